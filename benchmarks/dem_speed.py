"""DEM engine speed: steps/s on a 1055-particle ring-and-cytoplasm system.

The system is like the paper's cell (docs/theory.md §2): 155 membrane particles (radius 0.15 µm) joined
along a ring by the tensile law (5), 900 cytoplasm particles (radius 0.35 µm) hex-packed inside
with a small overlap, linear contacts (15), a normal dashpot, global drag, a bottom wall and a
top plate descending slowly. Timed: 1000 velocity-Verlet steps after compilation, float64 and
float32, in one compiled ``lax.scan`` chunk (the driver's) and through :func:`jaxseep.dem.run`;
beside it a straightforward NumPy dense (all-pairs) implementation of the same physics, whose
trajectory is first checked against the engine's, and two optional peers on the same system
with the same physics, each trajectory checked against the engine's after 100 steps first:
JAX-MD (its neighbour list, forces by hand or by autodiff of the energy) and LAMMPS
(hooke contacts by one ``gran/hooke`` per type pair, or by ``pair_style granular``; harmonic
ring bonds, harmonic walls; serial and 2 MPI ranks, timed by its own ``Loop time``; see
``benchmarks/_lammps_peer.py``). All contenders
run in interleaved rounds, at the engine's default neighbour skin and at a tuned one; the load
average is recorded. Writes ``benchmarks/results/dem_speed.json``.

``python -m benchmarks --only dem_speed [--quick]`` or ``python benchmarks/dem_speed.py``.

The peers are optional (the ``bench`` extra of ``pyproject.toml`` names them; never run-time
dependencies of jaxseep); each one absent is skipped with a message:

* JAX-MD: ``JAX_MD_PATH=/folder/with/jax_md`` (e.g. ``pip install --no-deps --target
  /tmp/jmd_site jax-md jraph``: only ``jax_md.space`` and ``jax_md.partition`` are used, so
  flax and its other dependencies are not needed), or ``jax_md`` importable.
* LAMMPS (with the GRANULAR and MOLECULE packages, as PyPI's build has): in a throwaway venv,
  ``python3 -m venv /tmp/lmp-venv && /tmp/lmp-venv/bin/pip install 'lammps[mpi]'``, then
  ``LAMMPS_VENV=/tmp/lmp-venv``; or ``LAMMPS_LMP=/path/to/lmp``, or ``lmp`` on ``$PATH``, or
  ``lammps[mpi]`` installed in this environment. It runs as a subprocess, so its venv needs
  nothing of this one.

E.g. ``JAX_MD_PATH=/tmp/jmd_site LAMMPS_VENV=/tmp/lmp-venv python -m benchmarks --only
dem_speed``.
"""

from __future__ import annotations

import glob
import math
import os
import subprocess
import sys
import time

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

N_MEMBRANE = 155
N_CYTOPLASM = 900
R_MEMBRANE = 0.15
R_CYTOPLASM = 0.35


def cell_like_system(spacing: float = 0.66, seed: int = 0):
    """``(state, params_kwargs)``: 900 hex-packed cytoplasm particles (centre spacing
    ``spacing`` µm, overlap ``0.7 - spacing``) in a ring of 155 membrane particles whose bonds
    rest at 0.95 of their initial length (mild tension), wall and plate touching."""
    from jaxseep import dem

    rng = np.random.default_rng(seed)
    pts = []
    m = 40
    for j in range(-m, m + 1):
        for i in range(-m, m + 1):
            pts.append((spacing * (i + 0.5 * (j % 2)), spacing * j * math.sqrt(3) / 2))
    pts = np.array(pts)
    pts = pts[np.argsort(np.hypot(*pts.T), kind="stable")][:N_CYTOPLASM]
    pts += rng.normal(scale=0.01 * spacing, size=pts.shape)
    ring_r = float(np.hypot(*pts.T).max()) + R_CYTOPLASM + R_MEMBRANE - 0.02
    th = 2 * np.pi * np.arange(N_MEMBRANE) / N_MEMBRANE
    x = np.concatenate([ring_r * np.cos(th), pts[:, 0]])
    y = np.concatenate([ring_r * np.sin(th), pts[:, 1]])
    r = np.concatenate([np.full(N_MEMBRANE, R_MEMBRANE), np.full(N_CYTOPLASM, R_CYTOPLASM)])
    t = np.concatenate([np.full(N_MEMBRANE, dem.MEMBRANE), np.full(N_CYTOPLASM, dem.CYTOPLASM)])
    k = np.arange(N_MEMBRANE)
    partner = np.stack([(k - 1) % N_MEMBRANE, (k + 1) % N_MEMBRANE], axis=1)
    rest = np.full(partner.shape, 0.95 * 2 * ring_r * math.sin(math.pi / N_MEMBRANE))
    state = dem.make_state((x, y), r, t, bond_partner=partner, bond_rest=rest)
    params = dict(kmp=6.0, kmm=100.0, k_membrane=100.0, k_cytoplasm=20.0, k_wall=100.0,
                  dashpot=0.05, drag=0.02, density=1.0, wall_y=float((y - r).min()),
                  plate_y0=float((y + r).max()), plate_speed=0.05)
    return state, params


