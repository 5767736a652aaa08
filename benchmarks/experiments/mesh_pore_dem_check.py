"""The probe on a mesh triangle simulated: a patch of a pre-tensioned membrane mesh in the 3D
DEM engine against ``analytic.max_seepage_mesh_pore`` (docs/theory.md §8).

The scene is built here from the lattice, without the analytic module: a flat triangular mesh
of membrane particles (radius ``rm``, spacing ``s``), the triangle under the probe and the three
vertices across its edges free in the mesh plane (no symmetry imposed), every vertex bonded to
them held at its rest position; every mesh edge a spring of law (5) with rest length ``L0``
(tension only, as the cell's), membrane–membrane contacts of stiffness ``kmm``, the probe free
along the triangle's normal only and started at first contact. The largest constant push it
holds is measured by the quasi-static staircase and multisection of held loads
(:func:`jaxseep.dem.bracket_seepage_force`, overdamped, bracket ``rtol`` 1e-3), as the 2D and
ring checks do. Seepage: the probe centre reaching the mesh plane. Target: within 1 %.

The parameter sets: the default 3D cell's pore (rp 0.35, rm 0.15 µm, kmm 10 nN/µm², L0 0.29
µm, its mean edge at rest 0.313 µm, so T0 = kmm rm (s - L0)/2) at kmp/kmm 0.0445 and 0.0762,
linear and Hertz; its tightest triangles (s = 0.30 µm); a probe the size of the membrane
particles on a wider mesh at kmp/kmm = 1.

``nice -n 10 python -m benchmarks.experiments.mesh_pore_dem_check`` writes
``results/mesh_pore_dem_check.json``; rows already there are kept (resumable).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

NAME = "mesh_pore_dem_check"
KMM = 10.0
#: (name, law, kmp/kmm, rm, rp, rest length L0, spacing s) [µm]
CASES = (
    ("cell", "linear", 0.0445, 0.15, 0.35, 0.29, 0.313),
    ("cell", "linear", 0.0762, 0.15, 0.35, 0.29, 0.313),
    ("cell", "hertz", 0.0445, 0.15, 0.35, 0.29, 0.313),
    ("cell_tight", "linear", 0.0445, 0.15, 0.35, 0.29, 0.300),
    ("small_probe", "linear", 1.0, 0.15, 0.15, 0.30, 0.33),
)


def lattice_patch(s: float):
    """Rest positions [µm] of the patch (unit vectors of the triangular lattice times ``s``,
    the centroid of the probe's triangle at the origin): ``(pos, mobile, bonds)``: ``pos``
    (P, 2), the first 6 mobile (the triangle, then the three vertices across its edges),
    ``bonds``: the lattice edges with at least one mobile end."""
    e1, e2 = np.array([1.0, 0.0]), np.array([0.5, math.sqrt(3.0) / 2.0])
    c = (e1 + e2) / 3.0

    def xy(i, j):
        return (i * e1 + j * e2 - c) * s

    def neighbours(i, j):
        return [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1), (i + 1, j - 1), (i - 1, j + 1)]

    triangle = [(0, 0), (1, 0), (0, 1)]
    across = [(1, 1), (-1, 1), (1, -1)]
    mobile = triangle + across
    fixed = sorted({q for p in mobile for q in neighbours(*p) if q not in mobile})
    keys = mobile + fixed
    index = {k: n for n, k in enumerate(keys)}
    bonds = sorted({tuple(sorted((index[p], index[q]))) for p in mobile for q in neighbours(*p)})
    return np.array([xy(*k) for k in keys]), len(mobile), bonds


def mesh_pore_scene(kmp, kmm, rm, rp, rest_length, spacing, law):
    """``(scene, params, state, probe)`` of the patch in reduced units (lengths ``rm``, forces
    ``kmm rm^2``), overdamped, all pairs."""
    import jax.numpy as jnp

    from jaxseep.dem import (CYTOPLASM, MEMBRANE, Params, all_pairs, critical_dt, make_scene,
                             make_state)

    s, l0, r = spacing / rm, rest_length / rm, rp / rm
    pos, n_mobile, bonds = lattice_patch(s)
    n_mem = len(pos)
    yc = math.sqrt((1.0 + r) ** 2 - s * s / 3.0)
    x = np.append(pos[:, 0], 0.0)
    y = np.append(pos[:, 1], 0.0)
    z = np.append(np.zeros(n_mem), yc)
    n = n_mem + 1
    partner = np.full((n_mobile, 6), n, int)
    fill = np.zeros(n_mobile, int)
    for a, b in bonds:
        for i, j in ((a, b), (b, a)):
            if i < n_mobile:
                partner[i, fill[i]] = j
                fill[i] += 1
    free = [1.0] * n_mobile + [0.0] * (n_mem - n_mobile)
    state = make_state((jnp.asarray(x), jnp.asarray(y), jnp.asarray(z)),
                       jnp.asarray([1.0] * n_mem + [r]), [MEMBRANE] * n_mem + [CYTOPLASM],
                       mobile=(free + [0.0], free + [0.0], [0.0] * n_mem + [1.0]),
                       load_dir=([0.0] * n, [0.0] * n, [0.0] * n_mem + [-1.0]),
                       bond_partner=partner, bond_rest=np.full(partner.shape, l0))
    scene = make_scene(state, law=law, integrator="overdamped", neighbors=None, bonds=True,
                       load=True)
    params = Params(kmp=kmp / kmm, kmm=1.0, k_membrane=1.0, k_cytoplasm=1.0, drag=1.0,
                    density=1.0, dt=1.0)
    dt = 0.5 * critical_dt(scene, params, state, all_pairs(state), overlap_ref=0.5)
    return scene, params.replace(dt=dt), state, n_mem


def dem_mesh_pore(kmp, kmm, rm, rp, rest_length, spacing, law, *, rtol=1e-3, points=15,
                  max_steps=400_000, chunk_steps=2000):
    """The largest push [force] the simulated patch holds: ``(lo, hi, y_held, steps, holds,
    wall_time_s, contacts)``."""
    from jaxseep.dem import PoreHeldOrSeeped, bracket_seepage_force

    t0 = time.perf_counter()
    scene, params, state, probe = mesh_pore_scene(kmp, kmm, rm, rp, rest_length, spacing, law)
    f_unit = kmm * rm * rm
    lo, hi, held, steps, holds = bracket_seepage_force(
        scene, params, state, until=PoreHeldOrSeeped(probe=probe, rtol=rtol / 10.0),
        seeped=lambda st: np.asarray(st.pos[2][..., probe]) <= 0.0,
        start_load=1e-3 * min(kmp / kmm, 1.0), rtol=rtol, points=points, max_steps=max_steps,
        chunk_steps=chunk_steps, force_unit=f_unit, name="mesh-pore")
    p = np.stack([np.asarray(a) for a in held.pos], axis=1)
    dist = np.linalg.norm(p[:probe] - p[probe], axis=1)
    contacts = int(np.sum(dist < 1.0 + rp / rm))
    return (lo * f_unit, hi * f_unit, float(p[probe, 2]) * rm, steps, holds,
            time.perf_counter() - t0, contacts)


def main():
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import RESULTS, log, write_json
    from jaxseep import analytic

    path = RESULTS / f"{NAME}.json"
    rows = json.loads(path.read_text())["rows"] if path.exists() else []
    done = {(r["case"], r["law"], r["kmp_ratio"]) for r in rows}
    for case, law, ratio, rm, rp, l0, s in CASES:
        if (case, law, ratio) in done:
            continue
        kmp = ratio * KMM
        t0 = KMM * rm * (s - l0) / 2.0
        p = analytic.PretensionParams(kmp, KMM, rm, rp, l0, t0)
        lo, hi, y_held, steps, holds, wall, contacts = dem_mesh_pore(kmp, KMM, rm, rp, l0, s, law)
        theory = analytic.max_seepage_mesh_pore(p, law)
        wide = analytic.max_seepage_mesh_pore(p, law, patch="wide")
        triangle = analytic.max_seepage_mesh_pore(p, law, patch="triangle")
        touching = analytic.max_seepage(analytic.Params(kmp, KMM, rm, rp), law, pore=3)
        dem = 0.5 * (lo + hi)
        row = dict(case=case, law=law, kmp_ratio=ratio, rm_um=rm, rp_um=rp, kmm=KMM,
                   rest_length_um=l0, spacing_um=s, tension_nN=t0,
                   dem_force_nN=dem, dem_held_nN=lo, dem_seeped_nN=hi,
                   analytic_nN=float(theory.force), rel_error=dem / float(theory.force) - 1.0,
                   held_le_exact=lo <= float(theory.force) * (1 + 1e-12),
                   seeped_ge_exact=hi >= float(theory.force) * (1 - 1e-12),
                   dem_y_um=y_held, analytic_y_um=float(theory.y),
                   dem_contacts_held=contacts, analytic_contacts=int(theory.contacts),
                   wide_patch_nN=float(wide.force), triangle_patch_nN=float(triangle.force),
                   touching_pore3_nN=float(touching.force),
                   mesh_over_touching_pore3=float(theory.force) / float(touching.force),
                   steps=steps, holds=holds, wall_time_s=wall)
        rows.append(row)
        log(json.dumps({k: row[k] for k in ("case", "law", "kmp_ratio", "dem_force_nN",
                                            "analytic_nN", "rel_error")}))
        write_json(NAME, _summary(rows))
    print(write_json(NAME, _summary(rows)))


def _summary(rows):
    worst = max((abs(r["rel_error"]) for r in rows), default=float("nan"))
    return dict(description=__doc__.split("\n\n")[0], target_rel_error=0.01,
                max_abs_rel_error=worst, all_within_target=bool(worst < 0.01), n=len(rows),
                rows=rows)


if __name__ == "__main__":
    main()
