"""The first compressions of a new process: cold (empty persistent compilation cache) and warm
(the cache populated by the cold run), and a second seed's first compression, against repeated
compressions in the same process.

Each phase is a fresh subprocess that imports jaxseep, calls :func:`jaxseep.enable_compile_cache`
on its own cache folder and times ``jaxseep.cell.compress(load_cell(s), kmp_ratio)`` four
times: seed ``seed`` (the first call: what a newcomer waits for), the same again (compiled
programs in memory: a repeated run), then seed ``seed2`` (a second packing of the same recipe:
its first compression) and the same again. Phases, in order, sharing one cache folder:

- ``cold``: the cache empty; the first call compiles everything.
- ``warm``: the cache holds the cold run's programs; the first call loads them.
- ``warm_other_seed``: the same as ``warm`` with the seeds swapped: its first call is of a seed
  that no process compiled for (a worker of ``jaxseep.distribute`` handed another seed than its
  neighbours'); a recipe's seeds sharing one program, it misses the cache nowhere.

Ratios, each from calls of one process (the machine is shared: ratios within one run, not clock
times, are what this measures): ``cold_first / cold repeat`` (the issue's target: <= 2),
``warm_first / warm repeat``, ``cold_first / warm_first`` (two processes), and
``second seed first / its repeat`` in each phase (the issue's target: <= 1.2; a recipe's seeds
share one program, docs/scale.md); ``cpu_*``: ``cold_first / cold repeat`` and ``cold_first /
warm_first`` from the process's CPU time (each call's ``cpu_s``), which the other processes of
a shared machine change less than its wall time. jax's monitoring events split each call into
tracing, lowering to MLIR, XLA compilation and cache retrieval, and count the XLA compilations; the cold
first call also lists its programs by compilation time (``jax_log_compiles``), which says what a
first run compiles and whether it compiles anything twice.

Per-phase results are appended to ``benchmarks/results/first_run.partial.jsonl`` as they come
(a rerun resumes; ``--fresh`` starts over) and the summary goes to
``benchmarks/results/first_run.json`` (with the load average before and after in its machine
block). ``python benchmarks/first_run.py [--quick] [--fresh]`` (``--quick``: a short
compression, ``eps_max`` 0.05, results under ``results/quick``).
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

from benchmarks._common import log, machine, results_dir, write_json  # noqa: E402

PHASES = ("cold", "warm", "warm_other_seed")
CALLS = ("first", "repeat", "second_seed_first", "second_seed_repeat")

#: jax.monitoring duration events, summed per call
_DURATIONS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
    "/jax/compilation_cache/cache_retrieval_time_sec": "cache_retrieval_s",
}


def _load() -> list | None:
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def _child(cache: str, seeds, kmp_ratio: float, small: bool, eps_max: float) -> dict:
    """One fresh process: two compressions of each of two seeds; times and compile events."""
    t_start = time.perf_counter()
    import logging
    import re

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.monitoring as mon

    import jaxseep

    jaxseep.enable_compile_cache(cache)
    from jaxseep.cell import CellConfig, compress, load_cell

    sums = {}
    counts = {"cache_hits": 0, "cache_misses": 0, "xla_compilations": 0}
    programs = []

    def on_duration(event, duration, **_):
        key = _DURATIONS.get(event)
        if key:
            sums[key] = sums.get(key, 0.0) + duration
        if event == "/jax/core/compile/backend_compile_duration":
            counts["xla_compilations"] += 1

    def on_event(event, **_):
        if event == "/jax/compilation_cache/cache_hits":
            counts["cache_hits"] += 1
        elif event == "/jax/compilation_cache/cache_misses":
            counts["cache_misses"] += 1

    class Programs(logging.Handler):  # the names of the programs compiled (jax_log_compiles)
        def emit(self, record):
            m = re.match(r"Finished XLA compilation of (.*) in ([0-9.e+-]+) sec",
                         record.getMessage())
            if m:
                programs.append((m.group(1), float(m.group(2))))

    mon.register_event_duration_secs_listener(on_duration)
    mon.register_event_listener(on_event)
    handler = Programs(level=logging.DEBUG)
    jax_logger = logging.getLogger("jax")
    config = CellConfig.small() if small else CellConfig()
    cells = {s: load_cell(s, config) for s in seeds}
    t_import = time.perf_counter() - t_start
    calls = {}
    for name, seed in zip(CALLS, (seeds[0], seeds[0], seeds[1], seeds[1])):
        sums.clear()
        counts.update(cache_hits=0, cache_misses=0, xla_compilations=0)
        programs.clear()
        if name == "first":
            jax.config.update("jax_log_compiles", True)
            jax_logger.addHandler(handler)
            jax_logger.propagate, propagate = False, jax_logger.propagate
        t0, c0 = time.perf_counter(), time.process_time()
        res = compress(cells[seed], kmp_ratio, eps_max=eps_max)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        calls[name] = {"seed": seed, "seconds": seconds, "cpu_s": cpu, "eps_star": res.eps_star,
                       "seeped_particle": res.seeped_particle, "gap": res.gap,
                       "status": res.status, "steps": res.steps,
                       "half_capacity": res.scene.neighbors.half_capacity,
                       **dict(sums), **counts}
        if name == "first":
            jax.config.update("jax_log_compiles", False)
            jax_logger.removeHandler(handler)
            jax_logger.propagate = propagate
            by_name = {}
            for prog, d in programs:
                n, total = by_name.get(prog, (0, 0.0))
                by_name[prog] = (n + 1, total + d)
            top = sorted(by_name.items(), key=lambda kv: -kv[1][1])
            calls[name]["programs"] = [{"program": p, "compilations": n, "compile_s": t}
                                       for p, (n, t) in top[:12]]
            calls[name]["other_programs"] = {
                "programs": len(top[12:]), "compilations": sum(n for _, (n, _) in top[12:]),
                "compile_s": sum(t for _, (_, t) in top[12:])}
    return {"import_and_load_s": t_import, **calls}


def _run_phase(phase, cache, args) -> dict:
    seeds = (args.seed2, args.seed) if phase == "warm_other_seed" else (args.seed, args.seed2)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", cache, "--seed",
           str(seeds[0]), "--seed2", str(seeds[1]), "--kmp-ratio", str(args.kmp_ratio),
           "--eps-max", str(args.eps_max)]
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


def run(quick: bool = False, fresh: bool = False, seed: int = 0, seed2: int = 1,
        kmp_ratio: float = 0.0762, eps_max: float = 0.7) -> dict:
    if seed2 == seed:
        raise ValueError(f"seed2: must differ from seed ({seed})")
    args = argparse.Namespace(quick=quick, seed=seed, seed2=seed2, kmp_ratio=kmp_ratio,
                              eps_max=0.05 if quick else eps_max)
    load_start = _load()
    out_dir = results_dir(quick)
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = out_dir / "first_run.partial.jsonl"
    done = {}
    if partial.exists() and not fresh:
        for line in partial.read_text().splitlines():
            if line.strip():
                item = json.loads(line)
                if "cpu_s" in item.get("first", {}):  # a phase of this version of the benchmark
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
            f"({_folder_bytes(Path(cache)) / 2 ** 20:.1f} MiB), load {_load()}")
        before = _folder_bytes(Path(cache))
        item = dict(_run_phase(phase, cache, args), phase=phase, cache=cache,
                    cache_bytes_before=before)
        with open(partial, "a") as fh:
            fh.write(json.dumps(item) + "\n")
        done[phase] = item
        log(f"{phase}: " + ", ".join(f"{c} {item[c]['seconds']:.1f} s" for c in CALLS))
    s = {p: {c: done[p][c]["seconds"] for c in CALLS} for p in PHASES}
    cpu = {p: {c: done[p][c]["cpu_s"] for c in CALLS} for p in PHASES}
    ratios = {
        "cold_first_over_repeat": s["cold"]["first"] / s["cold"]["repeat"],
        "warm_first_over_repeat": s["warm"]["first"] / s["warm"]["repeat"],
        "cold_first_over_warm_first": s["cold"]["first"] / s["warm"]["first"],
        "second_seed_first_over_repeat_cold": (s["cold"]["second_seed_first"]
                                               / s["cold"]["second_seed_repeat"]),
        "second_seed_first_over_repeat_warm": (s["warm"]["second_seed_first"]
                                               / s["warm"]["second_seed_repeat"]),
        "other_seed_warm_first_over_repeat": (s["warm_other_seed"]["first"]
                                              / s["warm_other_seed"]["repeat"]),
        "cpu_cold_first_over_repeat": cpu["cold"]["first"] / cpu["cold"]["repeat"],
        "cpu_cold_first_over_warm_first": cpu["cold"]["first"] / cpu["warm"]["first"],
    }
    pairs = (("first", "first"), ("repeat", "first"), ("second_seed_first", "second_seed_first"),
             ("second_seed_repeat", "second_seed_first"))
    swapped = {"first": "second_seed_first", "second_seed_first": "first"}
    same = all(done[p][c]["eps_star"] == done["cold"][c0 if p != "warm_other_seed" else
                                                  swapped[c0]]["eps_star"]
               for p in PHASES for c, c0 in pairs)
    data = {
        "work": {"cell": "default", "seeds": [seed, seed2], "kmp_ratio": kmp_ratio,
                 "eps_max": args.eps_max,
                 "call": "jaxseep.cell.compress(load_cell(seed), kmp_ratio)",
                 "calls_per_phase": list(CALLS),
                 "steps": {str(seed): done["cold"]["first"]["steps"],
                           str(seed2): done["cold"]["second_seed_first"]["steps"]}},
        "phases": {p: {k: v for k, v in done[p].items() if k not in ("phase", "cache")}
                   for p in PHASES},
        "ratios": ratios,
        "checks": {
            "second_seed_first_over_repeat<=1.2": max(
                ratios["second_seed_first_over_repeat_cold"],
                ratios["second_seed_first_over_repeat_warm"]) <= 1.2,
            "cold_first_over_repeat<=2": ratios["cold_first_over_repeat"] <= 2.0,
            "warm_first_over_repeat<=2": ratios["warm_first_over_repeat"] <= 2.0,
            "same_result_every_call_of_a_seed": same,
            "second_seed_compiles_no_more_than_a_repeat": all(
                done[p]["second_seed_first"]["xla_compilations"]
                <= done[p]["repeat"]["xla_compilations"] for p in PHASES),
            "warm_run_hit_the_cache": done["warm"]["first"].get("cache_hits", 0) > 0,
            "other_seed_missed_the_cache_nowhere": (
                done["warm_other_seed"]["first"]["cache_misses"] == 0
                and done["warm_other_seed"]["first"]["cache_hits"] > 0)},
        "cache_bytes": _folder_bytes(Path(cache)),
        "machine": dict(machine(), load_average_start=load_start, load_average_end=_load(),
                        nice=os.nice(0)),
    }
    path = write_json("first_run", data, quick=quick)
    log(", ".join(f"{k} {v:.2f}" for k, v in ratios.items()) + f" -> {path}")
    return data


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--fresh", action="store_true", help="ignore the partial results")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seed2", type=int, default=1, help="the second packing of the recipe")
    p.add_argument("--kmp-ratio", type=float, default=0.0762)
    p.add_argument("--eps-max", type=float, default=0.7)
    p.add_argument("--small", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child, (args.seed, args.seed2), args.kmp_ratio,
                                args.small, args.eps_max)))
        return 0
    run(quick=args.quick, fresh=args.fresh, seed=args.seed, seed2=args.seed2,
        kmp_ratio=args.kmp_ratio, eps_max=args.eps_max)
    return 0


if __name__ == "__main__":
    sys.exit(main())
