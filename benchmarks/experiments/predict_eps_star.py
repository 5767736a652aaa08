"""ε* predicted from the rest state against the exact ε* of the simulation (issue 28;
docs/theory.md §7, the load path of the drop).

The predictor (:func:`jaxseep.cell.predict.predict_eps_star`) reads one relaxation of each
cell at ``--rest-ratio`` (no compression) and predicts ε* at every ratio; nothing in it is
fitted to ε*. The exact ε* it is checked against:

- the shipped seeds 0-7 at the paper's six ratios: the 48 runs of
  ``results/pretension_margin.json`` (read, not rerun);
- held-out seeds (``--heldout``, default 8 9), never used while the law was written down:
  initialised (``load_cell`` caches them) and compressed here, one run per (seed, ratio),
  appended to ``results/predict_eps_star.jsonl`` as they come (the run resumes from it);
- beyond the table, ``results/cell_eps_star_all.json`` at kmp/kmm = 0.1 and 0.15 (seeds 0-3).

The inverse: the kmp giving ε* = 0.5 on seed 0 (:func:`jaxseep.cell.predict.kmp_for_eps_star`)
against ``jaxseep calibrate --target-eps 0.5`` (``--calibrate``: rerun here once, timed in the
same run; otherwise the recorded ``results/proxies_calibrate_default.json``). Timed as a
newcomer runs them, each command in a fresh process with empty caches: ``jaxseep advise --cell 0
--target-eps 0.5`` reading the shipped rest state, the same with ``--no-cache`` (one
relaxation, compiled), and ``jaxseep calibrate --target-eps 0.5``.

Stages: ``--exact`` (the held-out compressions, tens of minutes), then the default (rest states,
predictions, the table, the inverse and its timing, the figure). Writes
``results/predict_eps_star.json`` and ``.png``.

``nice -n 10 python -m benchmarks.experiments.predict_eps_star [--exact] [--heldout 8 9]
[--calibrate]``
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

RATIOS = (0.0445, 0.0593, 0.0667, 0.0711, 0.0741, 0.0762)
BEYOND = (0.1, 0.15)
SHIPPED = tuple(range(8))
RESULTS = Path(__file__).resolve().parents[1] / "results"
JSONL = RESULTS / "predict_eps_star.jsonl"
NAME = "predict_eps_star"
N_MEMBRANE = 155  # the default cell's
#: (seed, ratio) -> cytoplasm slot of the particle that seeped first in the exact run
SEEPED_SLOT = {}


def _rows():
    if not JSONL.exists():
        return []
    return [json.loads(s) for s in JSONL.read_text().splitlines() if s.strip()]


def _append(row):
    from benchmarks._common import append_jsonl

    append_jsonl(JSONL, row)


def run_exact(seeds, ratios):
    """The exact ε* of the held-out seeds (one compression per seed and ratio, resumable)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxseep.cell import compress, load_cell

    done = {(r["seed"], r["kmp_ratio"]) for r in _rows() if r.get("kind") == "exact"}
    for seed in seeds:
        t0 = time.perf_counter()
        cell = load_cell(seed)
        print(f"seed {seed}: D = {cell.diameter:.3f} um, leaked {cell.leaked}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        for r in ratios:
            if (seed, r) in done:
                continue
            t0 = time.perf_counter()
            c = compress(cell, r)
            row = {"kind": "exact", "seed": seed, "kmp_ratio": r, "status": c.status,
                   "eps_star": c.eps_star, "seeped_particle": c.seeped_particle, "gap": c.gap,
                   "diameter": cell.diameter, "steps": c.steps,
                   "wall_time_s": time.perf_counter() - t0}
            _append(row)
            print(json.dumps(row), flush=True)


def rest_of(seed, rest_ratio):
    """The seed's :class:`RestState` at ``rest_ratio`` (:func:`jaxseep.cell.predict.rest_state`:
    the shipped rest, else the stored one, else one relaxation, stored) and the call's wall time
    [s]."""
    from jaxseep.cell import load_cell
    from jaxseep.cell.predict import rest_state

    cell = load_cell(seed)
    t0 = time.perf_counter()
    rest = rest_state(cell, rest_ratio)
    return rest, time.perf_counter() - t0


def _cold_cli(argv):
    """Wall time [s] of ``python -m jaxseep ARGV`` in a new process with an empty jaxseep cache
    (no compiled program, no stored rest state or cell but the shipped ones), and its JSON."""
    import os
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory(prefix="jaxseep-cold-") as cache:
        env = dict(os.environ, JAXSEEP_CACHE=cache)
        env.pop("JAXSEEP_COMPILE_CACHE", None)
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "jaxseep", *argv], env=env, text=True,
                              capture_output=True)
        wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"jaxseep {' '.join(argv)}: exit {done.returncode}: "
                           f"{done.stderr[-1500:]}")
    return wall, json.loads(done.stdout)


