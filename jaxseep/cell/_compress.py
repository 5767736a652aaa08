"""The one compression pipeline (docs/cell.md, "Protocol and pipeline"): the relaxation at
the compression's kmp, then the plate descending at constant speed, both runs of the one
interval loop (:mod:`jaxseep.cell._loop`) with the exact seepage test and the plate force as
observers, plus any observers the caller passes. :func:`run_compression` is the one entry
point; :func:`compress` (one cell) and :func:`compress_ensemble` (several) are its thin
callers, and so are the ensembles, the table fit, the sweeps and the CLI."""

from __future__ import annotations

import dataclasses
import math
import time as _time
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.cell._build import Cell, compression_state
from jaxseep.cell._config import cell_params, cell_scene
from jaxseep.cell._seepage import seepage_test
from jaxseep.cell._loop import (ExactSeepage, FirstSeepage, PlateForce, _built_neighbors,
                                concat_records, interval_scan, loop_start, run_intervals)
from jaxseep.cell._protocol import Protocol
from jaxseep.cell._store import load_checkpoint, save_checkpoint
from jaxseep.dem import check_time_step, initialize, stack_trees

__all__ = ["Compression", "run_compression", "compress", "compress_ensemble",
           "CompressionStart", "compression_start", "compress_scan", "eps_star_summary",
           "prepare", "default_observers", "apply_theta", "point_values", "STATE_PARAMS",
           "resolve_protocol"]

#: The records every compression keeps (besides its observers' own): ``eps``, ``time`` [s],
#: ``plate_force`` [nN] and the exact seepage test's ``seeped``, ``particle``, ``gap``,
#: ``distance`` [µm].
BASE_RECORDS = ("eps", "time", "plate_force", "seeped", "particle", "gap", "distance")


