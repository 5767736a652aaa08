"""The paper's table (kmp/kmm, ε*) run with a recipe, seed by seed (docs/cell.md, "The
load-bearing cell"): 8-seed means at the six ratios beside the paper's, for the ``default``
and the ``paper`` recipe or for a variant given as CellConfig changes.

    python -m benchmarks.experiments.paper_recipe [--recipe paper] [--config '{"friction": 0.5}']
        [--theta '{"bond_rest": 0.04}'] [--seeds 0-7] [--ratios paper] [--workers 2]
        [--out paper_recipe] [--reuse paper_recipe,paper_recipe_heldout]

Every run is appended to ``benchmarks/results/<out>/runs.jsonl`` (a killed run resumes: the runs
already there, or in the folders of ``--reuse``, are not repeated); writes ``benchmarks/results/<out>.json`` (per ratio: the
seed-mean ε*, its spread, the counts of runs that held or leaked before compression, the
paper's value and the deviation; the rise at every step; D of the packings).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np


def _config(recipe_name, changes, theta):
    """The recipe's CellConfig with ``changes`` and its compression-time values with ``theta``."""
    from jaxseep import cell as jc

    rc = jc.recipe(recipe_name)
    config = rc.config.replace(**changes) if changes else rc.config
    return config, ({**rc.theta_dict, **(theta or {})} or None)


def _key(recipe_name, changes, theta, seed, ratio):
    """A run's key: the values in force (the recipe's digest and compression-time values), so
    that a recipe and the same values given as changes share their runs."""
    config, theta_all = _config(recipe_name, changes, theta)
    return json.dumps([config.digest(), theta_all, int(seed), round(float(ratio), 6)],
                      sort_keys=True)


def _work(args):
    recipe_name, changes, theta, seed, ratios, path = args
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxseep import cell as jc

    config, theta_all = _config(recipe_name, changes, theta)
    cell = jc.load_cell(seed, config)
    out = []
    for r in ratios:
        t0 = time.perf_counter()
        res = jc.run_compression(cell, r, theta=theta_all)
        row = {"key": _key(recipe_name, changes, theta, seed, r), "recipe": recipe_name,
               "config": changes, "theta": theta, "theta_in_force": theta_all, "seed": seed, "kmp_ratio": r, "status": res.status,
               "eps_star": res.eps_star, "gap": res.gap, "diameter": cell.diameter,
               "wall_s": time.perf_counter() - t0}
        with open(path, "a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(json.dumps({k: row[k] for k in ("seed", "kmp_ratio", "status", "eps_star",
                                               "wall_s")}), flush=True)
        out.append(row)
    return out


def summarise(rows, ratios, seeds, paper):
    table = []
    for r in ratios:
        sub = [x for x in rows if abs(x["kmp_ratio"] - r) < 1e-9 and x["seed"] in seeds]
        vals = [x["eps_star"] for x in sub if x["status"] == "seeped"]
        held = sum(x["status"] == "held" for x in sub)
        before = sum(x["status"] == "seeped_before_compression" for x in sub)
        # a run that held to eps_max counts at eps_max (a lower bound), flagged by n_held
        both = vals + [0.7] * held
        mean = float(np.mean(both)) if both else None
        target = paper.get(round(r, 4))
        table.append({"kmp_ratio": r, "n_runs": len(sub), "eps_star_all": [
            x["eps_star"] for x in sorted(sub, key=lambda x: x["seed"])],
            "eps_star_mean": mean, "eps_star_std": float(np.std(both, ddof=1)) if len(both) > 1
            else None, "n_held": held, "n_seeped_before": before, "paper": target,
            "deviation": (mean - target) if (mean is not None and target is not None) else None})
    means = [t["eps_star_mean"] for t in table]
    rises = [None if (a is None or b is None) else b - a for a, b in zip(means, means[1:])]
    devs = [abs(t["deviation"]) for t in table if t["deviation"] is not None]
    return {"table": table, "rises": rises,
            "rising_at_every_step": all(x is not None and x > 0 for x in rises),
            "max_abs_deviation": max(devs) if devs else None,
            "rms_deviation": float(np.sqrt(np.mean(np.square(devs)))) if devs else None,
            "within_0.03": bool(devs) and max(devs) <= 0.03 and len(devs) == len(table)}


