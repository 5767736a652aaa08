"""Analytic suite: accuracy, speed and the time-vs-error Pareto front of the max-seepage solver.

Issue 2 (targets) and issue 7 (analytic suite). Everything is compared with the independent
mpmath reference ``jaxseep.analytic.reference`` (docs/theory.md eq. (8)–(10) evaluated literally at 40 digits).

1. Accuracy (float64 and float32, linear law by closed form and by Newton, Hertz by Newton):
   random log-uniform points over ``kmp/kmm`` in [1e-6, 1e6], ``Rp/Rm`` in [1e-2, 1e2], ``Rm``
   in [1e-9, 1e-1] m (eight decades) and ``kmm`` in [1, 1e8] N/m^2, plus the corners of the
   (kmp/kmm, Rp/Rm) box. Points are rounded to float32 first, so the float32 and float64 solves
   see the same inputs and share the reference. Max relative error of ``force`` and ``a_mp``,
   counts of non-finite and unconverged outputs; gradient (all four ``Params`` fields) against
   central differences of the reference (in log-parameters), as the error of the elasticities
   ``d ln F / d ln theta``.
2. Speed: one jitted call on 1e6 Hertzian parameter sets (float64) against the linear closed form
   on the same points in the same process; the gradient of the batch against its value; the
   public wrapper's overhead; Newton iteration counts (the while loop runs until the slowest
   entry is done).
3. Pareto: time per solve against max relative error for this solver (value and gradient,
   float64 and float32), the closed form, a vectorised NumPy dense grid search over ``a_mp``
   (1e2 … 1e5 points per parameter set) and ``scipy.optimize`` per point in a Python loop.

Writes ``results/analytic_speed_accuracy.json`` and ``.png``. ``run(quick=True)`` < 2 min.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import multiprocessing
import os
import time

import numpy as np

from benchmarks._common import log, machine, machine_line, results_dir, timeit, timeit_interleaved, write_json

NAME = "analytic_speed_accuracy"

RANGES = {  # log10 bounds
    "k": (-6.0, 6.0),  # kmp/kmm
    "r": (-2.0, 2.0),  # Rp/Rm
    "rm": (-9.0, -1.0),  # Rm [m]
    "kmm": (0.0, 8.0),  # kmm [N/m^2]
}
TARGETS = {
    "f64_max_rel_err": 1e-12,
    "f32_max_rel_err": 1e-5,
    "hertz_over_closed": 20.0,
    "hertz_over_closed_goal": 10.0,
    "grad_over_value": 3.0,
}
LAW_N = {"linear": 1.0, "hertz": 1.5}


# --------------------------------------------------------------------------------------------
# points and the mpmath reference


def sample_points(n: int, seed: int = 20261212, corners: bool = True) -> dict:
    """``n`` log-uniform points (plus the 4 corners of the k, r box, at random Rm and kmm).

    Values are rounded to float32 (kept as float64), so both precisions solve identical inputs.
    """
    rng = np.random.default_rng(seed)
    logs = {key: rng.uniform(lo, hi, n) for key, (lo, hi) in RANGES.items()}
    if corners:
        ck, cr = np.meshgrid(RANGES["k"], RANGES["r"])
        logs["k"] = np.concatenate([logs["k"], ck.ravel()])
        logs["r"] = np.concatenate([logs["r"], cr.ravel()])
        for key in ("rm", "kmm"):
            lo, hi = RANGES[key]
            logs[key] = np.concatenate([logs[key], rng.uniform(lo, hi, ck.size)])
    rm = 10.0 ** logs["rm"]
    kmm = 10.0 ** logs["kmm"]
    pts = {"kmp": 10.0 ** logs["k"] * kmm, "kmm": kmm, "rm": rm, "rp": 10.0 ** logs["r"] * rm}
    return {key: v.astype(np.float32).astype(np.float64) for key, v in pts.items()}


def _ref_one(args):
    from jaxseep.analytic import reference

    kmp, kmm, rm, rp, n = args
    t0 = time.perf_counter()
    f, a, y = reference.max_seepage(kmp, kmm, rm, rp, n=n)
    return float(f), float(a), float(y), time.perf_counter() - t0


def _ref_grad_one(args, h=1e-12):
    """Elasticities ``d ln F / d ln theta`` of the reference by central differences in log theta."""
    import mpmath as mp

    from jaxseep.analytic import reference

    theta, n = list(args[:4]), args[4]
    with mp.workdps(60):
        f0 = reference.max_seepage(*theta, n=n, dps=50)[0]
        out = []
        for i in range(4):
            up, dn = list(theta), list(theta)
            up[i] = mp.mpf(theta[i]) * mp.exp(h)
            dn[i] = mp.mpf(theta[i]) * mp.exp(-h)
            fu = reference.max_seepage(*up, n=n, dps=50)[0]
            fd = reference.max_seepage(*dn, n=n, dps=50)[0]
            out.append(float((fu - fd) / (2 * h) / f0))
    return out


def _map(fn, items, processes):
    items = list(items)
    if processes <= 1 or len(items) < 8:
        return [fn(x) for x in items]
    ctx = multiprocessing.get_context("spawn")  # jax is initialised here: never fork
    with cf.ProcessPoolExecutor(processes, mp_context=ctx) as ex:
        return list(ex.map(fn, items, chunksize=max(1, len(items) // (8 * processes))))


def reference(points: dict, law: str, idx=None, processes: int = 1) -> dict:
    idx = np.arange(points["kmp"].size) if idx is None else np.asarray(idx)
    n = LAW_N[law]
    rows = _map(
        _ref_one,
        [(points["kmp"][i], points["kmm"][i], points["rm"][i], points["rp"][i], n) for i in idx],
        processes,
    )
    rows = np.array(rows)
    return {"force": rows[:, 0], "a_mp": rows[:, 1], "y": rows[:, 2], "seconds": rows[:, 3]}


def reference_elasticities(points: dict, law: str, idx, processes: int = 1) -> np.ndarray:
    n = LAW_N[law]
    rows = _map(
        _ref_grad_one,
        [(points["kmp"][i], points["kmm"][i], points["rm"][i], points["rp"][i], n) for i in idx],
        processes,
    )
    return np.array(rows)


def linear_reference_selfcheck(points: dict, ref_lin: dict, idx) -> float:
    """Max rel. difference between the mpmath linear reference and the closed form in mpmath."""
    import mpmath as mp

    worst = 0.0
    with mp.workdps(40):
        for j, i in enumerate(idx):
            kmp, kmm, rm, rp = (mp.mpf(points[key][i]) for key in ("kmp", "kmm", "rm", "rp"))
            big_r = 1 + rp / rm
            c = (kmp / kmm) * rp / (rm + rp)
            f = kmm * rm**2 * 2 * c / (1 + c) * (big_r - mp.cbrt(big_r)) * mp.sqrt(1 - big_r ** (-mp.mpf(2) / 3))
            worst = max(worst, float(abs(mp.mpf(ref_lin["force"][j]) / f - 1)))
    return worst


def rel_err(x, ref):
    x = np.asarray(x, np.float64)
    with np.errstate(all="ignore"):
        e = np.abs(x - ref) / np.abs(ref)
    return np.where(np.isfinite(e), e, np.inf)


# --------------------------------------------------------------------------------------------
# jax side


@functools.lru_cache(maxsize=None)
def _jax():
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from jaxseep import analytic
    from jaxseep.analytic import _solve
    from jaxseep.contact import HERTZ, LINEAR

    return jax, jnp, analytic, _solve, {"linear": LINEAR, "hertz": HERTZ}


def _params(points: dict, dtype, idx=None):
    jax, jnp, analytic, _, _ = _jax()
    sel = slice(None) if idx is None else np.asarray(idx)
    return analytic.Params(*(jnp.asarray(points[key][sel], dtype) for key in ("kmp", "kmm", "rm", "rp")))


@functools.lru_cache(maxsize=None)
def _value_fn(law: str, method: str, full: bool):
    jax, jnp, _, _solve, laws = _jax()

    def f(p):
        out = _solve._max_seepage(p, laws[law], method)
        return out if full else out.force

    return jax.jit(f)


CHUNK = 8192


@functools.lru_cache(maxsize=None)
def _chunked_fn(law: str, method: str, chunk: int = CHUNK):
    """The same kernel mapped (``jax.lax.map``) over chunks of ``chunk`` entries of a flat batch
    (padded by repeating the last entry): each chunk's working set stays in cache and its Newton
    loop stops at its own slowest entry. An experiment for the solver's owner, not the API."""
    jax, jnp, analytic, _solve, laws = _jax()

    def f(p):
        n = p.kmp.shape[0]
        m = -(-n // chunk) * chunk
        q = analytic.Params(*(jnp.pad(x, (0, m - n), mode="edge").reshape(-1, chunk) for x in p))
        out = jax.lax.map(lambda z: _solve._max_seepage(z, laws[law], method), q)
        return jax.tree.map(lambda x: x.reshape(-1)[:n], out)

    return jax.jit(f)


@functools.lru_cache(maxsize=None)
def _grad_fn(law: str, method: str):
    """``jax.grad`` of the summed force with respect to all four ``Params`` fields, jitted."""
    jax, jnp, _, _solve, laws = _jax()
    return jax.jit(jax.grad(lambda p: jnp.sum(_solve._max_seepage(p, laws[law], method).force)))


@functools.lru_cache(maxsize=None)
def _jvp_fn(law: str, method: str):
    """Forward mode: one ``jax.jvp`` with tangents on all four fields at once."""
    jax, jnp, _, _solve, laws = _jax()

    def f(p, t):
        return jax.jvp(lambda q: _solve._max_seepage(q, laws[law], method).force, (p,), (t,))

    return jax.jit(f)


@functools.lru_cache(maxsize=None)
def _iterations_fn(law: str):
    """Newton iterations per entry (third output of ``_root.implicit_root``), same setup as the
    solver (follows ``_solve``'s internals, which may change: two call conventions handled)."""
    jax, jnp, _, _solve, laws = _jax()
    from jaxseep.analytic._root import implicit_root

    try:
        from jaxseep.analytic._equilibrium import PAIR

        residual, bracket, _, _ = _solve._kernels(laws[law], PAIR)

        def reduced(p):
            return _solve._reduced(p, PAIR)[:2]
    except (ImportError, TypeError, AttributeError):
        from jaxseep.analytic._params import nondimensional

        residual, bracket, _, _ = _solve._kernels(laws[law])

        def reduced(p):
            return nondimensional(p)[:2]

    def f(p):
        k, r = reduced(p)
        return implicit_root(residual, bracket, k, r)[2]

    return jax.jit(f)


def accuracy(points, refs, grad_idx, grad_refs, smoke: bool = False) -> dict:
    """Public API ``analytic.max_seepage`` on all points, float64 and float32, vs the reference.

    ``smoke``: leave out the linear law by Newton (saves compilations in the test suite)."""
    import warnings

    jax, jnp, analytic, _, _ = _jax()
    cases = [("linear", "closed"), ("hertz", "newton")] if smoke else [
        ("linear", "closed"),
        ("linear", "newton"),
        ("hertz", "newton"),
    ]
    out = {}
    for dtype in ("float64", "float32"):
        p = _params(points, getattr(jnp, dtype))
        for law, method in cases:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m = analytic.max_seepage(p, law, method=method)
            ref = refs[law]
            fields = {key: np.asarray(getattr(m, key), np.float64) for key in ("force", "a_mp", "y")}
            e = {key: rel_err(fields[key], ref[key]) for key in fields}
            worst = int(np.argmax(e["force"]))
            finite = np.all([np.isfinite(np.asarray(getattr(m, key))) for key in m._fields[:-1]], axis=0)
            row = {
                "dtype": dtype,
                "law": law,
                "method": method,
                "n_points": int(p.kmp.size),
                "out_dtype": str(m.force.dtype),
                "max_rel_err_force": float(e["force"].max()),
                "median_rel_err_force": float(np.median(e["force"])),
                "max_rel_err_a_mp": float(e["a_mp"].max()),
                "max_rel_err_y": float(e["y"].max()),
                "n_nonfinite": int((~finite).sum()),
                "n_unconverged": int((~np.asarray(m.converged)).sum()),
                "worst_point": {
                    "kmp/kmm": points["kmp"][worst] / points["kmm"][worst],
                    "rp/rm": points["rp"][worst] / points["rm"][worst],
                    "rm": points["rm"][worst],
                },
            }
            # gradient (all four fields) as elasticities d ln F / d ln theta, vs the reference
            if law == "hertz" or method == "closed":
                g_all = _grad_fn(law, method)(p)  # all points (stress: finite), one compile
                theta = np.stack([points[key][grad_idx] for key in ("kmp", "kmm", "rm", "rp")], axis=1)
                theta = theta.astype(dtype).astype(np.float64)
                gnp = np.stack([np.asarray(x, np.float64)[grad_idx] for x in g_all], axis=1)
                el = gnp * theta / np.asarray(m.force, np.float64)[grad_idx][:, None]
                gref = grad_refs[law]
                el_err = np.abs(el - gref)
                el_err = np.where(np.isfinite(el_err), el_err, np.inf)
                comp_rel = rel_err(el, gref)
                row.update(
                    {
                        "grad_n_points": int(len(grad_idx)),
                        "grad_max_abs_err_elasticity": float(el_err.max()),
                        "grad_max_rel_err_component": float(comp_rel.max()),
                        "grad_median_rel_err_component": float(np.median(comp_rel)),
                        "grad_n_nonfinite_all_points": int(
                            sum((~np.isfinite(np.asarray(x))).sum() for x in g_all)
                        ),
                    }
                )
            out[f"{law}_{method}_{dtype}"] = row
            log(
                f"  accuracy {law:6s} {method:6s} {dtype}: max rel err force {row['max_rel_err_force']:.2e}"
                f" a_mp {row['max_rel_err_a_mp']:.2e} nonfinite {row['n_nonfinite']}"
                f" unconverged {row['n_unconverged']}"
                + (f" grad(elast.) {row['grad_max_abs_err_elasticity']:.2e}" if "grad_n_points" in row else "")
            )
    return out


def speed(n: int, rounds: int, seed: int = 7, extended: bool = True) -> dict:
    """Batch timings (``n`` = 1e6 points), all in this process, in interleaved rounds.

    ``n < 10_000`` is a smoke run (tests): only what the Pareto rows need, to save compilations.
    The Hertz law uses ``method="newton"`` (what ``"auto"`` means for it), so that kernels compiled
    for :func:`accuracy` are reused when the shapes agree.
    """
    smoke = n < 10_000
    import warnings

    jax, jnp, analytic, _, _ = _jax()
    pts = sample_points(n, seed=seed, corners=False)
    p64 = _params(pts, jnp.float64)
    p32 = _params(pts, jnp.float32)
    tangent = analytic.Params(*(x * 1e-3 for x in p64))

    def public():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return analytic.max_seepage(p64, "hertz")

    # the cost of the while loop running until the slowest entry is done: the same kernel on a
    # batch made of "easy" entries only (<= median iterations), timed with the others
    its = np.asarray(_iterations_fn("hertz")(p64))
    easy = np.flatnonzero(its <= np.median(its))
    p_easy = _params(pts, jnp.float64, easy[np.arange(n) % easy.size])
    its_easy = np.asarray(_iterations_fn("hertz")(p_easy))

    fns = {
        "closed_linear_f64": lambda: _value_fn("linear", "auto", True)(p64),
        "hertz_newton_f64": lambda: _value_fn("hertz", "newton", True)(p64),
        "hertz_newton_f64_grad": lambda: _grad_fn("hertz", "newton")(p64),
    }
    if not smoke:
        fns.update({
            "closed_linear_f32": lambda: _value_fn("linear", "auto", True)(p32),
            "hertz_newton_f32": lambda: _value_fn("hertz", "newton", True)(p32),
            "hertz_newton_f32_grad": lambda: _grad_fn("hertz", "newton")(p32),
            "hertz_newton_f64_easy_batch": lambda: _value_fn("hertz", "newton", True)(p_easy),
            "closed_linear_f64_force_only": lambda: _value_fn("linear", "auto", False)(p64),
            "hertz_newton_f64_force_only": lambda: _value_fn("hertz", "newton", False)(p64),
            "linear_newton_f64": lambda: _value_fn("linear", "newton", True)(p64),
        })
    if extended:
        fns.update({
            "hertz_newton_f64_jvp": lambda: _jvp_fn("hertz", "newton")(p64, tangent),
            "closed_linear_f64_grad": lambda: _grad_fn("linear", "auto")(p64),
            "hertz_public_api_f64": public,
            f"hertz_newton_f64_chunked{CHUNK}": lambda: _chunked_fn("hertz", "newton")(p64),
            f"closed_linear_f64_chunked{CHUNK}": lambda: _chunked_fn("linear", "auto")(p64),
        })
    fast = {key: 3 for key in fns if key.startswith("closed")}
    if extended:  # the chunked variant gives the same numbers
        a = _chunked_fn("hertz", "newton")(p64).force
        b = _value_fn("hertz", "newton", False)(p64)
        chunk_diff = float(jnp.max(jnp.abs(a / b - 1)))
        assert chunk_diff < 1e-13, f"chunked solve differs by {chunk_diff:.1e}"
        log(f"  chunked vs one batch: max rel. difference {chunk_diff:.1e}")
    t = timeit_interleaved(fns, rounds=rounds, inner=fast)
    for key, v in t.items():
        log(f"  speed {key:30s} min {v['min'] * 1e3:9.2f} ms  median {v['median'] * 1e3:9.2f} ms")

    its32 = its if smoke else np.asarray(_iterations_fn("hertz")(p32))
    # latency of one parameter set per call (what a Python loop over points would pay)
    p1 = analytic.Params(*(float(x[0]) for x in (pts["kmp"], pts["kmm"], pts["rm"], pts["rp"])))

    def public1():
        return analytic.max_seepage(p1, "hertz")

    t["hertz_public_api_f64_one_point"] = timeit(public1, repeats=5, min_time=0.1)
    if not smoke:
        t["hertz_kernel_f64_one_point"] = timeit(lambda: _value_fn("hertz", "newton", True)(p1), repeats=5,
                                                 min_time=0.1)
    for key in [k for k in t if k.endswith("_one_point")]:
        log(f"  speed {key:30s} min {t[key]['min'] * 1e6:9.1f} µs  median {t[key]['median'] * 1e6:9.1f} µs")

    def ratio(a, b, stat="min"):
        return t[a][stat] / t[b][stat] if a in t and b in t else None

    def paired(a, b):  # median over rounds of the per-round ratio
        if a not in t or b not in t:
            return None
        return float(np.median(np.array(t[a]["samples"]) / np.array(t[b]["samples"])))

    ratios = {
        "hertz_over_closed": ratio("hertz_newton_f64", "closed_linear_f64"),
        "hertz_over_closed_paired_median": paired("hertz_newton_f64", "closed_linear_f64"),
        "hertz_over_closed_force_only": ratio("hertz_newton_f64_force_only", "closed_linear_f64_force_only"),
        "grad_over_value": ratio("hertz_newton_f64_grad", "hertz_newton_f64_force_only"),
        "grad_over_value_paired_median": paired("hertz_newton_f64_grad", "hertz_newton_f64_force_only"),
        "grad_over_full_value": ratio("hertz_newton_f64_grad", "hertz_newton_f64"),
        "grad_over_value_f32": ratio("hertz_newton_f32_grad", "hertz_newton_f32"),
        "linear_newton_over_closed": ratio("linear_newton_f64", "closed_linear_f64"),
        "f32_over_f64_hertz": ratio("hertz_newton_f32", "hertz_newton_f64"),
        "easy_batch_over_closed": ratio("hertz_newton_f64_easy_batch", "closed_linear_f64"),
        "easy_batch_over_full_batch": ratio("hertz_newton_f64_easy_batch", "hertz_newton_f64"),
    }
    if extended:
        ratios["jvp_over_value"] = ratio("hertz_newton_f64_jvp", "hertz_newton_f64_force_only")
        ratios["public_api_over_kernel"] = ratio("hertz_public_api_f64", "hertz_newton_f64")
        ratios["public_api_over_kernel_paired_median"] = paired("hertz_public_api_f64", "hertz_newton_f64")
        ratios["public_api_overhead_s"] = t["hertz_public_api_f64"]["min"] - t["hertz_newton_f64"]["min"]
        ratios["hertz_chunked_over_closed"] = ratio(f"hertz_newton_f64_chunked{CHUNK}", "closed_linear_f64")
        ratios["hertz_chunked_over_unchunked_paired_median"] = paired(
            f"hertz_newton_f64_chunked{CHUNK}", "hertz_newton_f64")
        ratios["hertz_chunked_over_closed_chunked"] = ratio(
            f"hertz_newton_f64_chunked{CHUNK}", f"closed_linear_f64_chunked{CHUNK}")
    ratios = {key: v for key, v in ratios.items() if v is not None}
    if "grad_over_value" not in ratios:  # smoke: no force-only timing
        ratios["grad_over_value"] = ratio("hertz_newton_f64_grad", "hertz_newton_f64")
    iterations = {
        "f64": {
            "mean": float(its.mean()),
            "median": float(np.median(its)),
            "p90": float(np.percentile(its, 90)),
            "p99": float(np.percentile(its, 99)),
            "max": int(its.max()),
            "histogram": np.bincount(its).tolist(),
        },
        "f32": {"mean": float(its32.mean()), "max": int(its32.max())},
        "easy_batch_max": int(its_easy.max()),
        "seconds_per_loop_iteration": t["hertz_newton_f64"]["min"] / max(int(its.max()), 1),
    }
    for key, v in ratios.items():
        log(f"  ratio {key:32s} {v:8.3f}")
    log(f"  iterations f64: mean {its.mean():.1f}, median {np.median(its):.0f}, p99 "
        f"{iterations['f64']['p99']:.0f}, max {its.max()} (easy batch max {its_easy.max()})")
    return {"n": n, "rounds": rounds, "times_s": t, "ratios": ratios, "iterations": iterations}


# --------------------------------------------------------------------------------------------
# baselines a scientist would write: NumPy dense grid search, scipy per point


def _hertz_fseep_np(a, kmp, kmm, rm, rp):
    """docs/theory.md eq. (17), (10), (9), (8) literally, NumPy; NaN off the branch."""
    reff = rm * rp / (rm + rp)
    fmp = kmp * np.sqrt(reff) * a**1.5  # (17)
    a_mm = fmp * rm / (kmm * rm * (rm + rp - a) - fmp)  # (10)
    y2 = (rm + rp - a) ** 2 - (rm + a_mm) ** 2  # (9)
    y = np.sqrt(np.where((y2 >= 0) & (a_mm >= 0), y2, np.nan))
    return 2 * kmm * rm * a_mm * y / (rm + a_mm)  # (8)


def _upper_bound_np(kmp, kmm, rm, rp):
    """On the branch ``a_mp < Rp`` and ``Fmp < kmm Rm Rp`` (at ``Y = 0``, ``Fmp = kmm Rm a_mm``,
    ``a_mm = Rp - a_mp``): the interval a careful scientist would search."""
    reff = rm * rp / (rm + rp)
    return np.minimum(rp, (kmm * rm * rp / (kmp * np.sqrt(reff))) ** (2.0 / 3.0))


def grid_search_np(kmp, kmm, rm, rp, m: int, chunk_elems: int = 2_000_000):
    """Dense grid of ``m`` points per parameter set on ``(0, a_hi]``, vectorised over the batch."""
    out = np.empty(kmp.size)
    b = max(1, chunk_elems // m)
    frac = np.linspace(0.0, 1.0, m + 1)[1:]
    for s in range(0, kmp.size, b):
        sl = slice(s, s + b)
        a_hi = _upper_bound_np(kmp[sl], kmm[sl], rm[sl], rp[sl])
        a = a_hi[:, None] * frac[None, :]
        f = _hertz_fseep_np(a, kmp[sl, None], kmm[sl, None], rm[sl, None], rp[sl, None])
        out[sl] = np.nanmax(f, axis=1)
    return out


def scipy_bounded(kmp, kmm, rm, rp):
    """``scipy.optimize.minimize_scalar(method="bounded")`` per point in a Python loop.

    ``xatol`` relative to the interval (the default absolute 1e-5 means nothing at Rm = 1e-9 m).
    """
    from scipy.optimize import minimize_scalar

    out = np.empty(kmp.size)
    for i in range(kmp.size):
        args = (kmp[i], kmm[i], rm[i], rp[i])
        hi = _upper_bound_np(*args)
        res = minimize_scalar(
            lambda a: -np.nan_to_num(_hertz_fseep_np(a, *args)),
            bounds=(0.0, hi),
            method="bounded",
            options={"xatol": 1e-12 * hi},
        )
        out[i] = -res.fun
    return out


def scipy_brentq(kmp, kmm, rm, rp):
    """``scipy.optimize.brentq`` on a central-difference ``dFseep/da_mp`` per point, bracket from
    the sign change on a coarse 64-point grid."""
    from scipy.optimize import brentq

    out = np.empty(kmp.size)
    for i in range(kmp.size):
        args = (kmp[i], kmm[i], rm[i], rp[i])
        hi = _upper_bound_np(*args)
        h = 1e-6 * hi

        def df(a):
            return (np.nan_to_num(_hertz_fseep_np(a + h, *args)) - np.nan_to_num(_hertz_fseep_np(a - h, *args))) / (2 * h)

        grid = np.linspace(0, hi, 65)[1:-1]
        d = np.array([df(a) for a in grid])
        j = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))
        if j.size == 0:
            out[i] = np.nan
            continue
        a_star = brentq(df, grid[j[0]], grid[j[0] + 1], xtol=1e-15 * hi, rtol=4 * np.finfo(float).eps)
        out[i] = _hertz_fseep_np(a_star, *args)
    return out


