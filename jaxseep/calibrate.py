"""Calibration by gradient descent with optax: one loop for analytic and DEM objectives.

:func:`fit` minimises a scalar loss over positive parameters, optimising their logarithms (so a
stiffness can move over decades and never turns negative), with L-BFGS by default (few, exact
gradients: the analytic solver) or any optax optimiser (e.g. ``optax.adam`` for noisy DEM
proxies). Each step is jitted; the loop stops when the loss or the step falls below tolerance.

:func:`calibrate_max_seepage` is the analytic calibration: the value of one parameter for which
max Fseep (SPEC §1) hits a target, refused up front when the target lies beyond the limit case
that bounds it (the rigid-contact limit (14) for ``kmp``, the rigid-membrane limit (12) for
``kmm``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Dict, List, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxseep import analytic
from jaxseep.analytic._params import check_law

__all__ = ["FitResult", "fit", "calibrate_max_seepage"]


@dataclasses.dataclass(frozen=True)
class FitResult:
    """``values``: the fitted parameters; ``loss``; optimiser ``steps``; ``converged``; ``history``."""

    values: Dict[str, float]
    loss: float
    steps: int
    converged: bool
    history: List[float]
    wall_time_s: float


def fit(loss_fn: Callable[[Dict[str, jax.Array]], jax.Array], init: Dict[str, float], *,
        optimizer: Optional[optax.GradientTransformation] = None, max_steps: int = 200,
        loss_tol: float = 1e-24, step_tol: float = 1e-13,
        callback: Optional[Callable[[int, float, Dict[str, float]], None]] = None) -> FitResult:
    """Minimise ``loss_fn(params)`` over positive ``params`` (a dict of floats) in log space.

    ``optimizer`` defaults to ``optax.lbfgs()`` (with its zoom line search); any optax
    transformation works. Stops when ``loss <= loss_tol`` or the largest change of a log
    parameter is below ``step_tol``; ``converged`` says which happened before ``max_steps``.
    """
    for name, value in init.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: the initial value must be positive and finite, got {value!r}")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps: must be a positive integer, got {max_steps!r}")
    opt = optax.lbfgs() if optimizer is None else optimizer

    def objective(z):
        return loss_fn({k: jnp.exp(v) for k, v in z.items()})

    # L-BFGS's line search already evaluated the new point: reuse it from the state
    value_and_grad = (optax.value_and_grad_from_state(objective) if optimizer is None
                      else (lambda z, state: jax.value_and_grad(objective)(z)))

    @jax.jit
    def step(z, state):
        value, grad = value_and_grad(z, state=state)
        updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=objective)
        return optax.apply_updates(z, updates), state, value

    z = {k: jnp.log(jnp.asarray(v, float)) for k, v in init.items()}
    state = opt.init(z)
    history: List[float] = []
    converged = False
    start = time.perf_counter()
    steps = 0
    for steps in range(1, max_steps + 1):
        z_new, state, value = step(z, state)
        value = float(value)
        if not math.isfinite(value):
            raise FloatingPointError(f"fit: the loss became non-finite at step {steps}; "
                                     "start closer to the solution or bound the parameters")
        history.append(value)
        change = max(abs(float(z_new[k] - z[k])) for k in z)
        z = z_new
        if callback is not None:
            callback(steps, value, {k: float(jnp.exp(v)) for k, v in z.items()})
        if value <= loss_tol or change <= step_tol:
            converged = True
            break
    final = float(objective(z))
    return FitResult(values={k: float(jnp.exp(v)) for k, v in z.items()}, loss=final, steps=steps,
                     converged=converged or final <= loss_tol, history=history,
                     wall_time_s=time.perf_counter() - start)


_FIELDS = analytic.Params._fields


def calibrate_max_seepage(params: analytic.Params, target_force: float, param: str = "kmp", law="linear", *,
                          pore: int = 2, max_steps: int = 100) -> FitResult:
    """The value of ``param`` (one of kmp, kmm, rm, rp) for which max Fseep equals ``target_force``.

    The other fields of ``params`` (scalars) stay fixed. Raises ``ValueError`` when the target is
    out of reach: above the rigid-contact limit for ``kmp``, above the rigid-membrane limit for
    ``kmm``, and above the force at the optimal membrane radius for ``rm``.
    """
    law = check_law(law)
    if param not in _FIELDS:
        raise ValueError(f"param: must be one of {_FIELDS}, got {param!r}")
    if not (isinstance(target_force, (int, float)) and math.isfinite(target_force) and target_force > 0):
        raise ValueError(f"target_force: must be positive and finite, got {target_force!r}")
    analytic.max_seepage(params, law, pore=pore)  # validates params
    base = {k: float(v) for k, v in zip(_FIELDS, params)}
    limit = None
    if param == "kmp":
        limit = float(analytic.max_seepage_rigid_contact(params, pore=pore).force)
    elif param == "kmm":
        limit = float(analytic.max_seepage_rigid_membrane(params, law, pore=pore).force)
    elif param == "rm":
        limit = float(analytic.best_radius(params, law, "rm", pore=pore).force)
    if limit is not None and target_force >= limit:
        raise ValueError(f"target_force: {target_force:.6g} is out of reach by changing {param}: "
                         f"max Fseep is bounded by {limit:.6g} there")
    log_target = math.log(target_force)

    def loss(values):
        p = analytic.Params(**{**base, **values})
        force = analytic.max_seepage(p, law, pore=pore).force
        return (jnp.log(force) - log_target) ** 2

    result = fit(loss, {param: base[param]}, max_steps=max_steps)
    return result
