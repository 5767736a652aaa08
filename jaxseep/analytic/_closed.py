"""Closed forms: the linear law's maximum and the two limits, docs/theory.md eq. (11)–(16), reduced units.

Write ``U0 = (1 + r)/r0`` (``= R = 1 + Rp/Rm`` in 2D) and ``D = 1 + r - r0`` (``= r``). For the
linear law (15), ``f = c a`` with ``c = k r/(1+r)``, the seepage force is
``Fseep = n rho r0 c/(rho + c) s sqrt(1 - (U0 - s)^-2)`` with ``s = (rho + c) a/(rho r0)``: its
maximiser in ``s`` does not depend on the stiffnesses, and ``d/ds = 0`` gives ``(U0 - s)^3 = U0``,
i.e. ``cos(beta) = U0^(-1/3)``, which in 2D is (16). Hence, in 2D,

    max Fseep / (kmm Rm^2) = 2 c/(1+c) (R - R^(1/3)) sqrt(1 - R^(-2/3)),

and ``1/max Fseep = 1/F_rigid_contact + 1/F_rigid_membrane``: the contact and the membrane act as
two springs in series. The rigid-contact limit (kmp -> inf, (13)–(14)) is the factor
``c/(rho + c) -> 1`` for every contact law. The rigid-membrane limit (kmm -> inf, (11)–(12)) of a
power law ``f = kmp Reff^(2-n) a^n`` has its maximum where ``u = L/r0`` solves
``n u^3 - (n-1) u - U0 = 0`` (from ``d/da [a^n sqrt(1 - u^-2)] = 0``); for ``v = u - 1`` this is
``n v^3 + 3n v^2 + (2n+1) v - D/r0 = 0``, solved by Cardano's formula and polished by two Newton
steps in ``v`` so that small ``D`` keeps full relative precision.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxseep.analytic._equilibrium import PAIR, Pore, clearance
from jaxseep.contact import PowerLaw


def cbrt_u0_minus_one(r, pore: Pore = PAIR):
    """``U0^(1/3) - 1`` with ``U0 = (1 + r)/r0``, without cancellation for small ``D``."""
    return jnp.expm1(jnp.log1p(clearance(pore, r) / pore.r0) / 3.0)


def rigid_contact_maximum(r, pore: Pore = PAIR):
    """kmp -> inf, (13)–(14) at their maximum; reduced units of ``kmm Rm^2`` and ``Rm``.

    Returns ``(force, y, a_mm, f_mp, cos_beta)``.
    """
    w = cbrt_u0_minus_one(r, pore)  # u* - 1
    u = 1.0 + w
    f = pore.rho * (clearance(pore, r) - pore.r0 * w)
    sin_u = jnp.sqrt(w * (w + 2.0))
    return pore.n * f * sin_u / u, (1.0 + r) * sin_u / u, f / (pore.rho * u), f, 1.0 / u


def linear_argmax(k, r, pore: Pore = PAIR):
    """Reduced overlap at the maximum for the linear law: ``a = rho (D - r0 w)/(rho + c)``."""
    c = k * r / (1.0 + r)
    w = cbrt_u0_minus_one(r, pore)
    return pore.rho * (clearance(pore, r) - pore.r0 * w) / (pore.rho + c)


def rigid_membrane_v(law: PowerLaw, r, pore: Pore = PAIR, w=None):
    """``v = u - 1`` at the maximum of the rigid-membrane limit (kmm -> inf) for a power law.

    ``w``, if given, is ``cbrt_u0_minus_one(r, pore)`` (the linear law's answer), already computed.
    """
    n = law.n
    if n == 1.0:
        return cbrt_u0_minus_one(r, pore) if w is None else w
    rhs = clearance(pore, r) / pore.r0  # U0 - 1
    p = (1.0 - n) / n
    q = (1.0 + rhs) / n
    t = (0.5 * q + jnp.sqrt(0.25 * q * q + p * p * p / 27.0)) ** (1.0 / 3.0)  # > 0; polished below
    v = t - p / (3.0 * t) - 1.0
    for _ in range(2):
        g = ((n * v + 3.0 * n) * v + (2.0 * n + 1.0)) * v - rhs
        dg = (3.0 * n * v + 6.0 * n) * v + (2.0 * n + 1.0)
        v = v - g / dg
    return v


def rigid_membrane_maximum(law: PowerLaw, r, pore: Pore = PAIR):
    """kmm -> inf, (11)–(12) at their maximum, in units of ``kmp Rm^2`` and ``Rm``.

    Returns ``(force, y, a_mp, f_mp, f_resist, cos_beta)``; ``a_mm = 0`` in this limit.
    """
    v = rigid_membrane_v(law, r, pore)
    a = clearance(pore, r) - pore.r0 * v
    u = 1.0 + v
    f = law.force(1.0, r / (1.0 + r), a)
    sin_u = jnp.sqrt(v * (v + 2.0))  # u sin(beta)
    return pore.n * f * sin_u / u, pore.r0 * sin_u, a, f, f / u, 1.0 / u
