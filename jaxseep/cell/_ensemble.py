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
- ``"proxy"``: each seed's forward-mode derivative of a differentiable proxy
  (:func:`jaxseep.cell.eps_proxy_grad`): the event-time proxy's derivative over the last
  ``window`` chunks before its crossing (``proxy_window``, default 2; ``None``: the whole run),
  or, with ``proxy_kind="smooth"``, the smoothed first failure ``ε_τ`` differentiated through
  the whole run. One plain run plus one differentiated run per seed whatever ``P``; it sees the
  slope within a packing's smooth piece, not the switches of the critical site, so it is biased
  wherever the switches carry the trend (docs/cell.md, "Ensemble gradients").
- ``"hybrid"``: the proxy as a control variate of the finite differences (multi-fidelity Monte
  Carlo): the proxy on every seed, central differences on the first ``n_fd`` of them,
  ``μ = ȳ_K + β (x̄_N - x̄_K)`` with ``β = cov(x, y) / var(x)`` over the ``K`` seeds with
  both; its variance ``s_y^2 / K (1 - (1 - K/N) ρ^2)``. It gains over the finite differences of
  ``K`` seeds by the factor ``1 / (1 - (1 - K/N) ρ^2)`` in runs only where the per-seed
  correlation ``ρ`` of the two estimates is high.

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
from jaxseep.cell._compress import point_values, prepare, resolve_protocol, run_compression
from jaxseep.cell._protocol import Protocol
from jaxseep.cell._proxies import eps_proxy_grad, proxy_setup
from jaxseep.results import Result

__all__ = ["EnsembleGradient", "ensemble_gradient", "ESTIMATORS", "mean_ci95", "hybrid_ci95"]

#: The estimators of :func:`ensemble_gradient`.
ESTIMATORS = ("fd", "spsa", "proxy", "hybrid")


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