def cold_commands(calibrate: bool):
    """The design question as a newcomer asks it, each in a fresh process with empty caches:
    ``advise --cell 0 --target-eps 0.5`` with the shipped rest state, the same relaxing the
    cell (``--no-cache``: what a cell of one's own costs), and, if ``calibrate``,
    ``calibrate --target-eps 0.5`` (the simulation's answer), all timed in this run."""
    import os

    out = {"load_1min_before": os.getloadavg()[0]}
    base = ["advise", "--cell", "0", "--target-eps", "0.5", "--json"]
    for name, argv in (("advise_shipped_rest", base), ("advise_relaxing", base + ["--no-cache"])):
        wall, res = _cold_cli(argv)
        out[name] = dict(command="jaxseep " + " ".join(argv), wall_s=wall, kmp=res["kmp"],
                         eps_star_predicted_at_kmp=res["eps_star_predicted_at_kmp"])
        print(f"{name}: {wall:.1f} s, kmp {res['kmp']:.4f}", flush=True)
    if calibrate:
        argv = ["calibrate", "--target-eps", "0.5", "--json", "--quiet"]
        wall, res = _cold_cli(argv)
        out["calibrate"] = dict(command="jaxseep " + " ".join(argv), wall_s=wall,
                                kmp=res.get("value"), eps_star=res.get("eps_star"),
                                converged=res.get("converged"))
        print(f"calibrate: {wall:.1f} s, kmp {res.get('value')}", flush=True)
        for name in ("advise_shipped_rest", "advise_relaxing"):
            out[name]["speedup_vs_calibrate"] = wall / out[name]["wall_s"]
        out["kmp_relative_difference"] = out["advise_shipped_rest"]["kmp"] / res["value"] - 1.0
    out["load_1min_after"] = os.getloadavg()[0]
    return out


def _exact_table():
    """``{(seed, ratio): eps_star}``: the shipped seeds from pretension_margin.json, the
    held-out seeds from this benchmark's JSONL, the beyond-table points from
    cell_eps_star_all.json (seeds 0-3)."""
    out, source = {}, {}
    for r in json.loads((RESULTS / "pretension_margin.json").read_text())["rows"]:
        out[(r["seed"], r["kmp_ratio"])] = r["eps_star"]
        source[(r["seed"], r["kmp_ratio"])] = "pretension_margin.json"
        SEEPED_SLOT[(r["seed"], r["kmp_ratio"])] = r["seeping"]["particle_slot"]
    for r in _rows():
        if r.get("kind") == "exact":
            out[(r["seed"], r["kmp_ratio"])] = r["eps_star"]
            source[(r["seed"], r["kmp_ratio"])] = JSONL.name
            if r.get("seeped_particle") is not None and r["seeped_particle"] >= 0:
                SEEPED_SLOT[(r["seed"], r["kmp_ratio"])] = r["seeped_particle"] - N_MEMBRANE
    for r in json.loads((RESULTS / "cell_eps_star_all.json").read_text())["rows"]:
        if r["kmp_ratio"] in BEYOND:
            for s, e in enumerate(r["eps_star_all"]):
                out[(s, r["kmp_ratio"])] = e
                source[(s, r["kmp_ratio"])] = "cell_eps_star_all.json"
    return out, source