@dataclasses.dataclass(frozen=True, repr=False)
class Compression:
    """Result of :func:`run_compression` (and :func:`compress`).

    - ``status``: ``"seeped"`` (first seepage during the compression), ``"held"`` (no seepage up
      to ``eps_max``), ``"incomplete"`` (stopped by ``max_chunks`` before either), or
      ``"seeped_before_compression"`` (the cell leaked while it was
      initialised or relaxed at this kmp, before the plate moved; then ``eps_star`` is None).
    - ``eps_star``: ``ε`` at the first seepage (None unless ``status == "seeped"``).
    - ``seeped_particle`` (state index), ``gap`` (``i`` of the membrane gap ``(i, i+1)``),
      ``seep_time_s`` [s] (since the plate started), ``seep_distance`` [µm] (depth outside).
    - ``records``: a dict of per-check arrays of the compression (every ``check_every`` steps,
      up to the stop): ``eps``, ``time`` [s], ``plate_force`` [nN], the exact test's
      ``seeped``, ``particle``, ``gap``, ``distance`` [µm], and the outputs of every observer
      passed to the run; ``eps``, ``plate_force``, ``time`` are also attributes.
    - ``state``: the state at the end (at detection for a seeped run), ``params``, ``scene``.
    - ``protocol`` (:class:`Protocol`), ``kmp``, ``kmm`` [nN/µm^2], ``kmp_ratio``, ``diameter``
      [µm], ``dt`` [s] (in force), ``steps``, ``wall_time_s``, ``seed``.
    - ``frames``: with ``trajectory=True``, the state after every compiled chunk of the
      compression (host copies; for :func:`jaxseep.dem.io.write_xyz`).

    ``repr`` is one line (:meth:`summary`); :meth:`as_dict` is the JSON contract.
    """

    status: str
    eps_star: Optional[float]
    seeped_particle: Optional[int]
    gap: Optional[int]
    seep_time_s: Optional[float]
    seep_distance: Optional[float]
    records: dict
    state: object
    params: object
    scene: object
    nbrs: object
    protocol: Protocol
    kmp: float
    kmm: float
    kmp_ratio: float
    diameter: float
    dt: float
    steps: int
    wall_time_s: float
    seed: Optional[int] = None
    n_membrane: int = 0
    n_cytoplasm: int = 0
    frames: tuple = ()
    theta: Optional[dict] = None
    observed: tuple = ()

    @property
    def eps(self) -> np.ndarray:
        return self.records["eps"]

    @property
    def plate_force(self) -> np.ndarray:
        return self.records["plate_force"]

    @property
    def time(self) -> np.ndarray:
        return self.records["time"]

    @property
    def plate_speed(self) -> float:
        return self.protocol.plate_speed

    def summary(self) -> str:
        """One line: status, ``ε*``, seeped particle, gap, steps, seed."""
        eps = "None" if self.eps_star is None else f"{self.eps_star:.4f}"
        return (f"Compression(status={self.status!r}, eps_star={eps}, "
                f"seeped={self.seeped_particle}, gap={self.gap}, steps={self.steps}, "
                f"kmp_ratio={self.kmp_ratio:.4g}, seed={self.seed})")

    __repr__ = summary

    def as_dict(self) -> dict:
        """The JSON contract of ``jaxseep cell --json`` (units: µm, s, nN, nN/µm^2); with
        observers passed to the run, ``records`` holds their outputs per check (lists)."""
        out = {"status": self.status, "eps_star": self.eps_star,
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
        if self.observed:
            out["records"] = {k: np.asarray(self.records[k]).tolist() for k in self.observed
                              if k in self.records}
        return out


def default_observers(n_membrane: int) -> tuple:
    """The observers of every compression: the exact seepage test and the plate force."""
    return (ExactSeepage(n_membrane), PlateForce())


def resolve_protocol(protocol: Optional[Protocol] = None, **options) -> Protocol:
    """``protocol`` (default :class:`Protocol`) with ``options`` (its field names) replaced:
    the one place where keyword options become a protocol. ``None`` values keep the
    protocol's."""
    if protocol is None:
        protocol = Protocol()
    elif not isinstance(protocol, Protocol):
        raise ValueError(f"protocol: expected a jaxseep.cell.Protocol, got {protocol!r}")
    changes = {k: v for k, v in options.items() if v is not None}
    return protocol.replace(**changes) if changes else protocol


#: Parameters of a compression that live in the state, not in :class:`jaxseep.dem.Params`: the
#: membrane and cytoplasm radii [µm] and the ring springs' rest length [µm].
STATE_PARAMS = ("rm", "rp", "bond_rest")


def _check_theta(theta) -> dict:
    out = {}
    for k, v in dict(theta or {}).items():
        if isinstance(v, (bool, complex)) or not isinstance(v, (int, float, np.floating,
                                                                  np.integer)):
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"theta[{k!r}]: must be a real number, got {v!r}") from None
        if not math.isfinite(float(v)):
            raise ValueError(f"theta[{k!r}]: must be finite, got {v!r}")
        out[k] = float(v)
    return out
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
    state = compression_state(config, cell.state, kmp_ratio)  # the load-bearing terms, if any
    nm = config.n_membrane
    if theta:
        params, state = apply_theta(params, state, nm, theta)
    scene = cell_scene(config, state, growth=False)
    state = scene.neighbors.anchor(state)  # the packing's grid as data: one program per recipe
    # on the table the relaxation starts from: the check compiles no build of its own
    check_time_step(scene, params, state, _built_neighbors(scene.neighbors, state))
    top = float(np.max(np.asarray(state.pos[-1])[:nm]  # along the wall normal
                       + np.asarray(state.radius)[:nm]))
    params = params.replace(plate_y0=top, plate_speed=0.0)
    return config, scene, params, state


def _relax(scene, nm, params, state, protocol: Protocol, *, batched=False, progress=None):
    """The relaxation at this kmp, plate at rest: ``protocol.relax_time`` [s] of the interval
    loop with the exact detector. Returns ``(scene, state, seeped, first, n_relax, count)``:
    the state at the end (time reset to 0), whether (per member) a particle seeped, the first
    seeped record (particle, gap, distance) of a single member (None if none), the relaxation's
    intervals and the intervals run."""
    nbrs = _built_neighbors(scene.neighbors, state, batched)
    if batched:
        state, _ = jax.vmap(lambda p, s, nb: initialize(scene, p, s, nb))(params, state, nbrs)
        dt = float(np.asarray(params.dt).ravel()[0])
    else:
        state, _ = initialize(scene, params, state, nbrs)
        dt = float(params.dt)
    n_relax = protocol.relax_intervals(dt)
    limit = np.full(np.shape(np.asarray(params.dt)) if batched else (), n_relax, np.int32)
    scene, state, nbrs, _, count, records = run_intervals(
        scene, params, state, nbrs, limit, chunk_intervals=protocol.chunk_intervals,
        check_every=protocol.check_every, observers=default_observers(nm),
        event=FirstSeepage(), batched=batched, progress=progress, label="relaxation",
        total_intervals=n_relax, what="cell relaxation")
    rec = concat_records(records, axis=1 if batched else 0)
    seeped_rec = rec["seeped"] & rec["active"]
    seeped = seeped_rec.any(axis=-1)
    first = None
    if not batched and seeped:
        k = int(np.argmax(seeped_rec))
        first = (int(rec["particle"][k]), int(rec["gap"][k]), float(rec["distance"][k]))
    state = state.replace(time=jnp.zeros_like(state.time))
    return scene, state, seeped, first, n_relax, count


