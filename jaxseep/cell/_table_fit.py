"""Calibration of the cell to a table of ``(kmp/kmm, ε*)`` with an ensemble-mean objective, over
two or more unstated parameters (docs/cell.md, "Calibration to the paper's table").

The objective is the root mean square, over the table's ratios, of the seed-mean exact ``ε*``
against the targets. A packing's ``ε*`` is piecewise constant in the parameters (the critical
site switches), so the objective is fitted through a *surrogate*: a full quadratic in the log
parameters per ratio, least-squares fitted to the seed means on a grid over a box (shared
seeds: the same packings at every grid point), minimised by optax (Adam, projected on the box)
from the grid's best point; then verified by the exact ``ε*`` of every verification seed at the
minimum. The objective may instead be the largest deviation of a seed mean (``objective="max"``,
the form of a ``± tol`` target; minimised through a smooth maximum). Each *correction* then
adds to the surrogate the residual the verification measured at its minimum (verified seed
means minus the surrogate there: a zeroth-order correction, which removes the map seeds' bias
against the verification seeds and the surrogate's error at that point) and minimises again,
verified again; the point reported is the verified one with the best objective. The result
holds the map of the rms over the grid (the achievable envelope, when the target is out of
reach), the optimiser's path, every verified point and every run's ``ε*``.

Runs are independent members of :func:`jaxseep.distribute.run_members` (every core; a partial
table makes an interrupted fit resume where it stopped).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from typing import Dict, List, Optional, Sequence

import numpy as np

from jaxseep.cell._build import Cell
from jaxseep.cell._compress import compress, point_values, prepare
from jaxseep.cell._config import PAPER_TABLE, CellConfig
from jaxseep.cell._store import load_cell
from jaxseep.results import Result

__all__ = ["EnsembleFit", "fit_table", "FIT_PARAMS"]

#: Parameters :func:`fit_table` may vary: compression-time values the paper does not state
#: (docs/theory.md §2): the cytoplasm's contact stiffness [nN/µm^2], the membrane-wall one, the
#: drag [nN s/µm] and the ring's rest gap ``bond_rest`` [µm] (the pre-tension of the ring).
FIT_PARAMS = ("k_cytoplasm", "bond_rest", "k_membrane", "drag")
_SMOOTH_MAX = 1e-3  # temperature of the smooth maximum of |deviation| (objective "max")


@dataclasses.dataclass(frozen=True, repr=False)
class EnsembleFit(Result):
    """:func:`fit_table`'s result.

    - ``params``; ``base``: each parameter's recipe value; ``grid``: name -> the grid's values.
    - ``ratios``, ``targets``; ``map_seeds``, ``verify_seeds``; ``eps_max``.
    - ``map_means``: the seed mean of ``ε*`` per grid point and ratio (shape ``grid sizes +
      (ratios,)``; a run that held counts as ``eps_max``, one that seeped before the
      compression as 0); ``map_rms``: the rms of ``map_means - targets`` per grid point.
    - ``fitted``: name -> value at the best verified point; ``surrogate_rms``: the rms of the
      uncorrected surrogate at its first minimum;
      ``path``: the first minimisation's iterates (name -> values, and the objective's name,
      ``"rms"`` or ``"max"``, -> the surrogate's value of it).
    - ``verify_eps``: ``[seed][ratio]`` exact ``ε*`` at ``fitted``; ``verify_means``,
      ``verify_rms``, ``verify_max_dev`` (largest ``|mean - target|``); ``tol``;
      ``within_tol``: every seed mean within ``tol`` of its target; ``increasing``: the means
      rise with the ratio; ``diameter`` [µm]: the verification cells' mean height.
    - ``objective``: ``"rms"`` or ``"max"``; ``verified``: every verified point in order (the
      first minimum, then one per correction), each a dict with ``point`` (name -> value),
      ``predicted`` (the corrected surrogate's means there), ``means`` (the verified seed
      means), ``rms`` and ``max_dev``; ``fitted`` and ``verify_*`` are the best of them.
    - ``plain_runs``: compressions run (grid and verification).
    """

    params: tuple
    base: Dict[str, float]
    grid: Dict[str, list]
    ratios: List[float]
    targets: List[float]
    map_seeds: List[int]
    verify_seeds: List[int]
    eps_max: float
    map_means: list
    map_rms: list
    grid_best: Dict[str, float]
    fitted: Dict[str, float]
    surrogate_rms: float
    path: Dict[str, list]
    verify_eps: list
    verify_means: List[float]
    verify_rms: float
    verify_max_dev: float
    tol: float
    within_tol: bool
    increasing: bool
    diameter: float
    objective: str
    verified: list
    plain_runs: int

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@functools.lru_cache(maxsize=64)
def _cell(seed: int, config: CellConfig) -> Cell:
    return load_cell(seed, config)


def member_compression(member):
    """The compression of a member ``(config, seed, ratio, theta items, protocol items)``: its
    cell loaded by seed (once per process), :func:`jaxseep.cell.compress` at that point."""
    config, seed, ratio, theta, protocol = member
    return compress(_cell(int(seed), config), None if ratio is None else float(ratio),
                    theta=dict(theta) or None, **dict(protocol))


def _table_member(member) -> dict:
    """One exact compression (:func:`member_compression`) -> its ``ε*``, status and diameter
    (module level: a worker process runs it)."""
    r = member_compression(member)
    return {"eps_star": r.eps_star, "status": r.status, "diameter": float(r.diameter)}


def _member_key(member) -> str:
    config, seed, ratio, theta, protocol = member
    return json.dumps({"config": config.digest()[:16], "seed": seed, "kmp_ratio": ratio,
                       "theta": dict(theta), "protocol": dict(protocol)}, sort_keys=True)


def _eps_value(row: dict, eps_max: float) -> float:
    if row["status"] == "seeped":
        return float(row["eps_star"])
    return 0.0 if row["status"] == "seeped_before_compression" else float(eps_max)


def _features(z, xp=np):
    """The full quadratic's features of log-parameter offsets ``z`` (rows: points), in the
    array module ``xp`` (numpy for the least squares, jax.numpy for the optimiser)."""
    z = xp.atleast_2d(z)
    cols = [xp.ones(z.shape[0])] + [z[:, i] for i in range(z.shape[1])]
    cols += [z[:, i] * z[:, j] for i in range(z.shape[1]) for j in range(i, z.shape[1])]
    return xp.stack(cols, axis=1)


def fit_table(params: Sequence[str] = ("k_cytoplasm", "bond_rest"), *,
              factors=(0.5, 1.0, 2.0), ratios=None, targets=None,
              map_seeds: Sequence[int] = (0, 1), verify_seeds: Sequence[int] = tuple(range(8)),
              config: Optional[CellConfig] = None, tol: float = 0.03, plate_speed: float = 0.025,
              eps_max: float = 0.7, dt: Optional[float] = None, workers=None,
              table: Optional[str] = None, optimizer_steps: int = 300,
              learning_rate: float = 0.05, objective: str = "rms", corrections: int = 0,
              progress=None) -> EnsembleFit:
    """Fit ``params`` (two or more of :data:`FIT_PARAMS`) of the cell ``config`` (default: the
    default recipe) to the table (``ratios``, ``targets``; default the paper's,
    :data:`jaxseep.cell.PAPER_TABLE`) by the module's surrogate method: a grid of
    ``factors`` (each times the recipe's value: one sequence for every parameter, or a dict
    name -> its own sequence) run on ``map_seeds``, the
    quadratic surrogate minimised by optax within the grid's box, verified on
    ``verify_seeds``. ``tol``: the target's largest deviation of a seed mean. Protocol:
    ``plate_speed`` [µm/s], ``eps_max``, ``dt`` [s] as :func:`jaxseep.cell.compress`.
    ``workers``, ``table``: :func:`jaxseep.distribute.run_members` (``table``: a partial table
    to resume from). Cost: ``prod(len(factors)) len(map_seeds) len(ratios)`` plus
    ``(1 + corrections) len(verify_seeds) len(ratios)`` plain runs. ``objective``: ``"rms"``
    (of the seed means against the targets) or ``"max"`` (their largest deviation);
    ``corrections``: verified re-minimisations of the surrogate corrected by the last
    verification's residual (module docstring). ``progress(done, total)`` after each run.
    Raises ``ValueError`` naming the argument before any run."""
    import jax
    import jax.numpy as jnp
    import optax

    from jaxseep.distribute import run_members

    params = tuple(params)
    if len(params) < 2 or len(set(params)) != len(params) or not set(params) <= set(FIT_PARAMS):
        raise ValueError(f"params: two or more distinct names of {FIT_PARAMS}, got {params!r}")
    if not isinstance(factors, dict):
        factors = {n: factors for n in params}
    if set(factors) != set(params):
        raise ValueError(f"factors: one sequence for every parameter, or a dict with exactly "
                         f"the names {params!r}, got {sorted(factors)!r}")
    factors = {n: sorted(float(f) for f in factors[n]) for n in params}
    for n, fs in factors.items():
        if len(fs) < 3 or not all(math.isfinite(f) and f > 0 for f in fs):
            raise ValueError(f"factors: three or more positive numbers for {n} (a quadratic "
                             f"needs three levels), got {fs!r}")
    if ratios is None and targets is None:
        ratios, targets = list(PAPER_TABLE), list(PAPER_TABLE.values())
    if ratios is None or targets is None or len(ratios) != len(targets) or not ratios:
        raise ValueError("ratios: give both ratios and targets (one target per ratio), or "
                         "neither (the paper's table)")
    ratios, targets = [float(r) for r in ratios], [float(t) for t in targets]
    if not all(math.isfinite(r) and r > 0 for r in ratios):
        raise ValueError(f"ratios: positive numbers, got {ratios!r}")
    if not (0 < eps_max < 1) or not all(0 < t < eps_max for t in targets):
        raise ValueError(f"targets: each in (0, eps_max={eps_max}), got {targets!r}")
    for name, seeds in (("map_seeds", map_seeds), ("verify_seeds", verify_seeds)):
        if not seeds or not all(isinstance(s, (int, np.integer)) and s >= 0 for s in seeds):
            raise ValueError(f"{name}: a non-empty sequence of non-negative integers, "
                             f"got {seeds!r}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise ValueError(f"tol: must be positive, got {tol!r}")
    if objective not in ("rms", "max"):
        raise ValueError(f"objective: 'rms' or 'max', got {objective!r}")
    if not (isinstance(corrections, int) and corrections >= 0):
        raise ValueError(f"corrections: a non-negative integer, got {corrections!r}")
    if not (isinstance(optimizer_steps, int) and optimizer_steps >= 1):
        raise ValueError(f"optimizer_steps: a positive integer, got {optimizer_steps!r}")
    config = CellConfig() if config is None else config
    probe = _cell(int(map_seeds[0]), config)
    cfg, _, p0, s0 = prepare(probe, ratios[0], None, dt)
    base = dict(zip(params, (float(v) for v in point_values(p0, s0, cfg.n_membrane, params))))
    for name, v in base.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"params: {name} = {v!r} in this recipe; a relative grid needs a "
                             f"positive value")
    protocol = tuple(sorted({"plate_speed": float(plate_speed), "eps_max": float(eps_max),
                             **({} if dt is None else {"dt": float(dt)})}.items()))
    grid = {n: [base[n] * f for f in factors[n]] for n in params}
    points = list(itertools.product(*(range(len(factors[n])) for n in params)))

    def member(seed, ratio, point):
        theta = tuple((n, float(grid[n][k])) for n, k in zip(params, point)
                      if factors[n][k] != 1.0)
        return (config, int(seed), float(ratio), theta, protocol)

    map_members = [member(s, r, pt) for pt in points for s in map_seeds for r in ratios]
    total = len(map_members) + (1 + corrections) * len(verify_seeds) * len(ratios)
    count = {"n": 0}

    def tick(done, _):
        if progress is not None:
            progress(count["n"] + done, total)

    rows = run_members(_table_member, map_members, workers=workers, table=table,
                       key=_member_key, progress=tick)
    count["n"] = len(map_members)
    eps = np.array([_eps_value(r, eps_max) for r in rows], float)
    shape = tuple(len(factors[n]) for n in params)
    means = eps.reshape((len(points), len(map_seeds), len(ratios))).mean(axis=1)
    tgt = np.asarray(targets, float)
    rms = np.sqrt(np.mean((means - tgt) ** 2, axis=1))

    logf = {n: np.log(np.asarray(factors[n])) for n in params}
    z = np.array([[logf[n][k] for n, k in zip(params, pt)] for pt in points])
    coef, *_ = np.linalg.lstsq(_features(z), means, rcond=None)  # (features, ratios)
    lo = jnp.asarray([logf[n][0] for n in params])
    hi = jnp.asarray([logf[n][-1] for n in params])
    coef_j, tgt_j = jnp.asarray(coef), jnp.asarray(tgt)

    def surrogate(zv, offset):
        return (_features(zv, jnp) @ coef_j)[0] + offset

    def loss(zv, offset):
        dev = surrogate(zv, offset) - tgt_j
        if objective == "rms":
            return jnp.sqrt(jnp.mean(dev ** 2))
        return _SMOOTH_MAX * jax.nn.logsumexp(jnp.abs(dev) / _SMOOTH_MAX)

    def rms_max(means):
        dev = np.asarray(means) - tgt
        return float(np.sqrt(np.mean(dev ** 2))), float(np.abs(dev).max())

    value_and_grad = jax.jit(jax.value_and_grad(loss))
    surrogate_j = jax.jit(surrogate)
    opt = optax.adam(learning_rate)

    def minimise(z0, offset):
        zv, state, path = jnp.asarray(z0), opt.init(jnp.asarray(z0)), []
        for _ in range(optimizer_steps):
            val, g = value_and_grad(zv, offset)
            path.append((zv, float(val) if objective == "rms"
                         else rms_max(surrogate_j(zv, offset))[1]))
            upd, state = opt.update(g, state, zv)
            zv = jnp.clip(optax.apply_updates(zv, upd), lo, hi)
        return min(path, key=lambda p: p[1])[0], path

    def values(zv):
        return {n: float(base[n] * math.exp(float(zv[i]))) for i, n in enumerate(params)}

    k_best = int(np.argmin(rms))
    grid_best = {**{n: float(grid[n][k]) for n, k in zip(params, points[k_best])},
                 "rms": float(rms[k_best])}
    offset = jnp.zeros(len(ratios))
    z_fit, steps = minimise(z[k_best], offset)
    path = [{**values(zv), objective: val} for zv, val in steps]
    path = path[:: max(1, len(path) // 50)] + [path[-1]]
    first_rms = (min(val for _, val in steps) if objective == "rms"
                 else rms_max(surrogate_j(z_fit, offset))[0])

    verified, vruns = [], []
    for k in range(1 + corrections):
        if k:
            offset = jnp.asarray(verified[-1]["means"]) - surrogate_j(z_fit, 0 * offset)
            z_fit, _ = minimise(z_fit, offset)
        point = values(z_fit)
        theta = tuple((n, point[n]) for n in params)
        vrows = run_members(_table_member,
                            [(config, int(s), float(r), theta, protocol)
                             for s in verify_seeds for r in ratios],
                            workers=workers, table=table, key=_member_key, progress=tick)
        count["n"] += len(vrows)
        veps = np.array([_eps_value(r, eps_max) for r in vrows], float).reshape(
            len(verify_seeds), len(ratios))
        vmeans = veps.mean(axis=0)
        v_rms, v_max = rms_max(vmeans)
        verified.append({"point": point,
                         "predicted": np.asarray(surrogate_j(z_fit, offset)).tolist(),
                         "means": vmeans.tolist(), "rms": v_rms, "max_dev": v_max})
        vruns.append((veps, vrows))
        if k < corrections and point in [v["point"] for v in verified[:-1]]:
            break  # the corrected minimum is a point verified already
    k_best = min(range(len(verified)),
                 key=lambda k: verified[k]["rms" if objective == "rms" else "max_dev"])
    best = verified[k_best]
    veps, vrows = vruns[k_best]
    vmeans = veps.mean(axis=0)
    return EnsembleFit(
        params=params, base=base, grid=grid, ratios=ratios, targets=targets,
        map_seeds=[int(s) for s in map_seeds], verify_seeds=[int(s) for s in verify_seeds],
        eps_max=float(eps_max), map_means=means.reshape(shape + (len(ratios),)).tolist(),
        map_rms=rms.reshape(shape).tolist(), grid_best=grid_best, fitted=best["point"],
        surrogate_rms=first_rms,
        path={k: [p[k] for p in path] for k in path[0]},
        verify_eps=veps.tolist(), verify_means=vmeans.tolist(),
        verify_rms=best["rms"], verify_max_dev=best["max_dev"], tol=float(tol),
        within_tol=bool(best["max_dev"] <= tol),
        increasing=bool(np.all(np.diff(vmeans[np.argsort(ratios)]) > 0)),
        diameter=float(np.mean([r["diameter"] for r in vrows])),
        objective=objective, verified=verified,
        plain_runs=len(map_members) + sum(len(r) for _, r in vruns))
