"""The 3D cell's pores against the probe on a mesh triangle (docs/theory.md §8; docs/cell.md,
"The 3D experiment: what the theory predicts and what the cell shows").

Reads the membrane's largest push on a pore of each relaxed default 3D cell
(``results/cell3d_pore_load.json``: seeds 0–7 at kmp/kmm 0.0445, 0.05, 0.0593, 0.0762) and the
measured leaks before compression (``results/cell3d_eps_star.json``), and compares them with the
maximum of the mesh pore, ``analytic.max_seepage_mesh_pore``, at the cell's radii, kmm, rest
length and pre-tension. The mesh spacing is the cell's mean edge at rest, 0.313 µm (docs/cell.md,
"The 3D experiment"); 0.300 and 0.326 µm (the tightest open and the widest triangles) bound it.
For each sealed run: push / max. For each seed, the threshold the theory predicts from its lowest
sealed ratio (the ratio ``r*`` where ``max F(r*)`` equals that run's largest push, as
cell3d_pore_load.py does for the touching pore), and from it the seeds predicted to leak at each
ratio of the eps* table below ``r*``, against the measured ones. No cell is simulated.

ε* bounds: how the push on a pore grows as the sphere is squeezed between the plates, for a drop
whose free surface has one tension and constant mean curvature (Laplace, the membrane sliding on
the plates), its meridian integrated exactly; the push on a probe is the pressure times the
membrane area per cytoplasm particle, ``P V^(2/3)``. Two limits, both with their parameters from
the rest state only: the membrane keeps its area at constant tension (the cytoplasm gives way,
the 3D analogue of docs/theory.md §7's constant ring length), or the cytoplasm keeps its volume
and the membrane stretches, its springs' tension rising as ``(s' - L0)/(s - L0)`` with the edge
``s' = s (S/S0)^(1/2)``. With each seed's largest push at rest (the 0.0762 relaxation, as §7
relaxes once) and the mesh pore's maximum at each ratio, each limit gives an ε* where the push
reaches the maximum; the exact 3D ε* lies between them if the cytoplasm and the membrane share
the compression. The third path couples the two: the stretched mesh's Laplace pressure equals
the cytoplasm's, ``P0 (1 + (K/P0)(1 - V/V0))``, with ``K`` the affine bulk modulus of each
seed's initialised packing and ``P0`` its Laplace pressure (:func:`rest_bulk_modulus`).

``python -m benchmarks.experiments.cell3d_mesh_pore`` writes ``results/cell3d_mesh_pore.json``;
``--own-triangle`` then adds the most pushed probe of each seed's relaxed cell at 0.0445 and 0.05
against the mesh pore of its own triangle's spacing (16 relaxations).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
NAME = "cell3d_mesh_pore"
SPACINGS = (0.300, 0.313, 0.326)  # µm: tightest open, mean, widest edge of the cell at rest
MEAN_SPACING = 0.313
GRID = np.linspace(0.02, 0.12, 101)  # kmp/kmm
TABLE_RATIOS = (0.0445, 0.05, 0.055)


def fmax_mesh(config, ratios, spacing, patch="mesh"):
    """max F [nN] of the mesh pore at each kmp/kmm of ``ratios`` for the cell's radii, kmm,
    rest length and the pre-tension that holds its edges at ``spacing`` [µm]."""
    import jax.numpy as jnp

    from jaxseep.analytic import PretensionParams, max_seepage_mesh_pore

    r = jnp.asarray(ratios, float)
    t0 = config.kmm * config.rm * (spacing - config.bond_rest) / 2.0
    out = max_seepage_mesh_pore(PretensionParams(r * config.kmm, config.kmm, config.rm,
                                                 config.rp, config.bond_rest, t0),
                                config.law, patch=patch)
    assert bool(np.all(out.converged))
    return np.asarray(out.force), out


CELL_HEIGHT = 4.36  # µm: the default 3D cell's height at rest (docs/cell.md, 4.34–4.38)
REST_RATIO = 0.0762  # the relaxation whose pushes stand for the rest state


def _half_meridian(a, p):
    """The free surface of the squeezed drop (units of the sphere's radius), from the bottom
    plate's edge (``r = a``, ``z = 0``, tangent angle ``psi = 0``) to the mid-plane
    (``psi = pi/2``), with constant mean curvature ``p = P/gamma``: ``dr/dpsi = cos(psi)/k``,
    ``dz/dpsi = sin(psi)/k``, ``k = p - sin(psi)/r``. Returns ``(height, area, volume)`` of the
    whole drop (the two flat contacts included in the area)."""
    import math

    from scipy.integrate import solve_ivp

    def rhs(psi, y):
        r = y[0]
        ds = 1.0 / (p - math.sin(psi) / r)
        return [math.cos(psi) * ds, math.sin(psi) * ds, 2 * math.pi * r * ds,
                math.pi * r * r * math.sin(psi) * ds]

    sol = solve_ivp(rhs, (0.0, math.pi / 2), [a, 0.0, 0.0, 0.0], rtol=1e-11, atol=1e-13)
    _, z, area, vol = sol.y[:, -1]
    return 2.0 * z, 2.0 * math.pi * a * a + 2.0 * area, 2.0 * vol


def rest_bulk_modulus(config, seeds):
    """Per seed, from the initialised cell (no simulation): the Laplace pressure at rest
    ``P0 = 2 gamma0/R0`` [nN/µm^2] with the mesh's isotropic tension ``gamma0 = sqrt(3) T/s``
    (mean spring tension ``T`` over mean edge ``s``) and ``R0`` the radius of the sphere of the
    membrane centres' volume, and the cytoplasm's affine bulk modulus
    ``K = sum(k_n d^2 - F d)/(9 V) + P_virial`` over its contacts (linear law, ``k_n = k Reff``):
    the stiffness of the packing compressed uniformly, without rearrangement."""
    import math

    from scipy.spatial import cKDTree

    from jaxseep.cell import load_cell
    from jaxseep.cell.detect import membrane_triangles

    nm = config.n_membrane
    t = membrane_triangles(nm)
    edges = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]),
                              axis=1), axis=0)
    out = []
    for seed in seeds:
        st = load_cell(seed, config).state
        pos = np.stack([np.asarray(p) for p in st.pos], axis=1)
        r = np.asarray(st.radius)
        cyt = np.flatnonzero(np.asarray(st.alive) & (np.arange(len(r)) >= nm))
        pairs = cKDTree(pos[cyt]).query_pairs(2.0 * r[cyt].max(), output_type="ndarray")
        i, j = cyt[pairs[:, 0]], cyt[pairs[:, 1]]
        d = np.linalg.norm(pos[j] - pos[i], axis=1)
        on = r[i] + r[j] - d > 0
        kn = config.k_cytoplasm * r[i] * r[j] / (r[i] + r[j])
        f = kn * (r[i] + r[j] - d)
        m = pos[:nm]
        vol = float(np.einsum("ij,ij->i", m[t[:, 0]], np.cross(m[t[:, 1]], m[t[:, 2]])).sum()
                    / 6.0)
        virial = float(np.sum((f * d)[on]) / (3.0 * vol))
        bulk = float(np.sum((kn * d * d - f * d)[on]) / (9.0 * vol)) + virial
        edge = np.linalg.norm(m[edges[:, 1]] - m[edges[:, 0]], axis=1)
        tension = config.kmm * config.rm * np.maximum(edge - config.bond_rest, 0.0) / 2.0
        r0 = (3.0 * vol / (4.0 * math.pi)) ** (1.0 / 3.0)
        p0 = 2.0 * math.sqrt(3.0) * float(tension.mean()) / float(edge.mean()) / r0
        out.append({"seed": seed, "bulk_modulus": bulk, "laplace_pressure": p0,
                    "virial_pressure": virial, "bulk_over_pressure": bulk / p0,
                    "mean_edge_um": float(edge.mean())})
    return out


def drop_load_paths(spacing, rest_length, heights=None, bulk_over_pressure=None):
    """``(eps, g_area, g_volume)``: the growth of the push on a pore, ``P V^(2/3)`` over its rest
    value, against the compression ``eps = l/D``, for the drop that keeps its area at constant
    tension and for the one that keeps its volume with the springs' tension rising (module
    docstring)."""
    import math

    from scipy.optimize import fsolve

    heights = np.linspace(1.995, 0.3, 140) if heights is None else heights
    r0 = (CELL_HEIGHT - 0.3) / 2.0  # radius of the membrane centres' sphere [µm] (rm = 0.15)
    v0, s0 = 4.0 * math.pi / 3.0, 4.0 * math.pi
    def tension(area):  # the mesh's tension over its rest value at membrane area ``area``
        edge = spacing * math.sqrt(area / s0)
        return (edge - rest_length) / (spacing - rest_length) * spacing / edge

    out = {"area": [], "volume": [], "coupled": []}
    for kind in out:
        if kind == "coupled" and bulk_over_pressure is None:
            continue
        guess = [1e-2, 2.0, 1.0]
        for h in heights:
            def eqs(x, h=h, kind=kind):
                hh, area, vol = _half_meridian(abs(x[0]), x[1])
                if kind == "area":
                    return [hh - h, area / s0 - 1.0, x[2] - vol / v0]
                if kind == "volume":
                    return [hh - h, vol / v0 - 1.0, x[2] - 1.0]
                # the Laplace pressure of the stretched mesh = the cytoplasm's, linear in volume
                return [hh - h, vol / v0 - x[2],
                        tension(area) * x[1] / 2.0 - (1.0 + bulk_over_pressure * (1.0 - x[2]))]

            guess = fsolve(eqs, guess, xtol=1e-12)
            _, area, vol = _half_meridian(abs(guess[0]), guess[1])
            p = guess[1] / 2.0  # mean curvature over the rest one
            if kind == "area":
                out[kind].append(p * (vol / v0) ** (2.0 / 3.0))
            elif kind == "volume":
                out[kind].append(p * tension(area))
            else:
                out[kind].append(p * tension(area) * (vol / v0) ** (2.0 / 3.0))
    eps = r0 * (2.0 - heights) / CELL_HEIGHT
    return eps, np.array(out["area"]), np.array(out["volume"]), np.array(out["coupled"])


def _eps_at(growth, eps, g):
    """The first compression where the push has grown by ``growth`` (0 at or below 1; None if
    the load path never reaches it in the tabulated range)."""
    if growth <= 1.0:
        return 0.0
    above = np.flatnonzero(g >= growth)
    if not above.size:
        return None
    k = int(above[0])
    if k == 0:
        return float(eps[0])
    return float(eps[k - 1] + (eps[k] - eps[k - 1]) * (growth - g[k - 1]) / (g[k] - g[k - 1]))


def _threshold(load, curve):
    return float(np.interp(load, curve, GRID)) if curve[0] < load < curve[-1] else None


def run():
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks.experiments.cell3d_eps_star import max_force
    from jaxseep.cell import CellConfig

    config = CellConfig.sphere()
    runs = json.loads((RESULTS / "cell3d_pore_load.json").read_text())["3d"]["runs"]
    eps = json.loads((RESULTS / "cell3d_eps_star.json").read_text())
    measured = {}
    for row in eps["rows"]:
        measured[row["kmp_ratio"]] = {s: st == "seeped_before_compression"
                                      for s, st in zip(row["seeds"], row["status_all"])}
    curves = {s: fmax_mesh(config, GRID, s)[0] for s in SPACINGS}
    touching = max_force(config, GRID, 3)
    ratios = sorted({x["kmp_ratio"] for x in runs})
    at = {s: dict(zip(ratios, fmax_mesh(config, ratios, s)[0])) for s in SPACINGS}
    _, detail = fmax_mesh(config, ratios, MEAN_SPACING)
    wide = dict(zip(ratios, fmax_mesh(config, ratios, MEAN_SPACING, "wide")[0]))
    touching_at = dict(zip(ratios, max_force(config, ratios, 3)))
    theory = [{"kmp_ratio": r, "f_mesh_pore_nN": {str(s): float(at[s][r]) for s in SPACINGS},
               "f_mesh_pore_wide_patch_nN": float(wide[r]),
               "f_touching_pore3_nN": float(touching_at[r]),
               "mesh_over_touching": float(at[MEAN_SPACING][r] / touching_at[r]),
               "y_um": float(detail.y[i]), "contacts": int(detail.contacts[i]),
               "f_inner_nN": float(detail.f_inner[i]), "f_outer_nN": float(detail.f_outer[i])}
              for i, r in enumerate(ratios)]
    rows = []
    for x in runs:
        r = x["kmp_ratio"]
        rows.append({"seed": x["seed"], "kmp_ratio": r, "seeped_before": x["seeped_before"],
                     "max_push_nN": x["max_push_nN"],
                     "push_over_touching_pore3": x["max_push_nN"] / float(touching_at[r]),
                     "push_over_mesh_pore": {str(s): x["max_push_nN"] / float(at[s][r])
                                             for s in SPACINGS}})
    seeds = sorted({x["seed"] for x in runs})
    per_seed = []
    for seed in seeds:
        sealed = sorted((x for x in runs if x["seed"] == seed and not x["seeped_before"]),
                        key=lambda x: x["kmp_ratio"])
        lowest = sealed[0]
        thr = {str(s): _threshold(lowest["max_push_nN"], curves[s]) for s in SPACINGS}
        thr_touch = _threshold(lowest["max_push_nN"], touching)
        per_seed.append({"seed": seed, "lowest_sealed_ratio": lowest["kmp_ratio"],
                         "max_push_nN": lowest["max_push_nN"],
                         "predicted_threshold_mesh_pore": thr,
                         "predicted_threshold_touching_pore3": thr_touch,
                         "measured_leak": {str(r): measured[r][seed] for r in TABLE_RATIOS}})
    counts = {}
    for r in TABLE_RATIOS:
        key = str(MEAN_SPACING)
        pred = [p["predicted_threshold_mesh_pore"][key] is not None
                and r < p["predicted_threshold_mesh_pore"][key] for p in per_seed]
        pred_touch = [p["predicted_threshold_touching_pore3"] is not None
                      and r < p["predicted_threshold_touching_pore3"] for p in per_seed]
        meas = [measured[r][p["seed"]] for p in per_seed]
        counts[str(r)] = {"measured": int(sum(meas)), "predicted_mesh_pore": int(sum(pred)),
                          "predicted_touching_pore3": int(sum(pred_touch)),
                          "seeds_agreeing_mesh_pore": int(sum(a == b for a, b in zip(pred, meas))),
                          "seeds_agreeing_touching_pore3": int(sum(
                              a == b for a, b in zip(pred_touch, meas))),
                          "n": len(per_seed)}
    sealed = [x for x in rows if not x["seeped_before"]]
    bulk = rest_bulk_modulus(config, seeds)
    ratio_kp = float(np.mean([b["bulk_over_pressure"] for b in bulk]))
    eps_path, g_area, g_volume, g_coupled = drop_load_paths(MEAN_SPACING, config.bond_rest,
                                                            bulk_over_pressure=ratio_kp)
    rest_push = {x["seed"]: x["max_push_nN"] for x in runs if x["kmp_ratio"] == REST_RATIO}
    table = [row for row in eps["rows"] if row["kmp_ratio"] <= 0.1]
    fmax_table = dict(zip([row["kmp_ratio"] for row in table],
                          fmax_mesh(config, [row["kmp_ratio"] for row in table],
                                    MEAN_SPACING)[0]))
    eps_rows = []
    for row in table:
        r = row["kmp_ratio"]
        per = []
        for seed, exact, status in zip(row["seeds"], row["eps_star_all"], row["status_all"]):
            growth = float(fmax_table[r]) / rest_push[seed]
            per.append({"seed": seed, "exact": exact, "status": status, "growth_needed": growth,
                        "eps_area_limit": _eps_at(growth, eps_path, g_area),
                        "eps_volume_limit": _eps_at(growth, eps_path, g_volume),
                        "eps_coupled": _eps_at(growth, eps_path, g_coupled)})
        done = [x for x in per if x["exact"] is not None]
        mean = lambda key: (float(np.mean([x[key] for x in done]))  # noqa: E731
                            if done and all(x[key] is not None for x in done) else None)
        bracketed = [x for x in done if x["eps_volume_limit"] is not None
                     and x["eps_volume_limit"] <= x["exact"]
                     and (x["eps_area_limit"] is None or x["exact"] <= x["eps_area_limit"])]
        eps_rows.append({"kmp_ratio": r, "f_mesh_pore_nN": float(fmax_table[r]),
                         "exact_mean": mean("exact"), "volume_limit_mean": mean("eps_volume_limit"),
                         "area_limit_mean": mean("eps_area_limit"),
                         "coupled_mean": mean("eps_coupled"),
                         "runs_bracketed": len(bracketed), "runs": len(done), "seeds": per})
    errors = {}
    for key, mean_key in (("eps_area_limit", "area_limit_mean"),
                          ("eps_volume_limit", "volume_limit_mean"),
                          ("eps_coupled", "coupled_mean")):
        runs_err = [x[key] - x["exact"] for row in eps_rows for x in row["seeds"]
                    if x["exact"] is not None and x[key] is not None]
        mean_err = {str(row["kmp_ratio"]): (None if row[mean_key] is None
                                            else row[mean_key] - row["exact_mean"])
                    for row in eps_rows}
        errors[key] = {"seed_mean_error_by_ratio": mean_err,
                       "seed_mean_mae": float(np.mean([abs(v) for v in mean_err.values()
                                                       if v is not None])),
                       "per_run_mae": float(np.mean(np.abs(runs_err))),
                       "per_run_mean_error": float(np.mean(runs_err)),
                       "runs": len(runs_err)}
    path_table = [{"eps": float(e), "g_area_limit": float(a), "g_volume_limit": float(v),
                   "g_coupled": float(c)}
                  for e, a, v, c in zip(eps_path[::8], g_area[::8], g_volume[::8],
                                        g_coupled[::8])]

    def stats(values):
        values = [v for v in values if v is not None]
        return {"min": float(np.min(values)), "max": float(np.max(values)),
                "mean": float(np.mean(values)), "n": len(values)}

    summary = {
        "sealed_push_over_mesh_pore_by_ratio": {
            str(r): {str(s): stats([x["push_over_mesh_pore"][str(s)] for x in sealed
                                    if x["kmp_ratio"] == r]) for s in SPACINGS}
            for r in ratios},
        "sealed_push_over_touching_pore3_by_ratio": {
            str(r): stats([x["push_over_touching_pore3"] for x in sealed if x["kmp_ratio"] == r])
            for r in ratios},
        "predicted_threshold_mesh_pore": {
            str(s): stats([p["predicted_threshold_mesh_pore"][str(s)] for p in per_seed])
            for s in SPACINGS},
        "predicted_threshold_touching_pore3": stats(
            [p["predicted_threshold_touching_pore3"] for p in per_seed]),
        "leaks_before_compression": counts,
    }
    return {"description": __doc__.split("\n\n")[0], "config_digest": config.digest()[:16],
            "spacings_um": list(SPACINGS), "mean_spacing_um": MEAN_SPACING,
            "rest_length_um": config.bond_rest, "theory": theory, "summary": summary,
            "per_seed": per_seed, "runs": rows,
            "eps_star": {"rest_ratio": REST_RATIO, "cell_height_um": CELL_HEIGHT,
                         "rest_bulk_modulus": bulk, "bulk_over_pressure_mean": ratio_kp,
                         "load_paths": path_table, "errors": errors, "rows": eps_rows},
            "sources": ["results/cell3d_pore_load.json", "results/cell3d_eps_star.json"]}


OWN_RATIOS = (0.0445, 0.05)


def own_triangle(seeds, ratios=OWN_RATIOS):
    """The most pushed probe of each relaxed cell against the mesh pore of its own triangle:
    the cell relaxed at the ratio as cell3d_pore_load.py does (``compression_start``, 10 s),
    the probe with the largest push (``pore_load``), its nearest triangle, and the mean edge
    of that triangle and of the patch (the triangle and its three neighbours across the edges,
    nine edges): the spacing of the pore it presses on. A cell simulation per run."""
    import jax.numpy as jnp

    from jaxseep.cell import CellConfig, load_cell, pore_load
    from jaxseep.cell.detect import membrane_triangles, nearest_triangle
    from jaxseep.cell.loop import compression_start
    from jaxseep.dem import CYTOPLASM

    config = CellConfig.sphere()
    nm = config.n_membrane
    tri = membrane_triangles(nm)
    rows = []
    for seed in seeds:
        cell = load_cell(seed, config)
        for r in ratios:
            st = compression_start(cell, r, relax_time=10.0)
            load = pore_load(st.state, st.params, config, min_contacts=3)
            cyto = np.asarray(st.state.ptype) == CYTOPLASM
            probe = int(np.argmax(np.where(cyto, load, -1.0)))
            pos = np.stack([np.asarray(p) for p in st.state.pos], axis=1)
            k, dist = nearest_triangle(tuple(jnp.asarray(pos[[probe], a]) for a in range(3)),
                                       tuple(jnp.asarray(pos[:nm, a]) for a in range(3)), tri)
            t = tri[int(k[0])]
            edges = [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
            patch = list(edges)
            for i, j in edges:  # the triangle across each edge and its third vertex
                other = [u for u in tri if i in u and j in u and set(u) != set(t)][0]
                v = [w for w in other if w not in (i, j)][0]
                patch += [(i, v), (j, v)]

            def mean_edge(pairs):
                return float(np.mean([np.linalg.norm(pos[a] - pos[b]) for a, b in pairs]))

            s_tri, s_patch = mean_edge(edges), mean_edge(patch)
            own = {}
            for name, sp in (("triangle", s_tri), ("patch", s_patch)):
                f = float(fmax_mesh(config, [r], max(sp, 2.0 * config.rm))[0][0])
                own[name] = {"spacing_um": sp, "f_mesh_pore_nN": f,
                             "push_over_max": float(load[probe]) / f,
                             "spacing_clipped": sp < 2.0 * config.rm}
            rows.append({"seed": seed, "kmp_ratio": r, "seeped_before": bool(st.seeped_before),
                         "max_push_nN": float(load[probe]), "probe": probe,
                         "triangle": [int(x) for x in t],
                         "probe_to_triangle_um": float(dist[0]), "own": own})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def main():
    import argparse

    from benchmarks._common import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--own-triangle", action="store_true",
                    help="also relax the cells at 0.0445 and 0.05 and compare the most pushed "
                         "probe with the mesh pore of its own triangle (a cell simulation each)")
    ap.add_argument("--seeds", default="0,1,2,3,4,5,6,7")
    a = ap.parse_args()
    if a.own_triangle:
        import jax

        jax.config.update("jax_enable_x64", True)
        path = RESULTS / f"{NAME}.json"
        data = json.loads(path.read_text())
        data["own_triangle"] = own_triangle([int(x) for x in a.seeds.split(",")])
        print(write_json(NAME, data))
        return
    data = run()
    print(json.dumps(data["summary"], indent=1))
    print(json.dumps(data["eps_star"]["errors"], indent=1))
    for row in data["eps_star"]["rows"]:
        print(row["kmp_ratio"], row["exact_mean"], row["volume_limit_mean"],
              row["area_limit_mean"], row["coupled_mean"], f'{row["runs_bracketed"]}/{row["runs"]}')
    print(write_json(NAME, data))


if __name__ == "__main__":
    main()
