"""``jaxseep sweep``: a parameter grid in one vectorised call, sharded over the devices.

Two modes, one parser:

- analytic (default): the max seepage force (docs/theory.md §1) over the grid spanned by ``--kmp --kmm
  --rm --rp``, each a value or a log-spaced range ``START:STOP:NUM``;
- ``--dem``: ``ε*`` of the cell (docs/theory.md §2) for an ensemble of seeds x kmp/kmm ratios
  (:func:`jaxseep.sweep.sweep_cell`): fanned out over the cores (CPU) or the processes of a
  ``jax.distributed`` job, or every member in one jitted, vmapped program (GPU), with the
  per-ratio ensemble statistics and the figure of ε* against kmp/kmm (docs/scale.md).

The options of one mode are refused in the other (one line naming the option, exit 2).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from jaxseep.cli._common import DPI, dpi_value, positive_float, print_json, report

#: options (argparse ``dest``) of each mode; ``--law``, ``--out``, ``--json`` are shared
_ANALYTIC_ONLY = ("kmp", "kmm", "rm", "rp", "pore", "output", "units")
_DEM_ONLY = ("kmp_ratio", "seeds", "seed", "small", "plate_speed", "eps_max", "dt",
             "quiet", "workers", "strategy", "partial", "process_id",
             "num_processes", "coordinator", "no_proxies")


#: Limits of one sweep: points per axis, points in the grid (about 100 bytes each while
#: solving), DEM seeds (each one not shipped or cached takes minutes to initialise).
MAX_AXIS = 10 ** 7
MAX_GRID = 2 * 10 ** 7
MAX_SEEDS = 4096


def _count(num: float, text: str) -> int:
    """The NUM of a START:STOP:NUM range: an integer >= 2 and at most :data:`MAX_AXIS`."""
    if not (math.isfinite(num) and num == int(num) and num >= 2):
        raise argparse.ArgumentTypeError(
            f"a range is START:STOP:NUM with an integer NUM >= 2, got {text!r}")
    if num > MAX_AXIS:
        raise argparse.ArgumentTypeError(
            f"NUM = {num:.3g} points exceeds the limit of {MAX_AXIS:.0e} per axis (about "
            f"{num * 100 / 2 ** 30:.3g} GiB), got {text!r}")
    return int(num)


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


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
        elif len(parts) == 3:
            start, stop, num = numbers
            num = _count(num, text)
            if not (start > 0 and stop > 0 and math.isfinite(start) and math.isfinite(stop)):
                raise argparse.ArgumentTypeError(f"range ends must be positive and finite, got {text!r}")
            values = np.geomspace(start, stop, num)
        else:
            raise argparse.ArgumentTypeError(f"must be a number or START:STOP:NUM with NUM >= 2, got {text!r}")
        if not np.all(np.isfinite(values) & (values > 0)):
            raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
        return values

    parse.__name__ = name
    return parse


def _ratio_list(text: str) -> np.ndarray:
    """kmp/kmm ratios: ``R``, a comma list ``R1,R2,...`` or ``START:STOP:NUM`` (NUM values,
    *linearly* spaced, both ends included), for argparse ``type=``."""
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise argparse.ArgumentTypeError(
                    f"a range is START:STOP:NUM (linear, NUM >= 2 values), got {text!r}")
            if not all(math.isfinite(v) and v > 0 for v in parts[:2]):
                raise argparse.ArgumentTypeError(
                    f"range ends must be positive and finite, got {text!r}")
            with np.errstate(all="ignore"):  # the values are checked below
                values = np.linspace(parts[0], parts[1], _count(parts[2], text))
        else:
            values = np.asarray([float(p) for p in text.split(",")], float)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be R, R1,R2,... or START:STOP:NUM, got {text!r}") from None
    if not np.all(np.isfinite(values) & (values > 0)):
        raise argparse.ArgumentTypeError(f"ratios must be positive and finite, got {text!r}")
    if np.unique(values).size != values.size:
        raise argparse.ArgumentTypeError(f"repeated ratio in {text!r}")
    return values


_ratio_list.__name__ = "kmp-ratio"


def _seed_list(text: str) -> list:
    """Seeds: ``N`` (the ensemble 0..N-1, as ``jaxseep cell --seeds N``), ``A-B`` (A to B
    inclusive) or a comma list of seeds and ranges ``0,2,5-7``, for argparse ``type=``."""
    text = text.strip()
    try:
        if text.isdigit():
            n = int(text)
            if n < 1:
                raise argparse.ArgumentTypeError(f"N must be at least 1, got {n}")
            if n > MAX_SEEDS:
                raise argparse.ArgumentTypeError(
                    f"at most {MAX_SEEDS} seeds in one sweep (each seed that is not shipped or "
                    f"cached takes minutes to initialise), got {n}")
            return list(range(n))
        seeds = []
        for item in text.split(","):
            a, sep, b = item.strip().partition("-")
            if not a.strip().isdigit() or (sep and not b.strip().isdigit()):
                raise ValueError
            lo, hi = int(a), int(b) if sep else int(a)
            if hi < lo:
                raise argparse.ArgumentTypeError(f"range {item.strip()!r} runs backwards")
            if hi - lo >= MAX_SEEDS:
                raise argparse.ArgumentTypeError(
                    f"at most {MAX_SEEDS} seeds in one sweep, got the range {item.strip()!r}")
            seeds.extend(range(lo, hi + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be N, A-B or a list like 0,2,5-7 of non-negative integers, got {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"repeated seed in {text!r}")
    if len(seeds) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(
            f"at most {MAX_SEEDS} seeds in one sweep (each seed that is not shipped or cached "
            f"takes minutes to initialise), got {len(seeds)}")
    return seeds


_seed_list.__name__ = "seeds"

#: at most this many worker processes on one machine
MAX_WORKERS = 1024


def _worker_count(text: str) -> int:
    """``--workers``: an integer in ``[1, MAX_WORKERS]``, for argparse ``type=``."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if not 1 <= n <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"must lie in [1, {MAX_WORKERS}], got {n}")
    return n


