"""DEM accuracy against cost: error against wall time for the three-particle and cell
scenes, as the numerical settings vary.

**Three-particle scene** (docs/theory.md §1): the seepage force measured by simulation (the staircase +
multisection protocol of :func:`jaxseep.dem.three_particle_seepage`, replicated here so that the
integrator and the time-step safety factor can be varied: the scene
:func:`jaxseep.dem.three_particle` takes them, the protocol does not) against the exact answer
:func:`jaxseep.analytic.max_seepage` (round-off accurate, see the analytic suite). Varied: the
bracket tolerance ``rtol`` (default 1e-3), the integrator (``"overdamped"``, default, or
``"verlet"``), the time-step safety factor ``dt_safety`` (default 0.5 of the critical step),
precision (float64; float32 in a subprocess with x64 off), for the linear and Hertz laws at
kmp/kmm = 1 (and 0.05, 20 in full mode); Rp = Rm. Wall time: the warm call (compiled), min over
interleaved rounds; the first call's time (compilation) is recorded too.

**Cell scene** (docs/theory.md §2): ``ε*`` and the plate-force curve of seed 0 of the default cell at
kmp/kmm = 0.0762, against a reference run with the smallest time step (dt/4 = 0.0025 s, float64,
default plate speed and skin), as dt, the plate speed and the neighbour-list skin vary.
``compress`` has no skin argument: the skin variants patch the ``cell_scene`` that ``jaxseep.cell.compress`` calls for
the run (the neighbour list is exact for any skin: a different skin changes only the cost and
the floating-point summation order). In ``--quick`` mode no cell run is made: the suite reuses
seed 0 at 0.0762 from ``results/cell_convergence.json`` (default, dt/2, speed/2; the dt/2 run as
the reference) and says so in its JSON.

``python -m benchmarks.dem_accuracy_cost [--quick] [--replot JSON]`` writes
``results[/quick]/dem_accuracy_cost.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import time

import numpy as np

NAME = "dem_accuracy_cost"
DEFAULT_TP = {"integrator": "overdamped", "dt_safety": 0.5, "rtol": 1e-3, "dtype": "float64"}
CELL_RATIO = 0.0762
CELL_SEED = 0


# ------------------------------------------------------------------------------------------------
# three-particle scene


def tp_configs(quick: bool):
    """The settings to measure: one-at-a-time variations around the shipped defaults."""
    out = []

    def add(ratio, law, **kw):
        c = dict(DEFAULT_TP, ratio=ratio, law=law)
        c.update(kw)
        if c not in out:
            out.append(c)

    if quick:
        add(1.0, "linear")
        add(1.0, "linear", rtol=1e-2)
        add(1.0, "linear", dt_safety=0.25)
        add(1.0, "linear", dt_safety=0.9)
        add(1.0, "linear", integrator="verlet")
        add(1.0, "hertz")
        add(1.0, "hertz", integrator="verlet")
        add(1.0, "linear", rtol=1e-4)
        add(1.0, "linear", dtype="float32")
        add(1.0, "linear", dtype="float32", rtol=1e-2)
        return out
    for law in ("linear", "hertz"):
        for ratio in (1.0, 0.05, 20.0):
            add(ratio, law)
            for rtol in (1e-2, 1e-4):
                add(ratio, law, rtol=rtol)
            add(ratio, law, integrator="verlet")
            add(ratio, law, dtype="float32")
            add(ratio, law, dtype="float32", rtol=1e-2)
            if ratio == 1.0:
                add(ratio, law, rtol=1e-5)
                for s in (0.1, 0.25, 0.9):
                    add(ratio, law, dt_safety=s)
                for s in (0.25, 0.9):
                    add(ratio, law, integrator="verlet", dt_safety=s)
                add(ratio, law, integrator="verlet", rtol=1e-4)
    return out


def _measure(c):
    """One seepage-force measurement of the scene at setting ``c`` (nondimensional: kmm = rm =
    rp = 1): the protocol of ``three_particle_seepage`` with the scene's options exposed."""
    from jaxseep.dem import HeldOrSeeped, gap_signed_distance, three_particle
    from jaxseep.dem import bracket_seepage_force

    ratio = c["ratio"]
    scene, params, state = three_particle(ratio, 1.0, 1.0, 1.0, c["law"],
                                          integrator=c["integrator"], dt_safety=c["dt_safety"])
    lo, hi, _, steps, holds = bracket_seepage_force(
        scene, params, state, until=HeldOrSeeped(rtol=c["rtol"] / 10.0),
        seeped=lambda s: np.asarray(gap_signed_distance(s.pos, 0, 1, 2)) <= 0.0,
        start_load=1e-3 * min(ratio, 1.0), rtol=c["rtol"], points=15, max_steps=400_000,
        chunk_steps=2000)
    return {"force": 0.5 * (lo + hi), "force_held": lo, "force_seeped": hi, "steps": int(steps),
            "holds": int(holds), "dt": float(params.dt),
            "float_dtype": str(np.asarray(state.pos[0]).dtype)}