def cell_like_scene():
    """``(scene, params, state, params_kwargs, dt)``: :func:`cell_like_system` with the scene
    every contender simulates (linear contacts, dashpot, drag, ring bonds, wall, plate) and
    ``dt`` at half the engine's critical time step."""
    from jaxseep import dem

    state, pk = cell_like_system()
    scene = dem.make_scene(state, law="linear", integrator="verlet", bonds=True, dashpot=True,
                           drag=True, wall=True, plate=True)
    params = dem.Params(**pk)
    st0, nb0 = dem.initialize(scene, params, state)
    dt = 0.5 * float(dem.critical_dt(scene, params, st0, nb0))
    return scene, params, state, pk, dt


def settled(scene, params, state, pk, dt, quick=False):
    """The packing settled first (strong drag, plate at rest; untimed), time and velocities
    reset, and the parameters ``pk`` set for a quasi-static compression (the plate moves
    0.05 µm per 1000 steps of ``dt``): ``(scene, state, pk)``."""
    import jax.numpy as jnp

    from jaxseep import dem

    out = dem.run(scene, params.replace(dt=dt, drag=1.0, plate_speed=0.0), state,
                  500 if quick else 3000, chunk_steps=500)
    state = out.state.replace(time=jnp.zeros_like(out.state.time),
                              vel=tuple(jnp.zeros_like(v) for v in out.state.vel))
    pk = dict(pk, dt=dt, plate_speed=0.05 / (1000 * dt),
              plate_y0=float(jnp.max(state.pos[1] + state.radius)))
    return out.scene, state, pk


