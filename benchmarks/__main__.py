"""``python -m benchmarks [--quick] [--only NAME ...] [--list]``: run the benchmark suites.

The registry below lists suite modules in run order; each exposes ``run(quick: bool) -> dict``
and writes ``benchmarks/results/<name>.json`` (and usually a PNG). Suites whose module is not
there yet (or whose optional peer is not installed, signalled by ``ImportError`` at import) are
skipped with a message. To add a suite: write ``benchmarks/<name>.py`` with ``run`` and add its
name to ``SUITES`` (unregistered modules found in ``benchmarks/`` run too, after the listed ones).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
import traceback

SUITES = (
    "analytic_speed_accuracy",
    "dem_accuracy_cost",
    "dem_speed",
    "dem_scaling",
    "dem_kernels",
    "dem_ensemble",
)


def _discovered():
    """Suite modules present: the registry's order first, then any other ``benchmarks/<name>.py``
    (not starting with ``_``) alphabetically, so a new suite runs even before it is registered."""
    here = os.path.dirname(os.path.abspath(__file__))
    present = sorted(f[:-3] for f in os.listdir(here) if f.endswith(".py") and not f.startswith("_"))
    return [s for s in SUITES if s in present] + [s for s in present if s not in SUITES]


def _available():
    return _discovered()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (whole run < 5 min)")
    ap.add_argument("--only", action="append", metavar="NAME", help="run only this suite (repeatable)")
    ap.add_argument("--all", action="store_true",
                    help="also run the experiment scripts found in benchmarks/ (cell_*, proxies_*: "
                    "long; each is also runnable as python -m benchmarks.NAME)")
    ap.add_argument("--list", action="store_true", help="list the registered suites and exit")
    args = ap.parse_args(argv)

    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    if args.list:
        avail = _available()
        for s in list(SUITES) + [s for s in avail if s not in SUITES]:
            print(f"{s}{'' if s in avail else '  (module not present)'}")
        return 0
    if args.only:
        names = list(args.only)
    elif args.all:
        names = _available()
    else:  # the registered suites: the evidence of the README, --quick in < 5 min
        names = [s for s in SUITES if s in _available()]
    unknown = [n for n in names if n not in _available()]
    if unknown:
        print(f"--only: no such suite {unknown}; present: {_available()}", file=sys.stderr)
        return 2

    from benchmarks._common import log, machine_line

    log(f"machine: {machine_line()}")
    failed = []
    t_all = time.perf_counter()
    for name in names:
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(f"benchmarks.{name}")
        except ImportError as err:
            log(f"{name}: skipped ({err})")
            continue
        if not callable(getattr(mod, "run", None)):
            log(f"{name}: skipped (no run(quick) function: a helper module, not a suite)")
            continue
        log(f"{name}: start ({'quick' if args.quick else 'full'})")
        try:
            mod.run(quick=args.quick)
        except Exception:  # keep going: one broken suite must not hide the others
            traceback.print_exc()
            failed.append(name)
            log(f"{name}: FAILED after {time.perf_counter() - t0:.1f} s")
            continue
        log(f"{name}: done in {time.perf_counter() - t0:.1f} s")
    log(f"all done in {time.perf_counter() - t_all:.1f} s" + (f"; failed: {failed}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