def _observers(nm, observers) -> tuple:
    observers = tuple(observers or ())
    for o in observers:
        if not (callable(o) or hasattr(o, "check")):
            raise ValueError(f"observers: {o!r} is not an observer (jaxseep.cell.Observer)")
        try:
            hash(o)
        except TypeError:
            raise ValueError(f"observers: {o!r} is not hashable (make it a frozen "
                             "dataclass)") from None
    return default_observers(nm) + observers


def _observed_keys(rec: dict) -> tuple:
    return tuple(k for k in rec if k not in BASE_RECORDS + ("active",))


def _outcome(rec, valid, D, protocol):
    """``(records, seeped_at)`` of one member: the active checks' records with ``eps`` and the
    index of the first seeped check (None)."""
    records = {k: np.asarray(v)[valid] for k, v in rec.items() if k != "active"}
    records["eps"] = protocol.plate_speed * records["time"] / D
    seeped = records["seeped"]
    return records, (int(np.argmax(seeped)) if seeped.any() else None)


def _seeped_fields(records, k):
    if k is None:
        return dict(eps_star=None, seeped_particle=None, gap=None, seep_time_s=None,
                    seep_distance=None)
    return dict(eps_star=float(records["eps"][k]), seeped_particle=int(records["particle"][k]),
                gap=int(records["gap"][k]), seep_time_s=float(records["time"][k]),
                seep_distance=float(records["distance"][k]))


def _empty_records() -> dict:
    return {"eps": np.zeros(0), "plate_force": np.zeros(0), "time": np.zeros(0)}


def run_compression(cells: Union[Cell, Sequence[Cell]], kmp_ratio: Optional[float] = None,
                    protocol: Optional[Protocol] = None, *, observers: Sequence = (),
                    theta: Optional[dict] = None, batched: bool = False,
                    progress: Optional[Callable[[str, float, float], None]] = None,
                    checkpoint: Optional[str] = None, resume: bool = False,
                    trajectory: bool = False):
    """The unconfined compression (docs/theory.md §2) of one cell, or of several (a list of
    :class:`Compression`), at ``kmp / kmm = kmp_ratio`` (None: the recipe's) under
    ``protocol`` (:class:`Protocol`; default ``Protocol()``).

    The cell first relaxes for ``protocol.relax_time`` [s] at this kmp with the plate resting on
    its top (a cell that leaks then, or leaked in its initialisation, is reported as
    ``"seeped_before_compression"``); then the plate descends at ``protocol.plate_speed``
    [µm/s] and the exact seepage test (:func:`jaxseep.cell.seepage_test`), the plate force and
    the ``observers`` (:class:`jaxseep.cell.Observer`: hashable, traced; their records land in
    ``Compression.records``) run every ``check_every`` steps inside the scan, until the first
    seepage or ``ε = eps_max``. ``ε = l / D`` with ``l`` the plate travel and ``D`` the cell's
    height. A run stops when its question is answered: at the first seepage.

    ``theta``: other values of the traced parameters for the same packing (a dict of
    :class:`jaxseep.dem.Params` fields and :data:`STATE_PARAMS`, e.g. ``{"k_cytoplasm": 0.3}``;
    :func:`apply_theta`), applied before the relaxation. ``batched``: several cells (one
    recipe) as one batched program, the members advancing together (same dynamics up to
    rounding; on CPU slower than one after another). ``progress(stage, done, total)``: the
    progress protocol (:mod:`jaxseep.progress`), called between compiled chunks.
    ``checkpoint`` (one cell): a file where the run is saved after every chunk; with
    ``resume=True`` a run restarts from it (which must exist) and gives the same result, bit for
    bit, as an uninterrupted run. ``trajectory`` (one cell): keep the state after every chunk
    (``Compression.frames``).

    Raises ``ValueError`` naming the argument for invalid input (before any simulation) and
    :class:`jaxseep.dem.SimulationError` if the dynamics become unstable.
    """
    protocol = resolve_protocol(protocol)
    theta = _check_theta(theta)
    single = isinstance(cells, Cell)
    if single:
        if batched:
            raise ValueError("batched: needs a sequence of cells")
        return _run_one(cells, kmp_ratio, protocol, observers, theta, progress, checkpoint,
                        resume, trajectory)
    cells = list(cells)
    if not cells or not all(isinstance(c, Cell) for c in cells):
        raise ValueError("cells: give a Cell or a non-empty sequence of Cells")
    if checkpoint is not None or resume or trajectory:
        raise ValueError("checkpoint, resume, trajectory: for one cell at a time")
    if batched:
        return _run_batched(cells, kmp_ratio, protocol, observers, theta, progress)
    out = []
    for i, cell in enumerate(cells):
        prog = None
        if progress is not None and len(cells) > 1:
            prog = (lambda stage, d, t, s=cell.seed: progress(f"seed {s}: {stage}", d, t))
        elif progress is not None:
            prog = progress
        out.append(_run_one(cell, kmp_ratio, protocol, observers, theta, prog, None, False,
                            False))
    return out