# --------------------------------------------------------------------------- NumPy baseline
def numpy_dense_steps(state, p, n_steps):
    """The same physics, written the way a scientist would in NumPy: all pairs, dense (N, N)
    arrays, velocity Verlet with half-step velocities in the damping terms (as the engine)."""
    x = np.array(state.pos[0], float)
    y = np.array(state.pos[1], float)
    vx = np.array(state.vel[0], float)
    vy = np.array(state.vel[1], float)
    r = np.asarray(state.radius, float)
    typ = np.asarray(state.ptype)
    partner = np.asarray(state.bond_partner)
    rest = np.asarray(state.bond_rest, float)
    nb = partner.shape[0]
    m = p["density"] * math.pi * r * r
    kind = typ[:, None] + typ[None, :]
    kpair = np.where(kind == 1, p["kmp"], np.where(kind == 0, p["k_membrane"], p["k_cytoplasm"]))
    reff = r[:, None] * r[None, :] / (r[:, None] + r[None, :])
    rsum = r[:, None] + r[None, :]
    eye = np.eye(len(r), dtype=bool)
    dt = p["dt"]
    t = 0.0

    def forces(x, y, vx, vy, t):
        dx = x[None, :] - x[:, None]
        dy = y[None, :] - y[:, None]
        d = np.sqrt(dx * dx + dy * dy)
        d[eye] = 1.0
        a = np.where(eye, -1.0, rsum - d)
        f = np.where(a > 0, kpair * reff * a, 0.0)  # linear law (15)
        vn = ((vx[None, :] - vx[:, None]) * dx + (vy[None, :] - vy[:, None]) * dy) / d
        coef = -f / d + np.where(a > 0, p["dashpot"] * vn / d, 0.0)
        fx = (coef * dx).sum(1)
        fy = (coef * dy).sum(1)
        bx = x[partner] - x[:nb, None]
        by = y[partner] - y[:nb, None]
        bd = np.sqrt(bx * bx + by * by)
        pull = p["kmm"] * 0.5 * (r[:nb, None] + r[partner]) * np.maximum(0.5 * (bd - rest), 0.0)
        fx[:nb] += (pull / bd * bx).sum(1)
        fy[:nb] += (pull / bd * by).sum(1)
        fy += np.where(r - (y - p["wall_y"]) > 0, p["k_wall"] * r * (r - (y - p["wall_y"])), 0.0)
        plate = p["plate_y0"] - p["plate_speed"] * t
        fy -= np.where(r - (plate - y) > 0, p["k_wall"] * r * (r - (plate - y)), 0.0)
        fx -= p["drag"] * vx
        fy -= p["drag"] * vy
        return fx, fy

    fx, fy = forces(x, y, vx, vy, t)
    for _ in range(n_steps):
        vx = vx + 0.5 * dt * fx / m
        vy = vy + 0.5 * dt * fy / m
        x = x + dt * vx
        y = y + dt * vy
        t += dt
        fx, fy = forces(x, y, vx, vy, t)
        vx = vx + 0.5 * dt * fx / m
        vy = vy + 0.5 * dt * fy / m
    return x, y


def _chunk_call(scene, params, state, nbrs, n_steps):
    """A zero-argument call of the driver's compiled chunk of ``n_steps`` steps."""
    import jax.numpy as jnp

    from jaxseep.dem import _driver

    chunk = _driver._compiled_chunk(scene, n_steps, None, False)
    done = jnp.zeros((), bool)
    return lambda: chunk(params, state, nbrs, done)


def _jax_timed(fn, info=None):
    """A contender of :func:`_timed_rounds` from a zero-argument JAX call: its seconds measured
    here (to ``block_until_ready``), and ``info(output)`` beside them."""
    import jax

    def timed():
        c0, t0 = time.process_time(), time.perf_counter()
        out = jax.block_until_ready(fn())
        sec = time.perf_counter() - t0
        extra = info(out) if info is not None else None
        if not isinstance(extra, dict):
            extra = {} if extra is None else {"neighbor_builds": extra}
        return sec, dict(extra, cpu_s=time.process_time() - c0)

    timed.warmup = lambda: jax.block_until_ready(fn())
    return timed


def _timed_rounds(contenders, n_steps, rounds, log=None):
    """Every contender warmed up (compiled) first, then timed in interleaved rounds
    (A B C A B C ...), so that load from other processes on a shared machine biases none of
    them. A contender is a zero-argument call returning ``(seconds, info)``, ``info`` a dict
    of extra numbers (the last round's are kept) with ``cpu_s``: the CPU seconds the timed
    process(es) used, all threads and ranks (so ``cpu_use = cpu_s / seconds``: 1.0 = one core
    busy throughout; below it the process waited for a core, the machine's load; MPI ranks
    waiting for each other poll, and count), with an optional ``warmup``. Returns ``{name:
    {"steps_per_s_best", "steps_per_s_median", "cpu_use_best_round", "steps_per_cpu_s_best",
    "steps_per_cpu_s_median", ...}}``: steps per CPU second is the measure the load biases
    least."""
    for fn in contenders.values():
        getattr(fn, "warmup", fn)()
    times = {k: [] for k in contenders}
    cpu = {k: [] for k in contenders}
    extra = {}
    for _ in range(rounds):
        for key, fn in contenders.items():
            sec, info = fn()
            info = dict(info or {})
            times[key].append(sec)
            cpu[key].append(info.pop("cpu_s", None))
            extra[key] = info
    timings = {}
    for key, ts in times.items():
        row = {"steps_per_s_best": n_steps / min(ts),
               "steps_per_s_median": n_steps / float(np.median(ts))}
        if None not in cpu[key]:
            row["cpu_use_best_round"] = cpu[key][int(np.argmin(ts))] / min(ts)
            row["steps_per_cpu_s_best"] = n_steps / min(cpu[key])
            row["steps_per_cpu_s_median"] = n_steps / float(np.median(cpu[key]))
        row.update(extra[key])
        timings[key] = row
        if log is not None:
            log(f"dem_speed: {key}: {row['steps_per_s_best']:,.0f} steps/s (best of {rounds}), "
                f"median {row['steps_per_s_median']:,.0f}" +
                (f", {row['neighbor_builds']} neighbour builds" if "neighbor_builds" in row
                 else "") +
                (f", CPU use {row['cpu_use_best_round']:.2f} (best round), "
                 f"{row['steps_per_cpu_s_best']:,.0f} steps per CPU s"
                 if "cpu_use_best_round" in row else ""))
    return timings