@dataclasses.dataclass(frozen=True, repr=False)
class EnsembleGradient(Result):
    """:func:`ensemble_gradient`'s result (per unit of each parameter: ``ε*`` is dimensionless).

    - ``d_eps_star_mean``, ``ci95``: name -> the mean over seeds and its 95% interval.
    - ``per_seed``: name -> each seed's estimate (None where a run did not seep).
    - ``n_used``: name -> seeds in the mean; ``eps_star``: each seed's ``ε*`` at ``values``.
    - ``values``: the point; ``steps``: name -> the step ``h`` (fd) or ``c θ_i`` (spsa).
    - ``plain_runs``: compressions run (the cost); ``grad_runs``: differentiated proxy runs
      (``proxy``, ``hybrid``; each costs a few plain runs, ``benchmarks/results/
      ensemble_estimators.json``); ``estimator``; ``plateau``: for ``fd`` with
      ``check_plateau``, name -> ``{"half_step": estimate, "ci95": ..., "agrees": bool}``;
      ``correlation``: for ``hybrid``, name -> the per-seed correlation of proxy and finite
      differences (``ρ`` of the module docstring); ``base_runs``: when this call ran the
      compressions at the point itself (no ``base`` given), each seed's
      :meth:`Compression.as_dict` there (else None).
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
    grad_runs: int = 0
    correlation: Optional[Dict[str, float]] = None
    base_runs: Optional[list] = None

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
               "ensemble_grad_plain_runs": self.plain_runs,
               "ensemble_grad_differentiated_runs": self.grad_runs}
        if self.correlation is not None:
            out["ensemble_grad_correlation"] = {k: num(v) for k, v in self.correlation.items()}
        if self.plateau is not None:
            out["ensemble_grad_plateau"] = {
                k: {"half_step": num(p["half_step"]),
                    "ci95": [num(p["ci95"][0]), num(p["ci95"][1])], "agrees": p["agrees"]}
                for k, p in self.plateau.items()}
        return out


def hybrid_ci95(y, x_paired, x_all) -> tuple:
    """``(mean, (lo, hi), rho)``: the control-variate estimate of the mean of ``y`` (the seeds'
    finite differences) with ``x_paired`` (the proxy on the same seeds) and ``x_all`` (the
    proxy on every seed, a superset), ``μ = ȳ + β (x̄_all - x̄)``; its Student-t 95% interval
    with ``K - 2`` degrees of freedom (``K``: the paired seeds). NaN bounds for ``K < 3``."""
    from scipy.stats import t as student_t

    pairs = [(a, b) for a, b in zip(y, x_paired) if a is not None and b is not None
             and math.isfinite(a) and math.isfinite(b)]
    xs = np.asarray([v for v in x_all if v is not None and math.isfinite(v)], float)
    k = len(pairs)
    if k < 3:
        m = float(np.mean([a for a, _ in pairs])) if pairs else math.nan
        return m, (math.nan, math.nan), math.nan
    yk, xk = (np.asarray(v, float) for v in zip(*pairs))
    sx, sy = xk.std(ddof=1), yk.std(ddof=1)
    rho = float(np.corrcoef(xk, yk)[0, 1]) if sx > 0 and sy > 0 else 0.0
    beta = rho * sy / sx if sx > 0 else 0.0
    n = max(int(xs.size), k)
    mean = float(yk.mean() + beta * (xs.mean() - xk.mean()))
    var = sy ** 2 / k * (1.0 - (1.0 - k / n) * rho ** 2)
    half = float(student_t.ppf(0.975, k - 2) * math.sqrt(var))
    return mean, (mean - half, mean + half), rho


def _point(cell, kmp_ratio, names, law, dt):
    config, _, params, state = prepare(cell, kmp_ratio, law, dt)
    return dict(zip(names, point_values(params, state, config.n_membrane, names)))


def ensemble_gradient(cells: Sequence[Cell], kmp_ratio: Optional[float] = None,
                      wrt: Sequence[str] = ("kmp",), *, estimator: str = "fd",
                      rel_step: float = 0.05, n_directions: int = 2, rng_seed: int = 0,
                      check_plateau: bool = False, n_fd: Optional[int] = None,
                      proxy_kind: str = "event", proxy_window: Optional[int] = 2,
                      theta: Optional[Dict[str, float]] = None, progress=None, base=None,
                      workers=1, table=None, protocol: Optional[Protocol] = None,
                      **options) -> EnsembleGradient:
    """The derivative of the seed-mean ``ε*`` of ``cells`` (one packing per seed, same recipe)
    at ``kmp/kmm = kmp_ratio`` with respect to ``wrt`` (:class:`jaxseep.dem.Params` fields such
    as ``kmp``, ``kmm``, ``k_cytoplasm``, ``drag``, and ``rm``, ``rp``, ``bond_rest``), with a 95%
    confidence interval from the seeds (see the module docstring). ``rel_step``: the step as a
    fraction of each parameter's value; ``protocol`` (:class:`jaxseep.cell.Protocol`, its
    fields also as keyword ``options``: ``plate_speed``, ``eps_max``, ...) as
    :func:`jaxseep.cell.compress`. ``base``: the :class:`Compression` of each
    cell at the point, if already run (saves one run per seed). ``n_fd``: for ``hybrid``, the
    seeds (the first ``n_fd`` cells) that also get finite differences (default half, at least
    3); ``proxy_kind`` (``"event"`` or ``"smooth"``) and ``proxy_window``: the proxy of
    ``proxy`` and ``hybrid``. ``theta``: the point's values that differ from the cells'
    recipe (a named recipe's, :func:`jaxseep.cell.recipe`; default none), as
    :func:`jaxseep.cell.compress`'s ``theta`` (the finite-difference and SPSA estimators; the
    proxies are taken at the recipe's point and refuse ``theta``). ``progress(label, done,
    total)`` is called after each run.

    ``workers``: the plain runs of ``fd`` and ``spsa`` (every shifted compression) are
    independent members, run over that many processes of this machine by
    :func:`jaxseep.distribute.run_members` (an int, or a :class:`jaxseep.distribute.Workers`
    pool; ``None``: one per core; default 1: in this process), with the same numbers bit for bit;
    the cells must then be ones :func:`jaxseep.cell.load_cell` gives (shipped or cached: a
    worker loads its cell by seed). ``table``: a partial table (JSON lines) of those runs, so an
    interrupted call resumes without rerunning what it finished.
    Raises ``ValueError`` naming the argument before any run."""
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
    if proxy_kind not in ("event", "smooth"):
        raise ValueError(f"proxy_kind: expected 'event' or 'smooth', got {proxy_kind!r}")
    if proxy_window is not None and not (isinstance(proxy_window, int) and proxy_window >= 1):
        raise ValueError(f"proxy_window: must be None or a positive integer, got {proxy_window!r}")
    if estimator == "hybrid":
        n_fd = max(3, len(cells) // 2) if n_fd is None else n_fd
        if not (isinstance(n_fd, int) and 3 <= n_fd <= len(cells)):
            raise ValueError(f"n_fd: must be an integer from 3 to the number of cells "
                             f"({len(cells)}), got {n_fd!r}")
    protocol = resolve_protocol(protocol, **options)
    theta = dict(theta or {})
    if theta and estimator in ("proxy", "hybrid"):
        raise ValueError(f"theta: the {estimator} estimator differentiates at the recipe's own "
                         f"point; give no theta")
    values = _point(cells[0], kmp_ratio, tuple(dict.fromkeys(wrt + tuple(theta))),
                    protocol.law, protocol.dt)
    values.update({k: float(v) for k, v in theta.items()})
    values = {k: values[k] for k in wrt}
    for name, v in values.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"wrt: {name} = {v!r} must be positive to take a relative step")
    if base is not None and len(base) != len(cells):
        raise ValueError(f"base: one Compression per cell, got {len(base)} for {len(cells)}")
    runs = {"n": 0, "grad": 0}
    n_cd = n_fd if estimator == "hybrid" else len(cells)
    total = (len(cells) * (0 if base is not None else 1)
             + n_cd * 2 * len(wrt) * (2 if check_plateau else 1) * (estimator in ("fd", "hybrid"))
             + len(cells) * 2 * n_directions * (estimator == "spsa")
             + len(cells) * (estimator in ("proxy", "hybrid")))

    index = {id(c): i for i, c in enumerate(cells)}
    planned: Dict[tuple, Optional[float]] = {}
    run_dicts: Dict[tuple, Optional[dict]] = {}
    plan: list = []

    def eps(cell, shifted):
        """A plain run's ε*: planned on the first pass, looked up on the second."""
        key = (index[id(cell)], tuple(sorted((shifted or {}).items())))
        if key in planned:
            return planned[key]
        plan.append(key)
        return 0.0

    def run_plan():
        """Every plain run of the estimator, in the order one process would run them."""
        if base is None:
            for c in cells:
                eps(c, None)
        if estimator in ("fd", "hybrid"):
            for name in wrt:
                h = rel_step * values[name]
                for hh in ((h, h / 2.0) if check_plateau and estimator == "fd" else (h,)):
                    for c in cells[:n_cd]:
                        eps(c, {name: values[name] + hh})
                        eps(c, {name: values[name] - hh})
        elif estimator == "spsa":
            for d in range(n_directions):
                plus = {n: values[n] + signs[d, i] * (rel_step * values[n])
                        for i, n in enumerate(wrt)}
                minus = {n: values[n] - signs[d, i] * (rel_step * values[n])
                         for i, n in enumerate(wrt)}
                for c in cells:
                    eps(c, plus)
                    eps(c, minus)
        eps_of, run_of = _run_plain(cells, plan, kmp_ratio, protocol, theta, workers, table,
                                    progress, total)
        planned.update(eps_of)
        run_dicts.update(run_of)
        runs["n"] += len(plan)

    rng = np.random.default_rng(np.random.SeedSequence([20261217, int(rng_seed)]))
    signs = rng.choice([-1.0, 1.0], size=(n_directions, len(wrt)))
    run_plan()
    base_runs = None
    if base is None:
        base_runs = [run_dicts.get((index[id(c)], ())) for c in cells]
        base_runs = None if any(d is None for d in base_runs) else base_runs
    base = ([eps(c, None) for c in cells] if base is None else [r.eps_star for r in base])

    def proxy_derivatives():
        window = None if proxy_kind == "smooth" else proxy_window
        per = {name: [] for name in wrt}
        for c in cells:
            g = eps_proxy_grad(proxy_setup(c, kmp_ratio, protocol), wrt, window=window)
            runs["grad"] += 1
            runs["n"] += 1 if window is not None else 0  # the plain run that finds the window
            if progress is not None:
                progress("ensemble gradient: differentiated runs", runs["n"] + runs["grad"],
                         total)
            eps_g, d = ((g.eps_smooth, g.d_eps_smooth) if proxy_kind == "smooth"
                        else (g.eps_proxy, g.d_eps_proxy))
            for name in wrt:
                v = d[name]
                per[name].append(v if math.isfinite(eps_g) and math.isfinite(v) else None)
        return per

    def central(name, h):
        per = []
        for c in cells[:n_cd]:
            hi = eps(c, {name: values[name] + h})
            lo = eps(c, {name: values[name] - h})
            per.append(None if hi is None or lo is None else (hi - lo) / (2.0 * h))
        return per

    per_seed, steps, plateau, rho = {}, {}, None, None
    mean, ci, used = {}, {}, {}
    if estimator in ("proxy", "hybrid"):
        x = proxy_derivatives()
    if estimator == "proxy":
        per_seed = x
    elif estimator == "hybrid":
        rho = {}
        for name in wrt:
            steps[name] = rel_step * values[name]
            y = central(name, steps[name])
            per_seed[name] = y + [None] * (len(cells) - n_cd)
            mean[name], ci[name], rho[name] = hybrid_ci95(y, x[name][:n_cd], x[name])
            used[name] = sum(v is not None for v in y)
    elif estimator == "fd":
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
    for name in wrt:
        if name not in mean:
            mean[name], ci[name], used[name] = mean_ci95(per_seed[name])
    return EnsembleGradient(estimator=estimator, wrt=wrt, values=values, steps=steps,
                            d_eps_star_mean=mean, ci95=ci, per_seed=per_seed, n_used=used,
                            eps_star=base, plain_runs=runs["n"], plateau=plateau,
                            grad_runs=runs["grad"], correlation=rho, base_runs=base_runs)