def _run_one(cell, kmp_ratio, protocol, observers, theta, progress, checkpoint, resume,
             trajectory) -> Compression:
    t0 = _time.perf_counter()
    if resume and checkpoint is None:
        raise ValueError("resume: needs checkpoint=PATH (the file to resume from)")
    if checkpoint is not None and Path(checkpoint).is_dir():
        raise ValueError(f"checkpoint: {str(checkpoint)!r} is a folder; give a file path")
    if resume and not Path(checkpoint).exists():
        raise ValueError(f"checkpoint: nothing to resume from, {str(checkpoint)!r} does not "
                         "exist")
    config, scene, params, state = prepare(cell, kmp_ratio, protocol.law, protocol.dt, theta)
    protocol.relax_intervals(params.dt)
    protocol.compress_intervals(cell.diameter, params.dt)
    nm = config.n_membrane
    observers = _observers(nm, observers)
    D = float(cell.diameter)
    ratio = float(params.kmp) / float(params.kmm)
    meta = {"config": config.digest(), "seed": cell.seed, "kmp_ratio": ratio,
            "plate_speed": protocol.plate_speed, "dt": float(params.dt),
            "eps_max": protocol.eps_max, "relax_time": protocol.relax_time,
            "check_every": protocol.check_every, "chunk_intervals": protocol.chunk_intervals,
            "law": config.law}
    if theta:
        meta["theta"] = theta
    if len(observers) > 2:
        meta["observers"] = repr(observers[2:])
    common = dict(kmp=float(params.kmp), kmm=float(params.kmm), kmp_ratio=ratio, diameter=D,
                  protocol=protocol, dt=float(params.dt), seed=cell.seed, n_membrane=nm,
                  n_cytoplasm=cell.n_cytoplasm, theta=theta or None)
    frames = []

    def finish(status, st, pr, sc, nb, steps, records=None, k=None, seeped=None):
        fields = _seeped_fields(records, k) if seeped is None else seeped
        records = _empty_records() if records is None else records
        return Compression(status=status, records=records, state=st, params=pr, scene=sc,
                           nbrs=nb, steps=steps, wall_time_s=_time.perf_counter() - t0,
                           frames=tuple(frames), observed=_observed_keys(records), **fields,
                           **common)

    def before(part, gap, dist):
        return dict(eps_star=None, seeped_particle=part, gap=gap, seep_time_s=None,
                    seep_distance=dist)

    if cell.leaked:
        t = seepage_test(state, nm)
        return finish("seeped_before_compression", state, params, scene, None, 0,
                      seeped=before(int(t.particle), int(t.gap), float(t.distance)))

    resumed = None
    if checkpoint is not None and resume:
        resumed = load_checkpoint(checkpoint, meta=meta, like_state=state, scene=scene)

    if resumed is None:
        scene, state, seeped, first, n_relax, count = _relax(scene, nm, params, state, protocol,
                                                             progress=progress)
        relax_steps = int(np.asarray(count)) * protocol.check_every
        if seeped:
            return finish("seeped_before_compression", state, params, scene, None,
                          relax_steps, seeped=before(*first))
        params = params.replace(plate_speed=protocol.plate_speed)
        nbrs = _built_neighbors(scene.neighbors, state)
        start = None
    else:
        scene, state, nbrs, params, start, relax_steps = resumed
    n_total = int(protocol.compress_intervals(D, params.dt))

    def save(sc, st, nb, dn, ct, recs):
        if trajectory:
            frames.append(jax.tree.map(np.asarray, st))
        if checkpoint is not None:
            save_checkpoint(checkpoint, meta=meta, scene=sc, state=st, nbrs=nb, params=params,
                            done=dn, count=ct, records=recs, relax_steps=relax_steps)

    scene, state, nbrs, done, count, records = run_intervals(
        scene, params, state, nbrs, np.asarray(n_total, np.int32),
        chunk_intervals=protocol.chunk_intervals, check_every=protocol.check_every,
        observers=observers, event=FirstSeepage(), progress=progress, label="compression",
        total_intervals=n_total, on_chunk=save, start=start, max_chunks=protocol.max_chunks,
        what="cell compression")
    rec = concat_records(records)
    records, k = _outcome(rec, rec["active"], D, protocol)
    steps = relax_steps + int(np.asarray(count)) * protocol.check_every
    if progress is not None:  # the question is answered: the bar ends full, saying how
        progress("compression: " + ("no seepage up to eps_max" if k is None else
                                    f"seeped at eps = {float(records['eps'][k]):.4f}"),
                 n_total, n_total)
    if k is not None:
        return finish("seeped", state, params, scene, nbrs, steps, records, k)
    status = "held" if bool(np.asarray(done)) else "incomplete"
    return finish(status, state, params, scene, nbrs, steps, records)


