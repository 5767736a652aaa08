"""The paper's cell (SPEC §2, paper Section 3): initialisation by growth and division, and the
unconfined compression that measures ``ε*``.

Units: µm, s, nN (stiffnesses of laws (5), (15), (17) in nN/µm^2 = 1e3 N/m^2).

What the paper states is taken as stated: 155 membrane particles of radius ``Rm = 0.15`` on a
circle of radius 15, joined along the ring by the tensile law (5); 450 cytoplasm particles of
radius 0.2 placed at random inside; growth, division at twice the initial area (900 particles),
growth to ``Rp = 0.35``; adhesion of the membrane to the base (linear, 1e-11 N/µm = 1e-2 nN/µm,
cut-off 0.3 µm); a top plate descending at constant speed (0.025 µm/s); ``ε = l / D``.

What it does not state is chosen here, documented in :class:`CellConfig`, and configurable:

- **Dynamics: velocity Verlet with a global viscous drag and mass scaling** (the engine's
  ``"verlet"`` integrator, ``Scene.drag``). The paper's 1e-7 s step and 0.025 µm/s plate mean
  billions of steps; what matters for the result is only that the response is quasi-static, so
  the time scale is chosen for that: masses from a density of 2e-3 nN s^2/µm^3 (a fictitious
  inertia: quasi-static runs may scale masses freely, equilibria do not depend on them), the
  membrane's mass scaled up 10x (``membrane_mobility = 0.1``: ``State.mobile`` divides the
  acceleration, so it acts as a mass factor) so that the stiff ring and the soft cytoplasm
  have similar frequencies, and a drag of 1.5e-3 nN s/µm, about critical for the cell's
  slowest (squash) mode, so a disturbance dies out in about 1 s while high-frequency
  rattling is not over-damped (the paper's warning: too much damping stops motion from
  spreading and makes transient seepage more likely). The stable step is then about 0.024 s
  (:func:`stability_dt`); ``dt = 0.01 s``. The plate keeps the paper's speed, 0.025 µm/s:
  with a relaxation time estimated at about 1 s the plate moves some 0.025 µm (ε ~ 0.002) per
  relaxation time. An overdamped scheme (``drag dx/dt = F``) was tried first: the diffusive
  relaxation of the soft cytoplasm left a visible pressure gradient (loaded rim, unloaded
  centre, D = 18.8 µm) after 100 s of relaxation, at a stable step no larger than Verlet's.
  Quasi-staticity is not assumed but measured (``benchmarks/cell_convergence.py``: ``ε*``
  under ``dt/2`` and ``speed/2``).
- **Absolute kmm = 10 nN/µm^2 (1e4 N/m^2)**: the only absolute force scale the paper fixes is the
  adhesion; with this kmm the adhesion energy per length (about 1.4e-3 nN) is small against the
  ring tension (about 0.2 nN), so it flattens the base a little without spreading the cell.
- **Ring springs**: rest length ``bond_rest`` (centre to centre) shorter than ``2 Rm``, so that
  the ring is under tension at every size; at ``D = 16.3`` the centre spacing is about 0.324 µm
  and the tension is ``kmm Rm (0.324 - bond_rest) / 2``. This tension sets the internal pressure
  (Laplace, ``P = T / R``) that pushes cytoplasm into the membrane gaps, so ``bond_rest`` is the
  calibration knob of ``ε*`` (see ``benchmarks/cell_eps_star.py``).
- **Ring springs**, continued: ``bond_rest = 0.05 µm`` (tension about 0.21 nN at ``D``) was
  calibrated against the paper's table (0.1 µm: ε* too high at low ratios; 0 µm: the cell
  leaks at 0.0445 before compression).
- **Cytoplasm stiffness** ``k_cytoplasm = 0.245 nN/µm^2``: soft (the paper's nominal cytoplasm
  area is about 1.7 times the cell's, so the cytoplasm is heavily overlapped, mean overlap about
  0.14 µm); chosen with ``bond_rest`` so that the initialised cell has ``D = 16.3 ± 0.5``
  (measured 16.33-16.42 over the eight shipped seeds). Membrane-membrane contacts use
  ``k_membrane = kmm``; wall and plate ``k_wall = kmm``.
- **Growth**: every cytoplasm particle grows at the same rate, so all reach twice their initial
  area together and divide at once (each into two daughters of the parent's half area, placed
  along a random direction); the rate is slow against the packing's relaxation. Meanwhile the
  springs' rest length is lowered linearly from the initial spacing (0.61 µm) to ``bond_rest``,
  so the ring contracts slowly: a ring contracting at full tension sweeps the sparse cytoplasm
  out through its still wide gaps (tried: 39 of 68 particles of the small cell leaked).
- **Initialisation kmp**: ``init_kmp_ratio = 0.2``, above the paper's range, so that the
  initialisation never leaks.
- **The ratio kmp/kmm at initialisation**: the cell is initialised once per seed at
  ``init_kmp_ratio`` and shared by the compressions at every ratio, each of which starts by
  relaxing the cell at its own ``kmp`` with the plate touching (``relax_time``). A shared packing
  makes the comparison across ratios a paired one (the same random packing at every kmp), so the
  trend ``ε*(kmp)`` is not buried under packing noise; a cell that leaks during that relaxation is
  reported as seeped *before* compression. A cell initialised at its own ratio is available too:
  ``initialise_cell(seed, CellConfig(init_kmp_ratio=r))`` (on-disk cache). Measured
  (``benchmarks/cell_history.py``, seeds 0-3): the two choices give ensemble means of ``ε*``
  0.159 / 0.163 at 0.0445, 0.507 / 0.483 at 0.0593 and 0.616 / 0.622 at 0.0762 (shared / own),
  per-seed differences up to 0.065; none of the own-ratio cells leaked while initialised.

The layout of the state: membrane particles ``0 .. n_membrane - 1`` (counter-clockwise ring),
then ``2 n_cytoplasm`` cytoplasm slots, of which the second half is inactive until division
(static shapes: preallocate and activate with the alive mask).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time as _time
from pathlib import Path
from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.dem._cell_detect import seepage_test
from jaxseep.dem._driver import SimulationError, _grow, run
from jaxseep.dem._forces import plate_force
from jaxseep.dem._integrate import FLAG_OVERFLOW, initialize, step, step_batched
from jaxseep.dem._neighbors import NeighborSpec
from jaxseep.dem._neighbors import build as build_neighbors
from jaxseep.dem._scene import Params, make_scene
from jaxseep.dem._state import CYTOPLASM, MEMBRANE, make_state

__all__ = ["CellConfig", "Cell", "initialise_cell", "load_cell", "cell_params", "compress",
           "compress_ensemble", "Compression", "cell_scene", "contact_load", "PAPER_TABLE",
           "DEFAULT_SEEDS", "cache_dir", "eps_star_summary", "stability_dt",
           "CompressionStart", "compression_start", "compress_scan"]

#: The paper's table (SPEC §2): kmp/kmm -> ε*.
PAPER_TABLE = {0.0445: 0.22, 0.0593: 0.46, 0.0667: 0.49, 0.0711: 0.54, 0.0741: 0.57,
               0.0762: 0.63}

#: Seeds whose default cells ship as package data (``jaxseep/data``).
DEFAULT_SEEDS = tuple(range(8))

_FORMAT = 1
_FAR = 1.0e4  # µm: position of a boundary that is switched off


@dataclasses.dataclass(frozen=True)
class CellConfig:
    """The recipe of a cell (frozen, hashable; :meth:`digest` names it in caches).

    Stated by the paper (SPEC §2): ``n_membrane`` = 155, ``rm`` = 0.15 µm, ``ring_radius`` =
    15 µm, ``n_cytoplasm`` = 450 (before division), ``r_cytoplasm0`` = 0.2 µm, ``rp`` = 0.35 µm,
    ``adhesion_k`` = 1e-2 nN/µm, ``adhesion_cutoff`` = 0.3 µm, ``law``.

    Chosen here (module docstring): ``kmm`` [nN/µm^2]; ``init_kmp_ratio`` (kmp/kmm during the
    initialisation); ``k_cytoplasm``, ``k_membrane`` (None: = kmm), ``k_wall`` (None: = kmm)
    [nN/µm^2]; ``bond_rest`` [µm] (ring-spring rest length, centre to centre); ``density``
    [nN s^2/µm^3] (mass = density x area: a fictitious inertia for quasi-static runs);
    ``drag`` [nN s/µm] (global viscous damping ``-drag v`` of the Verlet integrator);
    ``membrane_mobility`` (``State.mobile`` of the membrane particles: their acceleration is
    divided by ``1 / membrane_mobility``, a mass scaling); ``dt`` [s]; ``growth_time`` [s] (time
    for the radii to grow from 0.2 to 0.35 µm, division included); ``relax_time`` [s] (free
    relaxation after growth); ``settle_time`` [s] (relaxation on the adhesive base).

    Changing any field changes :meth:`digest`, so cached cells are never reused for another
    recipe. ``CellConfig.small()`` is a reduced cell for tests.
    """

    n_membrane: int = 155
    rm: float = 0.15
    ring_radius: float = 15.0
    n_cytoplasm: int = 450
    r_cytoplasm0: float = 0.2
    rp: float = 0.35
    law: str = "linear"
    adhesion_k: float = 1e-2
    adhesion_cutoff: float = 0.3
    kmm: float = 10.0
    init_kmp_ratio: float = 0.2
    k_cytoplasm: float = 0.245
    k_membrane: Optional[float] = None
    k_wall: Optional[float] = None
    bond_rest: float = 0.05
    density: float = 2e-3
    drag: float = 1.5e-3
    membrane_mobility: float = 0.1
    dt: float = 0.01
    growth_time: float = 150.0
    relax_time: float = 40.0
    settle_time: float = 40.0

    def __post_init__(self):
        for name in ("n_membrane", "n_cytoplasm"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 3:
                raise ValueError(f"{name}: must be an integer >= 3, got {v!r}")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("n_membrane", "n_cytoplasm", "law") or v is None:
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{f.name}: must be positive and finite, got {v!r}")
        from jaxseep.contact import get_law

        get_law(self.law)  # ValueError naming the law
        if self.rp <= self.r_cytoplasm0:
            raise ValueError(f"rp: must exceed r_cytoplasm0 ({self.r_cytoplasm0}), got {self.rp}")
        if self.ring_radius <= 2 * (self.rm + self.r_cytoplasm0):
            raise ValueError(f"ring_radius: too small for the particles, got {self.ring_radius}")

    @classmethod
    def small(cls, **changes) -> "CellConfig":
        """A reduced cell for tests and quick looks: 60 membrane particles on a 5.8 µm circle
        and 68 -> 136 cytoplasm particles (the paper's ratios n_c / n_m^2 and R / n_m)."""
        base = dict(n_membrane=60, ring_radius=5.8, n_cytoplasm=68, growth_time=60.0,
                    relax_time=20.0, settle_time=20.0)
        base.update(changes)
        return cls(**base)

    def replace(self, **changes) -> "CellConfig":
        return dataclasses.replace(self, **changes)

    @property
    def n(self) -> int:
        """Particles in the state (membrane + preallocated cytoplasm slots)."""
        return self.n_membrane + 2 * self.n_cytoplasm

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        """SHA-256 of the recipe (and the cell format version): the cache key."""
        text = json.dumps({"format": _FORMAT, **self.as_dict()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def cell_params(config: CellConfig, kmp_ratio: Optional[float] = None, **changes) -> Params:
    """Engine :class:`~jaxseep.dem.Params` of a cell at ``kmp / kmm = kmp_ratio`` (default:
    ``config.init_kmp_ratio``), with the wall at ``y = 0``, adhesion, the plate and growth off;
    ``changes`` override fields."""
    ratio = config.init_kmp_ratio if kmp_ratio is None else float(kmp_ratio)
    if not (math.isfinite(ratio) and ratio > 0):
        raise ValueError(f"kmp_ratio: must be positive and finite, got {kmp_ratio!r}")
    kmm = float(config.kmm)
    p = Params(kmp=ratio * kmm, kmm=kmm,
               k_membrane=kmm if config.k_membrane is None else config.k_membrane,
               k_cytoplasm=config.k_cytoplasm,
               k_wall=kmm if config.k_wall is None else config.k_wall,
               drag=config.drag, density=config.density, wall_y=0.0, plate_y0=_FAR, plate_speed=0.0,
               adhesion_k=0.0, adhesion_cutoff=config.adhesion_cutoff, growth_rate=0.0,
               dt=config.dt)
    return p.replace(**changes)


def cell_scene(config: CellConfig, state, *, growth: bool):
    """The static scene of a cell: overdamped, ring bonds, bottom wall, top plate, adhesion;
    ``growth`` only during initialisation (a scene without growth reads pair radii from the
    neighbour table). The neighbour grid covers the initial ring with margins (wide enough for
    the flattened cell at ε = 0.7; particles outside it are clipped into the border cells, which
    stays exact)."""
    spec = NeighborSpec.for_state(state, capacity=24, cell_capacity=12)  # grown on overflow
    return make_scene(state, law=config.law, integrator="verlet", neighbors=spec, drag=True,
                      bonds=True, wall=True, plate=True, adhesion=True, growth=growth)


# ---------------------------------------------------------------------------------------------
# initialisation


@dataclasses.dataclass(frozen=True)
class Cell:
    """An initialised cell.

    - ``config``, ``seed``: its recipe; ``state``: the engine :class:`~jaxseep.dem.State`.
    - ``diameter`` [µm]: ``D``, the height of the cell (wall to top of the membrane), the length
      of ``ε = l / D``; ``width`` [µm]: its horizontal extent.
    - ``membrane_tension`` [nN]: mean force of the ring springs (law (5); > 0: tension);
      ``min_bond_force`` [nN]: the smallest (> 0: every spring in tension).
    - ``cytoplasm_pressure`` [nN/µm]: 2D virial pressure of the cytoplasm-cytoplasm contacts
      (> 0: compression); ``mean_cc_overlap`` [µm].
    - ``leaked``: number of cytoplasm centres outside the membrane polygon at the end (0 for a
      sound cell).
    - ``stages``: name -> ``(x, y, radius, alive)`` arrays: the paper's Fig. 10 stages.
    - ``steps``, ``wall_time_s``: cost of the initialisation (0 for a cell loaded from cache).
    """

    config: CellConfig
    seed: int
    state: object
    diameter: float
    width: float
    membrane_tension: float
    min_bond_force: float
    cytoplasm_pressure: float
    mean_cc_overlap: float
    leaked: int
    stages: dict
    steps: int = 0
    wall_time_s: float = 0.0

    @property
    def n_membrane(self) -> int:
        return self.config.n_membrane

    @property
    def n_cytoplasm(self) -> int:
        return int(np.sum(np.asarray(self.state.alive)[self.config.n_membrane:]))

    def summary(self) -> dict:
        return {"seed": self.seed, "diameter": self.diameter, "width": self.width,
                "n_membrane": self.n_membrane, "n_cytoplasm": self.n_cytoplasm,
                "membrane_tension": self.membrane_tension,
                "min_bond_force": self.min_bond_force,
                "cytoplasm_pressure": self.cytoplasm_pressure,
                "mean_cc_overlap": self.mean_cc_overlap, "leaked": self.leaked}


def _place(config: CellConfig, seed: int):
    """Membrane ring and random, non-overlapping cytoplasm placement (numpy RNG, seeded)."""
    rng = np.random.default_rng(np.random.SeedSequence([20261212, int(seed)]))
    nm, nc = config.n_membrane, config.n_cytoplasm
    R, rm, r0 = config.ring_radius, config.rm, config.r_cytoplasm0
    cy = R + rm  # the ring's bottom touches the wall y = 0
    theta = 2.0 * np.pi * np.arange(nm) / nm
    mx, my = R * np.cos(theta), cy + R * np.sin(theta)
    r_in = R - rm - r0 - 0.05
    px = np.empty(nc)
    py = np.empty(nc)
    k = 0
    tries = 0
    while k < nc:
        tries += 1
        if tries > 200 * nc:
            raise ValueError("initialise_cell: could not place the cytoplasm particles without "
                             "overlap; lower n_cytoplasm or raise ring_radius")
        rho = r_in * math.sqrt(rng.random())
        phi = 2.0 * math.pi * rng.random()
        x, y = rho * math.cos(phi), cy + rho * math.sin(phi)
        if k and np.min((px[:k] - x) ** 2 + (py[:k] - y) ** 2) < (2.0 * r0 + 0.02) ** 2:
            continue
        px[k], py[k] = x, y
        k += 1
    division_angle = 2.0 * np.pi * rng.random(nc)
    return (mx, my), (px, py), division_angle


def _initial_state(config: CellConfig, seed: int):
    (mx, my), (px, py), angle = _place(config, seed)
    nm, nc = config.n_membrane, config.n_cytoplasm
    x = np.concatenate([mx, px, px])  # daughters parked on their parents until division
    y = np.concatenate([my, py, py])
    r1 = config.r_cytoplasm0 * math.sqrt(2.0)
    radius = np.concatenate([np.full(nm, config.rm), np.full(2 * nc, config.r_cytoplasm0)])
    target = np.concatenate([np.full(nm, config.rm), np.full(2 * nc, r1)])
    ptype = np.concatenate([np.full(nm, MEMBRANE), np.full(2 * nc, CYTOPLASM)])
    alive = np.concatenate([np.ones(nm + nc, bool), np.zeros(nc, bool)])
    ring = np.arange(nm)
    partners = np.stack([(ring - 1) % nm, (ring + 1) % nm], axis=1)
    mob = np.concatenate([np.full(nm, config.membrane_mobility), np.ones(2 * nc)])
    state = make_state((jnp.asarray(x), jnp.asarray(y)), radius, ptype, radius_target=target,
                       alive=alive, bond_partner=partners, mobile=(mob, mob),
                       bond_rest=np.full((nm, 2), config.bond_rest))
    return state, angle


def _divide(config: CellConfig, state, angle):
    """Every grown cytoplasm particle splits into two of half its area (radius r0), placed at
    ``±r0/2`` along its division direction; the daughters are the preallocated slots."""
    nm, nc = config.n_membrane, config.n_cytoplasm
    r0 = config.r_cytoplasm0
    x, y = (np.array(p) for p in state.pos)
    par = slice(nm, nm + nc)
    dau = slice(nm + nc, nm + 2 * nc)
    ux, uy = 0.5 * r0 * np.cos(angle), 0.5 * r0 * np.sin(angle)
    px, py = x[par].copy(), y[par].copy()
    x[par], y[par] = px + ux, py + uy
    x[dau], y[dau] = px - ux, py - uy
    radius = np.array(state.radius)
    radius[nm:] = r0
    target = np.array(state.radius_target)
    target[nm:] = config.rp
    alive = np.array(state.alive)
    alive[dau] = True
    zeros = tuple(jnp.zeros_like(p) for p in state.pos)
    return state.replace(pos=(jnp.asarray(x), jnp.asarray(y)), radius=jnp.asarray(radius),
                         radius_target=jnp.asarray(target), alive=jnp.asarray(alive),
                         vel=zeros, force=zeros)


def stability_dt(config: CellConfig, params, state, *, near: float = 0.1) -> float:
    """Largest stable overdamped time step [s] of a cell state (numpy, concrete values).

    Velocity Verlet with a global drag: Gershgorin bound ``omega^2 <= max_i 2 sum_j k_ij / m_i``
    on ``M^-1 K``, ``dt_c = 2/omega (sqrt(1 + z^2) - z)`` with ``z`` the damping ratio; row ``i``
    of the stiffness matrix ``K``
    sums to at most ``2 sum_j k_ij`` over its contacts closer than ``near (r_i + r_j)`` to
    touching (linear tangent ``k Reff``; Hertzian at the current overlap), its ring springs
    (``kmm Rm / 2`` per unit change of length, law (5)) and, for membrane particles, the wall
    and the plate (cytoplasm reaches them only after seeping); explicit Euler is
    Unlike :func:`jaxseep.dem.critical_dt` it accounts for the mass scaling of the membrane
    (``State.mobile`` = 1/s scales the acceleration of a particle like a mass s times larger).
    """
    from scipy.spatial import cKDTree

    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    t = np.asarray(state.ptype)
    alive = np.flatnonzero(np.asarray(state.alive))
    pts = np.stack([x[alive], y[alive]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[alive])) * (1 + near),
                                     output_type="ndarray")
    i, j = alive[pairs[:, 0]], alive[pairs[:, 1]]
    gap = np.hypot(x[j] - x[i], y[j] - y[i]) - (r[i] + r[j])
    on = gap < near * (r[i] + r[j])
    i, j, gap = i[on], j[on], gap[on]
    kind = t[i] + t[j]
    k = np.where(kind == 1, float(params.kmp),
                 np.where(kind == 0, float(params.k_membrane), float(params.k_cytoplasm)))
    reff = r[i] * r[j] / (r[i] + r[j])
    if config.law in ("hertz", "hertzian"):
        a = np.maximum(-gap, 0.1 * reff)
        kt = 1.5 * k * np.sqrt(reff) * np.sqrt(a)
    else:
        kt = k * reff
    row = np.zeros(len(r))
    np.add.at(row, i, kt)
    np.add.at(row, j, kt)
    nm = config.n_membrane
    row[:nm] += 2 * 0.5 * float(params.kmm) * r[:nm]
    row[:nm] += 2 * float(params.k_wall) * r[:nm]  # wall and plate touch the membrane only
    mob = np.asarray(state.mobile[0])
    m = float(params.density) * np.pi * r * r / mob  # mass scaling: mobility 1/s -> mass s m
    omega = math.sqrt(np.max((2.0 * row / m)[alive]))
    zeta = np.max((float(params.drag) / m)[alive]) / (2.0 * omega)
    return float(2.0 / omega * (math.sqrt(1.0 + zeta * zeta) - zeta))


def _snapshot(state):
    return tuple(np.asarray(a) for a in (state.pos[0], state.pos[1], state.radius, state.alive))


def _measure(config: CellConfig, state) -> dict:
    """Geometry and stress signs of a cell state (numpy; see :class:`Cell`)."""
    from scipy.spatial import cKDTree

    nm = config.n_membrane
    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    alive = np.asarray(state.alive)
    mx, my = x[:nm], y[:nm]
    height = float(np.max(my + r[:nm]))  # wall at y = 0
    width = float(np.max(mx + r[:nm]) - np.min(mx - r[:nm]))
    d = np.hypot(np.roll(mx, -1) - mx, np.roll(my, -1) - my)
    a_mm = 0.5 * (d - config.bond_rest)
    bond = config.kmm * 0.5 * (r[:nm] + np.roll(r[:nm], -1)) * np.maximum(a_mm, 0.0)
    cyt = np.flatnonzero(alive & (np.arange(len(r)) >= nm))
    pts = np.stack([x[cyt], y[cyt]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[cyt])), output_type="ndarray")
    i, j = cyt[pairs[:, 0]], cyt[pairs[:, 1]]
    dist = np.hypot(x[j] - x[i], y[j] - y[i])
    overlap = r[i] + r[j] - dist
    on = overlap > 0
    reff = r[i] * r[j] / (r[i] + r[j])
    n_law = {"linear": 1.0, "hertz": 1.5, "hertzian": 1.5}.get(config.law, 1.0)
    f = config.k_cytoplasm * reff ** (2.0 - n_law) * np.where(on, overlap, 0.0) ** n_law
    area = 0.5 * abs(np.dot(mx, np.roll(my, -1)) - np.dot(my, np.roll(mx, -1)))
    pressure = float(np.sum(f * dist) / (2.0 * area))
    test = seepage_test(state, nm)
    return {"diameter": height, "width": width, "membrane_tension": float(np.mean(bond)),
            "min_bond_force": float(np.min(bond)), "cytoplasm_pressure": pressure,
            "mean_cc_overlap": float(np.mean(overlap[on])) if on.any() else 0.0,
            "leaked": int(test.n_outside)}


def _advance(scene, params, state, seconds, chunk, progress=None, label=""):
    n = int(math.ceil(seconds / float(params.dt) / chunk)) * chunk
    res = run(scene, params, state, n, chunk_steps=chunk, check_dt=False,
              progress=(lambda s, t: progress(label, s, t)) if progress else None)
    return res.scene, res.state, res.steps


def initialise_cell(seed: int = 0, config: Optional[CellConfig] = None, *,
                    progress: Optional[Callable[[str, int, int], None]] = None) -> Cell:
    """Initialise a cell from ``seed`` by the paper's protocol (SPEC §2), no cache involved.

    1. The ring and the random placement (:func:`numpy.random.default_rng` seeded by ``seed``).
    2. Growth of the cytoplasm radii at a constant rate to ``sqrt(2) r0`` (twice the area) while
       the ring springs' rest length is lowered from the initial spacing towards ``bond_rest``,
       so the ring contracts slowly; 3. division of every particle into two of radius
       ``r0`` (activating the preallocated slots); 4. growth to ``rp``; 5. free relaxation;
       6. the cell is set on the wall ``y = 0`` (a rigid translation until the lowest membrane
       particle touches it) and relaxes under the membrane adhesion (linear attraction
       ``adhesion_k``, cut-off ``adhesion_cutoff``), which flattens its base (with the defaults
       a little: for seed 0, 4 membrane particles touch the wall over about 1 µm and 14 lie
       within the cut-off).

    Deterministic: the same ``seed`` and ``config`` give the same cell bit for bit on the same
    machine and software. ``progress(stage, steps_done, steps_total)`` is called between chunks.
    See :func:`load_cell` for the cached version.
    """
    config = CellConfig() if config is None else config
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: must be a non-negative integer, got {seed!r}")
    t0 = _time.perf_counter()
    state, angle = _initial_state(config, int(seed))
    stages = {"placed": _snapshot(state)}
    scene = cell_scene(config, state.replace(radius_target=jnp.maximum(
        state.radius_target, config.rp)), growth=True)
    dr_total = (config.r_cytoplasm0 * math.sqrt(2.0) - config.r_cytoplasm0) + (
        config.rp - config.r_cytoplasm0)
    rate = dr_total / config.growth_time
    params = cell_params(config, growth_rate=rate)
    dt_c = stability_dt(config, params, state.replace(radius=state.radius_target))
    if not config.dt < dt_c:
        raise ValueError(f"dt: {config.dt} s exceeds the overdamped stability limit {dt_c:.4g} s"
                         " of this cell; lower dt or raise drag")
    chunk = 500
    steps = 0
    nm = config.n_membrane
    s0 = 2.0 * config.ring_radius * math.sin(math.pi / nm)  # initial centre spacing
    t_grow1 = (config.r_cytoplasm0 * (math.sqrt(2.0) - 1.0)) / rate
    t_grow2 = (config.rp - config.r_cytoplasm0) / rate
    t_ramp = config.growth_time  # the rest length reaches bond_rest when growth ends
    dt = float(params.dt)

    def ramped(state, t_end, label):
        """Advance to time ``t_end`` in chunks, lowering the ring springs' rest length linearly
        from the initial spacing to ``bond_rest`` over the growth (a slow contraction of the
        ring, so that it does not sweep sparse cytoplasm through its still wide gaps)."""
        nonlocal scene, steps
        n_total = int(math.ceil((t_end - float(state.time)) / dt / chunk))
        for k in range(n_total):
            t = float(state.time)
            rest = max(config.bond_rest, s0 - (s0 - config.bond_rest) * t / t_ramp)
            state = state.replace(bond_rest=jnp.full_like(state.bond_rest, rest))
            res = run(scene, params, state, chunk, chunk_steps=chunk, check_dt=False)
            scene, state = res.scene, res.state
            steps += res.steps
            if progress:
                progress(label, k + 1, n_total)
        return state

    state = ramped(state, t_grow1, "growth")
    r_c = np.asarray(state.radius)[nm:nm + config.n_cytoplasm]
    if not np.allclose(r_c, config.r_cytoplasm0 * math.sqrt(2.0)):
        raise SimulationError("initialise_cell: growth did not reach the division size")
    stages["grown"] = _snapshot(state)
    state = _divide(config, state, angle)
    stages["divided"] = _snapshot(state)
    state = ramped(state, float(state.time) + t_grow2, "growth after division")
    state = state.replace(bond_rest=jnp.full_like(state.bond_rest, config.bond_rest))
    scene, state, n = _advance(scene, params, state, config.relax_time, chunk, progress,
                               "relaxation")
    steps += n
    stages["fully grown"] = _snapshot(state)
    # set the cell on the base, then let the membrane adhere
    x, y = state.pos
    lift = float(jnp.min(y[:nm] - state.radius[:nm]))
    state = state.replace(pos=(x, y - lift))
    params = params.replace(adhesion_k=config.adhesion_k, growth_rate=0.0)
    scene, state, n = _advance(scene, params, state, config.settle_time, chunk, progress,
                               "adhesion")
    steps += n
    stages["initialised"] = _snapshot(state)
    state = state.replace(time=jnp.zeros_like(state.time), step=jnp.zeros_like(state.step))
    m = _measure(config, state)
    return Cell(config=config, seed=int(seed), state=state, stages=stages, steps=steps,
                wall_time_s=_time.perf_counter() - t0, **m)


# ---------------------------------------------------------------------------------------------
# cache


def cache_dir() -> Path:
    """On-disk cache of initialised cells: ``$JAXSEEP_CACHE`` or ``~/.cache/jaxseep``."""
    root = os.environ.get("JAXSEEP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "jaxseep"


def _data_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "data"


def _cache_name(config: CellConfig, seed: int) -> str:
    return f"cell-{config.digest()[:16]}-seed{int(seed)}.npz"


def load_cell(seed: int = 0, config: Optional[CellConfig] = None, *, cache: bool = True,
              progress=None) -> Cell:
    """The initialised cell of ``seed`` and ``config``: from the package data (default cells,
    :data:`DEFAULT_SEEDS`), else from the on-disk cache (:func:`cache_dir`), else computed by
    :func:`initialise_cell` and written to the on-disk cache (``cache=False``: no cache)."""
    from jaxseep.dem import io

    config = CellConfig() if config is None else config
    if cache:
        name = _cache_name(config, seed)
        for folder in (_data_dir(), cache_dir() / "cells"):
            path = folder / name
            if path.exists():
                return io.load_cell(path, config=config, seed=seed)
    cell = initialise_cell(seed, config, progress=progress)
    if cache:
        folder = cache_dir() / "cells"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            io.save_cell(folder / _cache_name(config, seed), cell)
        except OSError:
            pass  # a read-only home: the cell is still returned
    return cell


# ---------------------------------------------------------------------------------------------
# compression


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
      of the compression (host copies; for :func:`jaxseep.dem.io.write_xyz_frames`).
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
                "eps_end": float(self.eps[-1]) if len(self.eps) else 0.0}


def _tree_where(c, a, b):
    """Leafwise select; ``c`` (scalar, or one value per batch member) broadcasts over the
    trailing axes of each leaf."""

    def pick(u, v):
        cc = jnp.reshape(c, jnp.shape(c) + (1,) * (jnp.ndim(u) - jnp.ndim(c)))
        return jnp.where(cc, u, v)

    return jax.tree.map(pick, a, b)


def _step_each(scene, params, state, nbrs):
    """:func:`~jaxseep.dem.step_batched` with the neighbour lists updated member by member:
    when any member's table is stale, a ``lax.map`` over the members rebuilds the stale ones
    only (a real ``cond`` per member, not vmapped), so each member rebuilds exactly when it
    would alone (the same tables as the single-member run) and each table costs one
    single-member build, where ``step_batched`` rebuilds every member's table, vmapped, when
    any needs one (measured: ``benchmarks/dem_ensemble.py``)."""
    from jaxseep.dem import _integrate as _I
    from jaxseep.dem import _neighbors as _N

    spec = scene.neighbors
    moved, vel = jax.vmap(lambda p, s: _I._advance(scene, p, s))(params, state)
    if spec is not None:
        stale = jax.vmap(lambda nb, s: _N.is_stale(spec, nb, s))(nbrs, moved)

        def one(args):
            nb, s, st = args
            return jax.lax.cond(st, lambda: _N.rebuild(spec, nb, s), lambda: nb)

        nbrs = jax.lax.cond(jnp.any(stale), lambda: jax.lax.map(one, (nbrs, moved, stale)),
                            lambda: nbrs)
    new, flags = jax.vmap(lambda p, s, m, v, nb: _I._complete(scene, p, s, m, v, nb))(
        params, state, moved, vel, nbrs)
    return new, nbrs, flags


def _compress_chunk(scene, n_membrane, n_intervals, check_every, params, state, nbrs, done,
                    interval0, limit, batched=False):
    """``n_intervals`` intervals of ``check_every`` steps; after each, the exact seepage test
    and the plate force are recorded. A member stops (its state frozen) at the first seepage
    or when its interval count reaches ``limit``.

    ``batched``: every leaf has a leading ensemble axis; the members advance together, their
    neighbour lists rebuilt member by member, only the stale ones (:func:`_step_each`);
    ``batched="shared_rebuild"``: with :func:`~jaxseep.dem.step_batched` instead (every
    member's table rebuilt when any member's is stale). A ``vmap`` of the single-member chunk
    turns the rebuild ``cond`` into a select that builds every member's table at every step
    (measured: ``benchmarks/dem_ensemble.py``)."""
    if batched:
        advance = step_batched if batched == "shared_rebuild" else _step_each
        test_fn = jax.vmap(lambda s: seepage_test(s, n_membrane))
        force_fn = jax.vmap(lambda p, s: -jnp.sum(plate_force(scene, p, s)))
        zero_flags = jnp.zeros(jnp.shape(done), jnp.int32)
    else:
        advance = step
        test_fn = lambda s: seepage_test(s, n_membrane)  # noqa: E731
        force_fn = lambda p, s: -jnp.sum(plate_force(scene, p, s))  # noqa: E731
        zero_flags = jnp.zeros((), jnp.int32)

    def interval(carry, _):
        state, nbrs, done, flags, count = carry

        def inner(c, _):
            s, nb, fl = c
            s, nb, f = advance(scene, params, s, nb)
            return (s, nb, fl | f), None

        (s2, nb2, fl), _ = jax.lax.scan(inner, (state, nbrs, zero_flags), None,
                                        length=check_every)
        test = test_fn(s2)
        pf = force_fn(params, s2)
        frozen = done | (flags != 0)
        state = _tree_where(frozen, state, s2)
        nbrs = _tree_where(frozen, nbrs, nb2)
        flags = flags | jnp.where(frozen, 0, fl)
        count = count + jnp.where(frozen, 0, 1)
        done = done | (~frozen & (test.seeped | (count >= limit)))
        rec = (s2.time, pf, test.seeped & ~frozen, test.particle, test.gap, test.distance,
               ~frozen)
        return (state, nbrs, done, flags, count), rec

    carry = (state, nbrs, done, zero_flags, interval0)
    (state, nbrs, done, flags, count), rec = jax.lax.scan(interval, carry, None,
                                                          length=n_intervals)
    if batched:  # records with the member axis first, as a vmap of the chunk gives them
        rec = tuple(jnp.moveaxis(r, 0, 1) for r in rec)
    return state, nbrs, done, flags, count, rec


_CHUNKS = {}


def _chunk_fn(scene, n_membrane, n_intervals, check_every, batched):
    """The compiled chunk (cached); ``batched``: over a leading ensemble axis (see
    :func:`_compress_chunk`)."""
    key = (scene, n_membrane, n_intervals, check_every, batched)
    fn = _CHUNKS.get(key)
    if fn is None:
        def f(params, state, nbrs, done, interval0, limit):
            return _compress_chunk(scene, n_membrane, n_intervals, check_every, params, state,
                                   nbrs, done, interval0, limit, batched=batched)

        fn = jax.jit(f)
        _CHUNKS[key] = fn
    return fn


def contact_load(cell_or_state, params=None, config: Optional[CellConfig] = None, law=None):
    """Per particle, the sum of the magnitudes of its particle contact forces [nN] (numpy;
    laws (15)/(17), ``law`` defaulting to the config's): the paper's Fig. 11 colour ("net contact
    force on each particle", darker for higher forces). At equilibrium the vector sum is about
    zero, so the load carried, not the resultant, is what shows the stress pattern."""
    from scipy.spatial import cKDTree

    from jaxseep.contact import get_law

    state = getattr(cell_or_state, "state", cell_or_state)
    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    t = np.asarray(state.ptype)
    alive = np.flatnonzero(np.asarray(state.alive))
    cfg = config or getattr(cell_or_state, "config", None)
    if params is None:
        params = cell_params(cfg)
    law = get_law(law if law is not None else (cfg.law if cfg is not None else "linear"))
    pts = np.stack([x[alive], y[alive]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[alive])), output_type="ndarray")
    i, j = alive[pairs[:, 0]], alive[pairs[:, 1]]
    dist = np.hypot(x[j] - x[i], y[j] - y[i])
    overlap = r[i] + r[j] - dist
    kind = t[i] + t[j]
    k = np.where(kind == 1, float(params.kmp),
                 np.where(kind == 0, float(params.k_membrane), float(params.k_cytoplasm)))
    reff = r[i] * r[j] / (r[i] + r[j])
    f = np.asarray(law.force(k, reff, np.maximum(overlap, 0.0)))
    load = np.zeros(len(r))
    np.add.at(load, i, f)
    np.add.at(load, j, f)
    return load


