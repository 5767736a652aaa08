"""A fusion boundary for XLA:CPU.

XLA:CPU fuses a cheap elementwise producer into every consumer and recomputes it there, also
inside the scalar loop of a gather. Where a value feeds several consumers (each axis of a pair
force, each gather of a neighbour table) that recomputation can cost more than the memory the
fusion saves; :func:`materialize` computes it once.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["materialize"]


def materialize(x, true):
    """``x`` (a pytree of arrays), computed once into memory.

    A ``cond`` is a boundary that XLA's fusion does not cross (``optimization_barrier`` is
    removed before fusion on CPU). ``true`` is a traced boolean that holds at run time (a
    constant one would be folded away with the boundary); the other branch is never taken.
    Under ``vmap`` with a batched ``true`` the ``cond`` becomes a select: the result is still
    exact. Used where XLA:CPU would otherwise recompute a value in every consumer (the slot
    search of the neighbour compaction inside every gather that reads the table; the contacts'
    pair coefficient once per axis); ``benchmarks/dem_kernels.py`` measures the effect.
    """
    return jax.lax.cond(true, lambda v: v, lambda v: jax.tree.map(jnp.zeros_like, v), x)
