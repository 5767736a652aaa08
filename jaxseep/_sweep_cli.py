"""``jaxseep sweep``: max seepage force over a grid of parameters, in one sharded call."""

from __future__ import annotations

import argparse
import math

import numpy as np

from jaxseep.cli import print_json


def _value_or_range(name: str):
    """``X`` or ``START:STOP:NUM`` (log-spaced, positive), for argparse ``type=``."""

    def parse(text: str):
        parts = text.split(":")
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number or START:STOP:NUM, got {text!r}") from None
        if len(parts) == 1:
            values = np.asarray(numbers[0])
        elif len(parts) == 3 and numbers[2] == int(numbers[2]) and numbers[2] >= 2:
            start, stop, num = numbers
            if not (start > 0 and stop > 0 and math.isfinite(start) and math.isfinite(stop)):
                raise argparse.ArgumentTypeError(f"range ends must be positive and finite, got {text!r}")
            values = np.geomspace(start, stop, int(num))
        else:
            raise argparse.ArgumentTypeError(f"must be a number or START:STOP:NUM with NUM >= 2, got {text!r}")
        if not np.all(np.isfinite(values) & (values > 0)):
            raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
        return values

    parse.__name__ = name
    return parse


def _sweep(args) -> int:
    from jaxseep.sweep import sweep_max_seepage

    grid = {k: getattr(args, k) for k in ("kmp", "kmm", "rm", "rp")}
    n_axes = sum(np.ndim(v) == 1 for v in grid.values())
    if n_axes == 0:
        raise ValueError("give at least one parameter as a range START:STOP:NUM (e.g. --kmp 1e3:1e7:50)")
    outputs = tuple(dict.fromkeys([args.output, "converged"]))
    result = sweep_max_seepage(**grid, law=args.law, pore=args.pore, outputs=outputs)
    if args.out:
        if n_axes > 2:
            raise ValueError("--out: a plot needs one or two swept parameters")
        import matplotlib

        matplotlib.use("Agg")
        fig = result.plot(args.output)
        fig.savefig(args.out, dpi=110)
    if args.json:
        print_json(result.to_json())
    else:
        data = np.asarray(result[args.output], dtype=float)
        shape = "x".join(str(n) for n in data.shape)
        print(f"{args.output} over a {shape} grid ({', '.join(result.axes)}) on {result.devices} device(s):")
        print(f"  min {np.nanmin(data):.6g}   max {np.nanmax(data):.6g}   "
              f"converged {int(result['converged'].sum())}/{result['converged'].size}")
        if args.out:
            print(f"  plot: {args.out}")
    return 0


def register(subparsers) -> None:
    from jaxseep.analytic._cli import _pore_count

    p = subparsers.add_parser(
        "sweep",
        help="max seepage force over a parameter grid (vectorised, sharded over devices)",
        description="Max seepage force (SPEC §1) over the grid spanned by the parameters given "
        "as START:STOP:NUM (log-spaced); the others are fixed values.",
    )
    for name, example in (("kmp", "1e3:1e7:50"), ("kmm", "1e5"), ("rm", "1e-6"), ("rp", "2e-7:3e-6:40")):
        p.add_argument(f"--{name}", type=_value_or_range(name), required=True, help=f"value or range, e.g. {example}")
    p.add_argument("--law", default="linear", choices=("linear", "hertz"))
    p.add_argument("--pore", type=_pore_count, default=2, help="membrane particles around the gap (default 2)")
    p.add_argument("--output", default="force",
                   choices=("force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"))
    p.add_argument("--out", help="write a plot (PNG/PDF/SVG) of the output over the grid")
    p.add_argument("--json", action="store_true", help="print the axes and values as JSON")
    p.set_defaults(func=_sweep)
