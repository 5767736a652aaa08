"""ε* against kmp/kmm over an ensemble of seeds, beside the paper's table (docs/theory.md §2, issue 5).

For each ratio the default cells of the seeds (package data, :data:`jaxseep.cell.DEFAULT_SEEDS`)
are compressed with the shipped defaults (plate 0.025 µm/s, dt 0.01 s, to ε = 0.7; ratios above
the paper's range to ε = 0.85) and ``ε*`` is recorded per seed, with mean and spread over the
seeds that seeped. Three groups of ratios:

- ``paper``: the paper's six ratios (the table's targets);
- ``below``: lower ratios, to find where the cell cannot hold its cytoplasm at all (it seeps
  during the relaxation at that kmp, before the plate moves);
- ``above``: ratios well above the range.

``python -m benchmarks.experiments.cell_eps_star [--quick] [--group paper] [--seeds N]`` writes
``results/cell_eps_star[_GROUP].json`` and ``.png``; ``--merge`` combines the group files into
``results/cell_eps_star.json`` and its figure. ``--quick``: the reduced cell, two ratios, one
seed.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

GROUPS = {
    "paper": [0.0445, 0.0593, 0.0667, 0.0711, 0.0741, 0.0762],
    "below": [0.025, 0.03, 0.035, 0.04, 0.0425],
    "above": [0.1, 0.15, 0.25],
}


def _run_group(ratios, seeds, config, eps_max, log=print):
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxseep.cell import compress, eps_star_summary, load_cell

    cells = [load_cell(s, config) for s in seeds]
    rows = []
    for r in ratios:
        t0 = time.perf_counter()
        res = [compress(c, r, eps_max=eps_max) for c in cells]
        summ = eps_star_summary(res)
        row = {"kmp_ratio": r, **summ, "status_all": [x.status for x in res],
               "seeped_particle_all": [x.seeped_particle for x in res],
               "gap_all": [x.gap for x in res], "steps_all": [x.steps for x in res],
               "eps_end_all": [float(x.eps[-1]) if len(x.eps) else 0.0 for x in res],
               "max_plate_force_all": [float(np.max(x.plate_force)) if len(x.plate_force)
                                       else 0.0 for x in res],
               "wall_time_s": time.perf_counter() - t0, "eps_max": eps_max}
        rows.append(row)
        log(json.dumps({k: row[k] for k in ("kmp_ratio", "eps_star_mean", "eps_star_std",
                                            "eps_star_all", "n_held", "n_seeped_before",
                                            "wall_time_s")}))
    return rows


def _figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    from jaxseep.plots.cell import eps_star_table

    rows = sorted(rows, key=lambda r: r["kmp_ratio"])
    fig = eps_star_table([r["kmp_ratio"] for r in rows], [r["eps_star_mean"] for r in rows],
                         [r["eps_star_std"] for r in rows],
                         all_values=[r["eps_star_all"] for r in rows])
    ax = fig.axes[0]
    before = [(r["kmp_ratio"], r["n_seeped_before"] / len(r["status_all"])) for r in rows
              if r["n_seeped_before"]]
    if before:
        ax.scatter([b[0] for b in before], [0.0] * len(before), marker="x", color="C3",
                   s=[20 + 60 * b[1] for b in before], zorder=6,
                   label="seeped before compression\n(size: fraction of seeds)")
    held = [(r["kmp_ratio"], r["eps_max"]) for r in rows if r["n_held"]]
    if held:
        ax.scatter([h[0] for h in held], [h[1] for h in held], marker="^", color="C2",
                   zorder=6, label="no seepage up to ε_max")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_ylim(0, 0.9)
    fig.savefig(path, dpi=130)


def run(quick: bool = False, group: str = "paper", n_seeds=None) -> dict:
    from benchmarks._common import results_dir, write_json
    from jaxseep.cell import CellConfig, DEFAULT_SEEDS, PAPER_TABLE

    if quick:
        config, ratios, seeds = CellConfig.small(), [0.0445, 0.0762], [0]
    else:
        config, ratios = CellConfig(), GROUPS[group]
        seeds = list(DEFAULT_SEEDS)[: (n_seeds or len(DEFAULT_SEEDS))]
    eps_max = 0.85 if group == "above" else 0.7
    t0 = time.perf_counter()
    rows = _run_group(ratios, seeds, config, eps_max)
    data = {"group": group, "seeds": seeds, "config": config.as_dict(), "rows": rows,
            "paper": {str(k): v for k, v in PAPER_TABLE.items()},
            "wall_time_s": time.perf_counter() - t0}
    if group == "paper" or quick:
        data["deviation_from_paper"] = {
            str(r["kmp_ratio"]): (None if r["eps_star_mean"] is None else
                                  r["eps_star_mean"] - PAPER_TABLE[r["kmp_ratio"]])
            for r in rows if r["kmp_ratio"] in PAPER_TABLE}
    name = "cell_eps_star" if (quick or group == "paper") else f"cell_eps_star_{group}"
    write_json(name, data, quick=quick)
    _figure(rows, results_dir(quick) / f"{name}.png")
    return data


def merge() -> dict:
    from benchmarks._common import RESULTS, write_json

    rows = []
    for name in ("cell_eps_star", "cell_eps_star_below", "cell_eps_star_above"):
        p = RESULTS / f"{name}.json"
        if p.exists():
            rows += json.loads(p.read_text())["rows"]
    _figure(rows, RESULTS / "cell_eps_star_all.png")
    data = {"rows": sorted(rows, key=lambda r: r["kmp_ratio"])}
    write_json("cell_eps_star_all", data)
    return data


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--group", default="paper", choices=sorted(GROUPS))
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--merge", action="store_true")
    a = ap.parse_args()
    if a.merge:
        merge()
    else:
        run(quick=a.quick, group=a.group, n_seeds=a.seeds)