def _mean(v):
    v = [x for x in v if x is not None]
    return float(np.mean(v)) if v else None


def _group(name, seeds, ratios, pred, exact):
    """Per ratio the seeds' predicted and exact ε* and the errors; the MAE of the seed means,
    the per-run MAE and the error distribution."""
    per_ratio, errs = [], []
    for r in ratios:
        ss = [s for s in seeds if exact.get((s, r)) is not None]
        p = [pred[(s, r)] for s in ss]
        e = [exact[(s, r)] for s in ss]
        d = [a - b for a, b in zip(p, e)]
        errs += d
        per_ratio.append(dict(
            kmp_ratio=r, seeds=ss, eps_pred=p, eps_exact=e, error=d,
            eps_pred_mean=_mean(p), eps_exact_mean=_mean(e),
            eps_pred_std=float(np.std(p, ddof=1)) if len(p) > 1 else None,
            eps_exact_std=float(np.std(e, ddof=1)) if len(e) > 1 else None,
            mean_error=_mean(d), mean_abs_error=_mean(np.abs(d))))
    means = [(x["eps_pred_mean"], x["eps_exact_mean"]) for x in per_ratio
             if x["eps_pred_mean"] is not None]
    per_seed = {}
    for s in seeds:
        d = [pred[(s, r)] - exact[(s, r)] for r in ratios if exact.get((s, r)) is not None]
        per_seed[str(s)] = _mean(np.abs(d))
    a = np.abs(errs)
    pm = [m[0] for m in means]
    em = [m[1] for m in means]
    return dict(
        group=name, seeds=list(seeds), per_ratio=per_ratio,
        mae_of_seed_means=_mean([abs(p - e) for p, e in means]),
        mae_of_seed_means_without_lowest=_mean([abs(p - e) for p, e in means[1:]]),
        mae_per_run=_mean(a), mean_error_per_run=_mean(errs),
        abs_error_quantiles={q: float(np.quantile(a, q)) for q in (0.5, 0.9, 1.0)},
        mae_per_seed=per_seed,
        pred_means_rise_at_every_step=bool(np.all(np.diff(pm) > 0)),
        exact_means_rise_at_every_step=bool(np.all(np.diff(em) > 0)))


def paper_recipe_group(rest_ratio, curve):
    """The same predictor (the drop's load path) on the ``paper`` recipe (docs/cell.md, "The
    load-bearing cell"): each seed's rest with the recipe's cytoskeleton and cytoplasm
    stiffness, against the recipe's exact ε* of ``results/paper_recipe.json``."""
    import jax.numpy as jnp

    from jaxseep.cell import load_cell, recipe
    from jaxseep.cell.predict import rest_state

    rc = recipe("paper")
    table = json.loads((RESULTS / "paper_recipe.json").read_text())
    seeds = table["seeds"]
    exact = {(s, row["kmp_ratio"]): e for row in table["table"]
             for s, e in zip(seeds, row["eps_star_all"])}
    pred = {}
    for s in seeds:
        rest = rest_state(load_cell(s, rc.config), rest_ratio, theta=rc.theta_dict)
        for r, e in zip(RATIOS, np.asarray(curve(rest, jnp.asarray(RATIOS)))):
            pred[(s, r)] = float(e)
    return _group("paper recipe, seeds 0-7 (the drop's load path)", seeds, RATIOS, pred, exact)


def _curve():
    """The predictor over a vector of ratios, one compiled program (the groups' curve)."""
    import jax

    from jaxseep.cell.predict import predict_eps_star

    return jax.jit(jax.vmap(predict_eps_star, in_axes=(None, 0)))