_worker_count.__name__ = "workers"


def _check_modes(args) -> None:
    """One line naming the first option that belongs to the other mode."""
    def given(dest):
        v = getattr(args, dest)
        return v is not None and v is not False

    if args.dem:
        for dest in _ANALYTIC_ONLY:
            if given(dest):
                hint = " (the DEM sweep takes --kmp-ratio)" if dest in ("kmp", "kmm") else ""
                raise ValueError(f"{_flag(dest)}: an option of the analytic sweep, not of --dem{hint}")
    else:
        for dest in _DEM_ONLY:
            if given(dest):
                raise ValueError(f"{_flag(dest)}: an option of the DEM sweep; add --dem")


def _check_out(path, option="--out", table_only=False) -> None:
    """Refuse an output path that cannot be written, before the (possibly long) run: a plot
    (.png, .pdf, .svg, ...) or, for ``--out``, a table (.csv)."""
    if path is None:
        return
    if not str(path).strip():
        raise ValueError(f"{option}: an empty path; give a file name")
    from pathlib import Path

    from jaxseep.cli._common import check_output_file

    p = Path(path)
    suffix = p.suffix.lower().lstrip(".")
    if table_only and suffix != "csv":
        raise ValueError(f"{option}: a table is written as .csv, got {p.suffix or '(none)'!r}")
    if suffix != "csv":
        from matplotlib.figure import Figure

        if suffix not in Figure().canvas.get_supported_filetypes():
            raise ValueError(f"{option}: unknown format {p.suffix or '(none)'!r}; use .csv (a "
                             "table) or a plot: .png, .pdf, .svg, ...")
    if not p.parent.is_dir():
        raise ValueError(f"{option}: folder {str(p.parent)!r} does not exist")
    check_output_file(p, option)


def _is_table(path) -> bool:
    return bool(path) and str(path).lower().endswith(".csv")


def _write_files(args, result, output) -> dict:
    """The ``--out`` plot or table and the ``--table`` CSV; returns ``{kind: path}``."""
    files = {}
    tables = [args.table] if args.table else []
    if _is_table(args.out):
        tables.append(args.out)
    elif args.out:
        import matplotlib

        matplotlib.use("Agg")
        from jaxseep.dem.io import atomic_path

        style = {"title": args.title}
        if not args.dem:
            style.update(units=args.units or "SI", law=args.law or "linear", pore=args.pore)
        fig = result.plot(output, **style)
        with atomic_path(args.out) as tmp:
            fig.savefig(tmp, format=str(args.out).rsplit(".", 1)[-1], dpi=args.dpi)
        files["plot"] = str(args.out)
    units = None if args.dem else getattr(args, "units", None)
    for path in tables:
        files["table"] = str(result.write_csv(path, units=units))
    return files