def _prepare(cell, kmp_ratio, law, dt):
    """The compression's scene, params and relaxed start state for one cell."""
    config = cell.config
    if law is not None and law != config.law:
        config = config.replace(law=law)
    params = cell_params(config, kmp_ratio, adhesion_k=config.adhesion_k)
    if dt is not None:
        params = params.replace(dt=float(dt))
    state = cell.state
    scene = cell_scene(config, state, growth=False)
    dt_c = stability_dt(config, params, state)
    if not float(params.dt) < dt_c:
        raise ValueError(f"dt: {float(params.dt)} s exceeds the overdamped stability limit "
                         f"{dt_c:.4g} s; lower dt or raise drag")
    nm = config.n_membrane
    top = float(jnp.max(state.pos[1][:nm] + state.radius[:nm]))
    params = params.replace(plate_y0=top, plate_speed=0.0)
    return config, scene, params, state


def _run_chunks(scene, nm, params, state, nbrs, limit, n_int, check_every, batched, progress,
                label, total_intervals, on_chunk=None, start=None, max_chunks=None):
    """Python loop over compiled chunks until every member is done; neighbour-list overflow
    reruns a chunk with larger capacities. Returns the final carry and the stacked record."""
    if start is None:
        shape = np.shape(np.asarray(params.dt)) if batched else ()
        done = jnp.zeros(shape, bool)
        count = jnp.zeros(shape, jnp.int32)
        records = []
    else:
        done, count, records = start
    chunks = 0
    while not bool(np.all(np.asarray(done))):
        if max_chunks is not None and chunks >= max_chunks:
            break
        chunks += 1
        while True:
            fn = _chunk_fn(scene, nm, n_int, check_every, batched)
            out = fn(params, state, nbrs, done, count, limit)
            flags = int(np.bitwise_or.reduce(np.atleast_1d(np.asarray(out[3]))))
            if not flags & FLAG_OVERFLOW:
                break
            scene = _grow(scene, out[1])
            builder = (jax.vmap(lambda s: build_neighbors(scene.neighbors, s)) if batched
                       else (lambda s: build_neighbors(scene.neighbors, s)))
            nbrs = builder(state)
        if flags:
            from jaxseep.dem._integrate import describe_flags

            raise SimulationError(f"cell compression unstable ({describe_flags(flags)}); "
                                  f"reduce dt (now {float(np.max(np.asarray(params.dt)))} s)")
        state, nbrs, done, _, count, rec = out
        records.append(jax.tree.map(np.asarray, rec))
        if progress is not None:
            progress(label, int(np.min(np.asarray(count))), total_intervals)
        if on_chunk is not None:
            on_chunk(scene, state, nbrs, done, count, records)
    return scene, state, nbrs, done, count, records


