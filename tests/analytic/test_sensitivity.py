"""Elasticities of max Fseep, the best radius and the gains of each lever (claims C1–C6)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic
from jaxseep.analytic import Params

LAWS = ("linear", "hertz")


def _random_params(rng, n=16):
    return Params(
        kmp=10.0 ** rng.uniform(-3, 3, n),
        kmm=10.0 ** rng.uniform(-1, 1, n),
        rm=10.0 ** rng.uniform(-1, 1, n),
        rp=10.0 ** rng.uniform(-1, 1, n),
    )


@pytest.mark.parametrize("law", LAWS)
def test_euler_identities(rng, law):
    """max Fseep is homogeneous of degree 1 in the stiffnesses and 2 in the radii."""
    s = analytic.sensitivity(_random_params(rng), law)
    np.testing.assert_allclose(s.kmp + s.kmm, 1.0, rtol=1e-10)
    np.testing.assert_allclose(s.rm + s.rp, 2.0, rtol=1e-10)
    assert np.all((np.asarray(s.kmp) > 0) & (np.asarray(s.kmm) > 0))


@pytest.mark.parametrize("law", LAWS)
def test_agrees_with_finite_differences(rng, law):
    params = _random_params(rng, 8)
    s = analytic.sensitivity(params, law)
    h = 1e-5
    for i, name in enumerate(Params._fields):
        up = Params(*[p * np.exp(h) if j == i else p for j, p in enumerate(params)])
        down = Params(*[p * np.exp(-h) if j == i else p for j, p in enumerate(params)])
        fd = (np.log(analytic.max_seepage(up, law).force)
              - np.log(analytic.max_seepage(down, law).force)) / (2 * h)
        np.testing.assert_allclose(getattr(s, name), fd, rtol=1e-6, atol=1e-8, err_msg=name)


def test_linear_law_springs_in_series():
    """Linear law: e_kmp = 1/(1+c), c = (kmp/kmm) Rp/(Rm+Rp), from the closed form."""
    k = jnp.logspace(-3, 3, 13)
    r = jnp.array([0.3, 1.0, 3.0])[:, None]
    s = analytic.sensitivity(Params(k, 2.0, 0.5, 0.5 * r), "linear")
    c = (k / 2.0) * r / (1 + r)
    np.testing.assert_allclose(s.kmp, 1 / (1 + c), rtol=1e-12)


def test_batched_jit_and_vmap():
    params = Params(jnp.array([0.1, 1.0, 10.0]), 1.0, 1.0, jnp.array([[0.5], [2.0]]))
    eager = analytic.sensitivity(params, "hertz")
    assert eager.kmp.shape == (2, 3)
    jitted = jax.jit(lambda p: analytic.sensitivity(p, "hertz"))(params)
    flat = Params(*[jnp.broadcast_to(jnp.asarray(p, float), (2, 3)).ravel() for p in params])
    mapped = jax.vmap(lambda p: analytic.sensitivity(p, "hertz"))(flat)
    for a, b, c in zip(eager, jitted, mapped):
        np.testing.assert_allclose(a, b, rtol=1e-12)
        np.testing.assert_allclose(np.ravel(a), c, rtol=1e-12)


def test_scaling_both_stiffnesses_is_proportional():
    """C5: the stiffness elasticities sum to one, so raising both by s raises max Fseep by s."""
    p = Params(0.3, 2.0, 1.0, 1.5)
    f = analytic.max_seepage(p, "hertz").force
    f2 = analytic.max_seepage(Params(0.3 * 7, 2.0 * 7, 1.0, 1.5), "hertz").force
    np.testing.assert_allclose(f2 / f, 7.0, rtol=1e-12)


# --- the paper's claims, beyond the plotted ranges -------------------------------------------


@pytest.mark.parametrize("law", LAWS)
def test_c1_holds_for_all_probe_radii_and_force_is_unbounded(law):
    """C1: e_rp > 0 from Rp/Rm = 1e-3 to 1e6, tending to 1 (F ∝ Rp): no bound in Rp."""
    k = jnp.logspace(-3, 3, 7)[:, None]
    r = jnp.logspace(-3, 6, 19)
    s = analytic.sensitivity(Params(k, 1.0, 1.0, r), law)
    assert np.all(np.asarray(s.rp) > 0.9)
    if law == "linear":
        np.testing.assert_allclose(s.rp[:, -1], 1.0, atol=0.02)
    else:  # Hertz: slower, from above (the contact overlap grows as F^(2/3))
        assert np.all((np.asarray(s.rp[:, -1]) > 1.0) & (np.asarray(s.rp[:, -1]) < 1.3))
    best = analytic.best_radius(Params(k[:, 0], 1.0, 1.0, 1.0), law, "rp")
    assert not np.any(np.asarray(best.bounded))
    if law == "linear":  # (max_gain compiles every search: once is enough)
        assert np.all(np.isinf(analytic.max_gain(Params(k[:, 0], 1.0, 1.0, 1.0), law).rp))


@pytest.mark.parametrize("law", LAWS)
def test_c2_c6_turn_at_an_optimal_membrane_radius(law):
    """C2/C6 hold only below Rm*: max Fseep(Rm) rises, peaks at Rm* and then falls as Rm^(-1/2)."""
    k = jnp.array([0.01, 1.0, 100.0])
    params = Params(k, 1.0, 1.0, 1.0)
    best = analytic.best_radius(params, law, "rm")
    assert np.all(np.asarray(best.bounded))
    # independent check: a dense grid over Rm, same k
    x = jnp.logspace(-2, 4, 3001)
    grid = analytic.max_seepage(Params(k[:, None], 1.0, x, 1.0), law).force
    i = np.argmax(np.asarray(grid), axis=1)
    np.testing.assert_allclose(best.radius, x[i], rtol=0.01)
    np.testing.assert_allclose(best.force, grid[np.arange(3), i], rtol=1e-6)
    assert np.all(np.asarray(best.force) >= np.asarray(grid).max(axis=1) * (1 - 1e-12))
    # the elasticity changes sign there: C6 (smaller Rm, smaller force) below, C2 fails above
    below = analytic.sensitivity(Params(k, 1.0, best.radius / 2, 1.0), law).rm
    above = analytic.sensitivity(Params(k, 1.0, best.radius * 2, 1.0), law).rm
    assert np.all(np.asarray(below) > 0) and np.all(np.asarray(above) < 0)
    far = analytic.sensitivity(Params(k, 1.0, best.radius * 1e4, 1.0), law).rm
    np.testing.assert_allclose(far, -0.5, atol=0.05)


def test_optimal_membrane_radius_linear_asymptotes():
    """Linear law: Rm*/Rp -> 1.57 (rigid-membrane optimum) for kmp << kmm, ~kmp/kmm for kmp >> kmm."""
    k = jnp.array([1e-6, 1e3, 1e5])
    best = analytic.best_radius(Params(k, 1.0, 1.0, 1.0), "linear", "rm").radius
    # kmp << kmm: maximise kmp Rm^2 Phi_membrane(Rp/Rm), the rigid-membrane limit (12)
    x = jnp.logspace(-1, 1, 20001)
    membrane = analytic.max_seepage_rigid_membrane(Params(1.0, 1.0, x, 1.0)).force
    np.testing.assert_allclose(best[0], x[np.argmax(np.asarray(membrane))], rtol=1e-3)
    np.testing.assert_allclose(best[1:] / k[1:], 1.0, atol=0.02)


def test_hertz_soft_contact_prefers_smaller_membrane_particles():
    """Beyond the paper: Hertz, kmp << kmm: Rm* ≈ 0.57 Rp, so equal radii are past the optimum."""
    s = analytic.sensitivity(Params(0.01, 1.0, 1.0, 1.0), "hertz")
    assert float(s.rm) < 0
    best = analytic.best_radius(Params(0.01, 1.0, 1.0, 1.0), "hertz", "rm")
    assert 0.4 < float(best.radius) < 0.7


@pytest.mark.parametrize("law", LAWS)
def test_stiffness_gains_are_the_limit_cases(law):
    """C3/C4: max Fseep rises with kmp (kmm) towards the rigid-contact (rigid-membrane) limit."""
    p = Params(jnp.array([0.01, 1.0, 100.0]), 1.0, 1.0, 2.0)
    gain = analytic.max_gain(p, law)
    today = analytic.max_seepage(p, law).force
    stiffer = jnp.array([1.0, 10.0, 1e3, 1e6, 1e10])[:, None]
    f_kmp = analytic.max_seepage(Params(p.kmp * stiffer, 1.0, 1.0, 2.0), law).force / today
    f_kmm = analytic.max_seepage(Params(p.kmp, stiffer, 1.0, 2.0), law).force / today
    assert np.all(np.diff(np.asarray(f_kmp), axis=0) > 0)
    assert np.all(np.diff(np.asarray(f_kmm), axis=0) > 0)
    assert np.all(np.asarray(f_kmp) < np.asarray(gain.kmp))
    assert np.all(np.asarray(f_kmm) < np.asarray(gain.kmm))
    np.testing.assert_allclose(f_kmp[-1], gain.kmp, rtol=1e-3)
    np.testing.assert_allclose(f_kmm[-1], gain.kmm, rtol=1e-3)
    if law == "linear":
        c = p.kmp * 2.0 / 3.0
        np.testing.assert_allclose(gain.kmp, (1 + c) / c, rtol=1e-12)


def test_invalid_inputs():
    with pytest.raises(ValueError, match="rm"):
        analytic.sensitivity(Params(1.0, 1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="which"):
        analytic.best_radius(Params(1.0, 1.0, 1.0, 1.0), "linear", "kmp")


def test_stiffness_crossover_line_linear():
    """C3/C4 made quantitative: e_kmp = e_kmm = 1/2 exactly on kmp/kmm = 1 + Rm/Rp (linear law)."""
    r = jnp.array([0.2, 1.0, 5.0])
    s = analytic.sensitivity(Params(1.0 + 1.0 / r, 1.0, 1.0, r), "linear")
    np.testing.assert_allclose(s.kmp, 0.5, rtol=1e-12)


def test_best_membrane_radius_of_a_3d_pore():
    """pore >= 3: a large Rm opens the pore until the probe passes (F = 0); the optimum remains."""
    best = analytic.best_radius(Params(1.0, 1.0, 1.0, 1.0), "linear", "rm", pore=4)
    assert bool(best.bounded) and 0.3 < float(best.radius) < 1.0
    x = jnp.linspace(0.3, 1.0, 1401)
    grid = analytic.max_seepage(Params(1.0, 1.0, x, 1.0), "linear", pore=4).force
    np.testing.assert_allclose(best.radius, x[np.argmax(np.asarray(grid))], atol=1e-3)


def test_advise_batched_matches_pointwise_and_steps_are_exact():
    params = Params(jnp.array([0.01, 1.0, 100.0]), 1.0, jnp.array([1.0, 3.0, 0.5]), 1.0)
    batch = analytic.advise(params, "linear", 0.1)
    for i in range(3):
        one = analytic.advise(Params(*[jnp.asarray(p, float).reshape(-1)[min(i, jnp.size(p) - 1)]
                                       for p in params]), "linear", 0.1)
        for a, b in zip(jax.tree_util.tree_leaves(batch), jax.tree_util.tree_leaves(one)):
            np.testing.assert_allclose(np.asarray(a)[i], b, rtol=1e-10)
    # rm = 3 rp at kmp/kmm = 1 is past the optimum (2.69 rp): the advisor lowers it
    assert float(batch.direction.rm[1]) == -1.0 and float(batch.best_rm[1]) < 3.0
    # step gains are the full solver's, not the linearisation
    up = analytic.max_seepage(Params(params.kmp * 1.1, 1.0, params.rm, 1.0)).force
    np.testing.assert_allclose(batch.step_gain.kmp, up / batch.force, rtol=1e-12)
    with pytest.raises(ValueError, match="step"):
        analytic.advise(params, "linear", 1.5)


def test_best_radius_under_jit():
    f = jax.jit(lambda p: analytic.best_radius(p, "linear", "rm").radius)
    reference = analytic.best_radius(Params(1.0, 1.0, 1.0, 1.0)).radius
    np.testing.assert_allclose(f(Params(1.0, 1.0, 1.0, 2.0)), 2.0 * reference, rtol=1e-9)
