"""Contact laws: the one implementation that the analytic solver and the DEM share.

Every law here is a power law in the overlap ``a`` (docs/theory.md §1):

    Fmp = k * Reff**(2 - n) * a**n                     (15) for n = 1, (17) for n = 3/2

with ``Reff = R1 R2 / (R1 + R2)`` the effective radius and ``k`` a stiffness in units of force per
length squared (N/m^2, like ``kmm``), so that ``Fmp`` is a force for every ``n``. A law is a
frozen, hashable dataclass: it is *static* structure (it changes the compiled program), while
``k``, the radii and the overlap are traced values that may be batched or differentiated.

The membrane's tensile law (5), ``Fresist = kmm * Rm * a_mm``, lives here too, so that the
three-particle theory and the DEM ring springs are the same line of code.
"""

from __future__ import annotations

import dataclasses
from typing import Union

import jax.numpy as jnp

__all__ = [
    "PowerLaw",
    "LINEAR",
    "HERTZ",
    "LawLike",
    "get_law",
    "effective_radius",
    "tensile_force",
]


@dataclasses.dataclass(frozen=True)
class PowerLaw:
    """Normal contact law ``F = k Reff^(2-n) a^n`` for overlaps ``a > 0`` and 0 otherwise.

    ``n = 1`` is the paper's linear law (15), ``n = 3/2`` its Hertzian law (17). ``n`` must be a
    positive Python number: it is static structure, part of the compiled program.
    """

    n: float

    def __post_init__(self):
        n = self.n
        if isinstance(n, bool) or not isinstance(n, (int, float)):
            raise ValueError(f"law: PowerLaw exponent n must be a Python number, got {n!r}")
        if not (n > 0 and n < float("inf")):
            raise ValueError(f"law: PowerLaw exponent n must be positive and finite, got {n!r}")
        object.__setattr__(self, "n", float(n))

    @property
    def name(self) -> str:
        if self.n == 1.0:
            return "linear"
        if self.n == 1.5:
            return "hertz"
        return f"power({self.n:g})"

    def _overlap_pow(self, a, extra: float = 0.0):
        """``a**(n + extra)`` for ``a > 0``, exactly 0 otherwise, with finite derivatives at 0."""
        p = self.n + extra
        a = jnp.asarray(a)
        positive = a > 0
        a_safe = jnp.where(positive, a, jnp.ones_like(a))  # double-where: no inf*0 in the JVP
        if p == 1.0:
            val = a_safe
        elif p == 1.5:
            val = a_safe * jnp.sqrt(a_safe)
        elif p == 2.0:
            val = a_safe * a_safe
        elif p == 2.5:
            val = a_safe * a_safe * jnp.sqrt(a_safe)
        else:
            val = a_safe**p
        return jnp.where(positive, val, jnp.zeros_like(val))

    def force(self, k, reff, a):
        """Normal force of a contact with overlap ``a`` (> 0 in compression); (15)/(17).

        Units: ``k`` [force/length^2], ``reff`` and ``a`` [length] -> force.
        """
        return k * self._reff_factor(reff) * self._overlap_pow(a)

    def energy(self, k, reff, a):
        """Elastic energy stored in the contact, ``∫_0^a F da' = k Reff^(2-n) a^(n+1)/(n+1)``."""
        return k * self._reff_factor(reff) * self._overlap_pow(a, 1.0) / (self.n + 1.0)

    def overlap(self, k, reff, force):
        """Inverse of :meth:`force`: the overlap that carries ``force`` (>= 0)."""
        base = jnp.maximum(force, 0.0) / (k * self._reff_factor(reff))
        if self.n == 1.0:
            return base
        return base ** (1.0 / self.n)  # jnp.cbrt is ~3x slower than pow on CPU

    def _reff_factor(self, reff):
        e = 2.0 - self.n
        if e == 1.0:
            return reff
        if e == 0.5:
            return jnp.sqrt(reff)
        if e == 0.0:
            return jnp.ones_like(jnp.asarray(reff))
        return jnp.asarray(reff) ** e


LINEAR = PowerLaw(1.0)
HERTZ = PowerLaw(1.5)

LawLike = Union[str, PowerLaw]

_NAMED = {"linear": LINEAR, "hertz": HERTZ, "hertzian": HERTZ}


def get_law(law: LawLike) -> PowerLaw:
    """Resolve ``"linear"``, ``"hertz"`` or a :class:`PowerLaw`; a clear ``ValueError`` otherwise."""
    if isinstance(law, PowerLaw):
        return law
    if isinstance(law, str) and law.lower() in _NAMED:
        return _NAMED[law.lower()]
    raise ValueError(
        f"law: unknown contact law {law!r}; use 'linear', 'hertz' or jaxseep.contact.PowerLaw(n)"
    )


def effective_radius(r1, r2):
    """``Reff = R1 R2 / (R1 + R2)`` [length]."""
    return r1 * r2 / (r1 + r2)


def tensile_force(kmm, rm, a_mm):
    """Membrane tensile (attraction) law (5): ``Fresist = kmm * Rm * a_mm``.

    ``a_mm`` is *half* the increase of the centre-to-centre distance of two ring neighbours (the
    paper's convention), ``kmm`` [force/length^2], ``rm`` [length]; positive values pull the two
    particles together.
    """
    return kmm * rm * a_mm