def compress(cell: "Cell", kmp_ratio: Optional[float] = None, *, law: Optional[str] = None,
             plate_speed: float = 0.025, dt: Optional[float] = None, eps_max: float = 0.7,
             relax_time: float = 30.0, check_every: int = 25, chunk_intervals: int = 80,
             progress: Optional[Callable[[str, int, int], None]] = None,
             checkpoint: Optional[str] = None, resume: bool = False,
             max_chunks: Optional[int] = None, trajectory: bool = False) -> Compression:
    """Unconfined compression of ``cell`` at ``kmp / kmm = kmp_ratio`` (SPEC §2).

    The cell first relaxes for ``relax_time`` [s] at this kmp with the plate resting on its top
    (a cell that leaks then, or leaked in its initialisation, is reported as
    ``"seeped_before_compression"``); then the plate descends at ``plate_speed`` [µm/s] and the
    exact seepage test (:func:`jaxseep.dem.seepage_test`) and the plate force run every
    ``check_every`` steps inside the scan, until the first seepage or ``ε = eps_max``.
    ``ε = l / D`` with ``l`` the plate travel and ``D`` the cell's height.

    ``dt`` [s] defaults to the cell's; ``law`` to the cell's (``"linear"`` (15), ``"hertz"``
    (17)). ``progress(stage, done, total)`` is called between compiled chunks of
    ``chunk_intervals * check_every`` steps. ``checkpoint``: a path where the run's state is saved
    after every chunk (:mod:`jaxseep.dem.io`); with ``resume=True`` a run restarts from it and
    gives the same result, bit for bit, as an uninterrupted run. ``max_chunks``: stop the
    compression after this many chunks (status ``"incomplete"``; e.g. a run cut to a time budget,
    to be resumed from its checkpoint). ``trajectory``: keep the state after every chunk
    (``Compression.frames``).
    """
    from jaxseep.dem import io

    t0 = _time.perf_counter()
    if not (math.isfinite(plate_speed) and plate_speed > 0):
        raise ValueError(f"plate_speed: must be positive and finite, got {plate_speed!r}")
    if not (0 < eps_max < 1):
        raise ValueError(f"eps_max: must lie in (0, 1), got {eps_max!r}")
    if not (isinstance(check_every, (int, np.integer)) and check_every >= 1):
        raise ValueError(f"check_every: must be a positive integer, got {check_every!r}")
    config, scene, params, state = _prepare(cell, kmp_ratio, law, dt)
    nm = config.n_membrane
    D = float(cell.diameter)
    ratio = float(params.kmp) / float(params.kmm)
    meta = {"config": config.digest(), "seed": cell.seed, "kmp_ratio": ratio,
            "plate_speed": plate_speed, "dt": float(params.dt), "eps_max": eps_max,
            "relax_time": relax_time, "check_every": check_every,
            "chunk_intervals": chunk_intervals, "law": config.law}
    steps_per_interval = check_every
    common = dict(kmp=float(params.kmp), kmm=float(params.kmm), kmp_ratio=ratio, diameter=D,
                  plate_speed=plate_speed, dt=float(params.dt), seed=cell.seed,
                  n_membrane=nm, n_cytoplasm=cell.n_cytoplasm)

    frames = []

    def finish(status, eps_star, part, gap, t_seep, dist, rec_eps, rec_f, rec_t, st, pr, sc,
               nb, steps):
        return Compression(status=status, eps_star=eps_star, seeped_particle=part, gap=gap,
                           seep_time_s=t_seep, seep_distance=dist, eps=rec_eps,
                           plate_force=rec_f, time=rec_t, state=st, params=pr, scene=sc,
                           nbrs=nb, steps=steps, wall_time_s=_time.perf_counter() - t0,
                           frames=tuple(frames), **common)

    empty = np.zeros(0)
    if cell.leaked:
        t = seepage_test(state, nm)
        return finish("seeped_before_compression", None, int(t.particle), int(t.gap), None,
                      float(t.distance), empty, empty, empty, state, params, scene, None, 0)

    resumed = None
    if checkpoint is not None and resume and Path(checkpoint).exists():
        resumed = io.load_checkpoint(checkpoint, meta=meta, like_state=state, scene=scene)

    if resumed is None:
        # 1. relaxation at this kmp, plate at rest on the top
        state0, nbrs = initialize(scene, params, state)
        n_relax = max(1, int(math.ceil(relax_time / float(params.dt) / check_every)))
        scene, state, nbrs, done, count, rec = _run_chunks(
            scene, nm, params, state0, nbrs, jnp.asarray(n_relax, jnp.int32),
            chunk_intervals, check_every, False, progress, "relaxation", n_relax)
        relax_steps = int(np.asarray(count)) * check_every
        seeped = np.concatenate([r[2] for r in rec])
        if seeped.any():
            k = int(np.argmax(seeped))
            part = int(np.concatenate([r[3] for r in rec])[k])
            gap = int(np.concatenate([r[4] for r in rec])[k])
            dist = float(np.concatenate([r[5] for r in rec])[k])
            return finish("seeped_before_compression", None, part, gap, None, dist, empty,
                          empty, empty, state, params, scene, nbrs, relax_steps)
        # 2. compression: plate from the top at constant speed, time from 0
        state = state.replace(time=jnp.zeros_like(state.time))
        params = params.replace(plate_speed=float(plate_speed))
        nbrs = build_neighbors(scene.neighbors, state)
        start = None
    else:
        scene, state, nbrs, params, start, relax_steps = resumed
    n_total = int(math.ceil(eps_max * D / (plate_speed * float(params.dt) * check_every)))

    def save(sc, st, nb, dn, ct, recs):
        if trajectory:
            frames.append(jax.tree.map(np.asarray, st))
        if checkpoint is not None:
            io.save_checkpoint(checkpoint, meta=meta, scene=sc, state=st, nbrs=nb,
                               params=params, done=dn, count=ct, records=recs,
                               relax_steps=relax_steps)

    scene, state, nbrs, done, count, records = _run_chunks(
        scene, nm, params, state, nbrs, jnp.asarray(n_total, jnp.int32), chunk_intervals,
        check_every, False, progress, "compression", n_total, on_chunk=save, start=start,
        max_chunks=max_chunks)
    cat = [np.concatenate([r[k] for r in records]) for k in range(7)]
    valid = cat[6]
    t_rec, f_rec, seeped = cat[0][valid], cat[1][valid], cat[2][valid]
    eps_rec = plate_speed * t_rec / D
    steps = relax_steps + int(np.asarray(count)) * steps_per_interval
    if seeped.any():
        k = int(np.argmax(seeped))
        return finish("seeped", float(eps_rec[k]), int(cat[3][valid][k]),
                      int(cat[4][valid][k]), float(t_rec[k]), float(cat[5][valid][k]),
                      eps_rec, f_rec, t_rec, state, params, scene, nbrs, steps)
    status = "held" if bool(np.asarray(done)) else "incomplete"
    return finish(status, None, None, None, None, None, eps_rec, f_rec, t_rec, state, params,
                  scene, nbrs, steps)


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


