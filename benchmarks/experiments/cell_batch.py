"""Ensembles of seeds: one vmapped batch against one cell after another (issue 5/6).

``compress_ensemble(cells, ratio, batched=True)`` runs the compression phase of several seeds as
one ``vmap`` over the compiled chunk; ``batched=False`` runs them one after another. Both run
the same dynamics (equal up to rounding: vmap may fuse the arithmetic differently; the ``ε*`` of
the seeds here come out identical, checked). On CPU the batch is slower. When
``results/cell_batch.json`` was written the batched chunk was a ``vmap`` of the single-cell
chunk, under which the neighbour-list rebuild (a ``lax.cond``) becomes a select that rebuilds
for every member at every step; it now rebuilds each member's table only when that member needs
it, and ``benchmarks/dem_ensemble.py`` measures the remaining gap against batch size. Writes
``results/cell_batch.json`` (``--quick``: 2 seeds).
"""

from __future__ import annotations

import argparse
import time


def run(quick: bool = False, n_seeds: int = 3, ratio: float = 0.0762) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import write_json
    from jaxseep.cell import CellConfig, compress_ensemble, load_cell

    config = CellConfig.small()
    seeds = list(range(2 if quick else n_seeds))
    cells = [load_cell(s, config) for s in seeds]
    out = {"config": "CellConfig.small()", "seeds": seeds, "kmp_ratio": ratio}
    for rep in ("compile+run", "run"):
        for batched in (False, True):
            t0 = time.perf_counter()
            res = compress_ensemble(cells, ratio, batched=batched, eps_max=0.7)
            wall = time.perf_counter() - t0
            key = f"{'batched' if batched else 'sequential'} ({rep})"
            steps = sum(r.steps for r in res)
            out[key] = {"wall_time_s": wall, "eps_star_all": [r.eps_star for r in res],
                        "steps_total": steps, "cell_steps_per_s": steps / wall}
            print(key, out[key], flush=True)
    out["identical"] = (out["batched (run)"]["eps_star_all"]
                        == out["sequential (run)"]["eps_star_all"])
    out["batched_over_sequential_time"] = (out["batched (run)"]["wall_time_s"]
                                           / out["sequential (run)"]["wall_time_s"])
    write_json("cell_batch", out, quick=quick)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    run(quick=a.quick, n_seeds=a.seeds)