# --------------------------------------------------------------------------- JAX-MD baseline
def _import_jax_md():
    """``(space, partition)`` of JAX-MD, or None. Not a dependency: found on the path, or in
    the folder named by ``$JAX_MD_PATH`` (e.g. an unpacked wheel plus ``jraph``). Its package
    ``__init__`` pulls in flax for the neural-network potentials, which this benchmark does
    not need, so the two modules used are loaded directly when that import fails."""
    import importlib
    import types

    path = os.environ.get("JAX_MD_PATH")
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        from jax_md import partition, space
        return space, partition
    except ImportError:
        pass
    for base in ([path] if path else []) + sys.path:
        folder = os.path.join(base or ".", "jax_md")
        if os.path.isfile(os.path.join(folder, "partition.py")):
            pkg = types.ModuleType("jax_md")
            pkg.__path__ = [folder]
            sys.modules["jax_md"] = pkg
            try:
                return (importlib.import_module("jax_md.space"),
                        importlib.import_module("jax_md.partition"))
            except ImportError:
                del sys.modules["jax_md"]
                return None
    return None


def jax_md_program(state, p, n_steps, skin, autodiff=False):
    """The same physics on JAX-MD's neighbour list (ordered sparse format, the cell-list
    build of ``partition.neighbor_list``) and the same Verlet scheme, with the conservative
    forces either written by hand (``autodiff=False``: pair forces scattered with
    ``segment_sum``) or, as JAX-MD computes them, as ``-grad`` of the total elastic energy
    (``autodiff=True``); the dashpot and drag are added by hand in both. Returns
    ``(program, (R, V, nbrs), shift)`` with ``program(R, V, nbrs) -> (R, V, nbrs)``, or
    None when JAX-MD is not available."""
    mods = _import_jax_md()
    if mods is None:
        return None
    space, partition = mods
    import jax
    import jax.numpy as jnp

    r = jnp.asarray(state.radius)
    typ = jnp.asarray(state.ptype)
    partner = jnp.asarray(state.bond_partner)
    rest = jnp.asarray(state.bond_rest)
    nb = partner.shape[0]
    n = r.shape[0]
    m = p["density"] * math.pi * r * r
    R0 = jnp.stack([jnp.asarray(a) for a in state.pos], axis=1)
    shift = R0.min(axis=0) - 5.0
    box = float(jnp.max(R0.max(axis=0) - shift)) + 5.0
    displacement, _ = space.free()
    neighbor_fn = partition.neighbor_list(displacement, box, r_cutoff=float(2 * r.max()),
                                          dr_threshold=skin, capacity_multiplier=1.25,
                                          format=partition.NeighborListFormat.OrderedSparse)
    kk = jnp.stack([jnp.asarray(p["k_membrane"]), jnp.asarray(p["kmp"]),
                    jnp.asarray(p["k_cytoplasm"])])
    dt = p["dt"]

    def pair_geometry(R, nbrs):
        """Ordered-sparse pairs: indices (padding clamped), separation, distance (1 in padding),
        overlap (-1 in padding)."""
        i, j = nbrs.idx
        valid = i < n
        i_, j_ = jnp.minimum(i, n - 1), jnp.minimum(j, n - 1)
        dR = R[j_] - R[i_]
        d = jnp.sqrt(jnp.where(valid, jnp.sum(dR * dR, axis=1), 1.0))
        a = jnp.where(valid, r[i_] + r[j_] - d, -1.0)
        return i_, j_, dR, d, a

    def energy(R, nbrs, t):
        i_, j_, dR, d, a = pair_geometry(R, nbrs)
        reff = r[i_] * r[j_] / (r[i_] + r[j_])
        e = jnp.sum(jnp.where(a > 0, 0.5 * kk[typ[i_] + typ[j_]] * reff * a * a, 0.0))
        bR = R[partner] - R[:nb, None, :]
        bd = jnp.sqrt(jnp.sum(bR * bR, axis=2))
        ext = jnp.maximum(bd - rest, 0.0)
        e = e + jnp.sum(0.25 * p["kmm"] * 0.5 * (r[:nb, None] + r[partner]) * ext * ext) / 2
        y = R[:, 1] + shift[1]
        aw = r - (y - p["wall_y"])
        at = r - (p["plate_y0"] - p["plate_speed"] * t - y)
        e = e + jnp.sum(jnp.where(aw > 0, 0.5 * p["k_wall"] * r * aw * aw, 0.0))
        return e + jnp.sum(jnp.where(at > 0, 0.5 * p["k_wall"] * r * at * at, 0.0))

    def forces_autodiff(R, V, nbrs, t):
        i_, j_, dR, d, a = pair_geometry(R, nbrs)
        vn = jnp.sum((V[j_] - V[i_]) * dR, axis=1) / d
        pair = jnp.where(a > 0, p["dashpot"] * vn / d, 0.0)[:, None] * dR
        F = jax.ops.segment_sum(pair, i_, n) - jax.ops.segment_sum(pair, j_, n)
        return F - jax.grad(energy)(R, nbrs, t) - p["drag"] * V

    def forces(R, V, nbrs, t):
        if autodiff:
            return forces_autodiff(R, V, nbrs, t)
        i_, j_, dR, d, a = pair_geometry(R, nbrs)
        reff = r[i_] * r[j_] / (r[i_] + r[j_])
        f = jnp.where(a > 0, kk[typ[i_] + typ[j_]] * reff * a, 0.0)
        vn = jnp.sum((V[j_] - V[i_]) * dR, axis=1) / d
        coef = -f / d + jnp.where(a > 0, p["dashpot"] * vn / d, 0.0)
        pair = coef[:, None] * dR
        F = jax.ops.segment_sum(pair, i_, n) - jax.ops.segment_sum(pair, j_, n)
        bR = R[partner] - R[:nb, None, :]
        bd = jnp.sqrt(jnp.sum(bR * bR, axis=2))
        pull = p["kmm"] * 0.5 * (r[:nb, None] + r[partner]) * jnp.maximum(0.5 * (bd - rest), 0)
        F = F.at[:nb].add(jnp.sum((pull / bd)[..., None] * bR, axis=1))
        y = R[:, 1] + shift[1]
        wall = jnp.where(r - (y - p["wall_y"]) > 0, p["k_wall"] * r * (r - (y - p["wall_y"])), 0)
        plate = p["plate_y0"] - p["plate_speed"] * t
        top = jnp.where(r - (plate - y) > 0, p["k_wall"] * r * (r - (plate - y)), 0.0)
        F = F.at[:, 1].add(wall - top)
        return F - p["drag"] * V

    def program(R, V, nbrs, t0=0.0):
        def body(carry, k):
            R, V, F, nbrs = carry
            t = t0 + (k + 1) * dt
            V = V + 0.5 * dt * F / m[:, None]
            R = R + dt * V
            nbrs = nbrs.update(R)
            F = forces(R, V, nbrs, t)
            V = V + 0.5 * dt * F / m[:, None]
            return (R, V, F, nbrs), None

        F0 = forces(R, V, nbrs, t0)
        (R, V, F, nbrs), _ = jax.lax.scan(body, (R, V, F0, nbrs), jnp.arange(n_steps))
        return R, V, nbrs

    R = R0 - shift
    V = jnp.stack([jnp.asarray(a) for a in state.vel], axis=1)
    return jax.jit(program), (R, V, neighbor_fn.allocate(R)), shift