def _plain_member(cell, key, kmp_ratio, protocol, theta):
    """The :func:`jaxseep.distribute.run_members` member of one plain run."""
    from jaxseep.cell._protocol import Protocol as _P

    defaults = _P().as_dict()
    proto = tuple(sorted((k, v) for k, v in protocol.as_dict().items() if v != defaults[k]))
    shifted = dict(key[1])
    return (cell.config, int(cell.seed), None if kmp_ratio is None else float(kmp_ratio),
            tuple(sorted({**theta, **shifted}.items())), proto)


def _plain_run_member(member) -> dict:
    """One plain compression of a table member (:func:`member_compression`) -> its ``ε*``,
    status, diameter and :meth:`Compression.as_dict` (module level: a worker process runs
    it)."""
    from jaxseep.cell._table_fit import member_compression

    r = member_compression(member)
    return {"eps_star": r.eps_star, "status": r.status, "diameter": float(r.diameter),
            "run": r.as_dict()}


def _run_plain(cells, plan, kmp_ratio, protocol, theta, workers, table, progress, total):
    """The ε* of every planned plain run ``(cell index, shifted items)`` and its
    :meth:`Compression.as_dict` (None where a resumed table's line lacks it): in this process
    one after another (``workers == 1`` and no ``table``), or as members of
    :func:`jaxseep.distribute.run_members` (the same numbers, bit for bit)."""
    out, runs = {}, {}
    if workers == 1 and table is None:
        for n, key in enumerate(plan):
            shifted = dict(key[1])
            r = run_compression(cells[key[0]], kmp_ratio, protocol,
                                theta={**theta, **shifted} or None)
            out[key] = r.eps_star
            runs[key] = r.as_dict()
            if progress is not None:
                progress("ensemble gradient: compressions", n + 1, total)
        return out, runs
    from jaxseep import distribute
    from jaxseep.cell._table_fit import _member_key

    if any(c.seed is None for c in cells):
        raise ValueError("workers: fanned-out runs load their cell by seed; these cells have "
                         "none (give workers=1)")
    members = [_plain_member(cells[k[0]], k, kmp_ratio, protocol, theta) for k in plan]
    rows = distribute.run_members(
        _plain_run_member, members, workers=workers, table=table, key=_member_key,
        progress=None if progress is None else
        (lambda d, t: progress("ensemble gradient: compressions", d, total)))
    for key, row in zip(plan, rows):
        out[key] = row["eps_star"] if row["status"] == "seeped" else None
        runs[key] = row.get("run")
    return out, runs
