"""3D pores of n membrane particles: the ring model reduces to docs/theory.md §1 for n = 2."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic

PORES = (3, 4, 6)


def test_pore_of_two_is_the_papers_problem(law):
    p = analytic.Params(jnp.logspace(-3, 3, 7), 1.0, 1.0, jnp.array([[0.1], [1.0], [10.0]]))
    a = analytic.max_seepage(p, law)
    b = analytic.max_seepage(p, law, pore=2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("n", PORES)
def test_ring_equilibrium_balances_every_force_in_3d(law, n):
    """Place the particles in 3D from the curve and sum the forces: springs (5), contacts."""
    kmp, kmm, rm, rp = 2.0, 1.0, 1.0, 1.5
    p = analytic.Params(kmp, kmm, rm, rp)
    a_end, _ = analytic.branch_end(p, law, pore=n)
    for s in (0.2, 0.5, 0.9):
        c = analytic.seepage_curve(p, s * a_end, law, pore=n)
        ring = rm / math.sin(math.pi / n) + float(c.a_mm)
        ang = 2 * math.pi * np.arange(n) / n
        pos = np.stack([ring * np.cos(ang), ring * np.sin(ang), np.zeros(n)], axis=1)
        probe = np.array([0.0, 0.0, float(c.y)])
        # membrane particle 0: two springs with tension kmm Rm (d - 2 Rm)/2, and the contact
        force = np.zeros(3)
        for j in (1, n - 1):
            d = pos[j] - pos[0]
            dist = np.linalg.norm(d)
            force += kmm * rm * (dist - 2 * rm) / 2 * d / dist
        away = pos[0] - probe
        dist_p = np.linalg.norm(away)
        assert abs(rm + rp - dist_p - float(c.a_mp)) < 1e-12
        force += float(c.f_mp) * away / dist_p
        # in the plane of the ring everything balances; the axial part is the support's reaction
        assert np.max(np.abs(force[:2])) < 1e-12 * float(c.f_mp)
        assert abs(-force[2] * n - float(c.f_seep)) < 1e-12 * float(c.f_seep)
        # the probe: n contacts hold the push Fseep
        push = sum(float(c.f_mp) * (probe - q)[2] / np.linalg.norm(probe - q) for q in pos)
        assert abs(push - float(c.f_seep)) < 1e-12 * float(c.f_seep)


@pytest.mark.parametrize("n", PORES)
def test_linear_closed_form_matches_newton_in_3d(n):
    p = analytic.Params(jnp.logspace(-4, 4, 9)[:, None], 1.0, 1.0, jnp.array([1.0, 3.0, 20.0]))
    a = analytic.max_seepage(p, "linear", pore=n)
    b = analytic.max_seepage(p, "linear", pore=n, method="newton")
    assert bool(jnp.all(b.converged))
    np.testing.assert_allclose(a.force, b.force, rtol=1e-12)
    np.testing.assert_allclose(a.a_mp, b.a_mp, rtol=1e-10)
    # (16) generalised: cos(beta) = (r0 / (Rm + Rp))^(1/3)
    r0 = 1.0 / math.sin(math.pi / n)
    np.testing.assert_allclose(b.cos_beta, jnp.broadcast_to((r0 / (1.0 + p.rp)) ** (1 / 3), b.cos_beta.shape), rtol=1e-12)


@pytest.mark.parametrize("n", PORES)
def test_sampled_branch_peaks_at_the_solved_maximum_in_3d(law, n):
    p = analytic.Params(3.0, 1.0, 1.0, 2.0)
    c = analytic.sample_branch(p, law, num=2001, pore=n)
    m = analytic.max_seepage(p, law, pore=n)
    assert float(jnp.max(c.f_seep)) <= float(m.force) * (1 + 1e-13)
    assert float(jnp.max(c.f_seep)) > float(m.force) * (1 - 1e-5)
    assert float(c.f_seep[-1]) < 1e-6 * float(m.force) and float(c.f_seep[0]) == 0.0
    rc = analytic.max_seepage_rigid_contact(p, pore=n).force
    rmem = analytic.max_seepage_rigid_membrane(p, law, pore=n).force
    assert float(m.force) < float(rc) and float(m.force) < float(rmem)


@pytest.mark.parametrize("n", PORES)
def test_probes_smaller_than_the_pore_pass_untouched(n, law):
    critical = 1.0 / math.sin(math.pi / n) - 1.0  # Rp/Rm below which nothing touches
    below = analytic.Params(1.0, 1.0, 1.0, critical * (1 - 1e-9))
    above = analytic.Params(1.0, 1.0, 1.0, critical * 1.01)
    m0 = analytic.max_seepage(below, law, pore=n)
    m1 = analytic.max_seepage(above, law, pore=n)
    assert bool(m0.converged) and float(m0.force) == 0.0
    assert bool(m1.converged) and float(m1.force) > 0.0
    assert float(analytic.first_contact_height(below, pore=n)) == 0.0
    assert float(analytic.seepage_energy(below, law, pore=n)) == 0.0
    if n == 3:
        assert abs(critical - 0.1547) < 1e-4


@pytest.mark.parametrize("n", PORES)
def test_3d_gradients_are_exact(n, law):
    p = analytic.Params(2e4, 1e5, 1e-6, 1.5e-6)
    g = jax.grad(lambda q: analytic.max_seepage(q, law, pore=n).force)(p)
    f = float(analytic.max_seepage(p, law, pore=n).force)
    # Euler's identities for a force homogeneous of degree 1 in stiffness, 2 in length
    assert abs((g.kmp * p.kmp + g.kmm * p.kmm) / f - 1) < 1e-12
    assert abs((g.rm * p.rm + g.rp * p.rp) / f - 2) < 1e-12
    for i, name in enumerate(analytic.Params._fields):
        h = 1e-6 * p[i]
        up = list(p); up[i] += h
        dn = list(p); dn[i] -= h
        fd = (analytic.max_seepage(analytic.Params(*up), law, pore=n).force
              - analytic.max_seepage(analytic.Params(*dn), law, pore=n).force) / (2 * h)
        assert abs(float(getattr(g, name)) / float(fd) - 1) < 1e-7, name