def paper_only(rest_ratio):
    """The stored results with the ``paper_recipe`` group recomputed (the same predictor and
    rest ratio; the other groups and the timings kept, said in ``paper_recipe_refreshed``)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import machine, write_json

    data = json.loads((RESULTS / f"{NAME}.json").read_text())
    if abs(float(data.get("rest_ratio", rest_ratio)) - rest_ratio) > 1e-12:
        raise SystemExit(f"--rest-ratio {rest_ratio} is not the stored run's "
                         f"{data['rest_ratio']}")
    curve = _curve()
    data["paper_recipe"] = paper_recipe_group(rest_ratio, curve)
    data["paper_recipe_refreshed"] = {
        "what": "the paper recipe's group recomputed alone after results/paper_recipe.json "
                "changed (the other groups and timings are those of the machine above)",
        "machine": machine()}
    write_json(NAME, data, directory=RESULTS)


def _slope(group, lo=0.0593, hi=0.0762):
    pr = {x["kmp_ratio"]: x for x in group["per_ratio"]}
    dl = math.log(hi / lo)
    return {k: (pr[hi][f"eps_{k}_mean"] - pr[lo][f"eps_{k}_mean"]) / dl
            for k in ("pred", "exact")}


def predict_all(rest_ratio, heldout, do_calibrate):
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import timeit, write_json
    from jaxseep.cell.predict import kmp_for_eps_star, predict, predict_eps_star

    exact, source = _exact_table()
    heldout = [s for s in heldout if all((s, r) in exact for r in RATIOS)]
    seeds = list(SHIPPED) + heldout
    all_ratios = jnp.asarray(RATIOS + BEYOND)
    rests, walls, pred, probe = {}, {}, {}, {}
    curve = _curve()
    for s in seeds:
        rests[s], walls[s] = rest_of(s, rest_ratio)
        eps = np.asarray(curve(rests[s], all_ratios))
        for r, e in zip(RATIOS + BEYOND, eps):
            pred[(s, r)] = float(e)
            probe[(s, r)] = int(predict(rests[s], r).probe)
        print(f"seed {s}: predicted {np.round(eps, 3)}", flush=True)
    # which probe seeps: its rank at rest (1 = the largest push/max of its gap at that ratio)
    ranks, same = [], 0
    for (s, r), slot in sorted(SEEPED_SLOT.items()):
        if s not in rests or r not in RATIOS:
            continue
        out_r = predict(rests[s], r)
        touching = np.asarray(rests[s].touching)
        m = np.where(touching, np.asarray(rests[s].push) / np.asarray(out_r.fmax), -1.0)
        ranks.append(int(np.sum(m > m[slot])) + 1 if touching[slot] else None)
        same += int(int(out_r.probe) == slot)
    known = [k for k in ranks if k is not None]
    seeping_rank = dict(
        runs=len(ranks), predicted_probe_is_the_seeping_one=same,
        seeping_probe_touching_at_rest=len(known),
        rank_median=float(np.median(known)) if known else None,
        rank_quantiles={q: float(np.quantile(known, q)) for q in (0.1, 0.5, 0.9)}
        if known else None,
        touching_probes_median=float(np.median([int(np.sum(np.asarray(rests[s].touching)))
                                                for s in rests])))
    # the same predictor from a relaxation at another ratio (the rest's sensitivity)
    other = 0.0593 if abs(rest_ratio - 0.0593) > 1e-9 else 0.0762
    pred_other = {}
    for s in SHIPPED:
        rest_o, _ = rest_of(s, other)
        for r, e in zip(RATIOS, np.asarray(curve(rest_o, jnp.asarray(RATIOS)))):
            pred_other[(s, r)] = float(e)
    sensitivity = _group(f"shipped seeds 0-7, rest at {other}", SHIPPED, RATIOS, pred_other,
                         exact)
    shipped = _group("shipped seeds 0-7", SHIPPED, RATIOS, pred, exact)
    paper = paper_recipe_group(rest_ratio, curve)
    held = _group(f"held-out seeds {heldout}", heldout, RATIOS, pred, exact) if heldout else None
    every = _group("all seeds", seeds, RATIOS, pred, exact)
    beyond = _group("beyond the table (seeds 0-3)", [0, 1, 2, 3], BEYOND, pred, exact)

    # the inverse on seed 0 (the calibrate default) and on the shipped seeds' mean
    rest0 = rests[0]
    kmp0, eps0, ok0 = kmp_for_eps_star(rest0, 0.5)
    timing = timeit(lambda: kmp_for_eps_star(rest0, 0.5), repeats=7, warmup=1, min_time=0.05)
    stack = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[rests[s] for s in SHIPPED])
    mean_curve = jax.jit(lambda k: jnp.mean(jax.vmap(
        lambda r: predict_eps_star(r, kmp=k))(stack)))
    lo, hi = float(kmp0) / 4, float(kmp0) * 4
    for _ in range(60):  # bisection of the seed-mean prediction (monotone in kmp)
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if float(mean_curve(mid)) >= 0.5 else (mid, hi)
    recorded = json.loads((RESULTS / "proxies_calibrate_default.json").read_text())
    calib = dict(source="results/proxies_calibrate_default.json (recorded)",
                 kmp=recorded["value"], eps_star=recorded["eps_star"],
                 wall_time_s=recorded["wall_time_s"], seed=recorded["seed"])
    rest_timing = None
    cold = cold_commands(do_calibrate)
    if cold.get("calibrate"):
        c = cold["calibrate"]
        calib = dict(source="jaxseep calibrate --target-eps 0.5, a fresh process, this run",
                     kmp=c["kmp"], eps_star=c["eps_star"], wall_time_s=c["wall_s"], seed=0,
                     converged=c["converged"])
    from jaxseep.cell import load_cell
    from jaxseep.cell.predict import rest_state

    cell0 = load_cell(0)
    walls_rest = []
    for _ in range(2):  # in this process: one relaxation (compiled at the first), the inverse
        t0 = time.perf_counter()
        rest_fresh = rest_state(cell0, rest_ratio, cache=False)
        kmp_fresh = float(kmp_for_eps_star(rest_fresh, 0.5)[0])
        walls_rest.append(time.perf_counter() - t0)
    rest_timing = dict(first_s=walls_rest[0], second_s=walls_rest[1],
                       kmp_same_as_stored=kmp_fresh == float(kmp0))
    fine = np.linspace(0.042, 0.16, 119)
    fine_curve = jax.jit(jax.vmap(lambda r: jnp.mean(jax.vmap(
        lambda rest: predict_eps_star(rest, r))(stack))))(jnp.asarray(fine))
    fine_curve = np.asarray(fine_curve)
    curve_seed_mean = dict(kmp_ratio=fine.tolist(), eps_pred_mean=[
        float(e) if np.isfinite(e) else None for e in fine_curve])
    inverse = dict(
        target_eps=0.5, seed=0, rest_ratio=rest_ratio,
        kmp_predicted=float(kmp0), kmp_ratio_predicted=float(kmp0) / 10.0,
        bracketed=bool(ok0), predicted_eps_there=float(eps0),
        exact_eps_star_at_calibrated_kmp=calib["eps_star"],
        calibrate=calib, relative_difference=float(kmp0) / calib["kmp"] - 1.0,
        inverse_time_s=timing,
        speedup_inverse_only=calib["wall_time_s"] / timing["min"],
        relaxation_and_inverse_s=rest_timing,
        speedup_with_relaxation=(None if rest_timing is None else dict(
            first=calib["wall_time_s"] / rest_timing["first_s"],
            second=calib["wall_time_s"] / rest_timing["second_s"])),
        kmp_for_seed_mean_0_5=math.sqrt(lo * hi), cold_commands=cold)
    out = dict(
        description=__doc__.split("\n\n")[0].replace("\n", " "),
        rest_ratio=rest_ratio, ratios=list(RATIOS), beyond=list(BEYOND),
        targets=dict(mae_of_seed_means=0.05, kmp_relative=0.05, speedup=100),
        shipped=shipped, heldout=held, all=every, beyond_table=beyond, paper_recipe=paper,
        rest_at_other_ratio=sensitivity, seeping_probe_rank_at_rest=seeping_rank,
        slope_d_eps_d_ln_kmp_0593_0762=dict(shipped=_slope(shipped),
                                            all=_slope(every)),
        critical_probe={f"{s}/{r}": probe[(s, r)] for s in seeds for r in RATIOS},
        curve_seed_mean=curve_seed_mean,
        relaxation_wall_time_s={str(s): walls[s] for s in seeds},
        exact_sources=sorted(set(source.values())), inverse=inverse)
    path = write_json(NAME, out, directory=RESULTS)
    _figure(out)
    print(f"wrote {path}")
    for g in (shipped, held, every, beyond, sensitivity, paper):
        if g:
            print(f"{g['group']}: MAE of seed means {g['mae_of_seed_means']:.4f}, per run "
                  f"{g['mae_per_run']:.4f}; means pred "
                  f"{[round(x['eps_pred_mean'], 3) for x in g['per_ratio']]} exact "
                  f"{[round(x['eps_exact_mean'], 3) for x in g['per_ratio']]}")
    print(json.dumps(inverse, indent=1))


def _figure(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    grid = out.get("curve_seed_mean")
    if grid:
        ax.plot(grid["kmp_ratio"], [np.nan if e is None else e for e in grid["eps_pred_mean"]],
                "-", color="C0", lw=1.0, alpha=0.7,
                label="predicted, mean of seeds 0-7")
    for key, color, label, dx in (("shipped", "C0", "seeds 0-7", 0.0),
                                  ("heldout", "C3", "held-out", 0.0008)):
        g = out.get(key)
        if not g:
            continue
        for x in g["per_ratio"]:
            r = x["kmp_ratio"] + dx
            ax.plot([r] * len(x["eps_exact"]), x["eps_exact"], ".", color=color, alpha=0.35,
                    ms=4)
        rr = [x["kmp_ratio"] + dx for x in g["per_ratio"]]
        ax.errorbar(rr, [x["eps_exact_mean"] for x in g["per_ratio"]],
                    yerr=[x["eps_exact_std"] or 0 for x in g["per_ratio"]], fmt="o",
                    color=color, capsize=3, label=f"exact, {label} (mean ± sd)")
        ax.errorbar(rr, [x["eps_pred_mean"] for x in g["per_ratio"]],
                    yerr=[x["eps_pred_std"] or 0 for x in g["per_ratio"]], fmt="s",
                    mfc="none", color=color, capsize=3, label=f"predicted, {label}")
    b = out["beyond_table"]
    rr = [x["kmp_ratio"] for x in b["per_ratio"]]
    ax.plot(rr, [x["eps_exact_mean"] for x in b["per_ratio"]], "o", color="C2",
            label="exact beyond the table (seeds 0-3)")
    ax.plot(rr, [x["eps_pred_mean"] for x in b["per_ratio"]], "s", mfc="none", color="C2",
            label="predicted beyond the table")
    inv = out["inverse"]
    ax.axhline(0.5, color="0.6", lw=0.8)
    ax.axvline(inv["kmp_ratio_predicted"], color="C1", lw=0.8,
               label=f"predicted kmp/kmm for ε* = 0.5 (seed 0): {inv['kmp_ratio_predicted']:.4f}")
    ax.axvline(inv["calibrate"]["kmp"] / 10.0, color="C1", ls=":", lw=1.0,
               label=f"calibrate (seed 0): {inv['calibrate']['kmp'] / 10.0:.4f}")
    ax.set_xlabel("kmp / kmm")
    ax.set_ylabel("ε*")
    ax.set_title("ε* predicted from the rest state vs the exact compression")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(RESULTS / f"{NAME}.png", dpi=130)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exact", action="store_true", help="run the held-out compressions")
    ap.add_argument("--heldout", type=int, nargs="*", default=[8, 9])
    ap.add_argument("--rest-ratio", type=float, default=0.0762,
                    help="kmp/kmm of the one relaxation per seed (default 0.0762)")
    ap.add_argument("--calibrate", action="store_true",
                    help="rerun calibrate --target-eps 0.5 on seed 0 once, timed here")
    ap.add_argument("--paper-only", action="store_true",
                    help="recompute only the paper recipe's group (after paper_recipe.json "
                    "changed) into the stored results, the rest kept as it is")
    args = ap.parse_args(argv)
    if args.paper_only:
        paper_only(args.rest_ratio)
        return 0
    if args.exact:
        run_exact(args.heldout, RATIOS)
        return 0
    predict_all(args.rest_ratio, args.heldout, args.calibrate)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