def _time_np(fn, repeats=3):
    ts = []
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fn()
        ts.append(time.perf_counter() - t0)
    return res, min(ts), float(np.median(ts))


def pareto(points, refs, acc, spd, grid_sizes, n_grid, n_grid_big, n_scipy) -> list:
    n1e6 = spd["n"]
    t = spd["times_s"]
    rows = []

    def tmin(key):
        return t[key]["min"] if key in t else None

    def add(label, family, law, dtype, kind, time_total, n_time, err, n_err, **extra):
        if time_total is None:
            return
        row = {
            "label": label,
            "family": family,
            "law": law,
            "dtype": dtype,
            "kind": kind,  # value | gradient
            "seconds_per_solve": time_total / n_time,
            "max_rel_err": err,
            "n_timed": n_time,
            "n_error_points": n_err,
        }
        row.update(extra)
        rows.append(row)
        log(f"  pareto {label:40s} {row['seconds_per_solve']:.3e} s/solve  max rel err {err:.2e}")

    n_acc = acc["hertz_newton_float64"]["n_points"]
    ng = acc["hertz_newton_float64"]["grad_n_points"]
    add("jaxseep Hertz f64", "jaxseep", "hertz", "float64", "value",
        tmin("hertz_newton_f64"), n1e6, acc["hertz_newton_float64"]["max_rel_err_force"], n_acc)
    add("jaxseep Hertz f32", "jaxseep", "hertz", "float32", "value",
        tmin("hertz_newton_f32"), n1e6, acc["hertz_newton_float32"]["max_rel_err_force"], n_acc)
    add("jaxseep Hertz f64 grad", "jaxseep", "hertz", "float64", "gradient",
        tmin("hertz_newton_f64_grad"), n1e6, acc["hertz_newton_float64"]["grad_max_abs_err_elasticity"], ng,
        error_measure="max abs error of d ln F / d ln theta, all four fields")
    add("jaxseep Hertz f32 grad", "jaxseep", "hertz", "float32", "gradient",
        tmin("hertz_newton_f32_grad"), n1e6, acc["hertz_newton_float32"]["grad_max_abs_err_elasticity"], ng,
        error_measure="max abs error of d ln F / d ln theta, all four fields")
    add("jaxseep Hertz f64, 1 point per call", "jaxseep", "hertz", "float64", "value",
        tmin("hertz_public_api_f64_one_point"), 1, acc["hertz_newton_float64"]["max_rel_err_force"], n_acc)
    add("closed form (linear) f64", "closed", "linear", "float64", "value",
        tmin("closed_linear_f64"), n1e6, acc["linear_closed_float64"]["max_rel_err_force"], n_acc)
    add("closed form (linear) f32", "closed", "linear", "float32", "value",
        tmin("closed_linear_f32"), n1e6, acc["linear_closed_float32"]["max_rel_err_force"], n_acc)
    if "linear_newton_float64" in acc:
        add("jaxseep Newton (linear) f64", "jaxseep", "linear", "float64", "value",
            tmin("linear_newton_f64"), n1e6, acc["linear_newton_float64"]["max_rel_err_force"], n_acc)

    kmp, kmm, rm, rp = (points[key] for key in ("kmp", "kmm", "rm", "rp"))
    ref = refs["hertz"]["force"]
    for m in grid_sizes:
        nb = n_grid if m < 100_000 else n_grid_big
        sl = slice(0, nb)
        f, tmin, tmed = _time_np(lambda: grid_search_np(kmp[sl], kmm[sl], rm[sl], rp[sl], m))
        e = rel_err(f, ref[sl])
        add(f"NumPy grid {m:.0e}".replace("e+0", "e"), "grid", "hertz", "float64", "value",
            tmin, nb, float(e.max()), nb, grid_points=m, median_rel_err=float(np.median(e)))
    sl = slice(0, n_scipy)
    for label, fn in (("scipy minimize_scalar (loop)", scipy_bounded), ("scipy brentq on dF/da (loop)", scipy_brentq)):
        f, tmin, tmed = _time_np(lambda: fn(kmp[sl], kmm[sl], rm[sl], rp[sl]), repeats=2)
        e = rel_err(f, ref[sl])
        add(label, "scipy", "hertz", "float64", "value", tmin, n_scipy, float(e.max()), n_scipy,
            median_rel_err=float(np.median(e)), n_nonfinite=int((~np.isfinite(f)).sum()))
    add("mpmath reference (40 digits)", "reference", "hertz", "mpmath", "value",
        float(np.sum(refs["hertz"]["seconds"])), n_acc, 0.0, n_acc)
    return rows


