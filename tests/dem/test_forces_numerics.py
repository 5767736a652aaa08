"""The engine's float64 inverse square root: accuracy over the whole range, its derivative."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.dem._forces import _inv_sqrt, _slot_dot


def test_inv_sqrt_is_within_2_ulp_of_the_correctly_rounded_value_over_600_decades():
    rng = np.random.default_rng(0)
    x = np.concatenate([10.0 ** rng.uniform(-300, 300, 100_000), rng.uniform(1e-3, 10, 100_000),
                        [1.0, 4.0, 2.0 ** -990, 2.0 ** 1000, 1e-300, 1e300]])
    y = np.asarray(jax.jit(_inv_sqrt)(jnp.asarray(x)))
    ref = 1.0 / np.sqrt(x)  # correctly rounded sqrt, then one rounding of the division
    assert np.all(np.isfinite(y))
    assert np.max(np.abs(y / ref - 1.0)) <= 2.5 * np.finfo(float).eps


def test_inv_sqrt_derivative_is_minus_half_y_cubed():
    x = jnp.asarray([1e-30, 0.25, 3.0, 7e40])
    d = jax.vmap(jax.grad(_inv_sqrt))(x)
    np.testing.assert_allclose(np.asarray(d), -0.5 * np.asarray(x) ** -1.5, rtol=1e-15)
    # forward mode too, and the second derivative 3/4 x^(-5/2)
    _, t = jax.jvp(_inv_sqrt, (x,), (jnp.ones_like(x),))
    np.testing.assert_allclose(np.asarray(t), -0.5 * np.asarray(x) ** -1.5, rtol=1e-15)
    dd = jax.vmap(jax.grad(jax.grad(_inv_sqrt)))(x)
    np.testing.assert_allclose(np.asarray(dd), 0.75 * np.asarray(x) ** -2.5, rtol=1e-14)


def test_inv_sqrt_in_float32_is_the_native_rsqrt():
    x = jnp.asarray([0.5, 2.0, 9.0], jnp.float32)
    y = _inv_sqrt(x)
    assert y.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(y), 1 / np.sqrt(np.asarray(x)), rtol=3e-7)


def test_slot_dot_equals_the_sum_over_slots_for_every_capacity():
    rng = np.random.default_rng(1)
    for k in (1, 2, 8, 64, 65):
        a, b = rng.normal(size=(2, k, 37))
        np.testing.assert_allclose(np.asarray(_slot_dot(jnp.asarray(a), jnp.asarray(b))),
                                   (a * b).sum(0), rtol=1e-13, atol=1e-13)
