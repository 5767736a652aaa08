"""Convergence of ε* in the time step and the plate speed (quasi-staticity; docs/theory.md §2, issue 5).

At each ratio (the issue's 0.0593 and 0.0762, and the near-threshold 0.0445) the default cells
of a few seeds are compressed with the shipped defaults (dt = 0.01 s, plate 0.025 µm/s) and with
``dt / 2`` and ``speed / 2``; the change of ``ε*`` per seed and of the ensemble mean is recorded
(the target: below 0.02 at 0.0593 and 0.0762). ``python -m benchmarks.experiments.cell_convergence
[--quick] [--ratios 0.0593,0.0762] [--seeds N]`` writes ``results/cell_convergence.json``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

RATIOS = [0.0593, 0.0762, 0.0445]


def run(quick: bool = False, ratios=None, n_seeds: int = 4, name="cell_convergence",
        extra=()) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import write_json
    from jaxseep.cell import CellConfig, compress, load_cell

    if quick:
        config, ratios, seeds = CellConfig.small(), [0.0762], [0]
    else:
        config, seeds = CellConfig(), list(range(n_seeds))
        ratios = RATIOS if ratios is None else ratios
    base_dt, base_v = config.dt, 0.025
    variants = {"base": (base_dt, base_v), "dt/2": (base_dt / 2, base_v),
                "speed/2": (base_dt, base_v / 2)}
    if "speed/4" in extra:
        variants["speed/4"] = (base_dt, base_v / 4)
    cells = [load_cell(s, config) for s in seeds]
    rows = []
    t_all = time.perf_counter()
    for r in ratios:
        row = {"kmp_ratio": r, "seeds": seeds}
        for name_v, (dt, v) in variants.items():
            t0 = time.perf_counter()
            res = [compress(c, r, dt=dt, plate_speed=v) for c in cells]
            row[name_v] = {"dt": dt, "plate_speed": v,
                           "eps_star_all": [x.eps_star for x in res],
                           "status_all": [x.status for x in res],
                           "steps_all": [x.steps for x in res],
                           "wall_time_s": time.perf_counter() - t0}
        base = row["base"]["eps_star_all"]
        for name_v in [v for v in variants if v != "base"]:
            other = row[name_v]["eps_star_all"]
            diffs = [None if (a is None or b is None) else b - a for a, b in zip(base, other)]
            ok = [d for d in diffs if d is not None]
            row[name_v]["change_per_seed"] = diffs
            row[name_v]["max_abs_change"] = float(np.max(np.abs(ok))) if ok else None
            ma = [a for a in base if a is not None]
            mb = [b for b in other if b is not None]
            row[name_v]["change_of_mean"] = (float(np.mean(mb) - np.mean(ma)) if ma and mb
                                             else None)
        rows.append(row)
        print(json.dumps({"kmp_ratio": r, **{k: (row[k]["eps_star_all"],
                                                 row[k].get("max_abs_change"))
                                              for k in variants}}), flush=True)
    data = {"rows": rows, "config": config.as_dict(), "wall_time_s": time.perf_counter() - t_all}
    write_json(name, data, quick=quick)
    return data


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--ratios", default=None)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--name", default="cell_convergence")
    ap.add_argument("--speed4", action="store_true", help="also the plate speed / 4")
    a = ap.parse_args()
    ratios = None if a.ratios is None else [float(x) for x in a.ratios.split(",")]
    run(quick=a.quick, ratios=ratios, n_seeds=a.seeds, name=a.name,
        extra=("speed/4",) if a.speed4 else ())
