"""The probe on a mesh triangle (docs/theory.md §8): the isolated triangle recovers the 3D ring
of §4, with and without pre-tension; the mesh patch against an independent solution of the
unsymmetrised force balance (scipy) and against the rigid-membrane closed form; the untouched
passage; refusals; transforms; and a fast DEM check."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic

scipy_optimize = pytest.importorskip("scipy.optimize")

PT = analytic.PretensionParams
KMM, RM, RP, L0 = 10.0, 0.15, 0.35, 0.29


def cell_pore(ratio=0.0445, spacing=0.313, rp=RP, rest_length=L0):
    """The default 3D cell's pore: its radii, kmm, rest length and mean edge at rest."""
    return PT(ratio * KMM, KMM, RM, rp, rest_length, KMM * RM * (spacing - rest_length) / 2.0)


# ------------------------------------------------------------------ the isolated triangle

@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_touching_unstressed_triangle_is_the_pore_of_three(law):
    kmp = jnp.array([0.445, 0.762, 10.0, 200.0])
    out = analytic.max_seepage_mesh_pore(PT(kmp, KMM, RM, RP, 2.0 * RM, 0.0), law,
                                         patch="triangle")
    ref = analytic.max_seepage(analytic.Params(kmp, KMM, RM, RP), law, pore=3)
    assert np.all(out.converged)
    np.testing.assert_allclose(out.force, ref.force, rtol=1e-12)
    np.testing.assert_allclose(out.y, ref.y, rtol=1e-10)
    np.testing.assert_allclose(out.a_inner, ref.a_mm, rtol=1e-9)
    np.testing.assert_array_equal(out.contacts, 3)


def test_pretensioned_triangle_is_the_ring_of_radius_s_over_sqrt3_in_closed_form():
    """Linear law: the §4 closed form with the ring radius ``s/sqrt(3)`` (eq. (40)):
    ``max F = n rho r0 c/(rho + c) (U0 - U0^(1/3)) sqrt(1 - U0^(-2/3)) kmm rm^2``."""
    for ratio, spacing, rest in ((0.0445, 0.313, 0.29), (0.0762, 0.326, 0.20), (3.0, 0.36, 0.33)):
        p = cell_pore(ratio, spacing, rest_length=rest)
        out = analytic.max_seepage_mesh_pore(p, patch="triangle")
        n, rho, r = 3, 1.5, RP / RM
        r0 = spacing / RM / math.sqrt(3.0)
        c = ratio * r / (1.0 + r)
        u0 = (1.0 + r) / r0
        closed = n * rho * r0 * c / (rho + c) * (u0 - u0 ** (1 / 3)) * math.sqrt(
            1.0 - u0 ** (-2 / 3)) * KMM * RM * RM
        assert bool(out.converged)
        assert float(out.force) == pytest.approx(closed, rel=1e-11)


# ------------------------------------------------------------------ the mesh: references

def _lattice(spacing):
    """The patch from the lattice, independently of the module: positions (P, 2), 6 mobile
    first, and the bonds (lattice edges with a mobile end)."""
    e1, e2 = np.array([1.0, 0.0]), np.array([0.5, math.sqrt(3.0) / 2.0])
    c = (e1 + e2) / 3.0

    def nb(i, j):
        return [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1), (i + 1, j - 1), (i - 1, j + 1)]

    mobile = [(0, 0), (1, 0), (0, 1), (1, 1), (-1, 1), (1, -1)]
    fixed = sorted({q for p in mobile for q in nb(*p) if q not in mobile})
    keys = mobile + fixed
    idx = {k: n for n, k in enumerate(keys)}
    bonds = sorted({tuple(sorted((idx[p], idx[q]))) for p in mobile for q in nb(*p)})
    return np.array([(i * e1 + j * e2 - c) * spacing for i, j in keys]), np.array(bonds)