def _engine_contenders(scene, state, params, n_steps, suffix="", with_run=True):
    """The engine's contenders, float64 and float32: the driver's compiled chunk
    (``engine_<float><suffix>``) and, with ``with_run``, :func:`jaxseep.dem.run`
    (``engine_<float>_run``)."""
    import jax
    import jax.numpy as jnp

    from jaxseep import dem

    out = {}
    for dtype, name in ((jnp.float64, "float64"), (jnp.float32, "float32")):
        p = dem.cast_floats(jax.tree.map(lambda v: jnp.asarray(v, float), params), dtype)
        s, nb = dem.initialize(scene, p, dem.cast_floats(state, dtype))
        out[f"engine_{name}{suffix}"] = _jax_timed(
            _chunk_call(scene, p, s, nb, n_steps),
            lambda o, nb=nb: int(o[1].builds) - int(nb.builds))
        if with_run:
            dem.run(scene, p, s, n_steps, chunk_steps=n_steps)  # compiles the driver's helpers
            out[f"engine_{name}_run"] = _jax_timed(
                lambda p=p, s=s: dem.run(scene, p, s, n_steps, chunk_steps=n_steps).state.pos)
    return out


def _jax_md_contenders(state, pk, n_steps, skin, suffix=""):
    """JAX-MD's contenders (hand-written forces and energy autodiff), float64."""
    out = {}
    for label, autodiff in (("hand_forces", False), ("energy_autodiff", True)):
        prog, args, _ = jax_md_program(state, pk, n_steps, skin=skin, autodiff=autodiff)
        out[f"jax_md_{label}_float64{suffix}"] = _jax_timed(lambda prog=prog, args=args:
                                                            prog(*args))
    return out


