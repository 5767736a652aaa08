"""The recipe of the paper's cell (docs/cell.md): what the paper states, what is chosen here,
and the engine parameters and scene it gives.

Units: µm, s, nN (stiffnesses of laws (5), (15), (17) in nN/µm^2 = 1e3 N/m^2).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Optional

import jax
import numpy as np

from jaxseep.contact import get_law
from jaxseep.dem import NeighborSpec, Params, make_scene

__all__ = ["CellConfig", "COMPRESSION_TERMS", "STIFFNESS_READINGS", "SERIES_SCALE",
           "series_particle_stiffness", "PAPER_TABLE", "DEFAULT_SEEDS", "cell_params", "cell_scene",
           "float_dtype", "Recipe", "RECIPES", "recipe"]

PAPER_TABLE = {0.0445: 0.22, 0.0593: 0.46, 0.0667: 0.49, 0.0711: 0.54, 0.0741: 0.57,
               0.0762: 0.63}

#: Seeds whose default cells ship as package data (``jaxseep/data``).
DEFAULT_SEEDS = tuple(range(8))

#: The default 3D cell (CellConfig.sphere(); docs/cell.md, "The 3D cell" says why).
_SPHERE = dict(n_membrane=642, ring_radius=3.0, n_cytoplasm=192, bond_rest=0.29,
               density=4.3e-3, membrane_mobility=0.03, growth_time=100.0, relax_time=20.0,
               settle_time=20.0)
#: What the reduced 3D cell (CellConfig.small(dim=3)) changes of it.
_SPHERE_SMALL = dict(n_membrane=162, ring_radius=1.5, n_cytoplasm=24, growth_time=40.0,
                     relax_time=10.0, settle_time=10.0)

#: Fields of :class:`CellConfig` that act only in the compression (None: off), on the packing
#: of :meth:`CellConfig.packing` (docs/cell.md, "The load-bearing cell"): the cytoskeleton's
#: cohesive bonds, the cytoplasm's contact friction and the per-particle stiffness reading.
COMPRESSION_TERMS = ("cytoskeleton_k", "cytoskeleton_break_strain", "friction",
                     "tangential_ratio", "stiffness_reading")
#: Which particle the table's stiffness steps (``stiffness_reading``): the contact stiffness of
#: a pair is the series combination of its particles' stiffnesses (docs/theory.md (T1)).
STIFFNESS_READINGS = ("cytoplasm", "membrane")
#: The fixed particle's stiffness over kmm in the series readings: the table's ratios are
#: ``SERIES_SCALE j / (1 + j)``, j = 1..6 (docs/cell.md, "The load-bearing cell").
SERIES_SCALE = 0.0889
#: A breaking strain no bond of a compressed cell reaches (``cytoskeleton_break_strain`` None).
_UNBREAKABLE = 1.0e6

#: The values of the "paper" recipe (:data:`RECIPES`; docs/cell.md, "The load-bearing cell"):
#: the cytoskeleton's bond spring [nN/µm], and the compression's cytoplasm-cytoplasm contact
#: stiffness [nN/µm^2] and ring-spring rest length [µm], the minimum of
#: :func:`jaxseep.cell.fit_table` over those two (benchmarks/results/fit_table_paper.json).
_PAPER = {"cytoskeleton_k": 0.03, "k_cytoplasm": 0.3100230281349769,
          "bond_rest": 0.03923029225595226}

FORMAT = 1  #: version of the cell recipe and files (part of every digest)
_FAR = 1.0e4  # µm: position of a boundary that is switched off


@dataclasses.dataclass(frozen=True)
class CellConfig:
    """The recipe of a cell (frozen, hashable; :meth:`digest` names it in caches).

    Stated by the paper (docs/theory.md §2, docs/cell.md): ``n_membrane`` = 155, ``rm`` = 0.15 µm, ``ring_radius`` =
    15 µm, ``n_cytoplasm`` = 450 (before division), ``r_cytoplasm0`` = 0.2 µm, ``rp`` = 0.35 µm,
    ``adhesion_k`` = 1e-2 nN/µm, ``adhesion_cutoff`` = 0.3 µm, ``law``.

    Chosen here (docs/cell.md says why): ``kmm`` [nN/µm^2]; ``init_kmp_ratio`` (kmp/kmm during the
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
    dim: int = 2
    cytoskeleton_k: Optional[float] = None
    cytoskeleton_break_strain: Optional[float] = None
    friction: Optional[float] = None
    tangential_ratio: Optional[float] = None
    stiffness_reading: Optional[str] = None

    def __post_init__(self):
        if self.dim not in (2, 3) or not isinstance(self.dim, (int, np.integer)):
            raise ValueError(f"dim: a cell is 2D (a ring) or 3D (an icosphere), got {self.dim!r}")
        for name in ("n_membrane", "n_cytoplasm"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 3:
                raise ValueError(f"{name}: must be an integer >= 3, got {v!r}")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("n_membrane", "n_cytoplasm", "law", "dim", "stiffness_reading") or (
                    v is None):
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{f.name}: must be positive and finite, got {v!r}")
        get_law(self.law)  # ValueError naming the law
        if self.stiffness_reading not in (None,) + STIFFNESS_READINGS:
            raise ValueError(f"stiffness_reading: one of {STIFFNESS_READINGS} or None, got "
                             f"{self.stiffness_reading!r}")
        if self.tangential_ratio is not None and self.friction is None:
            raise ValueError("tangential_ratio: needs friction (the Coulomb coefficient)")
        if self.cytoskeleton_break_strain is not None and self.cytoskeleton_k is None:
            raise ValueError("cytoskeleton_break_strain: needs cytoskeleton_k")
        if self.dim == 3 and any(getattr(self, k) is not None for k in COMPRESSION_TERMS):
            raise ValueError(f"dim: the load-bearing terms {COMPRESSION_TERMS} are 2D only")
        if self.rp <= self.r_cytoplasm0:
            raise ValueError(f"rp: must exceed r_cytoplasm0 ({self.r_cytoplasm0}), got {self.rp}")
        if self.ring_radius <= 2 * (self.rm + self.r_cytoplasm0):
            raise ValueError(f"ring_radius: too small for the particles, got {self.ring_radius}")
        if self.dim == 3:
            from jaxseep.cell._mesh import icosphere_subdivisions
            icosphere_subdivisions(self.n_membrane)  # ValueError naming n_membrane

    @classmethod
    def small(cls, **changes) -> "CellConfig":
        """A reduced cell for tests and quick looks: 60 membrane particles on a 5.8 µm circle
        and 68 -> 136 cytoplasm particles (the paper's ratios n_c / n_m^2 and R / n_m).
        ``small(dim=3)``: the reduced 3D cell (:meth:`sphere` with 162 membrane particles)."""
        if changes.get("dim", 2) == 3:
            return cls.sphere(**{"n_membrane": 162, **_SPHERE_SMALL, **changes})
        base = dict(n_membrane=60, ring_radius=5.8, n_cytoplasm=68, growth_time=60.0,
                    relax_time=20.0, settle_time=20.0)
        base.update(changes)
        return cls(**base)

    @classmethod
    def sphere(cls, **changes) -> "CellConfig":
        """The default 3D cell (docs/cell.md, "The 3D cell"): a membrane of 642 particles on an
        icosphere, 3D growth and division, the same radii, stiffness ratios, adhesion and plate;
        the counts and a few chosen values scaled as docs/cell.md says."""
        return cls(**{**_SPHERE, **changes, "dim": 3})

    def replace(self, **changes) -> "CellConfig":
        return dataclasses.replace(self, **changes)

    @property
    def n(self) -> int:
        """Particles in the state (membrane + preallocated cytoplasm slots)."""
        return self.n_membrane + 2 * self.n_cytoplasm

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def packing(self) -> "CellConfig":
        """The recipe of the packing: this one with the compression-time terms
        (:data:`COMPRESSION_TERMS`) off. A recipe with those terms compresses the packing of
        this recipe (:func:`jaxseep.cell.load_cell` loads it and forms the terms on it)."""
        return dataclasses.replace(self, **{k: None for k in COMPRESSION_TERMS})

    def digest(self) -> str:
        """SHA-256 of the recipe (and the cell format version): the cache key. ``dim = 2``
        is left out, so that the 2D cells keep the digests they had before ``dim`` existed,
        and so are the compression-time terms that are off (:data:`COMPRESSION_TERMS`)."""
        fields = self.as_dict()
        if fields["dim"] == 2:
            del fields["dim"]
        for k in COMPRESSION_TERMS:
            if fields[k] is None:
                del fields[k]
        text = json.dumps({"format": FORMAT, **fields}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class Recipe:
    """A named cell (docs/cell.md, "Recipes"): the packings' recipe ``config`` (its cells, shipped
    or regenerated bit for bit) and ``theta``, the compression-time values that replace the
    recipe's parameters (:func:`jaxseep.cell.compress`'s ``theta``: set on the same packing
    before the relaxation at the compression's kmp), as sorted ``(name, value)`` pairs;
    ``source``: where the values come from."""

    name: str
    config: CellConfig
    theta: tuple = ()
    source: str = ""

    @property
    def theta_dict(self) -> dict:
        return dict(self.theta)


#: The named recipes of the 2D cell. ``"default"``: :class:`CellConfig` as it is. ``"paper"``:
#: the default packings compressed with a cytoskeleton (cohesive bonds between the cytoplasm
#: particles in contact, formed stress free, spring ``cytoskeleton_k`` [nN/µm]), its
#: ``k_cytoplasm`` [nN/µm^2] and ``bond_rest`` [µm] fitted to the paper's table
#: (docs/cell.md, "The load-bearing cell", says why and how close it comes). (The default
#: recipe's own minimum of :func:`jaxseep.cell.fit_table` over ``k_cytoplasm`` and
#: ``bond_rest`` is kept in ``benchmarks/results/fit_table.json``, not as a recipe: it is no
#: closer to the paper's table than ``"default"``; docs/cell.md, "Calibration to the paper's
#: table".)
RECIPES = {
    "default": Recipe("default", CellConfig(), (), "CellConfig() (docs/cell.md)"),
    "paper": Recipe("paper", CellConfig(cytoskeleton_k=_PAPER["cytoskeleton_k"]),
                    (("k_cytoplasm", _PAPER["k_cytoplasm"]), ("bond_rest", _PAPER["bond_rest"])),
                    "the default packings with a cytoskeleton of cohesive bonds formed on them, "
                    "the cytoplasm contact and ring rest length fitted to the paper's table "
                    "(docs/cell.md, 'The load-bearing cell'; benchmarks/results/"
                    "paper_recipe.json)"),
}


def recipe(name: str) -> Recipe:
    """The named recipe (:data:`RECIPES`); ``ValueError`` naming ``name`` for another."""
    if name not in RECIPES:
        raise ValueError(f"recipe: one of {sorted(RECIPES)}, got {name!r}")
    return RECIPES[name]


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
    if config.cytoskeleton_k is not None:
        brk = config.cytoskeleton_break_strain
        p = p.replace(cohesion_k=config.cytoskeleton_k,
                      cohesion_break_strain=_UNBREAKABLE if brk is None else brk)
    if config.friction is not None:
        ratio_t = config.tangential_ratio
        p = p.replace(friction_coefficient=config.friction,
                      tangential_ratio=1.0 if ratio_t is None else ratio_t)
    return p.replace(**changes)


def series_particle_stiffness(config: CellConfig, kmp_ratio: float):
    """``(k_membrane_particle, k_cytoplasm_particle)`` [nN/µm^2] of the series reading
    ``config.stiffness_reading`` at ``kmp / kmm = kmp_ratio``: the fixed particle at
    ``K = SERIES_SCALE kmm``, the stepped one at ``j K`` with ``j = r / (SERIES_SCALE - r)``, so
    that the membrane-cytoplasm pair's series stiffness is ``kmp`` (docs/theory.md (T1)).
    ``ValueError`` naming ``kmp_ratio`` at or above ``SERIES_SCALE``."""
    r = float(kmp_ratio)
    if not (0 < r < SERIES_SCALE):
        raise ValueError(f"kmp_ratio: the series reading needs 0 < kmp/kmm < {SERIES_SCALE}, "
                         f"got {kmp_ratio!r}")
    K = SERIES_SCALE * float(config.kmm)
    stepped = K * r / (SERIES_SCALE - r)
    if config.stiffness_reading == "cytoplasm":
        return K, stepped
    return stepped, K


def grid_cells(config: CellConfig, cell_size: float) -> tuple:
    """Cells per axis of the largest neighbour grid a packing of ``config`` needs, for cells of
    ``cell_size`` [µm]: the membrane starts on a circle (a sphere) of ``ring_radius`` and only
    contracts, so a packing's particle centres span at most ``D = 2 (ring_radius + rp)`` along
    any axis, and :meth:`jaxseep.dem.NeighborSpec.for_state`'s grid of such a packing (its box
    widened by a quarter of the largest extent plus a cell on every side) has at most
    ``ceil(1.5 D / cell_size) + 2`` cells per axis."""
    span = 2.0 * (config.ring_radius + config.rp)
    return (int(math.ceil(1.5 * span / cell_size)) + 2,) * config.dim


def cell_scene(config: CellConfig, state, *, growth: bool):
    """The static scene of a cell: velocity Verlet with drag, ring bonds, bottom wall, top plate, adhesion;
    ``growth`` only during initialisation (a scene without growth reads pair radii from the
    neighbour table). The neighbour grid covers the packing with margins (particles outside it
    are clipped into the border cells, which stays exact); without ``growth`` (a compression)
    it is fitted (:meth:`jaxseep.dem.NeighborSpec.fitted`, at most :func:`grid_cells` cells
    per axis): the grid of each packing is data, set on its state by
    ``scene.neighbors.anchor(state)``, so that every seed of a recipe runs the same compiled
    programs."""
    if state.dim == 2:
        spec = NeighborSpec.for_state(state, capacity=24, cell_capacity=12)  # grown on overflow
    else:  # sized for the grown, overlapped 3D packing (each overflow costs a compilation)
        spec = NeighborSpec.for_state(state, capacity=64, cell_capacity=24, half_capacity=40)
    if not growth:  # one program per recipe: the packing's grid is data (State.neighbor_grid)
        spec = spec.fitted(grid_cells(config, spec.cell_size))
    terms = {}
    if not growth:  # the compression-time terms (docs/cell.md, "The load-bearing cell")
        terms = dict(cohesion=config.cytoskeleton_k is not None,
                     friction=("cc",) if config.friction is not None else (),
                     particle_stiffness=config.stiffness_reading is not None)
        terms = {k: v for k, v in terms.items() if v}
    return make_scene(state, law=config.law, integrator="verlet", neighbors=spec, drag=True,
                      bonds=True, wall=True, plate=True, adhesion=True, growth=growth, **terms)


def float_dtype(dtype=None):
    """The floating type a cell is simulated in: float64 unless ``dtype="float32"`` asks for
    float32 (a documented opt-in). Raises ``ValueError`` naming ``dtype`` when float64 is
    needed and jax runs in float32 (its default): the cell's first seepage is an instability
    whose site and ``ε*`` change with the rounding (seed 0 at kmp/kmm = 0.0762: ε* 0.6076 at
    particle 977 in float64, 0.6452 at particle 478 in float32)."""
    if dtype is None or np.dtype(dtype) == np.float64:
        if not jax.config.jax_enable_x64:
            raise ValueError(
                "dtype: the cell needs float64, and jax is running in float32 (its default). "
                "Enable float64 at the start of the program with "
                "`jax.config.update(\"jax_enable_x64\", True)` (the jaxseep CLI does), or pass "
                "dtype=\"float32\" to accept results that differ from float64 (another "
                "particle may seep first)")
        return np.dtype(np.float64)
    if np.dtype(dtype) == np.float32:
        return np.dtype(np.float32)
    raise ValueError(f"dtype: expected 'float64' or 'float32', got {dtype!r}")

