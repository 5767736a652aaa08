"""``jaxseep.cell.predict``: ε* predicted from one relaxation at rest, without a compression
(docs/theory.md §7, the load path of the drop), and its inverse, the kmp (or kmm, rm) that gives
a target ε*."""

from jaxseep.cell._predict import (DESIGN_PARAMS, PredictedSeepage, RestState, free_until,
                                   kmp_for_eps_star, load_rest, predict, predict_eps_star,
                                   push_growth, rest_from_start, rest_key, rest_state,
                                   save_rest)

__all__ = ["RestState", "PredictedSeepage", "rest_state", "rest_from_start", "rest_key",
           "save_rest", "load_rest", "push_growth", "free_until", "predict", "predict_eps_star",
           "kmp_for_eps_star", "DESIGN_PARAMS"]
