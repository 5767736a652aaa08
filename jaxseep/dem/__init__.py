"""``jaxseep.dem``: a jittable, differentiable ``lax.scan`` DEM engine (SPEC §2).

Pure functions over pytrees: a :class:`State` (per-axis coordinate arrays, radii, types, ...),
a static, hashable :class:`Scene` (which force terms exist, the contact law, the integrator, the
neighbour-list capacities) and traced :class:`Params` (stiffnesses, damping, speeds, dt).
:func:`simulate` is the pure scan; :func:`run` drives it in compiled chunks with progress, early
stop and neighbour-list reallocation. :func:`three_particle_seepage` measures the seepage force
of SPEC §1 by simulation, to be compared with :func:`jaxseep.analytic.max_seepage`.

Units: µm, s, nN (stiffnesses of laws (5), (15), (17) in nN/µm^2 = 1e3 N/m^2).
"""

from jaxseep.dem._state import (CYTOPLASM, MEMBRANE, State, broadcast_tree, cast_floats,
                                make_state, stack_trees)
from jaxseep.dem._neighbors import NeighborList, NeighborSpec, all_pairs
from jaxseep.dem._neighbors import allocate as allocate_neighbors
from jaxseep.dem._neighbors import build as build_neighbors
from jaxseep.dem._scene import INTEGRATORS, TERMS, Params, Scene, make_scene
from jaxseep.dem._forces import (applied_load, bond_forces, contact_forces, kinetic_energy,
                                 masses, plate_force, plate_position, potential_energy,
                                 total_force, wall_force, adhesion_force)
from jaxseep.dem._integrate import (FLAG_NONFINITE, FLAG_OVERFLOW, FLAG_RUNAWAY, check_time_step,
                                    critical_dt, initialize, step, step_batched)
from jaxseep.dem._driver import RunResult, SimulationError, run, simulate
from jaxseep.dem._detect import HeldOrSeeped, ProbeSeeped, gap_signed_distance
from jaxseep.dem.scenes import three_particle
from jaxseep.dem._protocols import SeepageMeasurement, three_particle_seepage
from jaxseep.dem import io  # noqa: E402  (npz checkpoints, extended XYZ)
from jaxseep.dem.io import load_state, save_state, write_xyz

__all__ = [
    "CYTOPLASM", "MEMBRANE", "State", "make_state", "stack_trees", "broadcast_tree", "cast_floats",
    "NeighborSpec", "NeighborList", "all_pairs", "allocate_neighbors", "build_neighbors",
    "Scene", "Params", "make_scene", "INTEGRATORS", "TERMS",
    "masses", "contact_forces", "bond_forces", "wall_force", "plate_force", "adhesion_force",
    "applied_load", "plate_position", "total_force", "potential_energy", "kinetic_energy",
    "FLAG_NONFINITE", "FLAG_RUNAWAY", "FLAG_OVERFLOW", "initialize", "step", "step_batched",
    "critical_dt",
    "check_time_step",
    "SimulationError", "RunResult", "simulate", "run",
    "gap_signed_distance", "ProbeSeeped", "HeldOrSeeped",
    "three_particle", "three_particle_seepage", "SeepageMeasurement",
    "io", "save_state", "load_state", "write_xyz",
]

# the cell experiment (SPEC §2): initialisation, compression, seepage detection, files
from jaxseep.dem._cell_detect import SeepageTest, inside_polygon, nearest_gap, seepage_test
from jaxseep.dem._cell import (DEFAULT_SEEDS, PAPER_TABLE, Cell, CellConfig, Compression,
                               cell_params, cell_scene, compress, compress_ensemble,
                               contact_load, eps_star_summary, initialise_cell, load_cell,
                               stability_dt)
from jaxseep.dem import io  # noqa: E402

__all__ += [
    "SeepageTest", "seepage_test", "inside_polygon", "nearest_gap",
    "CellConfig", "Cell", "Compression", "initialise_cell", "load_cell", "compress",
    "compress_ensemble", "cell_params", "cell_scene", "contact_load", "stability_dt",
    "eps_star_summary", "PAPER_TABLE", "DEFAULT_SEEDS", "io",
]
from jaxseep.dem._cell import CompressionStart, compress_scan, compression_start  # noqa: E402

__all__ += ["CompressionStart", "compression_start", "compress_scan"]

# 3D pores (issue 8): a probe through a ring of n membrane particles
from jaxseep.dem._pore import PoreHeldOrSeeped, pore_scene, pore_seepage  # noqa: E402
from jaxseep.dem._protocols import bracket_seepage_force  # noqa: E402

__all__ += ["pore_scene", "pore_seepage", "PoreHeldOrSeeped", "bracket_seepage_force"]

# differentiable ε* proxies and gradients through the compression (issue 6)
from jaxseep.dem._proxies import (GradResult, MeanGradResult, ProxyConfig,  # noqa: E402
                                  ProxyResult, ProxySetup, eps_proxy, eps_proxy_grad,
                                  eps_proxy_grad_mean, leak_proxy, margin_ratio,
                                  probe_max_seepage, proxy_setup, run_ensemble, run_proxies,
                                  seepage_indicator)

__all__ += ["ProxyConfig", "ProxySetup", "ProxyResult", "GradResult", "MeanGradResult",
            "proxy_setup", "run_proxies", "eps_proxy", "eps_proxy_grad", "eps_proxy_grad_mean",
            "run_ensemble", "seepage_indicator",
            "margin_ratio", "leak_proxy", "probe_max_seepage"]