def measure_tp(configs, rounds: int):
    """Measure ``configs`` in this process (its precision), interleaved rounds; min wall time."""
    from jaxseep import analytic

    rows = []
    for c in configs:
        t0 = time.perf_counter()
        try:
            first = _measure(c)
        except Exception as err:  # a setting that fails is a result too
            rows.append(dict(c, error=f"{type(err).__name__}: {err}"))
            continue
        rows.append(dict(c, **first, first_call_s=time.perf_counter() - t0, times_s=[]))
    for _ in range(rounds):
        for r in rows:
            if "error" in r:
                continue
            t0 = time.perf_counter()
            again = _measure(r)
            r["times_s"].append(time.perf_counter() - t0)
            r["repeatable"] = r.get("repeatable", True) and again["force"] == r["force"]
    for r in rows:
        exact = float(analytic.max_seepage(analytic.Params(r["ratio"], 1.0, 1.0, 1.0),
                                           r["law"]).force)
        r["exact"] = exact
        if "error" in r:
            continue
        r["wall_s"] = min(r["times_s"])
        r["rel_error"] = abs(r["force"] - exact) / exact
        # the exact answer must lie in the final bracket [held, seeped] up to the hold test's
        # tolerance (rtol / 10 of the load): otherwise the dynamics, not the bracket, is off
        r["bracket_contains_exact"] = bool(r["force_held"] * (1 - r["rtol"] / 10) <= exact
                                           <= r["force_seeped"] * (1 + r["rtol"] / 10))
    return rows


def _worker_f32(configs, rounds):
    """Run float32 settings in a subprocess with x64 off (jax's default float32)."""
    env = dict(os.environ, JAX_ENABLE_X64="0", JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-m", "benchmarks.dem_accuracy_cost", "--worker-f32",
                          json.dumps({"configs": configs, "rounds": rounds})],
                         cwd=root, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode != 0:
        return [dict(c, error=f"float32 worker failed: {out.stderr[-800:]}") for c in configs]
    return json.loads(out.stdout.strip().splitlines()[-1])


def check_shipped(rows):
    """The replicated protocol at the defaults must give what ``three_particle_seepage`` gives."""
    from jaxseep.dem import three_particle_seepage

    out = []
    for r in rows:
        if {k: r[k] for k in DEFAULT_TP} == DEFAULT_TP and "error" not in r:
            m = three_particle_seepage(r["ratio"], 1.0, 1.0, 1.0, r["law"], rtol=r["rtol"])
            out.append({"law": r["law"], "ratio": r["ratio"], "shipped_force": m.force,
                        "replica_force": r["force"], "identical": m.force == r["force"]})
    return out


# ------------------------------------------------------------------------------------------------
# cell scene


@contextlib.contextmanager
def _skin(skin):
    """Run ``compress`` with the neighbour-list skin ``skin`` [µm] (None: the default)."""
    from jaxseep.cell import _compress as _cell  # the scene the compression builds
    from jaxseep.dem import NeighborSpec

    if skin is None:
        yield
        return
    orig = _cell.cell_scene

    def patched(config, state, *, growth):
        sc = orig(config, state, growth=growth)
        return sc.replace(neighbors=NeighborSpec.for_state(state, skin=skin, capacity=24,
                                                           cell_capacity=12))

    _cell.cell_scene = patched
    try:
        yield
    finally:
        _cell.cell_scene = orig


