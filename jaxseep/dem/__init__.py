"""``jaxseep.dem``: a jittable, differentiable ``lax.scan`` DEM engine (docs/theory.md §2).

The engine knows no experiment. Pure functions over pytrees: a :class:`State` (per-axis
coordinate arrays, radii, types, ...), a static, hashable :class:`Scene` (which force terms
exist, the contact law, the integrator, the neighbour-list capacities) and traced
:class:`Params` (stiffnesses, damping, speeds, dt). :func:`simulate` is the pure scan;
:func:`run` drives it in compiled chunks with progress, early stop and neighbour-list
reallocation. The validation scenes measure the three-particle seepage force
(:func:`three_particle_seepage`) and that of a 3D pore (:func:`pore_seepage`) by simulation, to
be compared with :func:`jaxseep.analytic.max_seepage`. The paper's cell is a user of this
engine: :mod:`jaxseep.cell`.

Units: µm, s, nN (stiffnesses of laws (5), (15), (17) in nN/µm^2 = 1e3 N/m^2).
"""

from jaxseep.dem import io
from jaxseep.dem._detect import (HeldOrSeeped, ProbeSeeped, gap_signed_distance,
                                 line_signed_distance)
from jaxseep.dem._driver import (RunResult, SimulationError, grow_neighbors, raise_for_flags,
                                 rerun_on_overflow, run, simulate)
from jaxseep.dem._cohesion import cohesion_forces, form_cohesive_bonds
from jaxseep.dem._forces import (adhesion_force, applied_load, bond_forces, contact_forces,
                                 forces_and_updates, kinetic_energy, masses, pair_stiffness,
                                 plate_force, plate_position, potential_energy, total_force,
                                 wall_force)
from jaxseep.dem._friction import friction_forces, refit_history
from jaxseep.dem._integrate import (FLAG_NONFINITE, FLAG_OVERFLOW, FLAG_RUNAWAY, Flag,
                                    check_time_step, critical_dt, describe_flags, initialize,
                                    step, step_batched, step_each)
from jaxseep.dem._neighbors import NeighborList, NeighborSpec, all_pairs, cut_half_tables
from jaxseep.dem._neighbors import allocate as allocate_neighbors
from jaxseep.dem._neighbors import build as build_neighbors
from jaxseep.dem._pore import PoreHeldOrSeeped, pore_scene, pore_seepage
from jaxseep.dem._protocols import (SeepageMeasurement, bracket_seepage_force,
                                    three_particle_seepage)
from jaxseep.dem._scene import FRICTION_PAIRS, INTEGRATORS, TERMS, Params, Scene, make_scene
from jaxseep.dem._state import (CYTOPLASM, MEMBRANE, State, broadcast_tree, cast_floats,
                                make_state, stack_trees, with_particle_stiffness)
from jaxseep.dem.io import load_state, save_state, write_xyz
from jaxseep.dem.scenes import three_particle

__all__ = [
    # state, scene, parameters
    "CYTOPLASM", "MEMBRANE", "State", "make_state", "stack_trees", "broadcast_tree", "cast_floats",
    "with_particle_stiffness", "form_cohesive_bonds",
    "Scene", "Params", "make_scene", "INTEGRATORS", "TERMS", "FRICTION_PAIRS",
    # neighbours
    "NeighborSpec", "NeighborList", "all_pairs", "allocate_neighbors", "build_neighbors",
    "cut_half_tables", "grow_neighbors",
    # forces and energies
    "masses", "contact_forces", "bond_forces", "wall_force", "plate_force", "adhesion_force",
    "applied_load", "plate_position", "total_force", "potential_energy", "kinetic_energy",
    "cohesion_forces", "friction_forces", "forces_and_updates", "refit_history",
    "pair_stiffness",
    # integration, flags, the driver
    "Flag", "FLAG_NONFINITE", "FLAG_RUNAWAY", "FLAG_OVERFLOW", "describe_flags",
    "raise_for_flags", "rerun_on_overflow", "initialize", "step", "step_batched", "step_each", "critical_dt",
    "check_time_step", "SimulationError", "RunResult", "simulate", "run",
    # detection and the validation scenes
    "gap_signed_distance", "line_signed_distance", "ProbeSeeped", "HeldOrSeeped",
    "three_particle", "three_particle_seepage", "SeepageMeasurement", "bracket_seepage_force",
    "pore_scene", "pore_seepage", "PoreHeldOrSeeped",
    # files
    "io", "save_state", "load_state", "write_xyz",
]