def _write_or_hold(args, result, output):
    """``(files, error)``: :func:`_write_files`, an ``OSError`` of it (a full disk) held as
    the one-line error to raise once the result is printed."""
    from jaxseep.cli._outputs import write_error

    try:
        return _write_files(args, result, output), None
    except OSError as err:
        return {}, write_error(err, "--out" if args.out else "--table", args.out or args.table)


def _sweep(args) -> int:
    _check_modes(args)
    _check_out(args.out)
    _check_out(args.table, "--table", table_only=True)
    return _sweep_dem(args) if args.dem else _sweep_analytic(args)


def _sweep_analytic(args) -> int:
    from jaxseep.sweep import sweep_max_seepage

    for dest in ("kmp", "kmm", "rm", "rp"):
        if getattr(args, dest) is None:
            raise ValueError(f"{_flag(dest)}: required (a value or START:STOP:NUM), or use --dem "
                             "for the DEM sweep")
    grid = {k: getattr(args, k) for k in ("kmp", "kmm", "rm", "rp")}
    n_axes = sum(np.ndim(v) == 1 for v in grid.values())
    points = int(np.prod([np.size(v) for v in grid.values()], dtype=float))
    if points > MAX_GRID:
        raise ValueError(f"the grid has {points:.3g} points, more than the limit of "
                         f"{MAX_GRID:.0e} (about {points * 100 / 2 ** 30:.3g} GiB); use fewer "
                         "points per axis")
    if n_axes == 0:
        raise ValueError("give at least one parameter as a range START:STOP:NUM (e.g. --kmp 1e3:1e7:50)")
    if args.out and not _is_table(args.out) and n_axes > 2:
        raise ValueError("--out: a plot needs one or two swept parameters (a .csv table takes "
                         "any number)")
    output = args.output or "force"
    outputs = tuple(dict.fromkeys([output, "converged"]))
    result = sweep_max_seepage(**grid, law=args.law or "linear", pore=args.pore or 2, outputs=outputs)
    files, unwritten = _write_or_hold(args, result, output)
    if args.json:
        out = result.to_json()
        if files:
            out["files"] = files
        conv = bool(np.all(result["converged"]))
        print_json(report("sweep", args, out, law=args.law or "linear", pore=args.pore or 2,
                          converged=conv, status="ok" if conv else "partial",
                          in_force={"law": args.law or "linear", "pore": args.pore or 2,
                                    "units": args.units or "SI",
                                    "output": args.output or "force"}))
    else:
        data = np.asarray(result[output], dtype=float)
        shape = "x".join(str(n) for n in data.shape)
        print(f"{output} over a {shape} grid ({', '.join(result.axes)}) on {result.devices} device(s):")
        print(f"  min {np.nanmin(data):.6g}   max {np.nanmax(data):.6g}   "
              f"converged {int(result['converged'].sum())}/{result['converged'].size}")
        for kind, path in files.items():
            print(f"  {kind}: {path}")
    if unwritten is not None:  # the result is printed: now the one line of the write error
        raise unwritten
    return 0