def _curve_error(ref, var):
    """Plate-force curve error: RMS of the difference of F(ε) on the reference's ε samples over
    the range both runs cover, relative to the reference's largest force."""
    e_r, f_r = np.asarray(ref["eps"]), np.asarray(ref["plate_force"])
    e_v, f_v = np.asarray(var["eps"]), np.asarray(var["plate_force"])
    if e_r.size < 2 or e_v.size < 2:
        return None
    hi = min(e_r.max(), e_v.max())
    sel = (e_r >= max(e_r.min(), e_v.min())) & (e_r <= hi)
    if sel.sum() < 2:
        return None
    fv = np.interp(e_r[sel], e_v, f_v)
    return float(np.sqrt(np.mean((fv - f_r[sel]) ** 2)) / np.max(np.abs(f_r)))


def cell_variants():
    """(name, dt, plate_speed, skin): the reference first, then one-at-a-time variations."""
    from jaxseep.dem import NeighborSpec
    from jaxseep.cell import CellConfig, load_cell

    cfg = CellConfig()
    dt0, v0 = cfg.dt, 0.025
    default_skin = NeighborSpec.for_state(load_cell(CELL_SEED, cfg).state).skin
    return default_skin, [
        ("reference dt/4", dt0 / 4, v0, None),
        ("default", dt0, v0, None),
        ("dt/2", dt0 / 2, v0, None),
        ("dt*1.5", dt0 * 1.5, v0, None),
        ("speed*2", dt0, 2 * v0, None),
        ("speed/2", dt0, v0 / 2, None),
        (f"skin {0.5 * default_skin:.3g}", dt0, v0, 0.5 * default_skin),
        (f"skin {3 * default_skin:.3g}", dt0, v0, 3 * default_skin),
    ]


EXTRA_SEED = 1  # a second seed, fewer variants: is what seed 0 shows noise or trend?
EXTRA_VARIANTS = ("reference dt/4", "default", "dt*1.5", "speed*2")