ERR_FLOOR = 1e-17
LABEL_OFFSETS = {  # points that sit close together: value below, gradient above
    "jaxseep Hertz f64": (8, -8),
    "jaxseep Hertz f32": (8, -10),
    "jaxseep Hertz f64 grad": (8, 5),
    "jaxseep Hertz f32 grad": (8, 5),
    "jaxseep Newton (linear) f64": (8, 4),
    "jaxseep Hertz f64, 1 point per call": (8, -4),
}


def plot(rows, path, mach_line):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.transforms

    style = {
        "jaxseep": ("tab:blue", "o"),
        "closed": ("tab:green", "s"),
        "grid": ("tab:orange", "D"),
        "scipy": ("tab:red", "^"),
        "reference": ("tab:gray", "*"),
    }
    fig, ax = plt.subplots(figsize=(9.5, 6.5), dpi=110)
    grid = [r for r in rows if r["family"] == "grid"]
    if grid:
        ax.plot([max(r["max_rel_err"], ERR_FLOOR) for r in grid], [r["seconds_per_solve"] for r in grid],
                "-", color="tab:orange", alpha=0.5, zorder=1)
    for r in rows:
        color, marker = style[r["family"]]
        x = max(r["max_rel_err"], ERR_FLOOR)
        face = "none" if r["kind"] == "gradient" else color
        ax.scatter([x], [r["seconds_per_solve"]], s=70, marker=marker, facecolors=face,
                   edgecolors=color, linewidths=1.6, zorder=3)
        label = r["label"] + (" (error 0: at floor)" if r["max_rel_err"] < ERR_FLOOR else "")
        offset = LABEL_OFFSETS.get(r["label"], (8, 4))
        ax.annotate(label, (x, r["seconds_per_solve"]), textcoords="offset points",
                    xytext=offset, fontsize=8.5, color=color)
    trans = matplotlib.transforms.blended_transform_factory(ax.transData, ax.transAxes)
    for xv, ls, text in ((1e-12, "--", "f64 target 1e-12 "), (1e-5, ":", "f32 target 1e-5 ")):
        ax.axvline(xv, color="k", ls=ls, lw=0.8)
        ax.text(xv, 1.005, text.strip(), transform=trans, fontsize=8, va="bottom", ha="center")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(ERR_FLOOR / 3, 10)
    ax.set_xlabel("max relative error of max Fseep vs mpmath (gradients: max abs error of d ln F/d ln θ)")
    ax.set_ylabel("time per solve [s]  (batched: batch time / batch size)")
    ax.set_title("Three-particle max seepage force: time per solve vs max error\n"
                 "filled = value, open = gradient (all 4 params); Hertz law unless 'linear'", fontsize=10, pad=16)
    ax.grid(True, which="major", alpha=0.3)
    fig.text(0.01, 0.005, mach_line, fontsize=7, color="0.35")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path)
    plt.close(fig)