def _sweep_dem(args) -> int:
    from jaxseep.cell import PAPER_TABLE, CellConfig, load_cell
    from jaxseep.cli._common import (cell_protocol, make_progress, check_kmp_ratio,
                                     enable_compile_cache, init_message)
    from jaxseep.sweep import sweep_cell

    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed: must be non-negative, got {args.seed}")
    seeds = [args.seed] if args.seed is not None else (args.seeds or [0])
    ratios = np.asarray(sorted(PAPER_TABLE) if args.kmp_ratio is None else args.kmp_ratio, float)
    config = CellConfig.small() if args.small else CellConfig()
    check_kmp_ratio(ratios.tolist(), config)
    protocol = cell_protocol(config, law=args.law, plate_speed=args.plate_speed, dt=args.dt,
                             eps_max=args.eps_max)
    fanout = _fanout_options(args)  # refused before any cell is initialised
    cell_name = "small" if args.small else "default"
    enable_compile_cache()
    missing = init_message(seeds, config)
    if missing:
        bar = make_progress(args)
        try:
            for s in missing:
                load_cell(s, config, progress=lambda st, d, t, s=s: bar(f"seed {s}: init {st}", d, t))
        finally:
            bar.close()
    kw = {"plate_speed": protocol.plate_speed, "eps_max": protocol.eps_max, "law": args.law,
          "dt": args.dt}
    kw.update(fanout)
    bar = make_progress(args) if kw["strategy"] != "vmap" else None
    n_members = len(seeds) * len(ratios)

    def members(done, total):
        if done:
            bar.line(f"member {int(done)}/{int(total)} finished")
        bar("sweep members (workers start and compile first)" if not done else
            "sweep members", done, total)

    try:
        if bar is not None:
            members(0, n_members)
        result = sweep_cell(seeds, ratios, config=config,
                            progress=None if bar is None else members, **kw)
    finally:
        if bar is not None:
            bar.close()
    group = kw.get("processes")
    if group is not None and group.process_id != 0:
        return 0  # process 0 reports the gathered table
    stats = result.ensemble("eps_star")
    paper = dict(PAPER_TABLE) if not args.small else None
    files, unwritten = _write_or_hold(args, result, "eps_star")
    if args.json:
        out = result.to_json()
        out.update(mode="dem", cell=cell_name, n_members=len(seeds) * ratios.size,
                   ensemble={k: _json_list(v) for k, v in stats.items()})
        if paper:
            out["paper"] = {"kmp_ratio": sorted(paper), "eps_star": [paper[r] for r in sorted(paper)]}
        if files:
            out["files"] = files
        fixed = result.fixed
        print_json(report("sweep", args, out, law=fixed["law"], pore=2, units="cell",
                          in_force={"law": fixed["law"], "pore": 2, "units": "um_nN",
                                    "strategy": fixed["strategy"], "dt": fixed["dt"],
                                    "plate_speed": fixed["plate_speed"],
                                    "eps_max": fixed["eps_max"], "seeds": seeds,
                                    "kmp_ratio": ratios.tolist()},
                          recipe=config.digest(),
                          files=[*out.get("files", {}).values(),
                                 *([args.partial] if args.partial else [])]))
        if unwritten is not None:
            raise unwritten
        return 0
    _print_table(result, stats, cell_name, paper)
    for k, v in files.items():
        print(f"wrote {k}: {v}")
    if unwritten is not None:  # the result is printed: now the one line of the write error
        raise unwritten
    return 0


def _check_partial(path) -> None:
    """``--partial``: a file this run can append to, and, if it exists, a table whose every
    line reads (a malformed line named FILE:LINE), before any work."""
    from jaxseep.cli._common import check_output_file
    from jaxseep.distribute import read_table

    check_output_file(path, "--partial")
    try:
        read_table(path)
    except ValueError as err:
        raise ValueError("--partial: " + str(err).removeprefix("table: ")) from None


def _fanout_options(args) -> dict:
    """``sweep_cell``'s strategy options from ``--strategy --workers --partial`` and the
    process group (``--process-id --num-processes --coordinator``, else ``JAXSEEP_*`` or SLURM's
    variables), checked before any work."""
    from pathlib import Path

    from jaxseep.distribute import process_group

    try:
        group = process_group(args.process_id, args.num_processes, args.coordinator)
    except ValueError as err:
        name, _, rest = str(err).partition(":")
        raise ValueError((_flag(name) if name.islower() else name) + ":" + rest) from None
    strategy = args.strategy or "auto"
    if args.no_proxies and strategy == "vmap":
        raise ValueError("--no-proxies: plain compressions fanned out, not --strategy vmap "
                         "(the batched proxies program)")
    if strategy == "vmap":
        for dest in ("workers", "partial"):
            if getattr(args, dest) is not None:
                raise ValueError(f"{_flag(dest)}: an option of the fan-out, not of "
                                 "--strategy vmap")
        if group is not None:
            raise ValueError("--num-processes: a multi-process sweep is a fan-out, not "
                             "--strategy vmap")
    if args.partial is not None:
        _check_partial(args.partial)
    if args.partial is not None and not Path(args.partial).parent.is_dir():
        raise ValueError(f"--partial: folder {str(Path(args.partial).parent)!r} does not exist")
    out = {"strategy": strategy}
    if args.no_proxies:
        out["proxies"] = False
    if args.workers is not None:
        out["workers"] = args.workers
    if args.partial is not None:
        out["table"] = args.partial
    if group is not None:
        out["processes"] = group
    return out


def _json_list(a):
    a = np.asarray(a)
    if a.dtype.kind in "iub":
        return a.tolist()
    return [None if not math.isfinite(v) else float(v) for v in a.astype(float)]