def compression_start(cell: "Cell", kmp_ratio: Optional[float] = None, *,
                      law: Optional[str] = None, plate_speed: float = 0.025,
                      dt: Optional[float] = None, eps_max: float = 0.7, relax_time: float = 30.0,
                      check_every: int = 25, chunk_intervals: int = 80) -> CompressionStart:
    """Everything :func:`compress` does before the plate moves (the relaxation at this kmp), for
    callers that run the compression scan themselves (:func:`compress_scan`: gradients through
    the compression, custom ensembles). Same arguments and defaults as :func:`compress`."""
    config, scene, params, state = _prepare(cell, kmp_ratio, law, dt)
    nm = config.n_membrane
    seeped_before = bool(cell.leaked)
    nbrs = None
    if not seeped_before:
        state0, nbrs = initialize(scene, params, state)
        n_relax = max(1, int(math.ceil(relax_time / float(params.dt) / check_every)))
        scene, state, nbrs, done, count, rec = _run_chunks(
            scene, nm, params, state0, nbrs, jnp.asarray(n_relax, jnp.int32),
            chunk_intervals, check_every, False, None, "relaxation", n_relax)
        seeped_before = bool(np.concatenate([r[2] for r in rec]).any())
        state = state.replace(time=jnp.zeros_like(state.time))
        nbrs = build_neighbors(scene.neighbors, state)
    params = params.replace(plate_speed=float(plate_speed))
    D = float(cell.diameter)
    n_int = int(math.ceil(eps_max * D / (plate_speed * float(params.dt) * check_every)))
    return CompressionStart(scene=scene, params=params, state=state, nbrs=nbrs,
                            n_intervals=n_int, check_every=check_every, n_membrane=nm,
                            diameter=D, seeped_before=seeped_before)


