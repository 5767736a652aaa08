"""Closed forms: the linear law's maximum and the two limits, SPEC (11)–(16), reduced units.

With ``R = 1 + r`` (``r = Rp/Rm``) the seepage force of the linear law (15) is
``Fseep = 2 c/(1+c) s sqrt(1 - (R - s)^-2)`` with ``s = (1 + c) a`` and ``c = k r/(1+r)``: its
maximiser in ``s`` does not depend on the stiffnesses, and ``d/ds = 0`` gives ``(R - s)^3 = R``,
i.e. ``cos(beta) = 1/(R - s) = R^(-1/3)``, which is (16). Hence

    max Fseep / (kmm Rm^2) = 2 c/(1+c) (R - R^(1/3)) sqrt(1 - R^(-2/3)),

and ``1/max Fseep = 1/F_rigid_contact + 1/F_rigid_membrane``: the contact and the membrane act as
two springs in series. The rigid-contact limit (kmp -> inf, (13)–(14)) is the factor ``c/(1+c) -> 1``
for every contact law. The rigid-membrane limit (kmm -> inf, (11)–(12)) of a power law
``f = kmp Reff^(2-n) a^n`` has its maximum where ``u = R - a`` solves ``n u^3 - (n-1) u - R = 0``
(from ``d/da [a^n sqrt(1 - u^-2)] = 0``); for ``v = u - 1`` this is the cubic
``n v^3 + 3n v^2 + (2n+1) v - r = 0``, solved by Cardano's formula and polished by two Newton steps
in ``v`` so that small ``r`` keeps full relative precision.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxseep.contact import PowerLaw


def cbrt_r_minus_one(r):
    """``R^(1/3) - 1`` with ``R = 1 + r``, without cancellation for small ``r``."""
    return jnp.expm1(jnp.log1p(r) / 3.0)


def rigid_contact_maximum(r):
    """kmp -> inf, (13)–(14) at their maximum; reduced units of ``kmm Rm^2`` and ``Rm``.

    Returns ``(force, y, a_mm, f_mp, cos_beta)``.
    """
    log_r1 = jnp.log1p(r)
    v3 = jnp.expm1(log_r1 / 3.0)  # R^(1/3) - 1
    one_minus = -jnp.expm1(-2.0 * log_r1 / 3.0)  # 1 - R^(-2/3)
    sin_beta = jnp.sqrt(one_minus)
    force = 2.0 * (r - v3) * sin_beta
    a_mm = jnp.expm1(2.0 * log_r1 / 3.0)  # R^(2/3) - 1
    y = (1.0 + r) * sin_beta
    cos_beta = jnp.exp(-log_r1 / 3.0)
    f_mp = a_mm / cos_beta
    return force, y, a_mm, f_mp, cos_beta


def linear_argmax(k, r):
    """Reduced overlap at the maximum for the linear law: ``a = (R - R^(1/3)) / (1 + c)``."""
    c = k * r / (1.0 + r)
    return (r - cbrt_r_minus_one(r)) / (1.0 + c)


def rigid_membrane_v(law: PowerLaw, r):
    """``v = u - 1`` at the maximum of the rigid-membrane limit (kmm -> inf) for a power law."""
    n = law.n
    if n == 1.0:
        return cbrt_r_minus_one(r)
    p = (1.0 - n) / n
    q = (1.0 + r) / n
    t = jnp.cbrt(0.5 * q + jnp.sqrt(0.25 * q * q + p * p * p / 27.0))
    v = t - p / (3.0 * t) - 1.0
    for _ in range(2):
        g = ((n * v + 3.0 * n) * v + (2.0 * n + 1.0)) * v - r
        dg = (3.0 * n * v + 6.0 * n) * v + (2.0 * n + 1.0)
        v = v - g / dg
    return v


def rigid_membrane_maximum(law: PowerLaw, r):
    """kmm -> inf, (11)–(12) at their maximum, in units of ``kmp Rm^2`` and ``Rm``.

    Returns ``(force, y, a_mp, f_mp, f_resist, cos_beta)``; ``a_mm = 0`` in this limit.
    """
    v = rigid_membrane_v(law, r)
    a = r - v
    u = 1.0 + v
    f = law.force(1.0, r / (1.0 + r), a)
    sin_u = jnp.sqrt(v * (v + 2.0))  # u sin(beta) = Y/Rm
    return 2.0 * f * sin_u / u, sin_u, a, f, f / u, 1.0 / u
