"""The first compression of a new process: cold (empty persistent compilation cache) and warm
(the cache populated by the cold run) against a second compression in the same process.

Each run is a fresh subprocess that imports jaxseep, calls :func:`jaxseep.enable_compile_cache`
on its own cache folder and times ``jaxseep.cell.compress(load_cell(seed), kmp_ratio)`` twice:
the first call (what a newcomer waits for) and a second, identical one (compiled programs in
memory: the warm baseline). Phases, in order, sharing one cache folder:

- ``cold``: the cache empty; the first call compiles everything.
- ``warm``: the cache holds the cold run's programs; the first call loads them.

Ratios: ``cold_first / second`` and ``warm_first / second`` (``second``: the median of the
phases' second calls, averaged); the issue's target is ``warm_first / second <= 2`` (the CLI has the
cache on by default, the API by one call). jax's monitoring events split each first call into
tracing, lowering to MLIR, XLA compilation and cache retrieval, which says what dominates.

Per-phase results are appended to ``benchmarks/results/first_run.partial.jsonl`` as they come
(a rerun resumes; ``--fresh`` starts over) and the summary goes to
``benchmarks/results/first_run.json``. ``python benchmarks/first_run.py [--quick] [--fresh]``
(``--quick``: a short compression, ``eps_max`` 0.05, results under ``results/quick``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import log, results_dir, write_json  # noqa: E402

PHASES = ("cold", "warm")

#: jax.monitoring duration events, summed per first and second call
_DURATIONS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
    "/jax/compilation_cache/cache_retrieval_time_sec": "cache_retrieval_s",
}


def _child(cache: str, seed: int, kmp_ratio: float, small: bool, eps_max: float) -> dict:
    """One fresh process: two identical compressions; times and jax's compile events."""
    t_start = time.perf_counter()
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.monitoring as mon

    import jaxseep

    jaxseep.enable_compile_cache(cache)
    from jaxseep.cell import CellConfig, compress, load_cell

    sums = {}

    def on_duration(event, duration, **_):
        key = _DURATIONS.get(event)
        if key:
            sums[key] = sums.get(key, 0.0) + duration

    hits = {"cache_hits": 0}

    def on_event(event, **_):
        if event == "/jax/compilation_cache/cache_hits":
            hits["cache_hits"] += 1

    mon.register_event_duration_secs_listener(on_duration)
    mon.register_event_listener(on_event)
    config = CellConfig.small() if small else CellConfig()
    cell = load_cell(seed, config)
    t_import = time.perf_counter() - t_start
    calls = []
    for _ in range(2):
        sums.clear()
        hits["cache_hits"] = 0
        t0 = time.perf_counter()
        res = compress(cell, kmp_ratio, eps_max=eps_max)
        calls.append({"seconds": time.perf_counter() - t0, "eps_star": res.eps_star,
                      "status": res.status, "steps": res.steps, **dict(sums), **hits})
    return {"import_and_load_s": t_import, "first": calls[0], "second": calls[1]}


def _run_phase(phase, cache, args) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", cache, "--seed",
           str(args.seed), "--kmp-ratio", str(args.kmp_ratio), "--eps-max", str(args.eps_max)]
    env = dict(os.environ, JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    env.pop("JAXSEEP_COMPILE_CACHE", None)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{phase} run failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_s"] = time.perf_counter() - t0
    return out


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def run(quick: bool = False, fresh: bool = False, seed: int = 0, kmp_ratio: float = 0.0762,
        eps_max: float = 0.7) -> dict:
    args = argparse.Namespace(quick=quick, seed=seed, kmp_ratio=kmp_ratio,
                              eps_max=0.05 if quick else eps_max)
    out_dir = results_dir(quick)
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = out_dir / "first_run.partial.jsonl"
    done = {}
    if partial.exists() and not fresh:
        for line in partial.read_text().splitlines():
            if line.strip():
                item = json.loads(line)
                done[item["phase"]] = item
    cache = done.get("cold", {}).get("cache")
    if cache is None or not Path(cache).is_dir():
        done, cache = {}, tempfile.mkdtemp(prefix="jaxseep-first-run-xla-")
        partial.write_text("")
    for phase in PHASES:
        if phase in done:
            log(f"{phase}: from {partial.name}")
            continue
        log(f"{phase}: a fresh process, cache {cache} "
            f"({_folder_bytes(Path(cache)) / 2 ** 20:.1f} MiB)")
        item = dict(_run_phase(phase, cache, args), phase=phase, cache=cache,
                    cache_bytes_before=_folder_bytes(Path(cache)))
        with open(partial, "a") as fh:
            fh.write(json.dumps(item) + "\n")
        done[phase] = item
        log(f"{phase}: first {item['first']['seconds']:.1f} s, second "
            f"{item['second']['seconds']:.1f} s")
    second = sum(done[p]["second"]["seconds"] for p in PHASES) / len(PHASES)
    cold, warm = done["cold"]["first"]["seconds"], done["warm"]["first"]["seconds"]
    same = all(done[p][c]["eps_star"] == done["cold"]["first"]["eps_star"]
               for p in PHASES for c in ("first", "second"))
    data = {
        "work": {"cell": "default", "seed": seed,
                 "kmp_ratio": kmp_ratio, "eps_max": args.eps_max,
                 "call": "jaxseep.cell.compress(load_cell(seed), kmp_ratio)",
                 "steps": done["cold"]["first"]["steps"]},
        "phases": {p: {k: v for k, v in done[p].items() if k not in ("phase", "cache")}
                   for p in PHASES},
        "second_s": second,
        "ratios": {"cold_first_over_second": cold / second,
                   "warm_first_over_second": warm / second,
                   "cold_first_over_warm_first": cold / warm},
        "checks": {"warm_first_over_second<=2": warm / second <= 2.0,
                   "same_eps_star_every_call": same,
                   "warm_run_hit_the_cache": done["warm"]["first"].get("cache_hits", 0) > 0},
        "cache_bytes": _folder_bytes(Path(cache)),
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }
    path = write_json("first_run", data, quick=quick)
    log(f"cold/second {cold / second:.2f}, warm/second {warm / second:.2f} -> {path}")
    return data


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--fresh", action="store_true", help="ignore the partial results")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--kmp-ratio", type=float, default=0.0762)
    p.add_argument("--eps-max", type=float, default=0.7)
    p.add_argument("--small", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child, args.seed, args.kmp_ratio, args.small,
                                args.eps_max)))
        return 0
    run(quick=args.quick, fresh=args.fresh, seed=args.seed, kmp_ratio=args.kmp_ratio,
        eps_max=args.eps_max)
    return 0


if __name__ == "__main__":
    sys.exit(main())
