"""Geometry and force balance along the equilibrium branch, SPEC (1)–(10), in reduced units.

Reduced units: lengths in ``Rm``, forces in ``kmm Rm^2``. With ``k = kmp/kmm``, ``r = Rp/Rm``,
``reff = r/(1+r)`` and ``f = Fmp/(kmm Rm^2) = law.force(k, reff, a)`` (the contact laws (15)/(17)
are homogeneous, so the same function serves in reduced and in physical units), the branch is
parametrised by the probe–membrane overlap ``a = a_mp/Rm``:

    L      = 1 + r - a                     distance of the centres, from (1)
    u      = L - f                          = 1/cos(beta)
    a_mm   = f / u                           (10)
    Y      = L sqrt((u - 1)(u + 1)) / u      (9)
    Fseep  = 2 f sqrt((u - 1)(u + 1)) / u    (8) = 2 Fmp sin(beta)
    Fresist = a_mm                            (5) = Fmp cos(beta), (4)

``u - 1 = r - a - f`` is formed directly, so ``Y`` and ``Fseep`` keep full relative precision
near both ends of the branch: ``a = 0`` (first contact, ``Y = Yc``, (2)) and ``u = 1`` (the probe
centre on the line of the membrane centres, ``Y = 0``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxseep.contact import PowerLaw, tensile_force


class Branch(NamedTuple):
    """Equilibrium quantities at overlap ``a`` (reduced units)."""

    a: jax.Array
    y: jax.Array
    a_mm: jax.Array
    f_seep: jax.Array
    f_mp: jax.Array
    f_resist: jax.Array
    cos_beta: jax.Array


def reduced_radius(r):
    return r / (1.0 + r)


def contact_force(law: PowerLaw, k, r, a):
    """Reduced contact force ``f(a)`` of (15)/(17)."""
    return law.force(k, reduced_radius(r), a)


def branch(law: PowerLaw, k, r, a) -> Branch:
    """The equilibrium branch (8)–(10) at reduced overlap ``a``; see the module docstring."""
    f = contact_force(law, k, r, a)
    length = 1.0 + r - a
    um1 = r - a - f
    u = 1.0 + um1
    sin_u = jnp.sqrt(jnp.maximum(um1 * (u + 1.0), 0.0))  # = u sin(beta)
    a_mm = f / u
    return Branch(
        a=a,
        y=length * sin_u / u,
        a_mm=a_mm,
        f_seep=2.0 * f * sin_u / u,
        f_mp=f,
        f_resist=tensile_force(1.0, 1.0, a_mm),
        cos_beta=1.0 / u,
    )


def stationarity(law: PowerLaw, a, k, r):
    """``(u^3 - u) f'(a) - f(a) (1 + f'(a))``: the sign of ``dFseep/da_mp`` on the branch.

    From (8): ``d ln Fseep/da = f'/f - (1 + f') / (u^3 - u)``; multiplied by the positive
    ``f (u^3 - u)`` it stays finite over the whole bracket, also past the branch end. ``f'`` comes
    from the contact law by autodiff. Decreasing in ``a`` on the branch for power laws, with a
    single root: the maximum of ``Fseep``.
    """
    f, df = jax.jvp(lambda x: contact_force(law, k, r, x), (a,), (jnp.ones_like(a),))
    um1 = r - a - f
    u = 1.0 + um1
    return u * um1 * (u + 1.0) * df - f * (1.0 + df)


def branch_end_residual(law: PowerLaw, a, k, r):
    """``r - a - f(a)``: zero where ``u = 1``, i.e. ``Y = 0``, the end of the branch (decreasing)."""
    return r - a - contact_force(law, k, r, a)


def y_contact(r):
    """First-contact height (2), reduced: ``Yc/Rm = sqrt(r (2 + r))``."""
    return jnp.sqrt(r * (2.0 + r))
