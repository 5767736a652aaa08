"""``jaxseep.cell``: the paper's cell under unconfined compression (docs/theory.md §2,
docs/cell.md), a user of the engine :mod:`jaxseep.dem`.

- the recipe: :class:`CellConfig` (what the paper states and what is chosen here),
  :data:`PAPER_TABLE`, :func:`cell_params`, :func:`cell_scene`;
- initialisation by growth and division: :func:`initialise_cell`, :class:`Cell`; the shipped
  and cached cells: :func:`load_cell`, :func:`cache_dir`, :func:`save_cell`;
- the exact seepage test: :func:`seepage_test`;
- the 3D cell (``CellConfig(dim=3)``, :meth:`CellConfig.sphere`): the icosphere membrane
  :func:`icosphere` and the 3D seepage test :func:`seepage_test_3d` (winding number over the
  membrane's triangles, the pores);
- the one compression loop, with observers and events as arguments: :func:`interval_scan`
  (pure), :func:`compress` (the experiment: relaxation, then the plate, until the first
  seepage), :func:`compress_scan`, :func:`compression_start`, :func:`compress_ensemble`;
- the derivative of the seed-mean ``ε*`` with 95% intervals: :func:`ensemble_gradient`;
- differentiable proxies of ``ε*`` and their gradients: :func:`proxy_setup`,
  :func:`run_proxies`, :func:`eps_proxy_grad`, :func:`eps_proxy_grad_mean`,
  :func:`run_ensemble`.

Units: µm, s, nN (stiffnesses in nN/µm^2 = 1e3 N/m^2).
"""

from jaxseep.cell._build import Cell, initialise_cell
from jaxseep.cell._compress import (PROTOCOL_DEFAULTS, STATE_PARAMS, Compression,
                                    CompressionStart, apply_theta,
                                    compress, compress_ensemble, compress_scan,
                                    compression_start, default_observers, eps_star_summary,
                                    point_values, prepare)
from jaxseep.cell._config import (DEFAULT_SEEDS, PAPER_TABLE, RECIPES, CellConfig, Recipe,
                                  cell_params, cell_scene, float_dtype, recipe)
from jaxseep.cell._ensemble import (ESTIMATORS, EnsembleGradient, ensemble_gradient, hybrid_ci95,
                                    mean_ci95)
from jaxseep.cell._detect import (SeepageTest, gap_signed_distances, inside_polygon, nearest_gap,
                                  probe_distances, seepage_test)
from jaxseep.cell._detect3d import (inside_mesh, membrane_triangles, nearest_triangle,
                                    seepage_test_3d, winding_number)
from jaxseep.cell._mesh import ICOSPHERE_COUNTS, SphereMesh, icosphere, icosphere_subdivisions
from jaxseep.cell._loop import (ExactSeepage, FirstSeepage, LoopState, Observer, PlateForce,
                                concat_records, interval_scan, loop_start, run_intervals)
from jaxseep.cell._gap_margin import GapMargin, gap_margin, gap_pretension, ring_tensions
from jaxseep.cell._measure import contact_load, measure, pore_load
from jaxseep.cell._proxies import (Capacities, GradResult, MeanGradResult,
                                   ProxyConfig, ProxyResult, ProxySetup, SeepageProxies,
                                   ensemble_static, eps_proxy, eps_proxy_grad,
                                   eps_proxy_grad_mean, leak_proxy, margin_ratio,
                                   probe_max_seepage, proxy_setup, run_ensemble, run_proxies,
                                   seepage_indicator, theta_values)
from jaxseep.cell._table_fit import FIT_PARAMS, EnsembleFit, fit_table
from jaxseep.cell._store import (cache_dir, cache_name, data_dir, load_cell, load_cell_file,
                                 load_checkpoint, save_cell, save_checkpoint)

__all__ = [
    # the recipe
    "CellConfig", "PAPER_TABLE", "DEFAULT_SEEDS", "cell_params", "cell_scene", "float_dtype",
    "Recipe", "RECIPES", "recipe",
    # initialisation, measurement, files
    "Cell", "initialise_cell", "measure", "contact_load", "pore_load",
    "load_cell", "cache_dir", "data_dir", "cache_name", "save_cell", "load_cell_file",
    "save_checkpoint", "load_checkpoint",
    # detection
    "SeepageTest", "seepage_test", "inside_polygon", "nearest_gap", "gap_signed_distances",
    "probe_distances",
    # the 3D cell: membrane mesh and detection
    "SphereMesh", "icosphere", "icosphere_subdivisions", "ICOSPHERE_COUNTS", "winding_number",
    "inside_mesh", "nearest_triangle", "membrane_triangles", "seepage_test_3d",
    # the one loop and the compression
    "Observer", "LoopState", "loop_start", "interval_scan", "run_intervals", "concat_records",
    "ExactSeepage", "PlateForce", "FirstSeepage", "default_observers", "prepare", "Compression", "compress",
    "PROTOCOL_DEFAULTS",
    "compress_ensemble", "CompressionStart", "compression_start", "compress_scan",
    "eps_star_summary", "point_values",
    # the seed-mean eps* and its derivative with intervals
    "ensemble_gradient", "EnsembleGradient", "ESTIMATORS", "mean_ci95", "hybrid_ci95",
    "fit_table", "EnsembleFit", "FIT_PARAMS",
    # proxies of eps* and gradients
    "ProxyConfig", "ProxySetup", "ProxyResult", "Capacities", "SeepageProxies", "GradResult", "MeanGradResult",
    "STATE_PARAMS", "proxy_setup", "run_proxies", "eps_proxy", "eps_proxy_grad",
    "eps_proxy_grad_mean", "run_ensemble", "ensemble_static", "apply_theta", "theta_values",
    "seepage_indicator", "margin_ratio", "leak_proxy", "probe_max_seepage",
    "GapMargin", "gap_margin", "gap_pretension", "ring_tensions",
]