def _run_batched(cells, kmp_ratio, protocol, observers, theta, progress) -> list:
    t0 = _time.perf_counter()
    configs = {c.config for c in cells}
    if len(configs) != 1:
        raise ValueError("cells: batched cells must share one CellConfig")
    prepared = [prepare(c, kmp_ratio, protocol.law, protocol.dt, theta) for c in cells]
    config, scene = prepared[0][0], prepared[0][1]
    nm = config.n_membrane
    observers = _observers(nm, observers)
    params = stack_trees([p[2] for p in prepared])
    state = stack_trees([p[3] for p in prepared])
    scene, state, seeped, _, n_relax, _ = _relax(scene, nm, params, state, protocol,
                                                 batched=True, progress=progress)
    leaked = seeped | np.array([c.leaked > 0 for c in cells])
    D = np.array([c.diameter for c in cells])
    dt_v = float(np.asarray(params.dt)[0])
    params = params.replace(plate_speed=jnp.full((len(cells),), protocol.plate_speed))
    nbrs = _built_neighbors(scene.neighbors, state, batched=True)
    n_total = protocol.compress_intervals(D, dt_v).astype(np.int32)
    n_total = np.where(leaked, 0, n_total)
    scene, state, nbrs, done, count, records = run_intervals(
        scene, params, state, nbrs, jnp.asarray(n_total),
        chunk_intervals=protocol.chunk_intervals, check_every=protocol.check_every,
        observers=observers, event=FirstSeepage(), batched=True, progress=progress,
        label="compression", total_intervals=int(n_total.max()), what="cell compression")
    rec = concat_records(records, axis=1)
    out = []
    wall = _time.perf_counter() - t0
    relax_steps = n_relax * protocol.check_every
    for b, cell in enumerate(cells):
        pb = jax.tree.map(lambda x: x[b], params)
        common = dict(kmp=float(pb.kmp), kmm=float(pb.kmm),
                      kmp_ratio=float(pb.kmp) / float(pb.kmm), diameter=float(D[b]),
                      protocol=protocol, dt=dt_v, seed=cell.seed, n_membrane=nm,
                      n_cytoplasm=cell.n_cytoplasm, state=jax.tree.map(lambda x: x[b], state),
                      params=pb, scene=scene, nbrs=None, wall_time_s=wall,
                      theta=theta or None)
        if leaked[b]:
            out.append(Compression(status="seeped_before_compression",
                                   records=_empty_records(), steps=relax_steps,
                                   **_seeped_fields(None, None), **common))
            continue
        member = {k: v[b] for k, v in rec.items()}
        records, k = _outcome(member, member["active"], D[b], protocol)
        steps = int(np.asarray(count)[b]) * protocol.check_every + relax_steps
        out.append(Compression(status="seeped" if k is not None else "held", records=records,
                               steps=steps, observed=_observed_keys(records),
                               **_seeped_fields(records, k), **common))
    return out