def compress_scan(scene, params, state, nbrs, n_intervals: int, check_every: int,
                  n_membrane: int, *, stop_at_seepage: bool = True):
    """The pure compression scan: ``n_intervals`` intervals of ``check_every`` engine steps,
    each followed by the exact seepage test and the plate force. Jittable (``scene``,
    ``n_intervals``, ``check_every``, ``n_membrane`` static), vmappable, differentiable with
    respect to ``params`` and ``state`` (forward mode through the scan; the seepage test's
    outputs are piecewise constant). With ``stop_at_seepage`` the state freezes at the first
    seepage, as in :func:`compress`. The neighbour list is not reallocated here: check
    ``flags & FLAG_OVERFLOW``.

    Returns ``(state, nbrs, flags, record)`` with ``record`` a dict of per-interval arrays:
    ``time`` [s], ``plate_force`` [nN], ``seeped`` (the first seepage), ``particle``, ``gap``,
    ``distance`` [µm] (the margin to the membrane polygon while sealed), ``active``.
    """
    limit = jnp.asarray(n_intervals if stop_at_seepage else 2 ** 30, jnp.int32)
    done = jnp.zeros((), bool)
    if stop_at_seepage:
        out = _compress_chunk(scene, n_membrane, n_intervals, check_every, params, state, nbrs,
                              done, jnp.zeros((), jnp.int32), limit)
        state, nbrs, done, flags, count, rec = out
    else:
        def interval(carry, _):
            st, nb, fl = carry

            def inner(c, _):
                s, b, f = c
                s, b, f2 = step(scene, params, s, b)
                return (s, b, f | f2), None

            (st, nb, fl), _ = jax.lax.scan(inner, (st, nb, fl), None, length=check_every)
            t = seepage_test(st, n_membrane)
            pf = -jnp.sum(plate_force(scene, params, st))
            return (st, nb, fl), (st.time, pf, t.seeped, t.particle, t.gap, t.distance,
                                  jnp.ones((), bool))

        (state, nbrs, flags), rec = jax.lax.scan(interval, (state, nbrs, jnp.zeros((), jnp.int32)),
                                                 None, length=n_intervals)
    names = ("time", "plate_force", "seeped", "particle", "gap", "distance", "active")
    return state, nbrs, flags, dict(zip(names, rec))