def _lammps_contenders(state, pk, n_steps, skin, suffix="", granular=False):
    """LAMMPS's contenders, serial and 2 MPI ranks: each call is a run of the ``lmp``
    executable, its seconds LAMMPS's own ``Loop time`` (no start-up, no input reading).
    ``lammps_serial``/``lammps_mpi2``: contacts by one ``gran/hooke`` per type pair (``pair_style
    hybrid``); with ``granular``, also ``lammps_granular_serial``/``_mpi2``: by ``pair_style
    granular`` (the same physics, slower)."""
    from benchmarks import _lammps_peer as lp

    out = {}
    runs = [(1, "hybrid", "serial"), (2, "hybrid", "mpi2")]
    if granular:
        runs += [(1, "granular", "granular_serial"), (2, "granular", "granular_mpi2")]
    for ranks, contact, label in runs:
        timer = lp.Timer(state, pk, n_steps, skin, ranks=ranks, contact=contact)

        def timed(timer=timer):
            sec = timer()
            return sec, {"neighbor_builds": timer.last["neighbor_builds"],
                         "ranks": timer.last["procs"],
                         "cpu_s": (None if timer.last["cpu_use"] is None else
                                   timer.last["cpu_use"] * sec * timer.last["procs"])}

        timed.close = timer.close
        out[f"lammps_{label}{suffix}"] = timed
    return out


def _lammps_version():
    """The PyPI version of the ``lammps`` package next to the executable found, or None."""
    from benchmarks import _lammps_peer as lp

    info = lp.lammps_info()
    found = glob.glob(os.path.join(os.path.dirname(info["lmp"]), "..", "lammps-*.dist-info"))
    return os.path.basename(sorted(found)[-1])[len("lammps-"):-len(".dist-info")] if found \
        else None


