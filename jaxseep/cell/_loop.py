"""The one compression loop: intervals of ``check_every`` engine steps, each followed by the
checks of its observers, until an event (or a limit) stops each member.

In the style of diffrax's ``SaveAt(fn=...)`` and ``Event``. An *observer* is a hashable object
(a frozen dataclass) with up to three methods, all pure and traced:

- ``init(ctx, scene, params, state) -> carry``: its state at the start (default ``()``);
- ``step(carry, ctx, scene, params, state) -> carry``: after every engine step, for observers
  with ``per_step = True`` (an event located inside an interval, such as a crossing time);
- ``check(carry, ctx, scene, params, state) -> (carry, record)``: after every interval; the
  ``record`` (a dict of arrays) is saved per interval. A stateless observer only defines
  ``__call__(scene, params, state) -> record`` (see :class:`Observer`).

``ctx`` is a pytree of traced values the observers share (e.g. the cell's diameter), given to
:func:`interval_scan`. An *event* is a hashable callable ``event(record) -> bool`` on one
interval's merged record: when true, the member stops. Adding an observable is writing one
observer; the relaxation, the compression, the proxies of ``ε*`` and the batched ensembles are
all runs of this loop with other observers and options.

A stopped member is frozen: a single run skips the remaining intervals (``lax.cond``), a
batched one keeps its members' states with ``where`` and skips only when every member is done.
Every record also holds ``time`` [s] (after the interval) and ``active`` (the interval ran);
records of skipped intervals are zeros. :func:`run_intervals` drives the loop from Python in
compiled chunks, with the engine's one overflow rerun, progress and a per-chunk callback.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.cell._seepage import seepage_test
from jaxseep.dem import (allocate_neighbors, cut_half_tables, plate_force, raise_for_flags,
                         refit_history, rerun_on_overflow, step, step_batched, step_each)

__all__ = ["Observer", "ExactSeepage", "PlateForce", "FirstSeepage", "LoopState",
           "interval_scan", "loop_start", "run_intervals", "tree_where", "concat_records"]


class Observer:
    """Base of the observers (see the module docstring): a stateless observer defines
    ``__call__(scene, params, state) -> dict``; a stateful one overrides :meth:`init`,
    :meth:`check` and, with ``per_step = True``, :meth:`step`."""

    per_step = False

    def init(self, ctx, scene, params, state):
        return ()

    def step(self, carry, ctx, scene, params, state):
        return carry

    def check(self, carry, ctx, scene, params, state):
        return carry, self(scene, params, state)

    def __call__(self, scene, params, state):
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class ExactSeepage(Observer):
    """Observer: the exact seepage test of the cell (:func:`jaxseep.cell.seepage_test`):
    ``seeped``, ``particle``, ``gap``, ``distance`` [µm]."""

    n_membrane: int

    def __call__(self, scene, params, state):
        t = seepage_test(state, self.n_membrane)
        return {"seeped": t.seeped, "particle": t.particle, "gap": t.gap,
                "distance": t.distance}


@dataclasses.dataclass(frozen=True)
class PlateForce(Observer):
    """Observer: the load on the plate, ``plate_force`` [nN] (positive when pressed)."""

    def __call__(self, scene, params, state):
        return {"plate_force": -jnp.sum(plate_force(scene, params, state))}


@dataclasses.dataclass(frozen=True)
class FirstSeepage:
    """Event: stop at the first interval whose ``seeped`` record is true (needs an observer
    that records ``seeped``, e.g. :class:`ExactSeepage`)."""

    def __call__(self, record):
        return record["seeped"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LoopState:
    """The carry of :func:`interval_scan`: the engine ``state`` and ``nbrs``, the OR of the step
    ``flags``, the intervals run (``count``), whether the member is ``done`` and the observers'
    carries (``observed``, a tuple in the observers' order)."""

    state: Any
    nbrs: Any
    flags: Any
    count: Any
    done: Any
    observed: tuple


def tree_where(c, a, b):
    """Leafwise select; ``c`` (scalar, or one value per batch member) broadcasts over the
    trailing axes of each leaf."""

    def pick(u, v):
        cc = jnp.reshape(c, jnp.shape(c) + (1,) * (jnp.ndim(u) - jnp.ndim(c)))
        return jnp.where(cc, u, v)

    return jax.tree.map(pick, a, b)


def _vm(fn, batched):
    return jax.vmap(fn) if batched else fn


def _built_neighbors(spec, state, batched=False):
    """The neighbour list of ``state`` for ``spec`` (:func:`jaxseep.dem.allocate_neighbors`;
    ``batched``: one per member of a leading axis) as one compiled program: the same table
    as the build run op by op, without compiling each of its few hundred operations in every
    new process. The program builds half tables of at least half the full table's slots with
    ``spec``'s capacity as data, cut to that capacity (:func:`jaxseep.dem.cut_half_tables`):
    a capacity that grows during a run up to those slots needs no other build program."""
    if spec is None or not spec.half_capacity:
        return _compiled_build(state, None, spec=spec, batched=bool(batched))
    wide = dataclasses.replace(spec, half_capacity=max(spec.half_capacity, spec.capacity // 2))
    nbrs = _compiled_build(state, np.int32(spec.half_capacity), spec=wide,
                           batched=bool(batched))
    return cut_half_tables(nbrs, spec.half_capacity)


@functools.partial(jax.jit, static_argnames=("spec", "batched"))
def _compiled_build(state, half_limit, *, spec, batched):
    return _vm(lambda s: allocate_neighbors(spec, s, half_limit), batched)(state)


def loop_start(scene, params, state, nbrs, *, observers: Sequence[Observer], ctx=None,
               done=None, batched=False) -> LoopState:
    """The :class:`LoopState` at the start of a run: the observers' :meth:`Observer.init`,
    no flags, no intervals, ``done`` (default: no member done)."""
    shape = jnp.shape(state.time)
    observed = tuple(_vm(lambda c, p, s, o=o: o.init(c, scene, p, s), batched)(ctx, params, state)
                     for o in observers)
    # host zeros: constants under a trace, and no compiled program when called eagerly
    return LoopState(state=state, nbrs=nbrs, flags=np.zeros(shape, np.int32),
                     count=np.zeros(shape, np.int32),
                     done=np.zeros(shape, bool) if done is None else done, observed=observed)


def interval_scan(scene, params, start: LoopState, *, n_intervals: int, check_every: int,
                  observers: Sequence[Observer], event: Optional[Callable] = None, ctx=None,
                  limit=None, batched=False, chunk_intervals: Optional[int] = None, lo=0,
                  hi=None, checkpoint: bool = False):
    """``n_intervals`` intervals of ``check_every`` steps from ``start`` (pure and jittable:
    everything after ``start`` that is not an array is static; see the module docstring).

    A member stops (is frozen) after the interval where ``event`` fires on its record, where
    its ``count`` reaches ``limit``, or where a step flagged it. ``batched``: every leaf has a
    leading member axis; the members advance together, their neighbour lists rebuilt member by
    member, only the stale ones (:func:`jaxseep.dem.step_each`); ``"shared_rebuild"``: with
    :func:`jaxseep.dem.step_batched` (every member's table rebuilt when any is stale).

    ``chunk_intervals``: the intervals run in chunks of that many (``n_intervals`` must be a
    multiple), and only chunks ``lo <= k < hi`` (traced bounds) run: the windows of a
    differentiated run. ``checkpoint``: every interval and every chunk under
    ``jax.checkpoint`` (reverse mode: memory ~ chunks + one chunk's intervals + one
    interval's steps).

    Returns ``(LoopState, record)``: ``record`` a dict of arrays with the interval axis last
    but for the observers' own trailing axes (after the member axis when batched).
    """
    observers = tuple(observers)
    if batched:
        advance = step_batched if batched == "shared_rebuild" else step_each
    else:
        advance = step
    fire = _vm(event, batched) if event is not None else None
    limit = jnp.asarray(2 ** 30 if limit is None else limit, jnp.int32)
    stepping = tuple(k for k, o in enumerate(observers) if o.per_step)

    def one_step(c: LoopState, _):
        s, nb, f = advance(scene, params, c.state, c.nbrs)
        obs = list(c.observed)
        for k in stepping:
            obs[k] = _vm(lambda oc, x, p, st, o=observers[k]: o.step(oc, x, scene, p, st),
                         batched)(obs[k], ctx, params, s)
        return dataclasses.replace(c, state=s, nbrs=nb, flags=c.flags | f,
                                   observed=tuple(obs)), None

    def interval(c: LoopState):
        new, _ = jax.lax.scan(one_step, c, None, length=check_every)
        obs, record = [], {}
        for o, oc in zip(observers, new.observed):
            oc, rec = _vm(lambda oc_, x, p, st, o=o: o.check(oc_, x, scene, p, st),
                          batched)(oc, ctx, params, new.state)
            obs.append(oc)
            record.update(rec)
        count = c.count + 1
        stop = (count >= limit) | (new.flags != 0)
        if fire is not None:
            stop = stop | fire(record)
        new = dataclasses.replace(new, count=count, done=stop, observed=tuple(obs))
        if batched:  # members already done keep their state
            new = tree_where(c.done, c, new)
        record = dict(record, time=new.state.time, active=~c.done)
        return new, record

    if checkpoint:
        interval = jax.checkpoint(interval)
    blank = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype),
                         jax.eval_shape(interval, start)[1])

    def maybe_interval(c, _):
        return jax.lax.cond(jnp.all(c.done), lambda c_: (c_, blank), interval, c)

    if chunk_intervals is None:
        out, record = jax.lax.scan(maybe_interval, start, None, length=n_intervals)
    else:
        n_chunks = n_intervals // chunk_intervals
        if n_chunks * chunk_intervals != n_intervals:
            raise ValueError(f"n_intervals: {n_intervals} is not a multiple of chunk_intervals "
                             f"({chunk_intervals})")
        hi = n_chunks if hi is None else hi

        def run_chunk(c):
            return jax.lax.scan(maybe_interval, c, None, length=chunk_intervals)

        if checkpoint:
            run_chunk = jax.checkpoint(run_chunk)
        blank_chunk = jax.tree.map(lambda a: jnp.zeros((chunk_intervals,) + a.shape, a.dtype),
                                   blank)

        def chunk(c, k):
            skip = (k < lo) | (k >= hi) | jnp.all(c.done)
            return jax.lax.cond(skip, lambda c_: (c_, blank_chunk), run_chunk, c)

        out, record = jax.lax.scan(chunk, start, jnp.arange(n_chunks))
        record = jax.tree.map(lambda a: a.reshape((n_intervals,) + a.shape[2:]), record)
    if batched:  # records with the member axis first
        record = {k: jnp.moveaxis(v, 0, 1) for k, v in record.items()}
    return out, record


@functools.partial(jax.jit, static_argnames=("scene", "n_intervals", "check_every", "observers",
                                              "event", "batched"))
def _chunk(params, start, limit, ctx, *, scene, n_intervals, check_every, observers, event,
           batched):
    return interval_scan(scene, params, start, n_intervals=n_intervals, check_every=check_every,
                         observers=observers, event=event, ctx=ctx, limit=limit,
                         batched=batched)


def run_intervals(scene, params, state, nbrs, limit, *, chunk_intervals: int, check_every: int,
                  observers: Sequence[Observer], event: Optional[Callable] = None, ctx=None,
                  batched=False, progress=None, label: str = "", total_intervals: int = 0,
                  on_chunk=None, start=None, max_chunks: Optional[int] = None, what: str = "run"):
    """Drive :func:`interval_scan` in compiled chunks of ``chunk_intervals`` intervals until
    every member is done (or ``max_chunks``). A neighbour-list overflow reruns the chunk with
    larger capacities (:func:`jaxseep.dem.rerun_on_overflow`); other step flags raise
    :class:`jaxseep.dem.SimulationError` naming ``what``. ``progress(label, intervals_done,
    total_intervals)`` and ``on_chunk(scene, state, nbrs, done, count, records)`` run after each
    chunk. ``start``: ``(done, count, records)`` to continue a run; stateless observers only.
    Returns ``(scene, state, nbrs, done, count, records)``, ``records`` a list of host record
    dicts, one per chunk."""
    observers = tuple(observers)
    if start is None:
        done, count, records = None, None, []
    else:
        done, count, records = start
    c = loop_start(scene, params, state, nbrs, observers=observers, ctx=ctx, done=done,
                   batched=batched)
    if count is not None:
        c = dataclasses.replace(c, count=jnp.asarray(count, jnp.int32))
    if progress is not None:
        progress(label, int(np.min(np.asarray(c.count))), total_intervals)
    chunks = 0
    while not bool(np.all(np.asarray(c.done))):
        if max_chunks is not None and chunks >= max_chunks:
            break
        chunks += 1

        def call(sc, given=scene.neighbors, c=c):
            if sc.neighbors != given:
                nbrs = _built_neighbors(sc.neighbors, c.state, batched)
                state = c.state
                if getattr(sc, "friction", ()):  # the contact history onto the grown table
                    state = _vm(refit_history, batched)(state, nbrs)
                c = dataclasses.replace(c, state=state, nbrs=nbrs)
            out = _chunk(params, c, limit, ctx, scene=sc, n_intervals=chunk_intervals,
                         check_every=check_every, observers=observers, event=event,
                         batched=batched)
            return out, out[0].flags, out[0].nbrs

        scene, (c, rec), flags = rerun_on_overflow(call, scene)
        raise_for_flags(flags, what, f"reduce dt (now {float(np.max(np.asarray(params.dt)))} s)")
        c = dataclasses.replace(c, flags=np.zeros(np.shape(c.flags), np.int32))
        records.append({k: np.asarray(v) for k, v in rec.items()})
        if progress is not None:
            progress(label, int(np.min(np.asarray(c.count))), total_intervals)
        if on_chunk is not None:
            on_chunk(scene, c.state, c.nbrs, c.done, c.count, records)
    return scene, c.state, c.nbrs, c.done, c.count, records


def concat_records(records, axis: int = 0) -> dict:
    """One record dict from a list of per-chunk records (intervals joined along ``axis``)."""
    if not records:
        return {}
    return {k: np.concatenate([r[k] for r in records], axis=axis) for k in records[0]}