def compress(cell: Cell, kmp_ratio: Optional[float] = None,
             protocol: Optional[Protocol] = None, *, observers: Sequence = (),
             theta: Optional[dict] = None,
             progress: Optional[Callable[[str, float, float], None]] = None,
             checkpoint: Optional[str] = None, resume: bool = False, trajectory: bool = False,
             **options) -> Compression:
    """The compression of one cell: :func:`run_compression` with ``protocol`` and its fields
    given as keyword ``options`` (``plate_speed`` [µm/s], ``dt`` [s], ``eps_max``,
    ``relax_time`` [s], ``check_every``, ``chunk_intervals``, ``max_chunks``, ``law``: see
    :class:`Protocol`; e.g. ``compress(cell, 0.0762, eps_max=0.5)``). Returns a
    :class:`Compression`; raises ``ValueError`` naming the argument before any work."""
    if not isinstance(cell, Cell):
        raise ValueError(f"cell: expected a jaxseep.cell.Cell, got {type(cell).__name__}")
    return run_compression(cell, kmp_ratio, resolve_protocol(protocol, **options),
                           observers=observers, theta=theta, progress=progress,
                           checkpoint=checkpoint, resume=resume, trajectory=trajectory)


def compress_ensemble(cells: Sequence[Cell], kmp_ratio: Optional[float] = None,
                      protocol: Optional[Protocol] = None, *, batched: bool = False,
                      observers: Sequence = (), theta: Optional[dict] = None, progress=None,
                      **options) -> list:
    """Compress several cells (e.g. seeds) at one ratio: :func:`run_compression` on a list,
    returning a list of :class:`Compression`. ``batched=True`` runs them as one batched program
    (same config; the same dynamics up to rounding), each member's neighbour list rebuilt when
    that member needs it (:func:`jaxseep.dem.step_each`). By default the cells run one after
    another, which is faster on CPU (``benchmarks/dem_ensemble.py``)."""
    return run_compression(list(cells), kmp_ratio, resolve_protocol(protocol, **options),
                           observers=observers, theta=theta, batched=batched,
                           progress=progress)


@dataclasses.dataclass(frozen=True, repr=False)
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

    def __repr__(self):
        return (f"CompressionStart(n_membrane={self.n_membrane}, diameter={self.diameter:.3f}, "
                f"n_intervals={self.n_intervals}, check_every={self.check_every}, "
                f"seeped_before={self.seeped_before})")


def compression_start(cell: Cell, kmp_ratio: Optional[float] = None,
                      protocol: Optional[Protocol] = None, *, theta: Optional[dict] = None,
                      **options) -> CompressionStart:
    """Everything :func:`run_compression` does before the plate moves (the relaxation at this
    kmp), for callers that run the compression loop themselves (:func:`compress_scan`:
    gradients through the compression, custom loops, the predictor's rest state).
    ``protocol``, ``theta`` and ``options`` as :func:`compress`."""
    protocol = resolve_protocol(protocol, **options)
    config, scene, params, state = prepare(cell, kmp_ratio, protocol.law, protocol.dt,
                                           _check_theta(theta))
    nm = config.n_membrane
    seeped_before = bool(cell.leaked)
    nbrs = None
    if not seeped_before:
        scene, state, seeped, _, _, _ = _relax(scene, nm, params, state, protocol)
        seeped_before = bool(seeped)
        nbrs = _built_neighbors(scene.neighbors, state)
    params = params.replace(plate_speed=protocol.plate_speed)
    D = float(cell.diameter)
    n_int = int(protocol.compress_intervals(D, params.dt))
    return CompressionStart(scene=scene, params=params, state=state, nbrs=nbrs,
                            n_intervals=n_int, check_every=protocol.check_every,
                            n_membrane=nm, diameter=D, seeped_before=seeped_before)


def compress_scan(scene, params, state, nbrs, n_intervals: int, check_every: int,
                  n_membrane: int, *, observers: Optional[Sequence[Callable]] = None,
                  stop_at_seepage: bool = True):
    """The pure compression (:func:`jaxseep.cell.loop.interval_scan`): ``n_intervals``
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


def eps_star_summary(results: Sequence[Compression]) -> dict:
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
