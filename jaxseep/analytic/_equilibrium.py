"""Geometry and force balance along the equilibrium branch, docs/theory.md eq. (1)–(10), in reduced units.

Reduced units: lengths in ``Rm``, forces in ``kmm Rm^2``. With ``k = kmp/kmm``, ``r = Rp/Rm``,
``reff = r/(1+r)`` and ``f = Fmp/(kmm Rm^2) = law.force(k, reff, a)`` (the contact laws (15)/(17)
are homogeneous, so the same function serves in reduced and in physical units), the branch is
parametrised by the probe–membrane overlap ``a = a_mp/Rm``.

The gap is a :class:`Pore` of ``n`` membrane particles whose centres lie on a circle of radius
``r0`` around the probe's axis (``n = 2``: the paper's 2D pair, ``r0 = Rm``). Each membrane
particle moves out by ``a_mm``; the tensile law (5) of its ring springs pulls it back with a
radial force ``rho kmm Rm a_mm`` (``rho = 1`` for the single spring of ``n = 2``,
``2 sin^2(pi/n)`` for two springs at the ring angle otherwise). Then

    L      = 1 + r - a                                   centre distance, (1)
    u      = (rho L - f) / (rho r0)                        = 1/cos(beta)
    a_mm   = f / (rho u)                                   radial balance, (4)–(5), (10)
    Y      = L sqrt((u - 1)(u + 1)) / u                    (9)
    Fseep  = n f sqrt((u - 1)(u + 1)) / u                  (3), (8): n Fmp sin(beta)
    Fresist = rho a_mm = f cos(beta)                        (4)–(5)

with ``u - 1 = (rho (D - a) - f) / (rho r0)`` and ``D = 1 + r - r0`` formed directly (``D = r``
exactly in 2D), so ``Y`` and ``Fseep`` keep full relative precision near both ends of the branch:
``a = 0`` (first contact, ``Y = Yc``, (2)) and ``u = 1`` (the probe centre in the plane of the
membrane centres, ``Y = 0``). For ``n = 2`` every line is the paper's equation as numbered.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxseep.contact import PowerLaw, tensile_force


@dataclasses.dataclass(frozen=True)
class Pore:
    """Static geometry of the gap: ``n`` touching membrane particles on a ring (``n = 2``: 2D).

    ``r0 = 1/sin(pi/n)`` is the ring radius in units of ``Rm``; ``rho`` the radial stiffness
    factor of the ring springs; ``n`` also counts the contacts that push back on the probe.
    """

    n: int = 2

    def __post_init__(self):
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n < 2:
            raise ValueError(f"pore: the number of membrane particles around the gap must be an integer >= 2, got {self.n!r}")

    @property
    def r0(self) -> float:
        return 1.0 if self.n == 2 else 1.0 / math.sin(math.pi / self.n)

    @property
    def one_minus_r0(self) -> float:
        """``1 - r0`` (exactly 0 in 2D)."""
        return 0.0 if self.n == 2 else 1.0 - self.r0

    @property
    def rho(self) -> float:
        return 1.0 if self.n == 2 else 2.0 * math.sin(math.pi / self.n) ** 2


PAIR = Pore(2)


def get_pore(pore) -> Pore:
    if isinstance(pore, Pore):
        return pore
    return Pore(pore)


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


def clearance(pore: Pore, r):
    """``D = 1 + r - r0``: the overlap at which the probe first touches the ring, reduced.

    ``D <= 0`` means the probe passes the pore without touching it (``Rp <= r0 - Rm``).
    """
    return r + pore.one_minus_r0


def branch(law: PowerLaw, k, r, a, pore: Pore = PAIR) -> Branch:
    """The equilibrium branch (8)–(10) at reduced overlap ``a``; see the module docstring."""
    f = contact_force(law, k, r, a)
    rho, r0 = pore.rho, pore.r0
    length = 1.0 + r - a
    um1 = (rho * (clearance(pore, r) - a) - f) / (rho * r0)
    u = 1.0 + um1
    sin_u = jnp.sqrt(jnp.maximum(um1 * (u + 1.0), 0.0))  # = u sin(beta)
    a_mm = f / (rho * u)
    return Branch(
        a=a,
        y=length * sin_u / u,
        a_mm=a_mm,
        f_seep=pore.n * f * sin_u / u,
        f_mp=f,
        f_resist=rho * tensile_force(1.0, 1.0, a_mm),
        cos_beta=1.0 / u,
    )


def stationarity(law: PowerLaw, a, k, r, pore: Pore = PAIR):
    """``(u^3 - u) f'(a) - f(a) (rho + f'(a)) / (rho r0)``: the sign of ``dFseep/da_mp``.

    From (8): ``d ln Fseep/da = f'/f + u'/(u^3 - u)`` with ``u' = -(rho + f')/(rho r0)``;
    multiplied by the positive ``f (u^3 - u)`` it stays finite over the whole bracket, also past
    the branch end. ``f'`` comes from the contact law by autodiff. Decreasing in ``a`` on the
    branch for power laws, with a single root: the maximum of ``Fseep``.
    """
    f, df = jax.jvp(lambda x: contact_force(law, k, r, x), (a,), (jnp.ones_like(a),))
    rho, r0 = pore.rho, pore.r0
    um1 = (rho * (clearance(pore, r) - a) - f) / (rho * r0)
    u = 1.0 + um1
    return u * um1 * (u + 1.0) * df - f * (rho + df) / (rho * r0)


def branch_end_residual(law: PowerLaw, a, k, r, pore: Pore = PAIR):
    """``rho (D - a) - f(a)``: zero where ``u = 1``, i.e. ``Y = 0``, the end of the branch."""
    return pore.rho * (clearance(pore, r) - a) - contact_force(law, k, r, a)


def y_contact(r, pore: Pore = PAIR):
    """First-contact height (2), reduced: ``Yc/Rm = sqrt((1 + r)^2 - r0^2)`` (``sqrt(r (2 + r))``)."""
    d = clearance(pore, r)
    return jnp.sqrt(jnp.maximum(d * (2.0 * pore.r0 + d), 0.0))
