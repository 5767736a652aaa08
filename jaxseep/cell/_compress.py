"""The unconfined compression that measures ``ε*`` (docs/theory.md §2, docs/cell.md): the
relaxation at the compression's kmp, then the plate descending at constant speed, both runs of
the one interval loop (:mod:`jaxseep.cell._loop`) with the exact seepage test and the plate
force as its observers."""

from __future__ import annotations

import dataclasses
import math
import time as _time
from pathlib import Path
from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.cell._build import Cell
from jaxseep.cell._config import cell_params, cell_scene
from jaxseep.cell._detect import seepage_test
from jaxseep.cell._loop import (ExactSeepage, FirstSeepage, PlateForce, _built_neighbors,
                                concat_records, interval_scan, loop_start, run_intervals)
from jaxseep.cell._store import load_checkpoint, save_checkpoint
from jaxseep.dem import check_time_step, initialize, stack_trees

__all__ = ["Compression", "compress", "compress_ensemble", "CompressionStart",
           "compression_start", "compress_scan", "eps_star_summary", "prepare",
           "default_observers", "apply_theta", "point_values", "STATE_PARAMS"]


@dataclasses.dataclass(frozen=True)
class Compression:
    """Result of :func:`compress`.

    - ``status``: ``"seeped"`` (first seepage during the compression), ``"held"`` (no seepage up
      to ``eps_max``), ``"incomplete"`` (stopped by ``max_chunks`` before either), or
      ``"seeped_before_compression"`` (the cell leaked while it was
      initialised or relaxed at this kmp, before the plate moved; then ``eps_star`` is None).
    - ``eps_star``: ``ε`` at the first seepage (None unless ``status == "seeped"``).
    - ``seeped_particle`` (state index), ``gap`` (``i`` of the membrane gap ``(i, i+1)``),
      ``seep_time_s`` [s] (since the plate started), ``seep_distance`` [µm] (depth outside).
    - ``eps``, ``plate_force`` [nN], ``time`` [s]: the record, every ``check_every`` steps.
    - ``state``: the state at the end (at detection for a seeped run), ``params``, ``scene``.
    - ``kmp``, ``kmm`` [nN/µm^2], ``kmp_ratio``, ``diameter`` [µm], ``plate_speed`` [µm/s],
      ``dt`` [s], ``steps``, ``wall_time_s``, ``seed``.
    - ``frames``: with ``compress(..., trajectory=True)``, the state after every compiled chunk
      of the compression (host copies; for :func:`jaxseep.dem.io.write_xyz`).
    """

    status: str
    eps_star: Optional[float]
    seeped_particle: Optional[int]
    gap: Optional[int]
    seep_time_s: Optional[float]
    seep_distance: Optional[float]
    eps: np.ndarray
    plate_force: np.ndarray
    time: np.ndarray
    state: object
    params: object
    scene: object
    nbrs: object
    kmp: float
    kmm: float
    kmp_ratio: float
    diameter: float
    plate_speed: float
    dt: float
    steps: int
    wall_time_s: float
    seed: Optional[int] = None
    n_membrane: int = 0
    n_cytoplasm: int = 0
    frames: tuple = ()
    theta: Optional[dict] = None

    def as_dict(self) -> dict:
        """The JSON contract of ``jaxseep cell --json`` (units: µm, s, nN, nN/µm^2)."""
        return {"status": self.status, "eps_star": self.eps_star,
                "seeped_particle": self.seeped_particle, "gap": self.gap,
                "seep_time_s": self.seep_time_s, "diameter": self.diameter,
                "n_membrane": self.n_membrane, "n_cytoplasm": self.n_cytoplasm,
                "kmp": self.kmp, "kmm": self.kmm, "kmp_ratio": self.kmp_ratio,
                "stiffness_units": "nN/um^2", "plate_speed": self.plate_speed, "dt": self.dt,
                "steps": self.steps, "wall_time_s": self.wall_time_s, "seed": self.seed,
                "max_plate_force": float(np.max(self.plate_force)) if len(self.plate_force)
                else 0.0,
                "eps_end": float(self.eps[-1]) if len(self.eps) else 0.0,
                **({"theta": dict(self.theta)} if self.theta else {})}