def _reference_max(kmp, kmm, rm, rp, l0, spacing, n):
    """max F from the force balance of the six mobile vertices, each free in the plane (12
    unknowns, no symmetry), written in physical units; the maximum over the probe height by a
    bounded scalar search."""
    pos0, bonds = _lattice(spacing)
    nm = 6
    reff = rm * rp / (rm + rp)
    others = [(a, b) for a in range(nm) for b in range(a + 1, len(pos0))]
    others = np.array(others)

    def law(k, re, a):
        return np.where(a > 0, k * re ** (2 - n) * np.maximum(a, 0) ** n, 0.0)

    def forces(x, y):
        pos = pos0.copy()
        pos[:nm] += x.reshape(nm, 2)
        f = np.zeros_like(pos)
        d = pos[bonds[:, 1]] - pos[bonds[:, 0]]
        dist = np.linalg.norm(d, axis=1)
        t = kmm * rm * np.maximum(dist - l0, 0.0) / 2.0
        np.add.at(f, bonds[:, 0], (t / dist)[:, None] * d)
        np.add.at(f, bonds[:, 1], -(t / dist)[:, None] * d)
        d = pos[others[:, 1]] - pos[others[:, 0]]
        dist = np.linalg.norm(d, axis=1)
        fc = law(kmm, rm / 2.0, 2.0 * rm - dist)
        np.add.at(f, others[:, 0], -(fc / dist)[:, None] * d)
        np.add.at(f, others[:, 1], (fc / dist)[:, None] * d)
        dp = np.sqrt(np.sum(pos * pos, axis=1) + y * y)
        fp = law(kmp, reff, rm + rp - dp)
        f += (fp / dp)[:, None] * pos
        return f[:nm].reshape(-1), float(np.sum(fp * y / dp))

    state = {"x": np.zeros(2 * nm)}

    def push(y):
        def balance(x):
            return forces(x, y)[0] / (kmm * rm * rm)

        sol = scipy_optimize.root(balance, state["x"], method="hybr", options={"xtol": 1e-13})
        if np.max(np.abs(sol.fun)) > 1e-13:  # a contact engaging inside a step: restart there
            sol = scipy_optimize.root(balance, sol.x, method="lm", options={"xtol": 1e-15,
                                                                             "ftol": 1e-15})
        assert np.max(np.abs(sol.fun)) < 1e-13, sol.message
        state["x"] = sol.x
        return forces(sol.x, y)[1]

    yc = math.sqrt((rm + rp) ** 2 - spacing ** 2 / 3.0)
    grid = np.linspace(yc, 0.0, 200)[1:-1]
    values = [push(y) for y in grid]  # continuation from first contact
    k = int(np.argmax(values))
    state["x"] = np.zeros(2 * nm)
    for y in grid[: k - 1]:
        push(y)
    res = scipy_optimize.minimize_scalar(lambda y: -push(y), bounds=(grid[k + 1], grid[k - 1]),
                                         method="bounded", options={"xatol": 1e-12})
    return -res.fun, res.x


@pytest.mark.parametrize("law,ratio,spacing", [("linear", 0.0445, 0.313),
                                               ("hertz", 0.0762, 0.313),
                                               ("linear", 0.0445, 0.302),
                                               ("linear", 1.0, 0.33)])
def test_mesh_patch_matches_the_unsymmetrised_force_balance(law, ratio, spacing):
    p = cell_pore(ratio, spacing)
    out = analytic.max_seepage_mesh_pore(p, law)
    ref, y_ref = _reference_max(ratio * KMM, KMM, RM, RP, L0, spacing,
                                1.0 if law == "linear" else 1.5)
    assert bool(out.converged)
    assert float(out.force) == pytest.approx(ref, rel=1e-8)
    assert float(out.y) == pytest.approx(y_ref, rel=1e-4)  # the maximum is flat in y


def test_rigid_membrane_limit_with_the_outer_vertices_out_of_reach():
    """kmm >> kmp and a probe that never reaches ring B at its maximum: the vertices do not
    move and the mesh holds what the rigid ring of radius ``s/sqrt(3)`` holds (§3's closed form,
    linear law: ``u^3 = U0``), to O(kmp/kmm)."""
    spacing, rp = 0.315, 0.18
    ratio = 1e-9
    out = analytic.max_seepage_mesh_pore(cell_pore(ratio, spacing, rp=rp), "linear")
    r, r0 = rp / RM, spacing / RM / math.sqrt(3.0)
    u = ((1.0 + r) / r0) ** (1 / 3)
    a = 1.0 + r - r0 * u
    closed = 3.0 * (r / (1.0 + r)) * a * math.sqrt(1.0 - u ** -2) * ratio * KMM * RM * RM
    assert bool(out.converged)
    assert int(out.contacts) == 3
    assert float(out.f_outer) == 0.0
    assert float(out.force) == pytest.approx(closed, rel=1e-6)


def test_the_cell_pore_holds_more_than_the_touching_triangle_and_the_boundary_barely_matters():
    p = cell_pore()
    mesh = analytic.max_seepage_mesh_pore(p)
    wide = analytic.max_seepage_mesh_pore(p, patch="wide")
    touching = analytic.max_seepage(analytic.Params(p.kmp, KMM, RM, RP), pore=3)
    ratio = float(mesh.force / touching.force)
    assert 1.15 < ratio < 1.25  # 1.203: the vertices across the edges take part
    assert int(mesh.contacts) == 6 and float(mesh.f_outer) > 0
    assert abs(float(wide.force / mesh.force) - 1.0) < 0.005  # ring C free: -0.13 %


# ------------------------------------------------------------------ passage, refusals