def _print_table(result, stats, cell_name, paper) -> None:
    f = result.fixed
    seeds = [int(s) for s in result.axes["seed"]]
    ratios = np.asarray(result.axes["kmp_ratio"], float)
    eps = np.asarray(result["eps_star"], float)
    before = np.asarray(result["seeped_before"], bool)
    how = (f"fanned out over {result.devices} process(es)" if f.get("strategy") == "fanout"
           else f"in one vmapped call on {result.devices} device(s)")
    print(f"ε* of the {cell_name} cell ({f['law']} law, plate {f['plate_speed']:g} µm/s, "
          f"dt {f['dt']:g} s, ε up to {f['eps_max']:g}): {len(seeds)} seed(s) x {ratios.size} "
          f"kmp/kmm {how}, {f['wall_time_s']:.1f} s"
          + ("" if f.get("proxies", True) else " (plain compressions: ε* alone, no proxies)"))

    def cell(v, held, bef):
        return "before" if bef else "held" if held else f"{v:.4f}"

    seed_cols = seeds if len(seeds) <= 8 else []
    head = f"  {'kmp/kmm':>8}" + "".join(f" {'seed ' + str(s):>8}" for s in seed_cols)
    head += f" {'mean':>8} {'std':>8} {'min':>8} {'max':>8} {'n':>3}"
    if paper:
        head += f" {'paper':>6}"
    print(head)
    for j, r in enumerate(ratios):
        row = f"  {r:>8.4g}"
        row += "".join(f" {cell(eps[i, j], not np.isfinite(eps[i, j]), before[i, j]):>8}"
                       for i in range(len(seed_cols)))
        for k in ("mean", "std", "min", "max"):
            v = stats[k][j]
            row += f" {v:>8.4f}" if np.isfinite(v) else f" {'-':>8}"
        row += f" {int(stats['n'][j]):>3}"
        if paper:
            match = [p for p in paper if abs(p - r) <= 1e-9 * max(abs(r), 1.0)]
            row += f" {paper[match[0]]:>6.2f}" if match else f" {'':>6}"
        print(row)
    print(f"  (n: seeds that seeped during the compression; held: no seepage up to ε = "
          f"{f['eps_max']:g}, so ε* >= {f['eps_max']:g}; before: seeped before the compression)")