def default_observers(n_membrane: int) -> tuple:
    """The observers of a compression: the exact seepage test and the plate force."""
    return (ExactSeepage(n_membrane), PlateForce())


#: Parameters of a compression that live in the state, not in :class:`jaxseep.dem.Params`: the
#: membrane and cytoplasm radii [µm] and the ring springs' rest length [µm].
STATE_PARAMS = ("rm", "rp", "bond_rest")


def apply_theta(params, state, n_membrane: int, theta):
    """``params`` and ``state`` with the values of ``theta`` (a dict: :class:`jaxseep.dem.Params`
    fields and :data:`STATE_PARAMS`); traced values pass through (differentiable)."""
    theta = dict(theta or {})
    changes = {k: v for k, v in theta.items() if k not in STATE_PARAMS}
    unknown = set(changes) - {f.name for f in dataclasses.fields(params)}
    if unknown:
        raise ValueError(f"theta: unknown parameter(s) {sorted(unknown)}; use Params fields or "
                         f"{STATE_PARAMS}")
    params = params.replace(**changes)
    if "rm" in theta or "rp" in theta:
        r = state.radius
        idx = jnp.arange(r.shape[0])
        if "rm" in theta:
            r = jnp.where(idx < n_membrane, theta["rm"], r)
        if "rp" in theta:
            r = jnp.where(idx >= n_membrane, theta["rp"], r)
        state = state.replace(radius=r, radius_target=r)
    if "bond_rest" in theta:
        state = state.replace(bond_rest=jnp.full_like(state.bond_rest, theta["bond_rest"]))
    return params, state


def point_values(params, state, n_membrane: int, names) -> list:
    """The values (floats) of the parameters ``names`` at ``params``, ``state``: Params fields,
    or the means of the membrane radii (``rm``), cytoplasm radii (``rp``) and ring rest lengths
    (``bond_rest``)."""
    fields = {f.name for f in dataclasses.fields(params)}
    out = []
    for n in names:
        if n == "rm":
            out.append(float(np.mean(np.asarray(state.radius)[:n_membrane])))
        elif n == "rp":
            alive = np.asarray(state.alive)[n_membrane:]
            out.append(float(np.mean(np.asarray(state.radius)[n_membrane:][alive])))
        elif n == "bond_rest":
            out.append(float(np.mean(np.asarray(state.bond_rest))))
        elif n in fields:
            out.append(float(np.asarray(getattr(params, n))))
        else:
            raise ValueError(f"wrt: unknown parameter {n!r}; use Params fields or "
                             f"{STATE_PARAMS}")
    return out


def prepare(cell: Cell, kmp_ratio, law=None, dt=None, theta=None):
    """The compression's ``(config, scene, params, state)`` for one cell: the cell's recipe at
    ``kmp/kmm = kmp_ratio`` (``law``, ``dt`` overriding the recipe's), adhesion on, the plate
    resting on the cell's top, then the values of ``theta`` (:func:`apply_theta`; the same
    packing at another parameter point); ``dt`` checked against the engine's critical time step
    (:func:`jaxseep.dem.critical_dt`, which counts the membrane's mobility as a mass)."""
    config = cell.config
    if law is not None and law != config.law:
        config = config.replace(law=law)
    params = cell_params(config, kmp_ratio, adhesion_k=config.adhesion_k)
    if dt is not None:
        params = params.replace(dt=float(dt))
    state = cell.state
    nm = config.n_membrane
    if theta:
        params, state = apply_theta(params, state, nm, theta)
    scene = cell_scene(config, state, growth=False)
    check_time_step(scene, params, state)
    top = float(np.max(np.asarray(state.pos[-1])[:nm]  # along the wall normal
                       + np.asarray(state.radius)[:nm]))
    params = params.replace(plate_y0=top, plate_speed=0.0)
    return config, scene, params, state


