"""Accuracy against the independent mpmath reference (jaxseep.analytic.reference)."""

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

from jaxseep import analytic
from jaxseep.analytic import reference

N_OF = {"linear": 1, "hertz": 1.5}


@pytest.fixture(scope="module")
def references(random_params):
    out = {}
    for law, n in N_OF.items():
        rows = [reference.max_seepage(*[float(x[i]) for x in random_params], n=n, dps=30) for i in range(len(random_params.kmp))]
        out[law] = (np.array([float(r[0]) for r in rows]), np.array([float(r[1]) for r in rows]))
    return out


@pytest.mark.parametrize(("law", "method"), [("linear", "auto"), ("linear", "newton"), ("hertz", "auto")])
def test_max_force_matches_mpmath_to_1e12_in_float64(law, method, random_params, references):
    m = analytic.max_seepage(random_params, law, method=method)
    assert bool(jnp.all(m.converged))
    f_ref, a_ref = references[law]
    assert np.max(np.abs(np.asarray(m.force) / f_ref - 1)) < 1e-12
    assert np.max(np.abs(np.asarray(m.a_mp) / a_ref - 1)) < 1e-10


def test_float32_is_finite_and_accurate_to_1e5(law, random_params, references):
    p32 = analytic.Params(*[jnp.asarray(x, jnp.float32) for x in random_params])
    m = analytic.max_seepage(p32, law)
    assert m.force.dtype == jnp.float32
    assert bool(jnp.all(m.converged))
    for field in m[:-1]:
        assert bool(jnp.all(jnp.isfinite(field)))
    f_ref, _ = references[law]
    assert np.max(np.abs(np.asarray(m.force, np.float64) / f_ref - 1)) < 1e-5


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_gradients_match_high_precision_finite_differences(law):
    n = N_OF[law]
    points = [(1e5, 1e5, 1e-6, 1e-6), (3e2, 1e5, 2e-6, 0.5e-6), (4e7, 2e4, 0.3e-6, 2e-6)]
    grad = jax.jit(jax.grad(lambda p: analytic.max_seepage(p, law).force))
    for point in points:
        g = grad(analytic.Params(*point))
        for i, name in enumerate(analytic.Params._fields):
            with mpmath.workdps(50):
                h = mpmath.mpf(point[i]) * mpmath.mpf("1e-15")
                up = list(map(mpmath.mpf, point)); up[i] += h
                dn = list(map(mpmath.mpf, point)); dn[i] -= h
                fd = (reference.max_seepage(*up, n=n, dps=45)[0] - reference.max_seepage(*dn, n=n, dps=45)[0]) / (2 * h)
            assert abs(float(getattr(g, name)) / float(fd) - 1) < 1e-9, (point, name)


def test_energy_matches_mpmath_quadrature(law):
    n = N_OF[law]
    for point in [(1e5, 1e5, 1e-6, 1e-6), (1e3, 1e5, 1e-6, 3e-6), (1e8, 1e5, 1e-6, 0.3e-6)]:
        e = analytic.seepage_energy(analytic.Params(*point), law)
        e_ref = reference.seepage_energy(*point, n=n, dps=25)
        assert abs(float(e) / float(e_ref) - 1) < 1e-12, point