def _cell_rows(cell, variants, default_skin, compress):
    rows = []
    for name, dt, v, skin in variants:
        try:
            with _skin(skin):
                if skin is not None:  # a new scene compiles: warm it first
                    compress(cell, CELL_RATIO, max_chunks=1)
                t0 = time.perf_counter()
                res = compress(cell, CELL_RATIO, dt=dt, plate_speed=v)
                wall = time.perf_counter() - t0
        except Exception as err:
            rows.append({"name": name, "dt": dt, "plate_speed": v, "skin": skin,
                         "seed": cell.seed, "error": f"{type(err).__name__}: {err}"})
            continue
        rows.append({"name": name, "seed": cell.seed, "dt": dt, "plate_speed": v,
                     "skin": default_skin if skin is None else skin, "status": res.status,
                     "eps_star": res.eps_star, "steps": int(res.steps), "wall_s": wall,
                     "eps": np.asarray(res.eps), "plate_force": np.asarray(res.plate_force)})
        print(json.dumps({k: rows[-1][k] for k in ("seed", "name", "eps_star", "steps",
                                                   "wall_s")}), flush=True)
    ref = rows[0]
    for r in rows:
        if "error" in r or "error" in ref:
            continue
        if r["eps_star"] is not None and ref["eps_star"] is not None:
            r["eps_star_error"] = abs(r["eps_star"] - ref["eps_star"])
        r["curve_error"] = _curve_error(ref, r)
    for r in rows:  # keep the JSON small: curves subsampled to <= 200 points
        for k in ("eps", "plate_force"):
            if k in r:
                a = r[k]
                r[k] = a[:: max(1, a.size // 200)]
    return rows


def run_cell():
    from jaxseep.cell import CellConfig, compress, load_cell

    cfg = CellConfig()
    default_skin, variants = cell_variants()
    out = {"source": "measured", "kmp_ratio": CELL_RATIO, "seed": CELL_SEED,
           "config": cfg.as_dict(), "default_skin_um": default_skin}
    for seed, key, vs in ((CELL_SEED, "rows", variants),
                          (EXTRA_SEED, "rows_seed1", [v for v in variants
                                                      if v[0] in EXTRA_VARIANTS])):
        cell = load_cell(seed, cfg)
        # compile once (default scene) so that the first timed run does not carry it
        t0 = time.perf_counter()
        compress(cell, CELL_RATIO, max_chunks=1)
        out[f"warmup_compile_s_seed{seed}"] = time.perf_counter() - t0
        out[key] = _cell_rows(cell, vs, default_skin, compress)
    return out


def reuse_cell_convergence():
    """--quick: seed 0 at 0.0762 from results/cell_convergence.json, dt/2 as the reference."""
    from benchmarks._common import RESULTS

    path = RESULTS / "cell_convergence.json"
    if not path.exists():
        return {"source": "none: results/cell_convergence.json absent and --quick makes no "
                          "cell run", "rows": []}
    d = json.loads(path.read_text())
    row = next((r for r in d["rows"] if abs(r["kmp_ratio"] - CELL_RATIO) < 1e-9), None)
    if row is None:
        return {"source": f"none: {CELL_RATIO} not in cell_convergence.json", "rows": []}
    i = row["seeds"].index(CELL_SEED)
    n = len(row["seeds"])
    rows = []
    for key, name in (("dt/2", "reference dt/2"), ("base", "default"), ("speed/2", "speed/2")):
        v = row[key]
        rows.append({"name": name, "dt": v["dt"], "plate_speed": v["plate_speed"],
                     "eps_star": v["eps_star_all"][i], "steps": v["steps_all"][i],
                     "wall_s": v["wall_time_s"] / n, "status": v["status_all"][i]})
    ref = rows[0]["eps_star"]
    for r in rows:
        r["eps_star_error"] = abs(r["eps_star"] - ref)
    return {"source": "reused from results/cell_convergence.json (its run of "
                      f"{d['machine']['date_utc']}); wall_s = the variant's time for "
                      f"{n} seeds / {n}; no plate-force curves stored there",
            "kmp_ratio": CELL_RATIO, "seed": CELL_SEED, "rows": rows}


# ------------------------------------------------------------------------------------------------
# front, plot, suite


TIME_NOISE = 1.15  # timings on the shared machine are not better than this (ratio)
ERR_MARGIN = 1.5  # errors closer than this ratio count as equal


def _front(points):
    """Indices of the points on the error-cost front, up to noise: a point is off the front
    only if another is no worse in both (time within TIME_NOISE, error within 1.05x) and clearly
    better in one (faster by TIME_NOISE, or more accurate by ERR_MARGIN)."""
    idx = []
    for i, (t, e) in enumerate(points):
        dominated = any(
            j != i and t2 <= t * TIME_NOISE and e2 <= e * 1.05
            and (t2 * TIME_NOISE < t or e2 * ERR_MARGIN < e)
            for j, (t2, e2) in enumerate(points))
        if not dominated:
            idx.append(i)
    return idx


def _tp_label(r):
    parts = []
    if r["integrator"] != DEFAULT_TP["integrator"]:
        parts.append(r["integrator"])
    if r["rtol"] != DEFAULT_TP["rtol"]:
        parts.append(f"rtol {r['rtol']:g}")
    if r["dt_safety"] != DEFAULT_TP["dt_safety"]:
        parts.append(f"dt x{r['dt_safety']:g}")
    if r["dtype"] != DEFAULT_TP["dtype"]:
        parts.append("f32")
    return ", ".join(parts) or "DEFAULT"


def analyse(data):
    """Front membership of the defaults (per law and ratio; per cell error measure)."""
    out = {"three_particle": [], "cell": {}}
    groups = {}
    for r in data["three_particle"]:
        if "rel_error" in r:
            groups.setdefault((r["law"], r["ratio"]), []).append(r)
    for (law, ratio), rs in groups.items():
        pts = [(r["wall_s"], max(r["rel_error"], 1e-17)) for r in rs]
        front = _front(pts)
        for i, r in enumerate(rs):
            r["on_front"] = i in front
        d = [r for r in rs if _tp_label(r) == "DEFAULT"]
        out["three_particle"].append({
            "law": law, "ratio": ratio,
            "default_on_front": bool(d and d[0]["on_front"]),
            "default_rel_error": d[0]["rel_error"] if d else None,
            "default_wall_s": d[0]["wall_s"] if d else None,
            "front": [(_tp_label(r), r["wall_s"], r["rel_error"]) for r in rs if r["on_front"]]})
    for rkey, tag in (("rows", ""), ("rows_seed1", "_seed1")):
        rows = [r for r in data["cell"].get(rkey, []) if "wall_s" in r
                and not r["name"].startswith("ref")]
        for key in ("eps_star_error", "curve_error"):
            rs = [r for r in rows if r.get(key) is not None]
            if not rs:
                continue
            front = _front([(r["wall_s"], r[key]) for r in rs])
            out["cell"][key + tag] = {
                "front": [rs[i]["name"] for i in front],
                "default_on_front": any(rs[i]["name"] == "default" for i in front)}
    return out


def plot(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(19, 6.8), gridspec_kw={"width_ratios": [1, 1, 1]})
    markers = {1.0: "o", 0.05: "s", 20.0: "^"}
    colors = {"overdamped": "tab:blue", "verlet": "tab:red"}
    for ax, law in zip(axes[:2], ("linear", "hertz")):
        rs = [r for r in data["three_particle"] if r["law"] == law and "rel_error" in r]
        seen = set()
        placed = []  # label positions used (log10 t, log10 e): offsets to avoid overlaps
        for r in sorted(rs, key=lambda r: (r["ratio"] != 1.0, r["wall_s"])):
            e = max(r["rel_error"], 1e-9)
            col = colors[r["integrator"]]
            face = col if r["dtype"] == "float64" else "none"
            ax.scatter(r["wall_s"], e, marker=markers.get(r["ratio"], "x"), s=45,
                       facecolors=face, edgecolors=col, alpha=0.85)
            name = _tp_label(r)
            if name == "DEFAULT":
                ax.scatter(r["wall_s"], e, s=280, facecolors="none", edgecolors="black",
                           linewidths=2, label=None if "def" in seen else "shipped default")
                seen.add("def")
            if r["ratio"] == 1.0 or name == "DEFAULT" or r["rtol"] != DEFAULT_TP["rtol"]:
                txt = name.replace("DEFAULT", "default")
                if r["ratio"] != 1.0:
                    txt += f" [{r['ratio']:g}]"
                x, y = np.log10(r["wall_s"]), np.log10(e)
                k = sum(1 for (px, py) in placed if abs(px - x) < 0.08 and abs(py - y) < 0.15)
                placed.append((x, y))
                ax.annotate(txt, (r["wall_s"], e), fontsize=7, xytext=(5, 3 - 9 * k),
                            textcoords="offset points", color=col)
        front = sorted([r for r in rs if r.get("on_front") and r["ratio"] == 1.0],
                       key=lambda r: r["wall_s"])
        if front:
            ax.step([r["wall_s"] for r in front], [max(r["rel_error"], 1e-9) for r in front],
                    where="post", color="gray", lw=0.8, ls="--", alpha=0.7,
                    label="front at kmp/kmm=1")
        failed = [r for r in data["three_particle"] if r["law"] == law and "error" in r]
        if failed:
            txt = "failed, not plotted (hold undecided\nin 400k steps):\n" + "\n".join(
                f"  kmp/kmm={r['ratio']:g}, {_tp_label(r)}" for r in failed[:8])
            ax.text(0.99, 0.99, txt, fontsize=7, transform=ax.transAxes, va="top", ha="right",
                    bbox=dict(fc="white", ec="gray", alpha=0.85))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time per measurement, warm [s]")
        ax.set_ylabel("|F_DEM − F_exact| / F_exact")
        ax.set_title(f"three-particle, {law} law: seepage force vs analytic.max_seepage\n"
                     "blue overdamped, red Verlet; hollow = float32; [ratio] if not 1",
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        for ratio, mk in markers.items():
            ax.scatter([], [], marker=mk, c="gray", s=45, label=f"kmp/kmm={ratio:g}")
        ax.legend(fontsize=7, loc="lower left")

    ax = axes[2]
    c = data["cell"]
    for key, mk, col, lab in (("eps_star_error", "o", "tab:green", "|ε* − ε*_ref|"),
                              ("curve_error", "D", "tab:purple",
                               "plate-force curve, RMS / max F_ref")):
        first = True
        for r in c["rows"]:
            if r.get(key) is None or r["name"].startswith("ref"):
                continue
            e = max(r[key], 1e-6)
            ax.scatter(r["wall_s"], e, marker=mk, c=col, s=50, label=lab if first else None)
            first = False
            ax.annotate(r["name"], (r["wall_s"], e), fontsize=8, xytext=(4, 3),
                        textcoords="offset points", color=col)
            if r["name"] == "default":
                ax.scatter(r["wall_s"], e, s=260, facecolors="none", edgecolors="black",
                           linewidths=2)
    for key, mk, col in (("eps_star_error", "o", "tab:green"), ("curve_error", "D", "tab:purple")):
        first = True
        for r in c.get("rows_seed1", []):
            if r.get(key) is None or r["name"].startswith("ref"):
                continue
            e = max(r[key], 1e-6)
            ax.scatter(r["wall_s"], e, marker=mk, facecolors="none", edgecolors=col, s=50,
                       label="seed 1 (hollow)" if first and key == "eps_star_error" else None)
            first = False
            ax.annotate(r["name"] + " s1", (r["wall_s"], e), fontsize=7, xytext=(4, -9),
                        textcoords="offset points", color=col)
    ref = next((r for r in c["rows"] if r["name"].startswith("ref") and "wall_s" in r), None)
    if ref is not None:
        ax.axvline(ref["wall_s"], color="gray", ls=":", lw=1)
        ax.text(ref["wall_s"], 0.98, f" {ref['name']}\n (reference)", fontsize=8, color="gray",
                transform=ax.get_xaxis_transform(), va="top")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time per compression [s]")
    ax.text(0.01, 0.01, "ε* of one seed: a first-passage event (±0.04 jumps);\n"
            "curve: RMS of F(ε) − F_ref(ε) over the common range", fontsize=7,
            transform=ax.transAxes, va="bottom", ha="left", color="gray")
    ax.set_ylabel("error vs reference")
    ax.set_title(f"cell scene: seed {c.get('seed', 0)}"
                 f"{' (filled), seed 1 (hollow)' if c.get('rows_seed1') else ''}, kmp/kmm={c.get('kmp_ratio', CELL_RATIO)}"
                 f" ({'measured' if c.get('source') == 'measured' else 'reused'}); "
                 "ring: default", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    if any(r.get("eps_star_error") is not None for r in c["rows"]):
        ax.legend(fontsize=8, loc="center right")
    m = data.get("machine", {})
    fig.suptitle(f"DEM error against wall time — {m.get('cpu', '?')}, {m.get('cores', '?')} "
                 f"cores, jax {m.get('jax', '?')}, {m.get('date_utc', '')}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(quick: bool = False, keep_cell: bool = False) -> dict:
    """The suite. ``keep_cell``: rerun only the three-particle part and keep the cell part of
    the existing results JSON (measured by this suite earlier; its date is recorded)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import log, machine, results_dir, write_json

    t_all = time.perf_counter()
    configs = tp_configs(quick)
    rounds = 2 if quick else 5
    f64 = [c for c in configs if c["dtype"] == "float64"]
    f32 = [c for c in configs if c["dtype"] == "float32"]
    log(f"{NAME}: three-particle, {len(f64)} float64 settings")
    tp = measure_tp(f64, rounds)
    log(f"{NAME}: three-particle, {len(f32)} float32 settings (subprocess, x64 off)")
    tp += _worker_f32(f32, rounds) if f32 else []
    shipped = check_shipped(tp)
    log(f"{NAME}: cell ({'reused' if quick else 'measured'})")
    if keep_cell:
        old = json.loads((results_dir(quick) / f"{NAME}.json").read_text())
        cell = dict(old["cell"], kept_from_run_of=old["machine"]["date_utc"])
    else:
        cell = reuse_cell_convergence() if quick else run_cell()
    data = {"three_particle": tp, "three_particle_shipped_check": shipped, "cell": cell,
            "defaults": {"three_particle": DEFAULT_TP,
                         "cell": {"dt": 0.01, "plate_speed": 0.025, "skin": "0.3 r_max"}},
            "quick": quick, "machine": machine()}
    data["analysis"] = analyse(data)
    data["wall_time_s"] = time.perf_counter() - t_all
    write_json(NAME, data, quick=quick)
    plot(data, results_dir(quick) / f"{NAME}.png")
    log(f"{NAME}: {json.dumps(data['analysis'], default=str)[:1500]}")
    return data


def tables(data) -> str:
    """Markdown tables of a result JSON (for the README)."""
    m = data["machine"]
    lines = [f"Machine: {m['cpu']}, {m['cores']} cores; jax {m.get('jax')}; {m['date_utc']}; "
             f"jaxseep {m.get('git_commit', '?')}" + ("+modified" if m.get(
                 "jaxseep_sources_modified") else ""), "",
             "**Three-particle scene** (Rp = Rm; error of the measured seepage force against "
             "`analytic.max_seepage`; warm wall time per measurement, min of the interleaved "
             "rounds; * = on the error-cost front of its law and ratio):", "",
             "| law | kmp/kmm | setting | rel. error | wall [s] | first call [s] | steps | "
             "holds | exact in bracket |", "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(data["three_particle"], key=lambda r: (r["law"], r["ratio"])):
        if "error" in r:
            lines.append(f"| {r['law']} | {r['ratio']:g} | {_tp_label(r)} | fails: "
                         f"{r['error'][:90]} | | | | | |")
            continue
        lines.append(f"| {r['law']} | {r['ratio']:g} | {_tp_label(r)}{' *' if r.get('on_front') else ''}"
                     f" | {r['rel_error']:.1e} | {r['wall_s']:.3g} | {r['first_call_s']:.3g} | "
                     f"{r['steps']} | {r['holds']} | {'yes' if r['bracket_contains_exact'] else 'no'} |")
    c = data["cell"]
    kept = f"; run of {c['kept_from_run_of']}" if c.get("kept_from_run_of") else ""
    lines += ["", f"**Cell scene** (seed {c.get('seed')}, kmp/kmm = {c.get('kmp_ratio')}; "
              f"{c.get('source')}{kept}):", "",
              "| setting | dt [s] | plate [µm/s] | skin [µm] | ε* | abs. error ε* | "
              "F(ε) curve error | steps | wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in c["rows"] + c.get("rows_seed1", []):
        if "error" in r:
            lines.append(f"| {r['name']} | {r['dt']:g} | {r['plate_speed']:g} | | fails: "
                         f"{r['error'][:80]} | | | | |")
            continue
        def f(x, fmt):
            return "" if x is None else format(x, fmt)

        eps = "none" if r["eps_star"] is None else format(r["eps_star"], ".4f")
        sd = f" (seed {r['seed']})" if r.get("seed", c.get("seed")) != c.get("seed") else ""
        lines.append(f"| {r['name']}{sd} | {r['dt']:g} | {r['plate_speed']:g} | "
                     f"{f(r.get('skin'), '.3g')} | {eps} | {f(r.get('eps_star_error'), '.4f')} | "
                     f"{f(r.get('curve_error'), '.1e')} | {r['steps']} | {r['wall_s']:.1f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--replot", metavar="JSON")
    ap.add_argument("--keep-cell", action="store_true",
                    help="rerun the three-particle part only; keep the cell part of the JSON")
    ap.add_argument("--table", metavar="JSON", help="print the README tables of a result")
    ap.add_argument("--worker-f32", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker_f32:
        import jax

        jax.config.update("jax_enable_x64", False)
        job = json.loads(a.worker_f32)
        from benchmarks._common import _clean

        print(json.dumps(_clean(measure_tp(job["configs"], job["rounds"]))))
        return 0
    if a.table:
        from pathlib import Path

        print(tables(json.loads(Path(a.table).read_text())))
        return 0
    if a.replot:
        from pathlib import Path

        data = json.loads(Path(a.replot).read_text())
        plot(data, Path(a.replot).with_suffix(".png"))
        return 0
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    run(quick=a.quick, keep_cell=a.keep_cell)
    return 0


if __name__ == "__main__":
    sys.exit(main())