def test_a_probe_inside_the_hole_passes_untouched():
    spacing = 0.33
    rp = spacing / math.sqrt(3.0) - RM  # exactly the hole's radius
    out = analytic.max_seepage_mesh_pore(cell_pore(0.05, spacing, rp=rp * (1 - 1e-12)))
    assert bool(out.passes) and bool(out.converged)
    assert float(out.force) == 0.0
    out = analytic.max_seepage_mesh_pore(cell_pore(0.05, spacing, rp=rp * 1.05))
    assert not bool(out.passes) and bool(out.converged) and float(out.force) > 0


@pytest.mark.parametrize("params,kwargs,field", [
    (PT(-1.0, KMM, RM, RP, L0, 0.02), {}, "kmp"),
    (PT(0.4, KMM, RM, RP, 0.32, -0.01), {}, "tension"),  # open (X0 > rm), but compressed
    (PT(0.4, KMM, RM, RP, 0.2, 0.0), {}, "rest_length"),  # s = 0.2 < 2 rm: closed mesh
    (PT(0.4, KMM, RM, RP, L0, 0.02), {"law": "quadratic"}, "law"),
    (PT(0.4, KMM, RM, RP, L0, 0.02), {"patch": "hexagon"}, "patch"),
    (analytic.Params(0.4, KMM, RM, RP), {}, "params"),
])
def test_bad_input_is_refused_naming_the_parameter(params, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}:"):
        analytic.max_seepage_mesh_pore(params, **kwargs)


# ------------------------------------------------------------------ transforms

@pytest.mark.slow  # about a minute: four programs compiled
def test_jit_and_vmap_agree_with_single_calls():
    ratios = jnp.array([0.0445, 0.0762])
    batch = analytic.max_seepage_mesh_pore(cell_pore(ratios))
    single = [float(analytic.max_seepage_mesh_pore(cell_pore(float(r))).force) for r in ratios]
    np.testing.assert_allclose(batch.force, single, rtol=1e-13)
    mapped = jax.vmap(lambda k: analytic.max_seepage_mesh_pore(cell_pore(k)).force)(ratios)
    np.testing.assert_allclose(mapped, single, rtol=1e-13)
    jitted = jax.jit(lambda k: analytic.max_seepage_mesh_pore(cell_pore(k)).force)(ratios)
    np.testing.assert_allclose(jitted, single, rtol=1e-13)


@pytest.mark.slow  # about 50 s: the traced solve and its derivative compiled
def test_invalid_input_inside_jit_is_flagged_with_nan_value_and_nan_gradient():
    f = jax.jit(lambda t: analytic.max_seepage_mesh_pore(
        PT(0.445, KMM, RM, RP, L0, t)))
    out = f(-0.01)  # a negative tension, traced
    assert not bool(out.converged) and np.isnan(float(out.force))
    with pytest.warns(analytic.SeepageWarning, match="did not converge"):
        g = jax.grad(lambda t: analytic.max_seepage_mesh_pore(
            PT(0.445, KMM, RM, RP, L0, t)).force)(-0.01)
    assert np.isnan(float(g))


@pytest.mark.slow  # 30-50 s on a loaded machine: the derivative's program compiled
def test_gradient_matches_central_differences_for_every_field():
    p = cell_pore(0.0593, 0.318)
    grad = jax.grad(lambda q: analytic.max_seepage_mesh_pore(q).force)(p)
    for i, name in enumerate(PT._fields):
        h = 1e-6 * abs(p[i])
        up = float(analytic.max_seepage_mesh_pore(p._replace(**{name: p[i] + h})).force)
        dn = float(analytic.max_seepage_mesh_pore(p._replace(**{name: p[i] - h})).force)
        fd = (up - dn) / (2 * h)
        assert float(grad[i]) == pytest.approx(fd, rel=1e-6), name


# ------------------------------------------------------------------ the DEM check, fast

@pytest.mark.slow  # the DEM engine's programs compiled and the staircase run
def test_the_simulated_patch_holds_the_predicted_maximum():
    """benchmarks/experiments/mesh_pore_dem_check.py at the cell's pore (kmp/kmm 0.0445,
    linear), with a coarser bracket (0.5 %): the held and the seeped loads bracket the
    theory's maximum and their midpoint is within 1 % of it."""
    from benchmarks.experiments.mesh_pore_dem_check import dem_mesh_pore

    p = cell_pore()
    lo, hi, *_ = dem_mesh_pore(p.kmp, KMM, RM, RP, L0, 0.313, "linear", rtol=5e-3, points=7)
    exact = float(analytic.max_seepage_mesh_pore(p).force)
    assert lo <= exact * (1 + 1e-9) and hi >= exact * (1 - 1e-9)
    assert abs(0.5 * (lo + hi) / exact - 1.0) < 0.01
