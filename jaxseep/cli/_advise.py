"""``jaxseep advise``: which design change raises the maximum seepage force most (the paper's
claims C1–C6 of docs/theory.md, made quantitative by :func:`jaxseep.analytic.advise`)."""

from __future__ import annotations

import math

from jaxseep.cli._common import positive_float, print_json, report

LEVERS = ("kmp", "kmm", "rm", "rp")


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _factor(gain: float) -> str:
    return f"{gain:.6g}x" if gain < 1.01 else f"{gain:.4g}x"


_LIMIT_NAMES = {"kmp": "the rigid-contact limit kmp -> inf, (14)",
                "kmm": "the rigid-membrane limit kmm -> inf, (12)"}


def _lever_line(name, advice, step, rp):
    e = float(getattr(advice.elasticity, name))
    d = float(getattr(advice.direction, name))
    verb = "raising" if d > 0 else "lowering"
    change = 100.0 * (float(getattr(advice.step_gain, name)) - 1.0)
    gain = float(getattr(advice.max_gain, name))
    effect = "raises" if change >= 0 else "lowers"  # a step can overshoot the optimal rm
    line = (f"{verb} {name} by {100 * step:g}% {effect} max Fseep by {abs(change):.3g}% "
            f"(elasticity {e:+.3f})\n       ")
    if name in _LIMIT_NAMES:
        line += f"{verb} {name} can at most raise it {_factor(gain)} ({_LIMIT_NAMES[name]})"
    elif name == "rm" and not math.isfinite(gain):
        line += (f"no optimum in rm/rp from 1e-4 to 1e4 x max(1, kmp/kmm): max Fseep keeps "
                 f"growing as rm {'grows' if d > 0 else 'shrinks'}")
    elif name == "rm":
        best = float(advice.best_rm)
        line += (f"the best rm is {best:.4g} (rm/rp = {best / rp:.3g}), {_factor(gain)} today's "
                 f"force; past it a larger rm lowers max Fseep (claims C2/C6 turn there)")
    else:
        line += ("no bound: max Fseep keeps growing with rp (C1, ~ rp for large rp); "
                 "rp is the cytoplasm particle size, which sets the cell's particle density")
    return line


def _advise(args) -> int:
    from jaxseep import analytic
    from jaxseep.cli._analytic import params_from_args

    step = args.step / 100.0
    if not 0 < step < 1:
        raise ValueError(f"--step: must be a percentage between 0 and 100, got {args.step:g}")
    params = params_from_args(args)
    pore = getattr(args, "pore", 2)
    advice = analytic.advise(params, args.law, step, pore=pore)
    if not math.isfinite(float(advice.force)):
        raise ValueError("the solver did not converge for these parameters")
    if float(advice.force) == 0.0:
        raise ValueError("the probe is smaller than the pore and passes without touching "
                         "(max Fseep = 0): there is no force to raise")
    ranking = sorted(LEVERS, key=lambda n: -float(getattr(advice.step_gain, n)))
    if args.json:
        print_json(report("advise", args, {
            "law": args.law,
            "pore": pore,
            "force": float(advice.force),
            "step_percent": args.step,
            "elasticity": {n: float(getattr(advice.elasticity, n)) for n in LEVERS},
            "direction": {n: int(getattr(advice.direction, n)) for n in LEVERS},
            "step_gain": {n: float(getattr(advice.step_gain, n)) for n in LEVERS},
            "max_gain": {n: _finite_or_none(getattr(advice.max_gain, n)) for n in LEVERS},
            "best_rm": _finite_or_none(advice.best_rm),
            "ranking": ranking,
        }, converged=True))
        return 0
    where = "" if pore == 2 else f", pore of {pore} membrane particles"
    print(f"max Fseep = {float(advice.force):.4g} ({args.law} contact law{where}, "
          "units of the inputs)")
    print(f"levers, most effective per percent first ({args.step:g}% change of one at a time):")
    for i, name in enumerate(ranking, 1):
        print(f"  {i}. {_lever_line(name, advice, step, args.rp)}")
    print(f"  scaling kmp and kmm together by {args.step:g}% raises max Fseep by exactly "
          f"{args.step:g}% (C5), without bound")
    return 0


def register(subparsers) -> None:
    from jaxseep.cli._analytic import add_params_arguments

    a = subparsers.add_parser(
        "advise",
        help="which design change raises the maximum seepage force most",
        description="Design advisor (the paper's claims C1-C6 of docs/theory.md made quantitative): "
        "the elasticity of max Fseep with respect to kmp, kmm, rm, rp, the effect of a --step "
        "percent change of each, and how far "
        "each lever can raise max Fseep before its limit case (or the optimal radius) caps it.",
    )
    add_params_arguments(a)
    a.add_argument("--step", type=positive_float("step"), default=10.0,
                   help="size of the change of each lever, in percent (default 10)")
    a.set_defaults(func=_advise)