#: The most engine steps one relaxation or compression runs (about a day of CPU time).
MAX_STEPS = 10 ** 9


def _limited(n_intervals, check_every, dt, what):
    steps = int(np.max(n_intervals)) * int(check_every)
    if steps > MAX_STEPS:
        raise ValueError(f"dt: the {what} at dt = {float(dt):.3g} s would take {steps:.3g} steps "
                         f"(more than {MAX_STEPS:.0e}, days of computing); raise dt")
    return n_intervals


def _n_relax(relax_time, dt, check_every):
    n = max(1, int(math.ceil(relax_time / float(dt) / check_every)))
    return _limited(n, check_every, dt, "relaxation")


def _n_compress(eps_max, diameter, plate_speed, dt, check_every):
    n = np.ceil(eps_max * np.asarray(diameter) / (plate_speed * float(dt) * check_every)
                ).astype(np.int64)
    return _limited(n, check_every, dt, "compression")


def _relax(scene, nm, params, state, relax_time, check_every, chunk_intervals, *,
           batched=False, progress=None):
    """The relaxation at this kmp, plate at rest: ``relax_time`` [s] of the interval loop with
    the exact detector. Returns ``(scene, state, seeped, first)``: the state at the end (time
    reset to 0), whether (per member) a particle seeped, and the first seeped record (particle,
    gap, distance) of a single member (None if none)."""
    nbrs = _built_neighbors(scene.neighbors, state, batched)
    if batched:
        state, _ = jax.vmap(lambda p, s, nb: initialize(scene, p, s, nb))(params, state, nbrs)
        dt = float(np.asarray(params.dt).ravel()[0])
    else:
        state, _ = initialize(scene, params, state, nbrs)
        dt = float(params.dt)
    n_relax = _n_relax(relax_time, dt, check_every)
    limit = np.full(np.shape(np.asarray(params.dt)) if batched else (), n_relax, np.int32)
    scene, state, nbrs, _, count, records = run_intervals(
        scene, params, state, nbrs, limit, chunk_intervals=chunk_intervals,
        check_every=check_every, observers=default_observers(nm), event=FirstSeepage(),
        batched=batched, progress=progress, label="relaxation", total_intervals=n_relax,
        what="cell relaxation")
    rec = concat_records(records, axis=1 if batched else 0)
    seeped_rec = rec["seeped"] & rec["active"]
    seeped = seeped_rec.any(axis=-1)
    first = None
    if not batched and seeped:
        k = int(np.argmax(seeped_rec))
        first = (int(rec["particle"][k]), int(rec["gap"][k]), float(rec["distance"][k]))
    state = state.replace(time=jnp.zeros_like(state.time))
    return scene, state, seeped, first, n_relax, count


#: The compression protocol's defaults (:func:`compress`, :func:`jaxseep.cell.proxy_setup`):
#: plate speed [µm/s], largest strain, relaxation before the plate moves [s], steps per check.
PROTOCOL_DEFAULTS = {"plate_speed": 0.025, "eps_max": 0.7, "relax_time": 30.0, "check_every": 25}