def plot(data: dict, default_rows, path) -> None:
    """The recipe's seed means (± std, and each seed) against the paper's table and the default
    recipe's 8-seed means (``cell_eps_star_all.json``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = np.array([t["kmp_ratio"] for t in data["table"]])
    fig, ax = plt.subplots(figsize=(6, 4.2), layout="constrained")
    paper = np.array([t["paper"] for t in data["table"]])
    ax.fill_between(r, paper - 0.03, paper + 0.03, color="k", alpha=0.1, label="paper ± 0.03")
    ax.plot(r, paper, "ks-", label="paper")
    if default_rows:
        ax.plot([x["kmp_ratio"] for x in default_rows], [x["eps_star_mean"] for x in default_rows],
                "o--", color="0.45", label="default recipe (8 seeds)")
    m = np.array([np.nan if t["eps_star_mean"] is None else t["eps_star_mean"]
                  for t in data["table"]])
    sd = np.array([np.nan if t["eps_star_std"] is None else t["eps_star_std"]
                   for t in data["table"]])
    ax.errorbar(r, m, yerr=sd, fmt="r*-", capsize=3,
                label=f"{data['recipe']} recipe ({len(data['seeds'])} seeds, ± std)")
    for t in data["table"]:
        ys = [v for v in t["eps_star_all"] if v is not None]
        ax.plot([t["kmp_ratio"]] * len(ys), ys, ".", color="r", alpha=0.35, ms=4)
    ax.set_xlabel("kmp/kmm")
    ax.set_ylabel("ε*")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    from benchmarks._common import RESULTS, write_json
    from jaxseep.cell import PAPER_TABLE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default="paper")
    ap.add_argument("--config", default="{}", help="CellConfig changes (JSON)")
    ap.add_argument("--theta", default="null", help="compression-time values (JSON)")
    ap.add_argument("--seeds", default="0-7")
    ap.add_argument("--ratios", default="paper")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="paper_recipe")
    ap.add_argument("--reuse", default="", help="other results folders whose runs count too "
                    "(comma-separated names; e.g. a table of more seeds from two runs)")
    a = ap.parse_args(argv)
    changes, theta = json.loads(a.config), json.loads(a.theta)
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi) + 1)) if hi else [int(s) for s in a.seeds.split(",")]
    ratios = sorted(PAPER_TABLE) if a.ratios == "paper" else [float(r) for r in
                                                               a.ratios.split(",")]
    folder = RESULTS / a.out
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "runs.jsonl"
    done = {}
    for runs in [RESULTS / n / "runs.jsonl" for n in a.reuse.split(",") if n] + [path]:
        if runs.exists():
            for line in runs.read_text().splitlines():
                row = json.loads(line)
                done[row["key"]] = row
    tasks = []
    for s in seeds:
        todo = [r for r in ratios if _key(a.recipe, changes, theta, s, r) not in done]
        if todo:
            tasks.append((a.recipe, changes, theta, s, todo, str(path)))
    if tasks:
        with mp.get_context("spawn").Pool(max(1, min(a.workers, len(tasks)))) as pool:
            for rows in pool.imap_unordered(_work, tasks):
                for row in rows:
                    done[row["key"]] = row
    rows = [done[_key(a.recipe, changes, theta, s, r)] for s in seeds for r in ratios
            if _key(a.recipe, changes, theta, s, r) in done]
    paper = {round(k, 4): v for k, v in PAPER_TABLE.items()}
    summary = summarise(rows, ratios, seeds, paper)
    from jaxseep.cell.recipes import COMPRESSION_TERMS

    config, theta_all = _config(a.recipe, changes, theta)
    terms = {k: getattr(config, k) for k in COMPRESSION_TERMS if getattr(config, k) is not None}
    write_json(a.out, {"recipe": a.recipe, "config_changes": changes, "theta": theta,
                       "compression_terms": terms, "theta_in_force": theta_all,
                       "seeds": seeds, "ratios": ratios,
                       "diameter_range": [min(r["diameter"] for r in rows),
                                          max(r["diameter"] for r in rows)] if rows else None,
                       **summary, "runs": rows})
    default_file = RESULTS / "cell_eps_star_all.json"
    default_rows = []
    if default_file.exists():
        default_rows = [x for x in json.loads(default_file.read_text())["rows"]
                        if any(abs(x["kmp_ratio"] - r) < 1e-9 for r in ratios)]
    plot({"recipe": a.recipe if not changes else "variant", "seeds": seeds, **summary},
         default_rows, RESULTS / f"{a.out}.png")
    print(json.dumps({k: summary[k] for k in ("rises", "max_abs_deviation", "rms_deviation",
                                               "within_0.03")}))
    for t in summary["table"]:
        print(t["kmp_ratio"], t["eps_star_mean"], t["paper"], t["n_held"], t["n_seeped_before"])


if __name__ == "__main__":
    main()
