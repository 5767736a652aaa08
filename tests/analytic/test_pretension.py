"""The open, pre-tensioned gap (docs/theory.md §6): the paper's problem recovered at L0 = 2 Rm,
an independent mpmath solution, the linear closed form, the untouched passage, transforms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic

mpmath = pytest.importorskip("mpmath")

PT = analytic.PretensionParams


def _reference(kmp, kmm, rm, rp, l0, t0, n, dps=40):
    """max Fseep from the force balances written literally in physical units (mpmath):
    membrane particle at x = X: ``Fmp X/L + T0 = kmm rm (X - L0/2)``, probe ``Fseep = 2 Fmp Y/L``
    with ``L = rm + rp - a_mp`` and ``Y = sqrt(L^2 - X^2)``; maximum where ``dFseep/da_mp = 0``."""
    mp = mpmath.mp
    with mp.workdps(dps + 15):
        kmp, kmm, rm, rp, l0, t0, n = (mp.mpf(v) for v in (kmp, kmm, rm, rp, l0, t0, n))
        reff = rm * rp / (rm + rp)

        def geometry(a):
            fmp = kmp * reff ** (2 - n) * a**n
            length = rm + rp - a
            x = (t0 + kmm * rm * l0 / 2) / (kmm * rm - fmp / length)
            return fmp, length, x

        def f_seep(a):
            fmp, length, x = geometry(a)
            return 2 * fmp * mp.sqrt(length**2 - x**2) / length

        def on_branch(a):
            fmp, length, x = geometry(a)
            return kmm * rm * length > fmp and x < length

        lo, hi = mp.mpf(0), rp
        for _ in range(100):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if on_branch(mid) else (lo, mid)
        a_end = lo

        def slope(a):
            return mp.diff(f_seep, a)

        lo, hi = a_end * mp.mpf("1e-20"), a_end * (1 - mp.mpf("1e-20"))
        for _ in range(24):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if slope(mid) > 0 else (lo, mid)
        a_star = mp.findroot(slope, (lo, hi), solver="anderson")
        return f_seep(a_star)


# (kmp, kmm, rm, rp, rest_length, tension): the cell's gap, wide and narrow openings, extremes
POINTS = [
    (0.445, 10.0, 0.15, 0.35, 0.05, 0.2055),
    (0.762, 10.0, 0.15, 0.35, 0.05, 0.2055),
    (1.0, 1.0, 1.0, 1.0, 2.6, 0.0),
    (50.0, 1.0, 1.0, 0.5, 1.0, 0.7),
    (1e-3, 1.0, 2.0, 3.0, 4.0, 1e-3),
]


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_touching_unstressed_gap_is_the_papers_problem(law):
    kmp = jnp.logspace(-3, 3, 7)[:, None]
    rp = jnp.array([0.1, 1.0, 10.0])
    a = analytic.max_seepage(analytic.Params(kmp, 1.3, 0.7, rp), law)
    b = analytic.max_seepage_pretensioned(PT(kmp, 1.3, 0.7, rp, rest_length=1.4), law)
    assert bool(jnp.all(b.converged)) and not bool(jnp.any(b.passes))
    for name in ("force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=2e-15, atol=0,
                                   err_msg=name)
    np.testing.assert_array_equal(b.half_opening, 0.0)


@pytest.mark.parametrize("law,n", [("linear", 1), ("hertz", 1.5)])
def test_maximum_matches_an_independent_mpmath_solution(law, n):
    p = PT(*[jnp.array(c) for c in zip(*POINTS)])
    out = analytic.max_seepage_pretensioned(p, law, method="newton")
    assert bool(jnp.all(out.converged))
    for i, point in enumerate(POINTS):
        ref = float(_reference(*point, n))
        assert abs(float(out.force[i]) - ref) <= 1e-12 * ref, (point, float(out.force[i]), ref)


def test_linear_closed_form_equals_the_newton_root():
    kmp = jnp.logspace(-4, 4, 9)[:, None]
    l0 = jnp.array([0.0, 0.2, 2.0, 2.5])
    p = PT(kmp, 1.0, 1.0, 1.5, l0, 1.0)
    a = analytic.max_seepage_pretensioned(p, "linear")
    b = analytic.max_seepage_pretensioned(p, "linear", method="newton")
    assert bool(jnp.all(b.converged))
    np.testing.assert_allclose(a.force, b.force, rtol=1e-13)

    # the closed form's gradient (autodiff through (26)) against central differences of it
    q = PT(*(jnp.asarray(v) for v in (0.7, 1.0, 1.0, 1.5, 0.4, 0.9)))
    g = jax.grad(lambda q: analytic.max_seepage_pretensioned(q, "linear").force)(q)
    for name in PT._fields:
        h = 1e-6 * float(getattr(q, name))
        up = analytic.max_seepage_pretensioned(q._replace(**{name: getattr(q, name) + h}))
        down = analytic.max_seepage_pretensioned(q._replace(**{name: getattr(q, name) - h}))
        want = float(up.force - down.force) / (2 * h)
        assert abs(float(getattr(g, name)) - want) <= 1e-7 * abs(want), name
    # (26): cos(beta) at the maximum depends on the radii and the opening only
    x0 = 0.5 * l0 + 1.0
    np.testing.assert_allclose(a.cos_beta, jnp.broadcast_to((x0 / 2.5) ** (1 / 3), a.force.shape),
                               rtol=1e-13)


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_forces_balance_at_the_maximum(law):
    kmp, kmm, rm, rp, l0, t0 = 2.0, 1.5, 0.8, 1.1, 0.4, 0.9
    m = analytic.max_seepage_pretensioned(PT(kmp, kmm, rm, rp, l0, t0), law)
    x = l0 / 2 + t0 / (kmm * rm) + float(m.a_mm)
    d = np.hypot(x, float(m.y))
    assert abs(rm + rp - d - float(m.a_mp)) < 1e-13
    spring = kmm * rm * (2 * x - l0) / 2
    assert abs(float(m.f_mp) * x / d + t0 - spring) < 1e-13 * spring
    assert abs(float(m.tension) - spring) < 1e-13 * spring
    assert abs(2 * float(m.f_mp) * float(m.y) / d - float(m.force)) < 1e-13 * float(m.force)


def test_probe_passes_an_opening_wider_than_itself_untouched():
    rp = jnp.array([0.29, 0.3, 0.31])  # free half-opening 0.3 (X0 = 1.3)
    m = analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, rp, jnp.full(3, 2.6)), "hertz")
    np.testing.assert_array_equal(m.passes, [True, True, False])  # (27), whatever the law
    np.testing.assert_array_equal(m.force[:2], 0.0)
    assert 0 < float(m.force[2]) < 1e-2
    assert bool(jnp.all(m.converged))
    assert bool(analytic.passes_untouched(PT(1.0, 1.0, 1.0, 0.2, 2.6)))
    # the maximum falls as the gap opens, for both laws
    l0 = jnp.linspace(2.0, 2.5, 3)
    f = analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, jnp.full(3, 0.3), l0), "hertz").force
    assert bool(jnp.all(jnp.diff(f) < 0))


def test_derivatives_under_jit_vmap_grad_match_the_reference():
    law, n = "hertz", 1.5  # the Newton path; the linear law's closed form is checked against it
    point = POINTS[2]
    p = PT(*[jnp.asarray(v) for v in point])

    def force(q):
        return analytic.max_seepage_pretensioned(q, law, method="newton").force

    g = jax.jit(jax.grad(force))(p)
    for i, name in enumerate(PT._fields):
        step = mpmath.mpf("1e-6") * max(point[i], 1.0)  # O(step^2) ~ 1e-12
        up, down = list(point), list(point)
        up[i], down[i] = mpmath.mpf(point[i]) + step, mpmath.mpf(point[i]) - step
        want = float((_reference(*up, n, dps=25) - _reference(*down, n, dps=25)) / (2 * step))
        assert abs(float(getattr(g, name)) - want) <= 1e-9 * (abs(want) + 1e-3), name
    batch = PT(*jnp.broadcast_arrays(jnp.array([0.5, 1.0, 2.0]), 1.0, 1.0, 1.0, 2.6,
                                     jnp.array([0.0, 0.1, 0.2])))
    v = jax.vmap(force)(batch)
    np.testing.assert_allclose(v, force(batch), rtol=1e-15)
    assert float(g.tension) < 0 and float(g.rest_length) < 0  # a wider gap holds less


def test_bad_input_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="rest_length: the free half-spacing"):
        analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, 1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="rest_length"):
        analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, 1.0, -1.0, 5.0))
    with pytest.raises(ValueError, match="tension"):
        analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, 1.0, 2.0, float("nan")))
    with pytest.raises(ValueError, match="kmp"):
        analytic.max_seepage_pretensioned(PT(-1.0, 1.0, 1.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="params"):
        analytic.max_seepage_pretensioned(analytic.Params(1.0, 1.0, 1.0, 1.0))
    # inside jit: converged=False, NaN value and NaN derivative (never a silent zero)
    def force(l0):
        return analytic.max_seepage_pretensioned(PT(1.0, 1.0, 1.0, 1.0, l0), "hertz").force

    out = jax.jit(jax.value_and_grad(force))(1.0)
    assert np.isnan(out[0]) and np.isnan(out[1])