def compress(cell: Cell, kmp_ratio: Optional[float] = None, *, law: Optional[str] = None,
             plate_speed: float = PROTOCOL_DEFAULTS["plate_speed"], dt: Optional[float] = None,
             eps_max: float = PROTOCOL_DEFAULTS["eps_max"],
             relax_time: float = PROTOCOL_DEFAULTS["relax_time"],
             check_every: int = PROTOCOL_DEFAULTS["check_every"], chunk_intervals: int = 80,
             progress: Optional[Callable[[str, int, int], None]] = None,
             checkpoint: Optional[str] = None, resume: bool = False,
             max_chunks: Optional[int] = None, trajectory: bool = False,
             theta: Optional[dict] = None) -> Compression:
    """Unconfined compression of ``cell`` at ``kmp / kmm = kmp_ratio`` (docs/theory.md §2).

    The cell first relaxes for ``relax_time`` [s] at this kmp with the plate resting on its top
    (a cell that leaks then, or leaked in its initialisation, is reported as
    ``"seeped_before_compression"``); then the plate descends at ``plate_speed`` [µm/s] and the
    exact seepage test (:func:`jaxseep.cell.seepage_test`) and the plate force run every
    ``check_every`` steps inside the scan, until the first seepage or ``ε = eps_max``.
    ``ε = l / D`` with ``l`` the plate travel and ``D`` the cell's height.

    ``dt`` [s] defaults to the cell's; ``law`` to the cell's (``"linear"`` (15), ``"hertz"``
    (17)). ``progress(stage, done, total)`` is called between compiled chunks of
    ``chunk_intervals * check_every`` steps. ``checkpoint``: a path where the run's state is saved
    after every chunk; with ``resume=True`` a run restarts from it and gives the same result,
    bit for bit, as an uninterrupted run. ``max_chunks``: stop the compression after this many
    chunks (status ``"incomplete"``; e.g. a run cut to a time budget, to be resumed from its
    checkpoint). ``trajectory``: keep the state after every chunk (``Compression.frames``).
    ``theta``: other values of the traced parameters for the same packing (a dict of
    :class:`jaxseep.dem.Params` fields and :data:`STATE_PARAMS`, e.g. ``{"k_cytoplasm": 0.3,
    "bond_rest": 0.06}``; :func:`apply_theta`), applied before the relaxation.

    Raises ``ValueError`` naming the argument for invalid input (before any simulation) and
    :class:`jaxseep.dem.SimulationError` if the dynamics become unstable.
    """
    t0 = _time.perf_counter()
    if not (math.isfinite(plate_speed) and plate_speed > 0):
        raise ValueError(f"plate_speed: must be positive and finite, got {plate_speed!r}")
    if not (0 < eps_max < 1):
        raise ValueError(f"eps_max: must lie in (0, 1), got {eps_max!r}")
    if not (isinstance(check_every, (int, np.integer)) and check_every >= 1):
        raise ValueError(f"check_every: must be a positive integer, got {check_every!r}")
    if not (isinstance(relax_time, (int, float)) and math.isfinite(relax_time)
            and relax_time > 0):
        raise ValueError(f"relax_time: must be positive and finite, got {relax_time!r}")
    theta = {k: float(v) for k, v in (theta or {}).items()}
    config, scene, params, state = prepare(cell, kmp_ratio, law, dt, theta)
    _n_relax(relax_time, params.dt, check_every)
    _n_compress(eps_max, cell.diameter, plate_speed, params.dt, check_every)
    nm = config.n_membrane
    D = float(cell.diameter)
    ratio = float(params.kmp) / float(params.kmm)
    meta = {"config": config.digest(), "seed": cell.seed, "kmp_ratio": ratio,
            "plate_speed": plate_speed, "dt": float(params.dt), "eps_max": eps_max,
            "relax_time": relax_time, "check_every": check_every,
            "chunk_intervals": chunk_intervals, "law": config.law}
    if theta:
        meta["theta"] = theta
    common = dict(kmp=float(params.kmp), kmm=float(params.kmm), kmp_ratio=ratio, diameter=D,
                  plate_speed=plate_speed, dt=float(params.dt), seed=cell.seed,
                  n_membrane=nm, n_cytoplasm=cell.n_cytoplasm, theta=theta or None)
    frames = []

    def finish(status, st, pr, sc, nb, steps, eps_star=None, part=None, gap=None, t_seep=None,
               dist=None, rec_eps=np.zeros(0), rec_f=np.zeros(0), rec_t=np.zeros(0)):
        return Compression(status=status, eps_star=eps_star, seeped_particle=part, gap=gap,
                           seep_time_s=t_seep, seep_distance=dist, eps=rec_eps,
                           plate_force=rec_f, time=rec_t, state=st, params=pr, scene=sc,
                           nbrs=nb, steps=steps, wall_time_s=_time.perf_counter() - t0,
                           frames=tuple(frames), **common)

    if cell.leaked:
        t = seepage_test(state, nm)
        return finish("seeped_before_compression", state, params, scene, None, 0,
                      part=int(t.particle), gap=int(t.gap), dist=float(t.distance))

    resumed = None
    if checkpoint is not None and resume and Path(checkpoint).exists():
        resumed = load_checkpoint(checkpoint, meta=meta, like_state=state, scene=scene)

    if resumed is None:
        scene, state, seeped, first, n_relax, count = _relax(
            scene, nm, params, state, relax_time, check_every, chunk_intervals,
            progress=progress)
        relax_steps = int(np.asarray(count)) * check_every
        if seeped:
            part, gap, dist = first
            return finish("seeped_before_compression", state, params, scene, None,
                          relax_steps, part=part, gap=gap, dist=dist)
        params = params.replace(plate_speed=float(plate_speed))
        nbrs = _built_neighbors(scene.neighbors, state)
        start = None
    else:
        scene, state, nbrs, params, start, relax_steps = resumed
    n_total = int(_n_compress(eps_max, D, plate_speed, params.dt, check_every))

    def save(sc, st, nb, dn, ct, recs):
        if trajectory:
            frames.append(jax.tree.map(np.asarray, st))
        if checkpoint is not None:
            save_checkpoint(checkpoint, meta=meta, scene=sc, state=st, nbrs=nb, params=params,
                            done=dn, count=ct, records=recs, relax_steps=relax_steps)

    scene, state, nbrs, done, count, records = run_intervals(
        scene, params, state, nbrs, np.asarray(n_total, np.int32),
        chunk_intervals=chunk_intervals, check_every=check_every,
        observers=default_observers(nm), event=FirstSeepage(), progress=progress,
        label="compression", total_intervals=n_total, on_chunk=save, start=start,
        max_chunks=max_chunks, what="cell compression")
    rec = concat_records(records)
    valid = rec["active"]
    t_rec, f_rec, seeped = rec["time"][valid], rec["plate_force"][valid], rec["seeped"][valid]
    eps_rec = plate_speed * t_rec / D
    steps = relax_steps + int(np.asarray(count)) * check_every
    traces = dict(rec_eps=eps_rec, rec_f=f_rec, rec_t=t_rec)
    if seeped.any():
        k = int(np.argmax(seeped))
        return finish("seeped", state, params, scene, nbrs, steps, eps_star=float(eps_rec[k]),
                      part=int(rec["particle"][valid][k]), gap=int(rec["gap"][valid][k]),
                      t_seep=float(t_rec[k]), dist=float(rec["distance"][valid][k]), **traces)
    status = "held" if bool(np.asarray(done)) else "incomplete"
    return finish(status, state, params, scene, nbrs, steps, **traces)


