"""The one compression loop: intervals of ``check_every`` engine steps, each followed by the
observers, until an event (or a limit) stops each member.

In the style of diffrax's ``SaveAt(fn=...)`` and ``Event``: an *observer* is a hashable callable
``observer(scene, params, state) -> dict`` of arrays, evaluated on the state at the end of every
interval and recorded; an *event* is a hashable callable ``event(record) -> bool`` on one
interval's record that, when true, stops (freezes) the member. Adding an observable is writing
one observer. The loop is pure and jittable (:func:`interval_scan`); :func:`run_intervals`
drives it from Python in compiled chunks, with the engine's one overflow rerun, progress and a
per-chunk callback (checkpoints, trajectories).

Every record also holds ``time`` [s] (the state's time after the interval) and ``active`` (the
interval ran: the member was not yet stopped; records of inactive intervals describe a state
that was discarded and must be masked out).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.cell._detect import seepage_test
from jaxseep.dem import (build_neighbors, plate_force, raise_for_flags, rerun_on_overflow, step,
                         step_batched, step_each)

__all__ = ["ExactSeepage", "PlateForce", "FirstSeepage", "interval_scan", "run_intervals",
           "tree_where", "concat_records"]


@dataclasses.dataclass(frozen=True)
class ExactSeepage:
    """Observer: the exact seepage test of the cell (:func:`jaxseep.cell.seepage_test`):
    ``seeped``, ``particle``, ``gap``, ``distance`` [µm]."""

    n_membrane: int

    def __call__(self, scene, params, state):
        t = seepage_test(state, self.n_membrane)
        return {"seeped": t.seeped, "particle": t.particle, "gap": t.gap,
                "distance": t.distance}


@dataclasses.dataclass(frozen=True)
class PlateForce:
    """Observer: the load on the plate, ``plate_force`` [nN] (positive when pressed)."""

    def __call__(self, scene, params, state):
        return {"plate_force": -jnp.sum(plate_force(scene, params, state))}


@dataclasses.dataclass(frozen=True)
class FirstSeepage:
    """Event: stop at the first interval whose ``seeped`` record is true (needs
    :class:`ExactSeepage` among the observers)."""

    def __call__(self, record):
        return record["seeped"]


def tree_where(c, a, b):
    """Leafwise select; ``c`` (scalar, or one value per batch member) broadcasts over the
    trailing axes of each leaf."""

    def pick(u, v):
        cc = jnp.reshape(c, jnp.shape(c) + (1,) * (jnp.ndim(u) - jnp.ndim(c)))
        return jnp.where(cc, u, v)

    return jax.tree.map(pick, a, b)


def _observe(observers, scene, params, state):
    out = {}
    for obs in observers:
        out.update(obs(scene, params, state))
    return out


def interval_scan(scene, params, state, nbrs, done, count, limit, *, n_intervals: int,
                  check_every: int, observers: Sequence[Callable],
                  event: Optional[Callable] = None, batched=False):
    """``n_intervals`` intervals of ``check_every`` steps (pure; jittable with everything after
    ``limit`` static). After each interval the ``observers`` run on the new state and their
    outputs are recorded; a member stops (its state frozen) when ``event`` fires on that
    record, when its interval ``count`` reaches ``limit`` or when a step flagged it.

    ``batched``: every leaf has a leading member axis; the members advance together, their
    neighbour lists rebuilt member by member, only the stale ones
    (:func:`jaxseep.dem.step_each`); ``batched="shared_rebuild"``: with
    :func:`jaxseep.dem.step_batched` (every member's table rebuilt when any is stale).

    Returns ``(state, nbrs, done, flags, count, record)``; ``record`` a dict of arrays with
    the interval axis first (after the member axis when batched).
    """
    observers = tuple(observers)
    if batched:
        advance = step_batched if batched == "shared_rebuild" else step_each
        observe = jax.vmap(lambda p, s: _observe(observers, scene, p, s))
        fire = jax.vmap(event) if event is not None else None
        zero_flags = jnp.zeros(jnp.shape(done), jnp.int32)
    else:
        advance = step
        observe = lambda p, s: _observe(observers, scene, p, s)  # noqa: E731
        fire = event
        zero_flags = jnp.zeros((), jnp.int32)

    def interval(carry, _):
        state, nbrs, done, flags, count = carry

        def inner(c, _):
            s, nb, fl = c
            s, nb, f = advance(scene, params, s, nb)
            return (s, nb, fl | f), None

        (s2, nb2, fl), _ = jax.lax.scan(inner, (state, nbrs, zero_flags), None,
                                        length=check_every)
        rec = observe(params, s2)
        frozen = done | (flags != 0)
        state = tree_where(frozen, state, s2)
        nbrs = tree_where(frozen, nbrs, nb2)
        flags = flags | jnp.where(frozen, 0, fl)
        count = count + jnp.where(frozen, 0, 1)
        stop = count >= limit
        if fire is not None:
            stop = fire(rec) | stop
        done = done | (~frozen & stop)
        return (state, nbrs, done, flags, count), dict(rec, time=s2.time, active=~frozen)

    carry = (state, nbrs, done, zero_flags, count)
    (state, nbrs, done, flags, count), rec = jax.lax.scan(interval, carry, None,
                                                          length=n_intervals)
    if batched:  # records with the member axis first, as a vmap of the loop gives them
        rec = {k: jnp.moveaxis(v, 0, 1) for k, v in rec.items()}
    return state, nbrs, done, flags, count, rec


@functools.partial(jax.jit, static_argnames=("scene", "n_intervals", "check_every", "observers",
                                              "event", "batched"))
def _chunk(params, state, nbrs, done, count, limit, *, scene, n_intervals, check_every,
           observers, event, batched):
    return interval_scan(scene, params, state, nbrs, done, count, limit,
                         n_intervals=n_intervals, check_every=check_every, observers=observers,
                         event=event, batched=batched)


def run_intervals(scene, params, state, nbrs, limit, *, chunk_intervals: int, check_every: int,
                  observers: Sequence[Callable], event: Optional[Callable] = None,
                  batched=False, progress=None, label: str = "", total_intervals: int = 0,
                  on_chunk=None, start=None, max_chunks: Optional[int] = None, what: str = "run"):
    """Drive :func:`interval_scan` in compiled chunks of ``chunk_intervals`` intervals until
    every member is done (or ``max_chunks``). A neighbour-list overflow reruns the chunk with
    larger capacities (:func:`jaxseep.dem.rerun_on_overflow`); other step flags raise
    :class:`jaxseep.dem.SimulationError` naming ``what``. ``progress(label, intervals_done,
    total_intervals)`` and ``on_chunk(scene, state, nbrs, done, count, records)`` run after each
    chunk. ``start``: ``(done, count, records)`` to continue a run. Returns ``(scene, state,
    nbrs, done, count, records)``, ``records`` a list of host record dicts, one per chunk."""
    if start is None:
        shape = np.shape(np.asarray(params.dt)) if batched else ()
        done = jnp.zeros(shape, bool)
        count = jnp.zeros(shape, jnp.int32)
        records = []
    else:
        done, count, records = start
    observers = tuple(observers)
    chunks = 0
    while not bool(np.all(np.asarray(done))):
        if max_chunks is not None and chunks >= max_chunks:
            break
        chunks += 1

        def call(sc, given=scene.neighbors, nbrs=nbrs, state=state, done=done, count=count):
            if sc.neighbors == given:
                nb = nbrs
            elif batched:
                nb = jax.vmap(lambda s: build_neighbors(sc.neighbors, s))(state)
            else:
                nb = build_neighbors(sc.neighbors, state)
            out = _chunk(params, state, nb, done, count, limit, scene=sc,
                         n_intervals=chunk_intervals, check_every=check_every,
                         observers=observers, event=event, batched=batched)
            return out, out[3], out[1]

        scene, out, flags = rerun_on_overflow(call, scene)
        raise_for_flags(flags, what, f"reduce dt (now {float(np.max(np.asarray(params.dt)))} s)")
        state, nbrs, done, _, count, rec = out
        records.append({k: np.asarray(v) for k, v in rec.items()})
        if progress is not None:
            progress(label, int(np.min(np.asarray(count))), total_intervals)
        if on_chunk is not None:
            on_chunk(scene, state, nbrs, done, count, records)
    return scene, state, nbrs, done, count, records


def concat_records(records, axis: int = 0) -> dict:
    """One record dict from a list of per-chunk records (intervals joined along ``axis``)."""
    if not records:
        return {}
    return {k: np.concatenate([r[k] for r in records], axis=axis) for k in records[0]}