def register(subparsers) -> None:
    from jaxseep.cli._common import pore_count

    p = subparsers.add_parser(
        "sweep",
        help="a parameter grid in one vectorised, sharded call: max seepage force, or "
        "ε* of the DEM cell over seeds x kmp/kmm (--dem)",
        description="Analytic (default): the max seepage force (docs/theory.md §1) over the grid spanned "
        "by --kmp --kmm --rm --rp, each a value or START:STOP:NUM (log-spaced). --dem: ε* of the "
        "paper's cell (docs/theory.md §2) for every seed x kmp/kmm, fanned out over the cores on "
        "CPU or one jitted, vmapped program sharded over the devices on GPU (--strategy); "
        "prints ε* per (seed, ratio) and the per-ratio mean, std "
        "(ddof=1), min and max over the seeds. Units (--dem): µm, s; kmp/kmm dimensionless.",
    )
    p.add_argument("--dem", action="store_true",
                   help="the DEM cell sweep (ε* over --seeds x --kmp-ratio) instead of the analytic one")
    a = p.add_argument_group("analytic sweep (default)")
    for name, example in (("kmp", "1e3:1e7:50"), ("kmm", "1e5"), ("rm", "1e-6"), ("rp", "2e-7:3e-6:40")):
        a.add_argument(f"--{name}", type=_value_or_range(name), default=None,
                       help=f"value or range, e.g. {example} (required)")
    a.add_argument("--pore", type=pore_count, default=None, help="membrane particles around the gap (default 2)")
    a.add_argument("--units", default=None, choices=("SI", "um_nN"),
                   help="the units the inputs are given in, named in the table's column names "
                   "(default SI: N, m; um_nN: nN, µm); the theory holds in any consistent units")
    a.add_argument("--output", default=None,
                   choices=("force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"),
                   help="the output to print and plot (default force)")
    d = p.add_argument_group("DEM sweep (--dem)")
    d.add_argument("--kmp-ratio", type=_ratio_list, default=None,
                   help="kmp/kmm: R, a list R1,R2,... or START:STOP:NUM (linear, ends included) "
                   "(default: the paper's six, 0.0445,0.0593,0.0667,0.0711,0.0741,0.0762)")
    seeds = d.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=_seed_list, default=None,
                       help="packing seeds: N (0..N-1, as 'jaxseep cell --seeds'), A-B (inclusive) "
                       "or a list 0,2,5-7 (default: seed 0; shipped default cells: 0-7)")
    seeds.add_argument("--seed", type=int, default=None, help="a single packing seed")
    d.add_argument("--small", action="store_true",
                   help="the reduced cell (60 membrane, 136 cytoplasm particles); no paper overlay")
    d.add_argument("--plate-speed", type=positive_float("plate-speed"), default=None,
                   help="plate speed [µm/s] (default 0.025, the paper's)")
    d.add_argument("--eps-max", type=positive_float("eps-max"), default=None,
                   help="stop at this ε if no seepage (default 0.7)")
    d.add_argument("--dt", type=positive_float("dt"), default=None,
                   help="time step [s] (default: the cell's, 0.01)")
    d.add_argument("--quiet", action="store_true",
                   help="no progress bar (cells initialised, fanned-out members)")
    d.add_argument("--progress-json", action="store_true",
                   help="progress as JSON lines on stderr, for scripts")
    f = p.add_argument_group(
        "DEM sweep: cores, processes, hosts (--dem; docs/scale.md)",
        "--strategy auto (default) fans the members out over the cores on CPU (one process "
        "per core, one member at a time each, bit for bit the serial run) and batches them "
        "in one vmapped program on a GPU or with several devices. A job of N processes "
        "(jax.distributed): member i (seed-major) runs on process i mod N; process 0 prints.")
    f.add_argument("--strategy", default=None, choices=("auto", "fanout", "vmap"),
                   help="how the members run (default auto)")
    f.add_argument("--no-proxies", action="store_true",
                   help="ε* alone: each member one plain compression (the run of 'jaxseep "
                   "cell', its ε* bit for bit, about a third of the proxies' cost), no "
                   "eps_proxy, eps_margin, margin_max; a fan-out (not --strategy vmap)")
    f.add_argument("--workers", type=_worker_count, default=None,
                   help="fan-out: worker processes on this machine (default: its cores; 1: "
                   "in this process)")
    f.add_argument("--partial", default=None, metavar="FILE",
                   help="fan-out: the partial table (JSON lines): each finished member is "
                   "appended, a rerun skips those already there (resume after a crash or "
                   "Ctrl-C)")
    f.add_argument("--process-id", type=int, default=None,
                   help="this process's id in [0, N) (default: $JAXSEEP_PROCESS_ID, or "
                   "$SLURM_PROCID with a coordinator)")
    f.add_argument("--num-processes", type=int, default=None,
                   help="N processes in the job (default: $JAXSEEP_NUM_PROCESSES, or "
                   "$SLURM_NTASKS with a coordinator)")
    f.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                   help="process 0's address for jax.distributed (default: "
                   "$JAXSEEP_COORDINATOR)")
    c = p.add_argument_group("both modes")
    c.add_argument("--law", default=None, choices=("linear", "hertz"),
                   help="contact law (default: linear; --dem: the cell's, linear)")
    c.add_argument("--out", help="write a table (.csv: one row per point, inputs and outputs, "
                   "units in the column names; docs/cli.md) or a plot (.png/.pdf/.svg): the "
                   "output over the grid, or (--dem) ε* against kmp/kmm, each seed and the mean "
                   "± std, with the paper's table for the default cell")
    c.add_argument("--table", default=None, metavar="FILE.csv",
                   help="also write the tidy table (CSV) here, beside an --out plot")
    c.add_argument("--dpi", type=dpi_value, default=float(DPI),
                   help=f"resolution of a PNG plot, 10 to 2400 (default {DPI})")
    c.add_argument("--title", action=argparse.BooleanOptionalAction, default=True,
                   help="a title above the plot: the law, pore and fixed values (default: yes)")
    c.add_argument("--json", action="store_true",
                   help="print one JSON object: axes, values (--dem: eps_star, eps_proxy, "
                   "eps_margin, margin_max, seeped_before, steps per seed x ratio; "
                   "--no-proxies: eps_star, seeped_before, steps), fixed, devices "
                   "(--dem: and ensemble, the per-ratio statistics)")
    p.set_defaults(func=_sweep)