@dataclasses.dataclass(frozen=True)
class CompressionStart:
    """The start of a compression (:func:`compression_start`): ``scene`` (static), ``params``
    (traced; the plate moving at ``plate_speed``), ``state`` (relaxed at this kmp, time 0),
    ``nbrs``, ``n_intervals`` (intervals of ``check_every`` steps to reach ``eps_max``),
    ``check_every``, ``n_membrane``, ``diameter`` [µm] and ``seeped_before`` (the cell leaked
    before the plate moved: then there is nothing to compress)."""

    scene: object
    params: object
    state: object
    nbrs: object
    n_intervals: int
    check_every: int
    n_membrane: int
    diameter: float
    seeped_before: bool


def compression_start(cell: Cell, kmp_ratio: Optional[float] = None, *,
                      law: Optional[str] = None, plate_speed: float = 0.025,
                      dt: Optional[float] = None, eps_max: float = 0.7, relax_time: float = 30.0,
                      check_every: int = 25, chunk_intervals: int = 80) -> CompressionStart:
    """Everything :func:`compress` does before the plate moves (the relaxation at this kmp), for
    callers that run the compression loop themselves (:func:`compress_scan`: gradients through
    the compression, custom observers). Same arguments and defaults as :func:`compress`."""
    config, scene, params, state = prepare(cell, kmp_ratio, law, dt)
    nm = config.n_membrane
    seeped_before = bool(cell.leaked)
    nbrs = None
    if not seeped_before:
        scene, state, seeped, _, _, _ = _relax(scene, nm, params, state, relax_time,
                                               check_every, chunk_intervals)
        seeped_before = bool(seeped)
        nbrs = _built_neighbors(scene.neighbors, state)
    params = params.replace(plate_speed=float(plate_speed))
    D = float(cell.diameter)
    n_int = int(_n_compress(eps_max, D, plate_speed, params.dt, check_every))
    return CompressionStart(scene=scene, params=params, state=state, nbrs=nbrs,
                            n_intervals=n_int, check_every=check_every, n_membrane=nm,
                            diameter=D, seeped_before=seeped_before)


