"""Does the initialisation's kmp matter? Shared cell vs a cell initialised at each ratio.

The shipped design (``docs/cell.md``): every compression starts from the seed's cell
initialised at ``init_kmp_ratio = 0.2`` and relaxed at the compression's own kmp. The
alternative initialises the cell at the compression's ratio (``CellConfig(init_kmp_ratio=r)``,
cached on disk). This suite compresses both for a few seeds at three ratios and records ``ε*``,
the diameter and whether the cell leaked during its initialisation. Writes
``results/cell_history.json`` (``--quick``: reduced cell, one seed, one ratio).
"""

from __future__ import annotations

import json
import time


def run(quick: bool = False, n_seeds: int = 4, ratios=(0.0445, 0.0593, 0.0762)) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import write_json
    from jaxseep.cell import CellConfig, compress, load_cell

    base = CellConfig.small() if quick else CellConfig()
    seeds = [0] if quick else list(range(n_seeds))
    ratios = [0.0762] if quick else list(ratios)
    rows = []
    t_all = time.perf_counter()
    for r in ratios:
        row = {"kmp_ratio": r, "seeds": seeds, "shared": [], "own": [], "own_diameter": [],
               "own_leaked_in_init": [], "shared_diameter": []}
        for s in seeds:
            shared = load_cell(s, base)
            own = load_cell(s, base.replace(init_kmp_ratio=r))
            a, b = compress(shared, r), compress(own, r)
            row["shared"].append(a.eps_star if a.status == "seeped" else a.status)
            row["own"].append(b.eps_star if b.status == "seeped" else b.status)
            row["shared_diameter"].append(shared.diameter)
            row["own_diameter"].append(own.diameter)
            row["own_leaked_in_init"].append(own.leaked)
        rows.append(row)
        print(json.dumps(row), flush=True)
    data = {"rows": rows, "wall_time_s": time.perf_counter() - t_all}
    write_json("cell_history", data, quick=quick)
    return data


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=4)
    a = ap.parse_args()
    run(quick=a.quick, n_seeds=a.seeds)
