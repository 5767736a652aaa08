"""The solver's output satisfies the paper's equations (1)–(10) and (16) to round-off."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic

P = analytic.Params(kmp=jnp.array([2e3, 1e5, 7e6]), kmm=1e5, rm=1.3e-6, rp=jnp.array([0.4e-6, 1e-6, 3e-6]))


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b)))


def test_curve_satisfies_geometry_1_and_force_balance_3_to_5(law):
    a_end, _ = analytic.branch_end(P, law)
    a = a_end[:, None] * jnp.linspace(0.05, 0.95, 7)
    p = analytic.Params(*[jnp.asarray(x)[:, None] if jnp.ndim(x) else x for x in P])
    c = analytic.seepage_curve(p, a, law)
    kmp, kmm, rm, rp = p
    dist = jnp.sqrt(c.y**2 + (rm + c.a_mm) ** 2)
    # (1), a residual measured against the size of its terms (Rm + Rp), as round-off is
    assert np.max(np.abs(np.asarray(rm + rp - dist - c.a_mp) / np.asarray(rm + rp))) < 1e-14
    assert _rel(2 * c.f_mp * c.y / dist, c.f_seep) < 1e-13  # (3)
    assert _rel(c.f_mp * (rm + c.a_mm) / dist, c.f_resist) < 1e-13  # (4)
    assert _rel(kmm * rm * c.a_mm, c.f_resist) < 1e-13  # (5)
    reff = rm * rp / (rm + rp)
    n = 1.0 if law == "linear" else 1.5
    assert _rel(kmp * reff ** (2 - n) * c.a_mp**n, c.f_mp) < 1e-13  # (15)/(17)
    assert _rel(2 * kmm * rm * c.a_mm * c.y / (rm + c.a_mm), c.f_seep) < 1e-13  # (8)


def test_maximum_is_a_stationary_point_of_the_curve(law):
    m = analytic.max_seepage(P, law)

    def f_seep(a_mp, i):
        q = analytic.Params(*[jnp.asarray(x)[i] if jnp.ndim(x) else x for x in P])
        return analytic.seepage_curve(q, a_mp, law).f_seep

    for i in range(3):
        a = m.a_mp[i]
        slope = jax.grad(f_seep)(a, i)
        # relative to the scale of the curve's slope, F/a
        assert abs(float(slope)) * float(a) / float(m.force[i]) < 1e-9
        for s in (0.999, 1.001):
            assert f_seep(a * s, i) < m.force[i]


def test_cos_beta_at_the_maximum_is_16_for_the_linear_law_solved_by_newton():
    m = analytic.max_seepage(P, "linear", method="newton")
    expected = (P.rm / (P.rm + P.rp)) ** (1.0 / 3.0)
    assert _rel(m.cos_beta, expected) < 1e-13


def test_linear_closed_form_agrees_with_the_newton_solver(random_params):
    closed = analytic.max_seepage(random_params, "linear", method="closed")
    newton = analytic.max_seepage(random_params, "linear", method="newton")
    for name in ("force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"):
        assert _rel(getattr(newton, name), getattr(closed, name)) < 1e-12, name


def test_linear_maximum_is_series_combination_of_the_two_limits(random_params):
    m = analytic.max_seepage(random_params, "linear", method="newton").force
    rc = analytic.max_seepage_rigid_contact(random_params).force
    rmem = analytic.max_seepage_rigid_membrane(random_params, "linear").force
    assert _rel(1.0 / m, 1.0 / rc + 1.0 / rmem) < 1e-12


@pytest.mark.parametrize("law", ["linear", "hertz", analytic.PowerLaw(1.25), analytic.PowerLaw(2.0)])
def test_limits_are_the_solver_at_extreme_stiffness(law):
    p_rigid_contact = analytic.Params(kmp=1e16, kmm=1.0, rm=1.0, rp=jnp.array([0.1, 1.0, 10.0]))
    m = analytic.max_seepage(p_rigid_contact, law, method="newton")
    rc = analytic.max_seepage_rigid_contact(p_rigid_contact)
    assert _rel(m.force, rc.force) < 1e-5
    assert _rel(m.cos_beta, rc.cos_beta) < 1e-5
    p_rigid_membrane = analytic.Params(kmp=1.0, kmm=1e16, rm=1.0, rp=jnp.array([0.1, 1.0, 10.0]))
    m = analytic.max_seepage(p_rigid_membrane, law, method="newton")
    rmem = analytic.max_seepage_rigid_membrane(p_rigid_membrane, law)
    assert _rel(m.force, rmem.force) < 1e-10
    assert _rel(m.a_mp, rmem.a_mp) < 1e-8


def test_limit_curves_bound_the_curve_and_match_their_maxima(law):
    p = analytic.Params(kmp=1e5, kmm=1e5, rm=1e-6, rp=1e-6)
    c = analytic.sample_branch(p, law, num=400)
    rc = analytic.rigid_contact_curve(p, c.y)
    rmem = analytic.rigid_membrane_curve(p, c.y, law)
    assert np.all(np.asarray(c.f_seep) <= np.asarray(rc) * (1 + 1e-12))
    y = jnp.linspace(0.0, 2e-6, 20001)
    assert _rel(jnp.max(analytic.rigid_contact_curve(p, y)), analytic.max_seepage_rigid_contact(p).force) < 1e-6
    assert _rel(jnp.max(analytic.rigid_membrane_curve(p, y, law)), analytic.max_seepage_rigid_membrane(p, law).force) < 1e-6
    # the curve's own maximum over the samples is the solver's maximum (from below)
    m = analytic.max_seepage(p, law).force
    assert float(jnp.max(c.f_seep)) <= float(m) * (1 + 1e-14)
    assert float(jnp.max(c.f_seep)) > float(m) * (1 - 1e-3)


def test_first_contact_height_is_2():
    p = analytic.Params(1.0, 1.0, 2.0, 3.0)
    assert abs(float(analytic.first_contact_height(p)) - np.sqrt(3.0 * (2 * 2.0 + 3.0))) < 1e-14
    c = analytic.sample_branch(p, "hertz", num=8)
    assert abs(float(c.y[0]) - np.sqrt(21.0)) < 1e-13
