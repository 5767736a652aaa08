"""The derivative of the cell's ``ε*`` — a mean over packings — with confidence intervals.

A single packing's ``ε*`` is piecewise constant in every parameter and jumps when the critical
site switches; the derivative of the seed-mean ``ε*`` is the slope within the smooth pieces
*plus* how often, and by how much, the site switches. Estimators that see both difference the
exact ``ε*`` of the same packings (shared seeds: :func:`jaxseep.cell.compress` with ``theta``)
at steps large against the spacing of the jumps:

- ``"fd"``: central differences per parameter, ``(ε*(θ + h e_i) - ε*(θ - h e_i)) / 2h`` per
  seed, ``h = rel_step θ_i``; ``2 P`` runs per seed for ``P`` parameters. With
  ``check_plateau`` the estimate is repeated at ``h/2`` and ``plateau`` says whether the two
  agree within their intervals (a step in the plateau between the jump scale and curvature).
- ``"spsa"``: simultaneous perturbation with antithetic pairs, ``θ ± c Δ∘θ`` with ``Δ`` random
  signs (seeded), ``g_i = (ε*(+) - ε*(-)) / (2 c θ_i Δ_i)``, averaged over ``n_directions``;
  ``2 n_directions`` runs per seed whatever ``P``.

The interval is a Student-t 95% interval over the seeds (each seed's estimate is one sample);
a seed whose run did not seep at one of its points (held to ``eps_max``, or seeped before the
compression) is left out and counted. docs/cell.md describes the estimators and their limits.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, Optional, Sequence

import numpy as np

from jaxseep.cell._build import Cell
from jaxseep.cell._compress import compress, point_values, prepare

__all__ = ["EnsembleGradient", "ensemble_gradient", "ESTIMATORS", "mean_ci95"]

#: The estimators of :func:`ensemble_gradient`.
ESTIMATORS = ("fd", "spsa")


def mean_ci95(samples) -> tuple:
    """``(mean, (lo, hi), n)`` of the finite ``samples``: the Student-t 95% interval of the mean
    (NaN bounds for fewer than two samples)."""
    from scipy.stats import t as student_t

    x = np.asarray([s for s in samples if s is not None and math.isfinite(s)], float)
    n = int(x.size)
    if n == 0:
        return math.nan, (math.nan, math.nan), 0
    mean = float(x.mean())
    if n < 2:
        return mean, (math.nan, math.nan), n
    half = float(student_t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return mean, (mean - half, mean + half), n


@dataclasses.dataclass(frozen=True)
class EnsembleGradient:
    """:func:`ensemble_gradient`'s result (per unit of each parameter: ``ε*`` is dimensionless).

    - ``d_eps_star_mean``, ``ci95``: name -> the mean over seeds and its 95% interval.
    - ``per_seed``: name -> each seed's estimate (None where a run did not seep).
    - ``n_used``: name -> seeds in the mean; ``eps_star``: each seed's ``ε*`` at ``values``.
    - ``values``: the point; ``steps``: name -> the step ``h`` (fd) or ``c θ_i`` (spsa).
    - ``plain_runs``: compressions run (the cost); ``estimator``; ``plateau``: for ``fd`` with
      ``check_plateau``, name -> ``{"half_step": estimate, "ci95": ..., "agrees": bool}``.
    """

    estimator: str
    wrt: tuple
    values: Dict[str, float]
    steps: Dict[str, float]
    d_eps_star_mean: Dict[str, float]
    ci95: Dict[str, tuple]
    per_seed: Dict[str, list]
    n_used: Dict[str, int]
    eps_star: list
    plain_runs: int
    plateau: Optional[dict] = None

    def as_dict(self) -> dict:
        """The ``--ensemble-grad`` part of ``jaxseep cell --json``."""

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        out = {"ensemble_grad_estimator": self.estimator,
               "ensemble_grad_values": dict(self.values),
               "ensemble_grad_steps": dict(self.steps),
               "d_eps_star_mean": {k: num(v) for k, v in self.d_eps_star_mean.items()},
               "d_eps_star_mean_ci95": {k: [num(a), num(b)] for k, (a, b) in self.ci95.items()},
               "d_eps_star_per_seed": {k: [num(v) for v in vs]
                                       for k, vs in self.per_seed.items()},
               "ensemble_grad_n_used": dict(self.n_used),
               "ensemble_grad_plain_runs": self.plain_runs}
        if self.plateau is not None:
            out["ensemble_grad_plateau"] = {
                k: {"half_step": num(p["half_step"]),
                    "ci95": [num(p["ci95"][0]), num(p["ci95"][1])], "agrees": p["agrees"]}
                for k, p in self.plateau.items()}
        return out


def _point(cell, kmp_ratio, names, law, dt):
    config, _, params, state = prepare(cell, kmp_ratio, law, dt)
    return dict(zip(names, point_values(params, state, config.n_membrane, names)))


def ensemble_gradient(cells: Sequence[Cell], kmp_ratio: Optional[float] = None,
                      wrt: Sequence[str] = ("kmp",), *, estimator: str = "fd",
                      rel_step: float = 0.05, n_directions: int = 2, rng_seed: int = 0,
                      check_plateau: bool = False, progress=None, base=None,
                      **compress_kw) -> EnsembleGradient:
    """The derivative of the seed-mean ``ε*`` of ``cells`` (one packing per seed, same recipe)
    at ``kmp/kmm = kmp_ratio`` with respect to ``wrt`` (:class:`jaxseep.dem.Params` fields such
    as ``kmp``, ``kmm``, ``k_cytoplasm``, ``drag``, and ``rm``, ``rp``, ``bond_rest``), with a 95%
    confidence interval from the seeds (see the module docstring). ``rel_step``: the step as a
    fraction of each parameter's value; ``compress_kw``: :func:`jaxseep.cell.compress`'s
    protocol (``plate_speed``, ``eps_max``, ...). ``base``: the :class:`Compression` of each
    cell at the point, if already run (saves one run per seed). ``progress(label, done,
    total)`` is called after each run. Raises ``ValueError`` naming the argument before any
    run."""
    cells = list(cells)
    wrt = tuple(wrt)
    if not cells:
        raise ValueError("cells: give at least one cell (one per seed)")
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator: expected one of {ESTIMATORS}, got {estimator!r}")
    if not wrt or len(set(wrt)) != len(wrt):
        raise ValueError(f"wrt: give distinct parameter names, got {wrt!r}")
    if not (isinstance(rel_step, (int, float)) and 0 < rel_step < 0.5):
        raise ValueError(f"rel_step: must lie in (0, 0.5), got {rel_step!r}")
    if not (isinstance(n_directions, int) and n_directions >= 1):
        raise ValueError(f"n_directions: must be a positive integer, got {n_directions!r}")
    law, dt = compress_kw.get("law"), compress_kw.get("dt")
    values = _point(cells[0], kmp_ratio, wrt, law, dt)  # ValueError for unknown names
    for name, v in values.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"wrt: {name} = {v!r} must be positive to take a relative step")
    if base is not None and len(base) != len(cells):
        raise ValueError(f"base: one Compression per cell, got {len(base)} for {len(cells)}")
    runs = {"n": 0}
    total = len(cells) * ((0 if base is not None else 1)
                          + (2 * len(wrt) * (2 if check_plateau else 1) if estimator == "fd"
                             else 2 * n_directions))

    def eps(cell, theta):
        r = compress(cell, kmp_ratio, theta=theta, **compress_kw)
        runs["n"] += 1
        if progress is not None:
            progress("ensemble gradient", runs["n"], total)
        return r.eps_star

    base = ([eps(c, None) for c in cells] if base is None else [r.eps_star for r in base])

    def central(name, h):
        per = []
        for c in cells:
            hi = eps(c, {name: values[name] + h})
            lo = eps(c, {name: values[name] - h})
            per.append(None if hi is None or lo is None else (hi - lo) / (2.0 * h))
        return per

    per_seed, steps, plateau = {}, {}, None
    if estimator == "fd":
        for name in wrt:
            steps[name] = rel_step * values[name]
            per_seed[name] = central(name, steps[name])
        if check_plateau:
            plateau = {}
            for name in wrt:
                half = central(name, steps[name] / 2.0)
                m_half, ci_half, _ = mean_ci95(half)
                _, ci_full, _ = mean_ci95(per_seed[name])
                agrees = bool(ci_half[0] <= ci_full[1] and ci_full[0] <= ci_half[1])
                plateau[name] = {"half_step": m_half, "ci95": ci_half, "agrees": agrees}
    else:
        rng = np.random.default_rng(np.random.SeedSequence([20261217, int(rng_seed)]))
        signs = rng.choice([-1.0, 1.0], size=(n_directions, len(wrt)))
        for name in wrt:
            steps[name] = rel_step * values[name]
        sums = [[0.0] * len(wrt) for _ in cells]
        ok = [True] * len(cells)
        for d in range(n_directions):
            plus = {n: values[n] + signs[d, i] * steps[n] for i, n in enumerate(wrt)}
            minus = {n: values[n] - signs[d, i] * steps[n] for i, n in enumerate(wrt)}
            for s, c in enumerate(cells):
                hi, lo = eps(c, plus), eps(c, minus)
                if hi is None or lo is None:
                    ok[s] = False
                    continue
                for i, n in enumerate(wrt):
                    sums[s][i] += (hi - lo) / (2.0 * signs[d, i] * steps[n])
        for i, n in enumerate(wrt):
            per_seed[n] = [sums[s][i] / n_directions if ok[s] else None
                           for s in range(len(cells))]
    mean, ci, used = {}, {}, {}
    for name in wrt:
        mean[name], ci[name], used[name] = mean_ci95(per_seed[name])
    return EnsembleGradient(estimator=estimator, wrt=wrt, values=values, steps=steps,
                            d_eps_star_mean=mean, ci95=ci, per_seed=per_seed, n_used=used,
                            eps_star=base, plain_runs=runs["n"], plateau=plateau)
