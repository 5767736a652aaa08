"""The paper's claims C1–C9 (docs/theory.md §1), each as a test."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep import analytic

RATIOS = jnp.array([0.01, 0.1, 1.0, 10.0, 100.0])


def _increasing(x, axis=-1):
    return bool(np.all(np.diff(np.asarray(x), axis=axis) > 0))


def test_C1_max_force_increases_with_probe_radius(law):
    rp = jnp.logspace(-1, 1, 41)
    p = analytic.Params(kmp=RATIOS[:, None], kmm=1.0, rm=1.0, rp=rp)
    assert _increasing(analytic.max_seepage(p, law).force)


def test_C2_max_force_increases_with_membrane_radius_significantly_only_at_large_kmp():
    """Fig. 4a (linear law, Rm/Rp <= 1). With the Hertz law at small kmp/kmm the trend turns
    inside this range: an optimum membrane radius (see the advisor, notebook 01)."""
    rm = jnp.linspace(0.1, 1.0, 37)  # Fig. 4a, normalised by Rp and kmm
    p = analytic.Params(kmp=RATIOS[:, None], kmm=1.0, rm=rm, rp=1.0)
    f = analytic.max_seepage(p, "linear").force
    assert _increasing(f)
    gain = np.asarray(f[:, -1] / f[:, 0])
    assert _increasing(gain)  # the larger kmp/kmm, the more Rm matters


def test_C3_max_force_increases_with_kmp_bounded_by_rigid_contact_and_effective_below_kmm(law):
    kmp = jnp.logspace(-4, 4, 81)
    p = analytic.Params(kmp=kmp, kmm=1.0, rm=1.0, rp=1.0)
    f = analytic.max_seepage(p, law).force
    bound = analytic.max_seepage_rigid_contact(p).force
    assert _increasing(f)
    assert np.all(np.asarray(f) < np.asarray(bound))
    elasticity = jax.vmap(jax.grad(lambda k: jnp.log(analytic.max_seepage(analytic.Params(jnp.exp(k), 1.0, 1.0, 1.0), law).force)))(jnp.log(kmp))
    e = np.asarray(elasticity)
    assert np.all(e > 0)
    assert e[kmp < 1e-2].min() > 0.9  # kmp << kmm: F ~ kmp
    assert e[kmp > 1e2].max() < 0.1  # kmp >> kmm: saturated at the limit (14)


def test_C4_max_force_increases_with_kmm_bounded_by_rigid_membrane_and_effective_below_kmp(law):
    kmm = jnp.logspace(-4, 4, 81)
    p = analytic.Params(kmp=1.0, kmm=kmm, rm=1.0, rp=1.0)
    f = analytic.max_seepage(p, law).force
    bound = analytic.max_seepage_rigid_membrane(p, law).force
    assert _increasing(f)
    assert np.all(np.asarray(f) < np.asarray(bound))
    assert float(f[-1] / bound[-1]) > 0.999
    assert float(f[0] / bound[0]) < 0.01


def test_C5_scaling_both_stiffnesses_scales_the_force(law):
    p = analytic.Params(kmp=jnp.array([3e2, 1e5, 2e7]), kmm=1e5, rm=1e-6, rp=0.7e-6)
    for s in (1e-3, 2.5, 1e4):
        q = analytic.Params(p.kmp * s, p.kmm * s, p.rm, p.rp)
        f, g = analytic.max_seepage(p, law), analytic.max_seepage(q, law)
        np.testing.assert_allclose(g.force, s * f.force, rtol=1e-13)
        np.testing.assert_allclose(g.y, f.y, rtol=1e-13)


def test_C6_max_force_decreases_as_the_membrane_radius_gets_smaller(law):
    rm = jnp.linspace(0.1e-6, 1e-6, 31)  # Fig. 6: kmm = kmp = 1e5 N/m^2, Rp = 1 µm, Rm <= Rp
    m = analytic.max_seepage(analytic.Params(1e5, 1e5, rm, 1e-6), law)
    assert _increasing(m.force)
    assert _increasing(m.f_resist)


def test_C7_angle_at_the_maximum_is_independent_of_the_stiffnesses_for_the_linear_law():
    p = analytic.Params(kmp=jnp.logspace(-5, 5, 11)[:, None], kmm=1.0, rm=1.0, rp=jnp.array([0.05, 1.0, 20.0]))
    m = analytic.max_seepage(p, "linear", method="newton")
    np.testing.assert_allclose(m.cos_beta, jnp.broadcast_to((1.0 / (1.0 + p.rp)) ** (1 / 3), m.cos_beta.shape), rtol=1e-13)
    # ... and not for the Hertz law
    h = analytic.max_seepage(p, "hertz")
    assert float(jnp.ptp(h.cos_beta[:, 1])) > 1e-3


def test_C8_hertz_changes_force_and_energy_only_a_little():
    k = jnp.logspace(-3, 3, 25)
    p = analytic.Params(kmp=k, kmm=1.0, rm=1.0, rp=1.0)
    dF = np.asarray(analytic.force_difference(p))
    dE = np.asarray(analytic.energy_difference(p))
    assert np.all(np.abs(dF) < 0.25) and np.all(np.abs(dE) < 0.15)
    # both laws share the rigid-contact limit: the difference vanishes as kmp -> inf ...
    big = analytic.Params(1e8, 1.0, 1.0, 1.0)
    assert abs(float(analytic.force_difference(big))) < 1e-3
    assert abs(float(analytic.energy_difference(big))) < 1e-3
    # ... and tends to the ratio of the rigid-membrane limits as kmp -> 0
    small = analytic.Params(1e-8, 1.0, 1.0, 1.0)
    ratio = analytic.max_seepage_rigid_membrane(small, "hertz").force / analytic.max_seepage_rigid_membrane(small, "linear").force
    assert abs(float(analytic.force_difference(small)) - float(ratio - 1)) < 1e-6


def test_C9_seepage_force_vanishes_at_first_contact_and_at_Y_zero(law):
    p = analytic.Params(kmp=jnp.array([0.01, 1.0, 100.0]), kmm=1.0, rm=1.0, rp=jnp.array([0.2, 1.0, 5.0]))
    c = analytic.sample_branch(p, law, num=64)
    yc = analytic.first_contact_height(p)
    np.testing.assert_allclose(c.y[:, 0], yc, rtol=1e-14)
    assert np.all(np.asarray(c.f_seep[:, 0]) == 0.0)
    assert np.all(np.abs(np.asarray(c.y[:, -1])) < 1e-6 * np.asarray(yc))
    assert np.all(np.abs(np.asarray(c.f_seep[:, -1])) < 1e-6 * np.asarray(jnp.max(c.f_seep, axis=1)))
    assert np.all(np.asarray(c.f_seep[:, 1:-1]) > 0)