def compress_scan(scene, params, state, nbrs, n_intervals: int, check_every: int,
                  n_membrane: int, *, observers: Optional[Sequence[Callable]] = None,
                  stop_at_seepage: bool = True):
    """The pure compression (:func:`jaxseep.cell.interval_scan`): ``n_intervals``
    intervals of ``check_every`` engine steps, each followed by the ``observers`` (default: the
    exact seepage test and the plate force, :func:`default_observers`). Jittable (``scene``,
    ``n_intervals``, ``check_every``, ``n_membrane`` and ``observers`` static), vmappable,
    differentiable with respect to ``params`` and ``state`` (forward mode through the scan; the
    seepage test's outputs are piecewise constant). With ``stop_at_seepage`` the state freezes
    at the first seepage, as in :func:`compress`. The neighbour list is not reallocated here:
    check ``flags & FLAG_OVERFLOW``.

    Returns ``(state, nbrs, flags, record)`` with ``record`` a dict of per-interval arrays: the
    observers' outputs (by default ``plate_force`` [nN], ``seeped``, ``particle``, ``gap``,
    ``distance`` [µm]: the margin to the membrane polygon while sealed), ``time`` [s] and
    ``active`` (false after the stop).
    """
    observers = default_observers(n_membrane) if observers is None else tuple(observers)
    start = loop_start(scene, params, state, nbrs, observers=observers)
    out, rec = interval_scan(scene, params, start, n_intervals=n_intervals,
                             check_every=check_every, observers=observers,
                             event=FirstSeepage() if stop_at_seepage else None)
    return out.state, out.nbrs, out.flags, rec


def compress_ensemble(cells: Sequence[Cell], kmp_ratio: Optional[float] = None, *,
                      batched: bool = False, progress=None, **kw) -> list:
    """Compress several cells (e.g. seeds) at one ratio; returns a list of
    :class:`Compression`. ``batched=True`` runs the relaxation and the compression as one
    batched program (same config; the same dynamics up to rounding), the members advancing
    together and each member's neighbour list rebuilt when that member needs it
    (:func:`jaxseep.dem.step_each`). By default the cells run one after another, which is
    faster on CPU (``benchmarks/dem_ensemble.py``: the batched call runs fewer cell-steps per
    second than the cells one after another, the fewer the larger the batch)."""
    if not batched:
        out = []
        for i, cell in enumerate(cells):
            prog = None
            if progress is not None:
                prog = (lambda stage, d, t, i=i: progress(f"seed {cells[i].seed}: {stage}", d,
                                                          t))
            out.append(compress(cell, kmp_ratio, progress=prog, **kw))
        return out
    return _compress_batched(cells, kmp_ratio, progress=progress, **kw)