# --------------------------------------------------------------------------------------------


def _primary(spd, key):
    """The ratio the targets are checked on: the median over rounds of the per-round ratio (both
    timed back to back), falling back to the ratio of the minima."""
    return spd["ratios"].get(f"{key}_paired_median", spd["ratios"][key])


def run(quick: bool = False, *, out_dir=None, n_acc=None, n_speed=None, n_grad=None, n_loop=None,
        processes=None, rounds=None) -> dict:
    """Run the suite; returns the result dict (also written as JSON + PNG).

    Sizes (full / quick): ``n_acc`` accuracy points 1000 / 80 (+4 corners), ``n_grad`` gradient
    reference points 120 / 12, ``n_speed`` batch 1e6 / 2.5e5, ``n_loop`` points for the scipy
    loops and the 1e5-point grid 200 / 20, ``rounds`` of interleaved timing 11 / 3.
    """
    t_start = time.perf_counter()
    mach = machine()  # at the start: the commit measured, not the one at the end
    out_dir = results_dir(quick) if out_dir is None else out_dir
    n_acc = n_acc if n_acc is not None else (80 if quick else 1000)
    n_speed = n_speed if n_speed is not None else (250_000 if quick else 1_000_000)
    n_grad = min(n_acc + 4, n_grad if n_grad is not None else (12 if quick else 120))
    n_loop = n_loop if n_loop is not None else (20 if quick else 200)
    processes = processes if processes is not None else (1 if quick else min(2, os.cpu_count() or 1))
    rounds = rounds if rounds is not None else (3 if quick else 11)
    log(f"analytic: {n_acc}+4 accuracy points, gradient on {n_grad}, speed batch {n_speed}, rounds {rounds}")

    points = sample_points(n_acc)
    rng = np.random.default_rng(3)
    grad_idx = np.sort(rng.choice(points["kmp"].size, n_grad, replace=False))
    grad_idx[-min(4, n_grad):] = np.arange(points["kmp"].size - min(4, n_grad), points["kmp"].size)  # corners
    grad_idx = np.unique(grad_idx)

    t0 = time.perf_counter()
    refs = {law: reference(points, law, processes=processes) for law in ("linear", "hertz")}
    grad_refs = {law: reference_elasticities(points, law, grad_idx, processes) for law in ("hertz", "linear")}
    t_ref = time.perf_counter() - t0
    selfcheck = linear_reference_selfcheck(points, refs["linear"], np.arange(points["kmp"].size))
    log(f"  reference: {t_ref:.1f} s; linear reference vs closed form in mpmath: {selfcheck:.1e}")

    acc = accuracy(points, refs, grad_idx, grad_refs, smoke=n_speed < 10_000)
    spd = speed(n_speed, rounds, extended=not quick)
    grid_sizes = (100, 1000, 10_000, 100_000)
    rows = pareto(points, refs, acc, spd, grid_sizes,
                  n_grid=min(n_acc, 200 if quick else 1000),
                  n_grid_big=min(n_loop, n_acc), n_scipy=min(n_loop, n_acc))

    f64 = [v for v in acc.values() if v["dtype"] == "float64"]
    f32 = [v for v in acc.values() if v["dtype"] == "float32"]
    checks = {
        "f64_max_rel_err_force<=1e-12": max(v["max_rel_err_force"] for v in f64) <= TARGETS["f64_max_rel_err"],
        "f64_all_finite": all(v["n_nonfinite"] == 0 for v in f64),
        "f64_all_converged": all(v["n_unconverged"] == 0 for v in f64),
        "f32_all_finite": all(v["n_nonfinite"] == 0 for v in f32),
        "f32_max_rel_err_force<=1e-5": max(v["max_rel_err_force"] for v in f32) <= TARGETS["f32_max_rel_err"],
        # ratios of the per-round times (paired median): robust against a lucky minimum of one side
        "hertz_batch_over_closed<=20": _primary(spd, "hertz_over_closed") <= TARGETS["hertz_over_closed"],
        "hertz_batch_over_closed<=10 (goal)": _primary(spd, "hertz_over_closed") <= TARGETS["hertz_over_closed_goal"],
        "grad_over_value<=3": _primary(spd, "grad_over_value") <= TARGETS["grad_over_value"],
    }
    for key, ok in checks.items():
        log(f"  target {key:36s} {'PASS' if ok else 'MISS'}")

    result = {
        "suite": NAME,
        "quick": quick,
        "machine": mach,
        "ranges_log10": RANGES,
        "targets": TARGETS,
        "checks": checks,
        "reference": {
            "module": "jaxseep.analytic.reference (mpmath, dps=40)",
            "seconds_total": t_ref,
            "linear_selfcheck_vs_closed_form_mpmath": selfcheck,
            "gradient": "central differences of the reference in log theta, h=1e-12, 60 digits",
        },
        "accuracy": acc,
        "speed": spd,
        "pareto": rows,
        "seconds_total": None,
    }
    png = os.path.join(out_dir, f"{NAME}.png")
    os.makedirs(out_dir, exist_ok=True)
    plot(rows, png, machine_line(mach) + ("  [quick]" if quick else ""))
    result["seconds_total"] = time.perf_counter() - t_start
    path = write_json(NAME, result, directory=out_dir)
    log(f"  wrote {path} and {png} ({result['seconds_total']:.0f} s)")
    return result


