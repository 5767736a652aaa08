"""jax 0.10.2 silently miscompiles on CPU (jax issue 39103); the pin must keep it out."""

import jax
import jax.numpy as jnp
import numpy as np


def test_installed_jax_is_not_a_known_miscompiling_release():
    assert jax.__version__ not in {"0.10.2", "0.11.0"}


def test_vmapped_matvec_then_reduction_is_correct_under_jit():
    for dtype, n in ((jnp.float64, 16_385), (jnp.float32, 32_769)):
        i = jnp.arange(n, dtype=dtype)
        x = jnp.stack((i, jnp.zeros_like(i), jnp.zeros_like(i)), axis=1)
        matrix = jnp.eye(3, dtype=dtype)

        def f(x):
            return jax.vmap(lambda row: jnp.sum((matrix @ row) ** 2))(x)

        expected = float(n - 1) ** 2
        assert float(f(x)[-1]) == expected
        assert float(jax.jit(f)(x)[-1]) == expected
        np.testing.assert_array_equal(np.asarray(jax.jit(f)(x)), np.asarray(f(x)))
