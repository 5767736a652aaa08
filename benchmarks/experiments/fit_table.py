"""The calibration of the default cell to the paper's ``(kmp/kmm, ε*)`` table over two unstated
parameters, ``k_cytoplasm`` and ``bond_rest`` (docs/cell.md, "Calibration to the paper's
table"), by :func:`jaxseep.cell.fit_table` on every core:

    python -m benchmarks.experiments.fit_table [--map-seeds 4] [--verify-seeds 8]
        [--factors 0.5,1,2] [--recipe paper] [--objective max] [--corrections 2]

Every run is appended to ``benchmarks/results/fit_table/runs.jsonl`` (a killed run resumes);
writes ``benchmarks/results/fit_table.json`` (the map of the rms over the grid, the surrogate's
minimum and path, the exact 8-seed means there against the paper, the runs it cost) and
``fit_table.png`` (the map; the fitted curve against the paper's and the default recipe's).
``--recipe NAME``: another named recipe's packings and compression terms (its ``k_cytoplasm`` and
``bond_rest`` factors count from the packing's values); its runs and results go to
``fit_table_NAME/`` and ``fit_table_NAME.json``/``.png``.
"""

from __future__ import annotations

import argparse
import sys
import time


def plot(data: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    p1, p2 = data["params"]
    g1, g2 = (np.asarray(data["grid"][p]) for p in (p1, p2))
    rms = np.asarray(data["map_rms"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    m = ax.pcolormesh(g2, g1, rms, shading="nearest", cmap="viridis")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(g2, [f"{v:.3g}" for v in g2])
    ax.set_yticks(g1, [f"{v:.3g}" for v in g1])
    ax.minorticks_off()
    for i, a in enumerate(g1):
        for j, b in enumerate(g2):
            ax.text(b, a, f"{rms[i, j]:.3f}", ha="center", va="center", color="w", fontsize=8)
    ax.plot(data["path"][p2], data["path"][p1], "r.-", ms=3, lw=1, label="optimiser path")
    ax.plot([data["fitted"][p2]], [data["fitted"][p1]], "r*", ms=12,
            label="fitted (best verified point)")
    if len(data.get("verified", [])) > 1:
        ax.plot([v["point"][p2] for v in data["verified"]],
                [v["point"][p1] for v in data["verified"]], "wx--", ms=7, lw=0.8,
                label="verified points (first minimum, then corrections)")
    ax.set_xlabel(f"{p2} [µm]")
    ax.set_ylabel(f"{p1} [nN/µm²]")
    ax.legend(loc="lower left", fontsize=8)
    fig.colorbar(m, ax=ax, label=f"rms of the {len(data['map_seeds'])}-seed mean ε* vs paper")
    r = np.asarray(data["ratios"])
    bx.plot(r, data["targets"], "ks-", label="paper")
    if data.get("default_means"):
        bx.plot(r, data["default_means"], "o--", color="0.5", label="default recipe (8 seeds)")
    v = np.asarray(data["verify_eps"])
    bx.errorbar(r, v.mean(axis=0), yerr=v.std(axis=0, ddof=1), fmt="r*-", capsize=3,
                label=f"fitted ({len(data['verify_seeds'])} seeds, ± std)")
    bx.fill_between(r, np.asarray(data["targets"]) - data["tol"],
                    np.asarray(data["targets"]) + data["tol"], color="k", alpha=0.1,
                    label=f"paper ± {data['tol']:g}")
    bx.set_xlabel("kmp/kmm")
    bx.set_ylabel("ε*")
    bx.legend(fontsize=8)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.experiments.fit_table")
    ap.add_argument("--map-seeds", type=int, default=3)
    ap.add_argument("--verify-seeds", type=int, default=8)
    ap.add_argument("--factors", default="k_cytoplasm=0.85,1,1.15;bond_rest=0.5,1,2",
                    help="NAME=F,F,F;NAME=F,F,F (the grid of each parameter, times its value)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--recipe", default="default")
    ap.add_argument("--objective", choices=("rms", "max"), default="rms")
    ap.add_argument("--corrections", type=int, default=0)
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import json

    from benchmarks._common import log, results_dir, write_json
    from jaxseep import cell as jc

    name = "fit_table" if args.recipe == "default" else f"fit_table_{args.recipe}"
    config = jc.recipe(args.recipe).config
    work = results_dir() / name
    work.mkdir(parents=True, exist_ok=True)
    factors = {name: [float(f) for f in fs.split(",")]
               for name, fs in (item.split("=") for item in args.factors.split(";"))}
    t0 = time.perf_counter()
    last = {"t": 0.0}

    def progress(done, total):
        if time.perf_counter() - last["t"] > 30 or done == total:
            last["t"] = time.perf_counter()
            log(f"fit_table: {done}/{total} runs")

    r = jc.fit_table(("k_cytoplasm", "bond_rest"), factors=factors,
                     map_seeds=tuple(range(args.map_seeds)),
                     verify_seeds=tuple(range(args.verify_seeds)), workers=args.workers,
                     config=config, objective=args.objective, corrections=args.corrections,
                     table=str(work / "runs.jsonl"), progress=progress)
    data = r.as_dict()
    ref = results_dir() / "cell_eps_star.json"
    if ref.exists():  # the default recipe's 8-seed means, for the figure
        rows = {round(row["kmp_ratio"], 6): row["eps_star_mean"]
                for row in json.loads(ref.read_text())["rows"]}
        data["default_means"] = [rows.get(round(q, 6)) for q in r.ratios]
        if None not in data["default_means"]:
            dev = [m - t for m, t in zip(data["default_means"], r.targets)]
            data["default_rms"] = (sum(d * d for d in dev) / len(dev)) ** 0.5
            data["default_max_dev"] = max(abs(d) for d in dev)
    data["recipe"] = args.recipe
    data["what"] = (f"k_cytoplasm and bond_rest of the {args.recipe} recipe fitted to the paper's "
                    "table: grid x map seeds, quadratic surrogate per ratio minimised by optax "
                    f"(Adam) in the box ({r.objective} of the seed means' deviations), exact eps* "
                    "of the verification seeds at the minimum"
                    + (f", {args.corrections} correction(s) of the surrogate by the verified "
                       "residual, the best verified point reported" if args.corrections else ""))
    data["protocol"] = {"plate_speed": 0.025, "eps_max": 0.7}
    data["wall_time_s"] = time.perf_counter() - t0  # of this call (a resumed fit: seconds)
    lines = [json.loads(x) for x in (work / "runs.jsonl").read_text().splitlines()[1:] if x]
    data["table_runs"] = len(lines)  # every grid tried, the first (0.5, 1, 2 for both) too
    data["table_member_seconds"] = sum(x.get("seconds", 0.0) for x in lines)
    write_json(name, data)
    plot(data, results_dir() / f"{name}.png")
    log(f"fit_table: fitted {r.fitted}; exact {len(r.verify_seeds)}-seed means "
        f"{[round(v, 3) for v in r.verify_means]} vs {r.targets}: rms {r.verify_rms:.4f}, "
        f"max dev {r.verify_max_dev:.4f} ({'within' if r.within_tol else 'NOT within'} "
        f"{r.tol}); {r.plain_runs} runs")


if __name__ == "__main__":
    sys.exit(main())
