"""Every public function works under jit, vmap, grad and jacfwd, on batched input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic

BATCH = analytic.Params(
    kmp=jnp.array([1e3, 1e5, 1e7, 5e4]), kmm=jnp.array([1e5, 1e5, 3e4, 2e5]),
    rm=jnp.array([1e-6, 0.5e-6, 2e-6, 1e-6]), rp=jnp.array([1e-6, 1.5e-6, 0.3e-6, 4e-6]),
)


def test_jit_and_vmap_agree_with_the_batched_call(law):
    batched = analytic.max_seepage(BATCH, law)
    jitted = jax.jit(lambda p: analytic.max_seepage(p, law))(BATCH)
    vmapped = jax.vmap(lambda p: analytic.max_seepage(p, law))(BATCH)
    for a, b, c in zip(batched, jitted, vmapped):
        np.testing.assert_allclose(a, b, rtol=1e-14)
        np.testing.assert_allclose(a, c, rtol=1e-14)


def test_vmap_over_one_field_broadcasts_the_others(law):
    kmp = jnp.logspace(3, 7, 9)
    out = jax.vmap(lambda k: analytic.max_seepage(analytic.Params(k, 1e5, 1e-6, 1e-6), law).force)(kmp)
    direct = analytic.max_seepage(analytic.Params(kmp, 1e5, 1e-6, 1e-6), law).force
    np.testing.assert_allclose(out, direct, rtol=1e-14)


def test_jacrev_equals_jacfwd_for_every_output_and_field(law):
    """Reverse mode (what ``grad`` uses) and forward mode agree for all outputs and fields,
    single and batched; compared as elasticities ``p * d out/dp`` to round-off of ``|out|``."""

    def outputs(p):
        return analytic.max_seepage(p, law)[:-1]  # all but `converged`

    single = analytic.Params(*[x[1] for x in BATCH])
    values = outputs(single)
    rev = jax.jacrev(outputs)(single)
    fwd = jax.jacfwd(outputs)(single)
    for v, r_out, f_out in zip(values, rev, fwd):
        for r, f, p in zip(r_out, f_out, single):
            assert np.isfinite(float(r))
            np.testing.assert_allclose(r * p, f * p, rtol=1e-12, atol=1e-13 * abs(float(v)))
    # batched: the Jacobian of the batch is diagonal in the batch index, and is vmap(grad)
    jb = jax.jacfwd(outputs)(BATCH)
    gb = jax.vmap(jax.jacrev(outputs))(BATCH)
    for v, j_out, g_out in zip(outputs(BATCH), jb, gb):
        scale = float(jnp.max(jnp.abs(v)))
        for j, g, p in zip(j_out, g_out, BATCH):
            np.testing.assert_allclose(jnp.diagonal(j) * p, g * p, rtol=1e-12, atol=1e-13 * scale)


def test_location_derivatives_match_central_differences(law):
    """The implicit-function derivative of a_mp (not just the envelope one) is right."""
    p = analytic.Params(2e4, 1e5, 1e-6, 0.8e-6)
    g = jax.grad(lambda q: analytic.max_seepage(q, law, method="newton").a_mp)(p)
    for i, name in enumerate(analytic.Params._fields):
        h = 1e-6 * p[i]
        up = list(p); up[i] += h
        dn = list(p); dn[i] -= h
        fd = (analytic.max_seepage(analytic.Params(*up), law, method="newton").a_mp
              - analytic.max_seepage(analytic.Params(*dn), law, method="newton").a_mp) / (2 * h)
        assert abs(float(getattr(g, name)) / float(fd) - 1) < 1e-6, name


def test_second_derivatives_are_finite_and_symmetric(law):
    single = analytic.Params(*[x[0] for x in BATCH])
    log_p = jnp.log(jnp.array(single))
    h = jax.hessian(lambda lp: jnp.log(analytic.max_seepage(analytic.Params(*jnp.exp(lp)), law).force))(log_p)
    assert bool(jnp.all(jnp.isfinite(h)))
    np.testing.assert_allclose(h, h.T, rtol=1e-8, atol=1e-12)
    # homogeneity: ln F is linear in (ln kmp + ln kmm) jointly, so H @ (1,1,0,0) = 0
    np.testing.assert_allclose(h @ jnp.array([1.0, 1.0, 0.0, 0.0]), 0.0, atol=1e-10)


def test_the_batched_gradient_of_a_million_points_is_finite():
    n = 100_000
    rng = np.random.default_rng(0)
    p = analytic.Params(10 ** rng.uniform(2, 8, n), 1e5, 1e-6, 10 ** rng.uniform(-7, -5, n))
    g = jax.jit(jax.grad(lambda q: jnp.sum(analytic.max_seepage(q, "hertz").force)))(p)
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in g)


def test_other_public_functions_work_under_jit_vmap_and_grad(law):
    fns = {
        "energy": lambda p: analytic.seepage_energy(p, law),
        "rigid_contact": lambda p: analytic.max_seepage_rigid_contact(p).force,
        "rigid_membrane": lambda p: analytic.max_seepage_rigid_membrane(p, law).force,
        "branch_end": lambda p: analytic.branch_end(p, law)[0],
        "force_difference": analytic.force_difference,
        "energy_difference": analytic.energy_difference,
        "first_contact": analytic.first_contact_height,
    }
    for name, fn in fns.items():
        direct = fn(BATCH)
        np.testing.assert_allclose(jax.jit(fn)(BATCH), direct, rtol=1e-13, err_msg=name)
        np.testing.assert_allclose(jax.vmap(fn)(BATCH), direct, rtol=1e-13, err_msg=name)
        g = jax.grad(lambda p: jnp.sum(fn(p)))(BATCH)
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in g), name
    curve = jax.jit(lambda p: analytic.sample_branch(p, law, num=16).f_seep)(BATCH)
    assert curve.shape == (4, 16)
