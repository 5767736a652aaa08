"""Seepage detection (docs/theory.md §1-§2).

A seepage event is the three-particle event of docs/theory.md §1 at one membrane gap: for a
particle ``p`` near the segment between membrane particles ``i`` and ``j``, its signed distance
to the line through their centres is the ``Y`` of §1, and seepage is ``Y`` reaching 0.
This module holds that exact test (2D) and the stopping rules the three-particle protocol uses;
the cell experiment extends it to the whole ring.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from jaxseep.dem._forces import load_magnitude

__all__ = ["line_signed_distance", "gap_signed_distance", "ProbeSeeped", "HeldOrSeeped", "in_equilibrium"]


def line_signed_distance(ax, ay, bx, by, px, py):
    """Signed distance [µm] of the points ``(px, py)`` to the lines through ``(ax, ay)`` and
    ``(bx, by)`` (2D, arrays broadcast together): positive on the left of ``a -> b``. This is
    the ``Y`` of docs/theory.md §1 for the gap ``a, b`` and the probe ``p``; ``Y <= 0`` is
    seepage. The one implementation of ``Y``: every detector and proxy calls it."""
    ex, ey = bx - ax, by - ay
    cross = ex * (py - ay) - ey * (px - ax)
    return cross / jnp.sqrt(ex * ex + ey * ey)


def gap_signed_distance(pos, i, j, p):
    """:func:`line_signed_distance` of the centre of particle ``p`` to the line through the
    centres of ``i`` and ``j`` (``pos``: the state's two coordinate arrays)."""
    if len(pos) != 2:
        raise ValueError(f"gap_signed_distance: defined in 2D, got {len(pos)} axes")
    x, y = pos
    return line_signed_distance(x[..., i], y[..., i], x[..., j], y[..., j], x[..., p],
                                y[..., p])


@dataclasses.dataclass(frozen=True)
class ProbeSeeped:
    """Stopping rule: probe ``probe`` has crossed the line of membrane particles ``gap``."""

    gap: tuple = (0, 1)
    probe: int = 2

    def __call__(self, state, params):
        return gap_signed_distance(state.pos, self.gap[0], self.gap[1], self.probe) <= 0.0


@dataclasses.dataclass(frozen=True)
class HeldOrSeeped:
    """Stopping rule of a load hold: the probe seeped, or the assembly is in equilibrium — every
    mobile force component below ``rtol`` times the applied load. (A hold just above the
    seepage force lingers near the lost equilibrium with a residual of about the excess load, so
    at most a relative ``rtol`` above the true maximum can be taken for held.)"""

    rtol: float = 1e-4
    gap: tuple = (0, 1)
    probe: int = 2

    def __call__(self, state, params):
        seeped = ProbeSeeped(self.gap, self.probe)(state, params)
        return seeped | in_equilibrium(state, params, self.rtol)


def in_equilibrium(state, params, rtol):
    """Every mobile force component below ``rtol`` times the applied load (traced bool)."""
    residual = jnp.max(jnp.stack([jnp.max(jnp.abs(f * m)) for f, m in zip(state.force, state.mobile)]))
    return residual <= rtol * jnp.abs(load_magnitude(params, state.time))
