"""Numerical stability over the extreme ranges, float64 and float32, values and gradients."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic


def _grid(dtype):
    k = np.logspace(-6, 6, 13)
    r = np.logspace(-2, 2, 9)
    rm = np.logspace(-9, -1, 5)
    kk, rr, mm = (a.ravel() for a in np.meshgrid(k, r, rm, indexing="ij"))
    kmm = 1e5
    return analytic.Params(*(jnp.asarray(x, dtype) for x in (kk * kmm, np.full_like(kk, kmm), mm, rr * mm)))


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
@pytest.mark.parametrize("law", ["linear", "hertz", analytic.PowerLaw(1.25), analytic.PowerLaw(2.0)])
def test_extreme_ranges_converge_with_finite_values_and_gradients(law, dtype):
    p = _grid(dtype)
    m = analytic.max_seepage(p, law)
    assert bool(jnp.all(m.converged))
    for field in m[:-1]:
        assert field.dtype == dtype
        assert bool(jnp.all(jnp.isfinite(field)))
    assert bool(jnp.all(m.force > 0))
    g = jax.jit(jax.grad(lambda q: jnp.sum(jnp.log(analytic.max_seepage(q, law).force))))(p)
    for x in g:
        assert bool(jnp.all(jnp.isfinite(x)))
    if dtype == jnp.float32:
        m64 = analytic.max_seepage(analytic.Params(*(x.astype(jnp.float64) for x in p)), law)
        assert float(jnp.max(jnp.abs(m.force.astype(jnp.float64) / m64.force - 1))) < 1e-5


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_energy_and_curves_stay_finite_at_the_extremes(law):
    for k, r in itertools.product([1e-6, 1e6], [1e-2, 1e2]):
        p = analytic.Params(k, 1.0, 1.0, r)
        assert np.isfinite(float(analytic.seepage_energy(p, law)))
        c = analytic.sample_branch(p, law, num=32)
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in c)