def _lammps_check(state, pk, n_check, skin, engine_pos, log):
    """The ``results["lammps"]`` entry: LAMMPS's version and its trajectories after ``n_check``
    steps against the engine's positions ``engine_pos`` (serial, 2 ranks, and with
    ``pair_style granular``)."""
    from benchmarks import _lammps_peer as lp

    def dev(contact="hybrid", ranks=1):
        x, y, info = lp.lammps_trajectory(state, pk, n_check, skin=skin, ranks=ranks,
                                          contact=contact)
        return float(max(np.max(np.abs(x - engine_pos[0])),
                         np.max(np.abs(y - engine_pos[1])))), info

    info = lp.lammps_info()
    dev1, run_info = dev()
    dev2, _ = dev(ranks=2)
    dev_granular, _ = dev(contact="granular")
    log(f"dem_speed: LAMMPS {info['version']} trajectory vs engine after {n_check} steps: "
        f"{dev1:.2e} µm serial, {dev2:.2e} µm on 2 ranks, {dev_granular:.2e} µm with "
        "pair_style granular")
    return {
        "trajectory_max_deviation_um_vs_engine": dev1,
        "trajectory_max_deviation_um_vs_engine_2_ranks": dev2,
        "granular_trajectory_max_deviation_um_vs_engine": dev_granular,
        "min_bond_extension_um_start_end": run_info["min_bond_extension"],
        "version": info["version"], "pypi_version": _lammps_version(), "float": "float64",
        "note": "the lmp executable in a subprocess, timed by its own Loop time (start-up "
                "and input reading excluded). lammps_serial/_mpi2: contacts by pair_style "
                "hybrid of one gran/hooke per type pair (kn = k_pair Reff, gamman = dashpot "
                "/ meff, no friction); lammps_granular_*: by pair_style granular hooke + "
                "damping velocity, no tangential force (the same physics, slower). Both: "
                "bond_style harmonic (the bonds stay stretched, where it equals the "
                "engine's tension-only law), fix wall/harmonic, fix viscous, fix nve; "
                "neighbor skin = the engine's, neigh_modify delay 0 every 1 check yes; "
                "see benchmarks/_lammps_peer.py"}