def _compress_batched(cells, kmp_ratio, *, law=None, plate_speed=0.025, dt=None, eps_max=0.7,
                      relax_time=30.0, check_every=25, chunk_intervals=80, progress=None):
    t0 = _time.perf_counter()
    configs = {c.config for c in cells}
    if len(configs) != 1:
        raise ValueError("cells: batched cells must share one CellConfig")
    prepared = [prepare(c, kmp_ratio, law, dt) for c in cells]
    config, scene = prepared[0][0], prepared[0][1]
    nm = config.n_membrane
    params = stack_trees([p[2] for p in prepared])
    state = stack_trees([p[3] for p in prepared])
    scene, state, seeped, _, n_relax, _ = _relax(scene, nm, params, state, relax_time,
                                                 check_every, chunk_intervals, batched=True,
                                                 progress=progress)
    leaked = seeped | np.array([c.leaked > 0 for c in cells])
    D = np.array([c.diameter for c in cells])
    dt_v = float(np.asarray(params.dt)[0])
    params = params.replace(plate_speed=jnp.full((len(cells),), float(plate_speed)))
    nbrs = _built_neighbors(scene.neighbors, state, batched=True)
    n_total = _n_compress(eps_max, D, plate_speed, dt_v, check_every).astype(np.int32)
    n_total = np.where(leaked, 0, n_total)
    scene, state, nbrs, done, count, records = run_intervals(
        scene, params, state, nbrs, jnp.asarray(n_total), chunk_intervals=chunk_intervals,
        check_every=check_every, observers=default_observers(nm), event=FirstSeepage(),
        batched=True, progress=progress, label="compression",
        total_intervals=int(n_total.max()), what="cell compression")
    rec = concat_records(records, axis=1)
    out = []
    wall = _time.perf_counter() - t0
    for b, cell in enumerate(cells):
        pick = jax.tree.map(lambda x: x[b], state)
        pb = jax.tree.map(lambda x: x[b], params)
        common = dict(kmp=float(pb.kmp), kmm=float(pb.kmm),
                      kmp_ratio=float(pb.kmp) / float(pb.kmm), diameter=float(D[b]),
                      plate_speed=plate_speed, dt=dt_v, seed=cell.seed, n_membrane=nm,
                      n_cytoplasm=cell.n_cytoplasm, state=pick, params=pb, scene=scene,
                      nbrs=None, wall_time_s=wall)
        valid = rec["active"][b]
        t_rec, f_rec = rec["time"][b][valid], rec["plate_force"][b][valid]
        seeped_b = rec["seeped"][b][valid]
        eps_rec = plate_speed * t_rec / D[b]
        steps = int(np.asarray(count)[b]) * check_every + n_relax * check_every
        none = dict(eps_star=None, seeped_particle=None, gap=None, seep_time_s=None,
                    seep_distance=None)
        if leaked[b]:
            out.append(Compression(status="seeped_before_compression", eps=np.zeros(0),
                                   plate_force=np.zeros(0), time=np.zeros(0),
                                   steps=n_relax * check_every, **none, **common))
        elif seeped_b.any():
            k = int(np.argmax(seeped_b))
            out.append(Compression(status="seeped", eps_star=float(eps_rec[k]),
                                   seeped_particle=int(rec["particle"][b][valid][k]),
                                   gap=int(rec["gap"][b][valid][k]), seep_time_s=float(t_rec[k]),
                                   seep_distance=float(rec["distance"][b][valid][k]),
                                   eps=eps_rec, plate_force=f_rec, time=t_rec, steps=steps,
                                   **common))
        else:
            out.append(Compression(status="held", eps=eps_rec, plate_force=f_rec, time=t_rec,
                                   steps=steps, **none, **common))
    return out


def eps_star_summary(results: Sequence[Compression], eps_max: Optional[float] = None) -> dict:
    """Mean and spread of ``ε*`` over an ensemble. Runs that held to the end count as
    ``ε* >= eps_end`` and are reported (``n_held``), not averaged; runs that seeped before the
    compression count in ``n_seeped_before``. ``eps_star_all`` lists each run's ``ε*`` (None for
    the others)."""
    vals = [r.eps_star for r in results]
    seeped = np.array([v for v in vals if v is not None], float)
    return {"eps_star_all": vals,
            "eps_star_mean": float(seeped.mean()) if seeped.size else None,
            "eps_star_std": float(seeped.std(ddof=1)) if seeped.size > 1 else (
                0.0 if seeped.size == 1 else None),
            "n_seeped": int(seeped.size),
            "n_held": sum(r.status == "held" for r in results),
            "n_seeped_before": sum(r.status == "seeped_before_compression" for r in results)}
