"""A vectorised, safeguarded Newton root finder whose derivative is the implicit-function one.

``implicit_root(residual, bracket, *theta)`` solves ``residual(x, *theta) = 0`` elementwise for
arrays ``theta`` of one shape, inside the bracket ``lo < x < hi`` given by ``bracket(*theta)``
with ``residual(lo) > 0 > residual(hi)`` (a decreasing residual). Each iteration takes the Newton
step when it stays inside the bracket, and bisects otherwise, so it always converges; the bracket
shrinks at every step.

The iterations never enter the derivative: ``custom_jvp`` returns
``dx = -(d_theta residual . dtheta) / d_x residual`` (the implicit function theorem), which is
exact at the root and costs one extra residual evaluation, in forward and in reverse mode and to
any order.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

MAX_ITER = 100


def _float0_like(x):
    return np.zeros(jnp.shape(x), dtype=jax.dtypes.float0)


def bracketed_newton_step(x, g, dg, lo, hi, newton_tol, eps):
    """One step of the safeguarded Newton iteration on a residual ``g`` that decreases through
    its root in ``[lo, hi]`` (``dg`` its derivative at ``x``): the bracket narrowed by the sign
    of ``g``, then the Newton point if it lands strictly inside the new bracket (or is smaller
    than ``newton_tol |x|``: converged, even if round-off puts it on the bracket's edge), else
    the bracket's midpoint. Returns ``(x_new, lo_new, hi_new, step_small, width_small)``,
    ``width_small`` when the bracket is within ``4 eps |x_new|``."""
    lo_new = jnp.where(g > 0, x, lo)
    hi_new = jnp.where(g > 0, hi, x)
    step = g / dg
    x_newton = x - step
    descending = (dg < 0) & jnp.isfinite(step)
    step_small = descending & (jnp.abs(step) <= newton_tol * jnp.abs(x))
    inside = descending & (x_newton > lo_new) & (x_newton < hi_new)
    x_new = jnp.where(inside | step_small, x_newton, 0.5 * (lo_new + hi_new))
    width_small = (hi_new - lo_new) <= 4 * eps * jnp.abs(x_new)
    return x_new, lo_new, hi_new, step_small, width_small


def _solve(residual, bracket, theta):
    lo, hi, x0 = bracket(*theta)
    dtype = x0.dtype
    eps = jnp.finfo(dtype).eps
    newton_tol = eps ** (2.0 / 3.0)  # a Newton step this small leaves an error ~ step^2 < eps
    x0 = jnp.where((x0 > lo) & (x0 < hi), x0, 0.5 * (lo + hi))
    g_hi = residual(hi, *theta)
    sign_ok = g_hi < 0

    def body(state):
        x, lo, hi, done, it = state
        g, dg = jax.jvp(lambda z: residual(z, *theta), (x,), (jnp.ones_like(x),))
        x_new, lo_new, hi_new, step_small, width_small = bracketed_newton_step(
            x, g, dg, lo, hi, newton_tol, eps)
        converged_now = step_small | width_small | (g == 0)
        x_new = jnp.where(g == 0, x, x_new)
        keep = done
        return (
            jnp.where(keep, x, x_new),
            jnp.where(keep, lo, lo_new),
            jnp.where(keep, hi, hi_new),
            done | converged_now,
            it + jnp.where(keep, 0, 1).astype(it.dtype),
        )

    def cond(state):
        _, _, _, done, it = state
        return jnp.any(~done) & (jnp.max(it) < MAX_ITER)

    done0 = ~sign_ok  # nothing to iterate on without a valid bracket
    state = (x0, lo, hi, done0, jnp.zeros(x0.shape, jnp.int32))
    x, lo, hi, done, it = jax.lax.while_loop(cond, body, state)
    converged = done & sign_ok & jnp.isfinite(x)
    return x, converged, it


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def implicit_root(residual, bracket, *theta):
    """Return ``(x, converged, iterations)``; see the module docstring."""
    theta = jax.lax.stop_gradient(theta)
    return _solve(residual, bracket, theta)


@implicit_root.defjvp
def _implicit_root_jvp(residual, bracket, primals, tangents):
    x, converged, it = implicit_root(residual, bracket, *primals)
    g_x = jax.jvp(lambda z: residual(z, *primals), (x,), (jnp.ones_like(x),))[1]
    g_theta = jax.jvp(lambda *th: residual(x, *th), tuple(primals), tuple(tangents))[1]
    x_dot = -g_theta / g_x
    return (x, converged, it), (x_dot, _float0_like(converged), _float0_like(it))