def run(quick: bool = False) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from jaxseep import dem

    try:
        from benchmarks._common import log, machine, write_json
    except ImportError:  # run as a script
        from _common import log, machine, write_json
    from benchmarks import _lammps_peer as lp

    scene, params, state, pk, dt = cell_like_scene()
    n_steps = 200 if quick else 1000
    rounds = 3 if quick else 7
    results = {}
    # the transient right after construction (the packing relaxes: frequent list rebuilds)
    p_tr = jax.tree.map(lambda v: jnp.asarray(v, float), params.replace(dt=dt))
    s_tr, nb_tr = dem.initialize(scene, p_tr, state)
    tr = _timed_rounds({"transient": _jax_timed(
        _chunk_call(scene, p_tr, s_tr, nb_tr, n_steps),
        lambda o: {"neighbor_builds": int(o[1].builds) - int(nb_tr.builds),
                   "flags": int(o[3])})}, n_steps, 5)["transient"]
    results["float64_transient_after_construction"] = {
        "steps_per_s_scan": tr["steps_per_s_best"],
        "steps_per_s_scan_median": tr["steps_per_s_median"],
        "neighbor_builds": tr["neighbor_builds"], "flags": tr["flags"],
        "cpu_use_best_round": tr.get("cpu_use_best_round")}
    log("dem_speed: float64, transient after construction: "
        f"{tr['steps_per_s_best']:,.0f} steps/s, {tr['neighbor_builds']} builds")
    scene, state, pk = settled(scene, params, state, pk, dt, quick)
    params = dem.Params(**pk)
    results.update({"n_particles": state.n, "n_membrane": N_MEMBRANE,
                    "n_cytoplasm": N_CYTOPLASM, "steps_timed": n_steps, "dt_s": dt,
                    "plate_speed_um_per_s": pk["plate_speed"],
                    "neighbor_spec": repr(scene.neighbors),
                    "load_average_at_start": list(os.getloadavg())})

    # trajectory check: engine vs NumPy dense after 100 steps
    n_check = 50 if quick else 100
    ref = numpy_dense_steps(state, pk, n_check)
    out = dem.run(scene, params, state, n_check, chunk_steps=n_check)
    engine_pos = [np.asarray(a) for a in out.state.pos]
    dev = max(float(np.max(np.abs(a - b))) for a, b in zip(engine_pos, ref))
    results["trajectory_max_deviation_um_vs_numpy"] = dev
    log(f"dem_speed: engine vs NumPy after {n_check} steps: max |dx| = {dev:.2e} µm")

    # the contenders, each at the engine's default skin and at a tuned one
    default_skin = scene.neighbors.skin
    tuned_skin = 0.3  # µm: for this packing the rows barely grow with the skin (K 9 -> 9)
    results["skins_um"] = {"default": default_skin, "tuned": tuned_skin}
    skins = (("", default_skin, scene),
             ("_skin0.3", tuned_skin,
              scene.replace(neighbors=dem.NeighborSpec.for_state(state, skin=tuned_skin))))
    contenders = {}
    for suffix, skin, sc in skins:
        contenders.update(_engine_contenders(sc, state, params, n_steps, suffix,
                                             with_run=not suffix))

    jmd = jax_md_program(state, pk, n_steps, skin=default_skin)
    if jmd is None:
        results["jax_md"] = "not installed (optional: set JAX_MD_PATH to an unpacked jax-md)"
        log("dem_speed: JAX-MD not found, skipped")
    else:
        _, (R, V, nbrs), shift = jmd
        check = jax_md_program(state, pk, n_check, skin=default_skin)[0]
        Rc = np.asarray(check(R, V, nbrs)[0] + shift)
        dev_md = float(max(np.max(np.abs(Rc[:, a] - engine_pos[a])) for a in range(2)))
        dist = sorted(glob.glob(os.path.join(os.environ.get("JAX_MD_PATH", "."),
                                             "jax_md-*.dist-info")))
        results["jax_md"] = {"trajectory_max_deviation_um_vs_engine": dev_md,
                             "format": "OrderedSparse", "float": "float64",
                             "version": os.path.basename(dist[-1])[7:-10] if dist else "?",
                             "note": "jax_md.space + jax_md.partition only (cell-list "
                                     "neighbour list, dr_threshold = the engine's skin); "
                                     "forces as described in jax_md_program"}
        log(f"dem_speed: JAX-MD trajectory vs engine after {n_check} steps: {dev_md:.2e} µm")
        for suffix, skin, _ in skins:
            contenders.update(_jax_md_contenders(state, pk, n_steps, skin, suffix))

    if not lp.lammps_available():
        why = ("not found" if lp.lammps_info() is None
               else "found without the GRANULAR and MOLECULE packages")
        results["lammps"] = (f"{why} (optional: a venv with PyPI's lammps[mpi], named by "
                             "LAMMPS_VENV; see benchmarks/_lammps_peer.py)")
        log(f"dem_speed: LAMMPS {why}, skipped")
    else:
        try:
            results["lammps"] = _lammps_check(state, pk, n_check, default_skin, engine_pos, log)
        except (RuntimeError, OSError, subprocess.SubprocessError) as err:
            results["lammps"] = f"found, but a run failed (skipped): {err}"[:3000]
            log(f"dem_speed: LAMMPS failed, skipped: {err}")
        else:
            for suffix, skin, _ in skins:
                contenders.update(_lammps_contenders(state, pk, n_steps, skin, suffix,
                                                     granular=not suffix))

    try:
        results["timings"] = _timed_rounds(contenders, n_steps, rounds, log=log)
    finally:
        for fn in contenders.values():
            getattr(fn, "close", lambda: None)()
    results["timing_rounds"] = rounds
    results["load_average_after_timing"] = list(os.getloadavg())

    n_np = 5 if quick else 20
    t0 = time.perf_counter()
    numpy_dense_steps(state, pk, n_np)
    t_np = time.perf_counter() - t0
    results["numpy_dense"] = {"steps_per_s": n_np / t_np, "steps_timed": n_np}
    log(f"dem_speed: NumPy dense: {n_np / t_np:,.1f} steps/s")
    results["load_average_at_end"] = list(os.getloadavg())
    results["machine"] = machine()
    write_json("dem_speed", results, quick=quick)
    return results


if __name__ == "__main__":
    run(quick="--quick" in sys.argv)