def _fmt_t(sec):
    if sec >= 1.0:
        return f"{sec:.3g} s"
    if sec >= 1e-3:
        return f"{sec * 1e3:.3g} ms"
    if sec >= 1e-6:
        return f"{sec * 1e6:.3g} µs"
    return f"{sec * 1e9:.3g} ns"


def tables(data: dict) -> str:
    """Markdown tables (accuracy, speed, Pareto) from a results dict / JSON."""
    acc, spd, rows = data["accuracy"], data["speed"], data["pareto"]
    t, ratios, its = spd["times_s"], spd["ratios"], spd["iterations"]
    out = [f"Machine: {machine_line(data['machine'])}" + (" (quick run)" if data.get("quick") else ""), ""]
    n_pts = next(iter(acc.values()))["n_points"]
    out += [
        f"**Accuracy** against the mpmath reference ({n_pts} log-uniform points: kmp/kmm 1e-6..1e6, "
        "Rp/Rm 1e-2..1e2, Rm 1e-9..1e-1 m, kmm 1..1e8 N/m², with the box corners); gradient = max abs "
        "error of the elasticities d ln F/d ln θ over all four fields "
        f"({next(v['grad_n_points'] for v in acc.values() if 'grad_n_points' in v)} points):",
        "",
        "| law, method | dtype | max rel. err force | max rel. err a_mp | non-finite | unconverged | gradient err |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in acc.values():
        g = f"{v['grad_max_abs_err_elasticity']:.1e}" if "grad_max_abs_err_elasticity" in v else "–"
        out.append(f"| {v['law']}, {v['method']} | {v['dtype']} | {v['max_rel_err_force']:.1e} | "
                   f"{v['max_rel_err_a_mp']:.1e} | {v['n_nonfinite']} | {v['n_unconverged']} | {g} |")
    n = spd["n"]
    out += [
        "",
        f"**Speed**, one jitted call on {n:,} parameter sets (min of {spd['rounds']} interleaved rounds, median in "
        "brackets; ratios in bold: median over rounds of the per-round ratio):",
        "",
        "| what | time | ratio | target |",
        "|---|---|---|---|",
        f"| linear closed form, f64 (all outputs) | {_fmt_t(t['closed_linear_f64']['min'])} "
        f"({_fmt_t(t['closed_linear_f64']['median'])}) | 1 | |",
        f"| Hertz, safeguarded Newton, f64 (all outputs) | {_fmt_t(t['hertz_newton_f64']['min'])} "
        f"({_fmt_t(t['hertz_newton_f64']['median'])}) | **{ratios['hertz_over_closed_paired_median']:.1f}x** closed "
        f"(paired median; ratio of minima {ratios['hertz_over_closed']:.1f}x) | <= 20x (goal 10x) |",
        f"| Hertz gradient, all 4 fields (`jax.grad` of the summed force) | {_fmt_t(t['hertz_newton_f64_grad']['min'])} | "
        f"**{ratios.get('grad_over_value_paired_median', ratios['grad_over_value']):.2f}x** its value "
        f"(ratio of minima {ratios['grad_over_value']:.2f}x) | <= 3x |",
    ]
    if "jvp_over_value" in ratios:
        out.append(f"| Hertz `jax.jvp`, all 4 tangents | {_fmt_t(t['hertz_newton_f64_jvp']['min'])} | "
                   f"{ratios['jvp_over_value']:.2f}x its value | |")
    if "hertz_newton_f32" in t:
        out.append(f"| Hertz, f32 | {_fmt_t(t['hertz_newton_f32']['min'])} | {ratios['f32_over_f64_hertz']:.2f}x f64 | |")
    if "linear_newton_f64" in t:
        out.append(f"| linear law by Newton, f64 | {_fmt_t(t['linear_newton_f64']['min'])} | "
                   f"{ratios['linear_newton_over_closed']:.1f}x closed | |")
    if "hertz_newton_f64_easy_batch" in t:
        out.append(
            f"| Hertz on a batch of easy entries only (<= {its['easy_batch_max']} iterations) | "
            f"{_fmt_t(t['hertz_newton_f64_easy_batch']['min'])} | {ratios['easy_batch_over_closed']:.1f}x closed"
            + (f", {ratios['easy_batch_over_full_batch']:.2f}x the full batch" if "easy_batch_over_full_batch" in ratios else "")
            + " | |")
    if "hertz_kernel_f64_one_point" in t:
        out.append(f"| one parameter set per call: public API / jitted kernel | "
                   f"{_fmt_t(t['hertz_public_api_f64_one_point']['min'])} / "
                   f"{_fmt_t(t['hertz_kernel_f64_one_point']['min'])} | | |")
    if "hertz_chunked_over_closed" in ratios:
        out.append(f"| Hertz, same kernel `jax.lax.map`-ped over chunks of {CHUNK} (experiment) | "
                   f"{_fmt_t(t[f'hertz_newton_f64_chunked{CHUNK}']['min'])} | "
                   f"{ratios['hertz_chunked_over_closed']:.1f}x closed | |")
    if "public_api_over_kernel" in ratios:
        out.append(f"| public `analytic.max_seepage` (validation + host check) | "
                   f"{_fmt_t(t['hertz_public_api_f64']['min'])} | {ratios['public_api_over_kernel']:.2f}x the kernel "
                   f"(paired median {ratios.get('public_api_over_kernel_paired_median', float('nan')):.2f}x) | |")
    out += [
        "",
        f"Newton iterations per entry (f64): mean {its['f64']['mean']:.1f}, median {its['f64']['median']:.0f}, "
        f"p99 {its['f64']['p99']:.0f}, max {its['f64']['max']}; the vectorised loop runs until the slowest entry is done.",
        "",
        "**Pareto**: time per solve against max relative error of max Fseep (Hertz law unless said; "
        "gradient rows: error of d ln F/d ln θ):",
        "",
        "| method | time per solve | max rel. error | points (error) |",
        "|---|---|---|---|",
    ]
    for r in rows:
        out.append(f"| {r['label']}{' [' + r['kind'] + ']' if r['kind'] == 'gradient' else ''} | "
                   f"{_fmt_t(r['seconds_per_solve'])} | {r['max_rel_err']:.1e} | {r['n_error_points']} |")
    return "\n".join(out) + "\n"


README_START = "<!-- analytic results: "
README_END = "<!-- end analytic results -->"


def update_readme(json_path, readme=None) -> str:
    """Rewrite the analytic block of ``benchmarks/README.md`` (between its markers) from a JSON."""
    import json

    readme = readme or os.path.join(os.path.dirname(os.path.abspath(__file__)), "README.md")
    text = open(readme).read()
    i, j = text.index(README_START), text.index(README_END)
    block = (
        "<!-- analytic results: python -m benchmarks.analytic_speed_accuracy --readme "
        "benchmarks/results/analytic_speed_accuracy.json -->\n### analytic_speed_accuracy\n\n"
        + tables(json.loads(open(json_path).read()))
        + "\n![time per solve vs max relative error](results/analytic_speed_accuracy.png)\n"
    )
    with open(readme, "w") as fh:
        fh.write(text[:i] + block + text[j:])
    return readme


def replot(json_path) -> str:
    """Redraw the PNG next to a JSON written by :func:`run`."""
    import json

    data = json.loads(open(json_path).read())
    png = os.path.splitext(json_path)[0] + ".png"
    plot(data["pareto"], png, machine_line(data["machine"]) + ("  [quick]" if data.get("quick") else ""))
    return png


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="analytic speed/accuracy suite (or: python -m benchmarks --only analytic_speed_accuracy)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--replot", metavar="JSON", help="only redraw the PNG from a results JSON")
    ap.add_argument("--table", metavar="JSON", help="only print the markdown tables of a results JSON")
    ap.add_argument("--readme", metavar="JSON", help="only rewrite the results block of benchmarks/README.md")
    args = ap.parse_args()
    if args.readme:
        print(update_readme(args.readme))
    elif args.table:
        import json

        print(tables(json.loads(open(args.table).read())))
    elif args.replot:
        print(replot(args.replot))
    else:
        run(quick=args.quick)