def compress_ensemble(cells: Sequence["Cell"], kmp_ratio: Optional[float] = None, *,
                      batched: bool = False, progress=None, **kw) -> list:
    """Compress several cells (e.g. seeds) at one ratio; returns a list of
    :class:`Compression`. ``batched=True`` runs the relaxation and the compression as one
    batched program (same config; the same dynamics up to rounding), the members advancing
    together and each member's neighbour list rebuilt when that member needs it
    (:func:`_step_each`). By default the cells run one after another, which is faster on CPU
    (measured on 2 cores, ``benchmarks/dem_ensemble.py``: the batched call runs fewer
    cell-steps per second than the cells one after another, the fewer the larger the batch;
    ``step_batched``, which rebuilds every member's table when any needs one, is slower still
    where rebuilds are frequent, and a ``vmap`` of the single-cell chunk, which rebuilds every
    table at every step, more than 10x slower)."""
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
    from jaxseep.dem._state import stack_trees

    t0 = _time.perf_counter()
    configs = {c.config for c in cells}
    if len(configs) != 1:
        raise ValueError("compress_ensemble: batched cells must share one CellConfig")
    prepared = [_prepare(c, kmp_ratio, law, dt) for c in cells]
    config, scene = prepared[0][0], prepared[0][1]
    nm = config.n_membrane
    params = stack_trees([p[2] for p in prepared])
    state = stack_trees([p[3] for p in prepared])
    state, nbrs = jax.vmap(lambda p, s: initialize(scene, p, s))(params, state)
    dt_v = float(np.asarray(params.dt)[0])
    n_relax = max(1, int(math.ceil(relax_time / dt_v / check_every)))
    lim = jnp.full((len(cells),), n_relax, jnp.int32)
    scene, state, nbrs, done, count, rec = _run_chunks(
        scene, nm, params, state, nbrs, lim, chunk_intervals, check_every, True,
        progress, "relaxation", n_relax)
    leaked = np.concatenate([r[2] for r in rec], axis=1).any(axis=1) | np.array(
        [c.leaked > 0 for c in cells])
    D = np.array([c.diameter for c in cells])
    state = state.replace(time=jnp.zeros_like(state.time))
    params = params.replace(plate_speed=jnp.full((len(cells),), float(plate_speed)))
    nbrs = jax.vmap(lambda s: build_neighbors(scene.neighbors, s))(state)
    n_total = np.ceil(eps_max * D / (plate_speed * dt_v * check_every)).astype(np.int32)
    n_total = np.where(leaked, 0, n_total)
    scene, state, nbrs, done, count, records = _run_chunks(
        scene, nm, params, state, nbrs, jnp.asarray(n_total), chunk_intervals, check_every,
        True, progress, "compression", int(n_total.max()))
    cat = [np.concatenate([r[k] for r in records], axis=1) for k in range(7)]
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
        valid = cat[6][b]
        t_rec, f_rec, seeped = cat[0][b][valid], cat[1][b][valid], cat[2][b][valid]
        eps_rec = plate_speed * t_rec / D[b]
        steps = int(np.asarray(count)[b]) * check_every + n_relax * check_every
        if leaked[b]:
            out.append(Compression(status="seeped_before_compression", eps_star=None,
                                   seeped_particle=None, gap=None, seep_time_s=None,
                                   seep_distance=None, eps=np.zeros(0), plate_force=np.zeros(0),
                                   time=np.zeros(0), steps=n_relax * check_every, **common))
        elif seeped.any():
            k = int(np.argmax(seeped))
            out.append(Compression(status="seeped", eps_star=float(eps_rec[k]),
                                   seeped_particle=int(cat[3][b][valid][k]),
                                   gap=int(cat[4][b][valid][k]), seep_time_s=float(t_rec[k]),
                                   seep_distance=float(cat[5][b][valid][k]), eps=eps_rec,
                                   plate_force=f_rec, time=t_rec, steps=steps, **common))
        else:
            out.append(Compression(status="held", eps_star=None, seeped_particle=None, gap=None,
                                   seep_time_s=None, seep_distance=None, eps=eps_rec,
                                   plate_force=f_rec, time=t_rec, steps=steps, **common))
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
