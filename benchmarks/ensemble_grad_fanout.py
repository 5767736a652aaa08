"""``jaxseep cell --seeds 16 --ensemble-grad kmp`` on every core against the same call with
``--workers 1``: the fan-out of the ensemble derivative's compressions.

The work: the CLI as a user types it, in a fresh process each time, on the default cell at
``--kmp-ratio R`` (default 0.0762), the central-difference estimator (two shifted
compressions per seed, 2 x S in all). Seeds 8 and up are not shipped; they are initialised
first, once, into a fresh cell cache (``$JAXSEEP_CACHE``) that both calls then read, so the
comparison is of the derivative alone, compilation included in both (each call starts from an
empty compilation cache). The two calls' JSON outputs must agree in every number except the
wall times and the provenance.

Writes ``results/ensemble_grad_fanout.json``: the initialisation's wall time, each call's
wall time, the ratio, the load average around each call, and whether the numbers agree.
``--quick``: 4 seeds.

``--sweep``: instead, ``jaxseep sweep --dem --no-proxies --seeds 4 --kmp-ratio 0.0593,0.0762``
(fanned out over the cores, each member one plain compression: the question is ε* alone)
against the same members one after another as a user would run them without it, ``jaxseep cell
--seeds 4 --kmp-ratio R`` for each ratio (fresh processes, empty compilation caches,
compilation included in both; the shipped seeds, no initialisation); the eight ε* must agree
bit for bit (``identical_eps_star``: the sweep's ``eps_star`` per member against the cell calls'
``eps_star_all``). Writes ``results/sweep_vs_cell.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from benchmarks._common import log, machine, write_json  # noqa: E402

VOLATILE = ("provenance", "wall_time_s", "inputs")  # the times, the commit, the argv


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _cli(args, env):
    cmd = [sys.executable, "-m", "jaxseep", *args]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {done.returncode}: {done.stderr[-2000:]}")
    return json.loads(done.stdout), wall, (load0, os.getloadavg()[0])


def _initialise(seeds, env):
    code = ("import sys\nimport jax\njax.config.update(\"jax_enable_x64\", True)\n"
            "from jaxseep.cell import load_cell\n"
            "for s in sys.argv[1:]:\n    load_cell(int(s))\n")
    t0 = time.perf_counter()
    halves = [seeds[0::2], seeds[1::2]]
    procs = [subprocess.Popen([sys.executable, "-c", code, *map(str, h)], env=env, cwd=ROOT)
             for h in halves if h]
    if any(p.wait() != 0 for p in procs):
        raise RuntimeError("initialising the unshipped seeds failed")
    return time.perf_counter() - t0


def run(n_seeds: int = 16, ratio: float = 0.0762, workers: int = 2, quick: bool = False):
    if quick:
        n_seeds = 4
    cache = tempfile.mkdtemp(prefix="jaxseep-grad-fanout-")
    env = dict(os.environ, JAXSEEP_CACHE=cache)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    unshipped = list(range(8, n_seeds))
    init_s = _initialise(unshipped, env) if unshipped else 0.0
    log(f"initialised seeds {unshipped} in {init_s:.0f} s")
    base = ["cell", "--seeds", str(n_seeds), "--kmp-ratio", str(ratio), "--ensemble-grad",
            "kmp", "--json", "--quiet"]
    out = {"seeds": n_seeds, "kmp_ratio": ratio, "estimator": "fd", "workers": workers,
           "initialise_unshipped_s": init_s, "calls": {}}
    results = {}
    for w in (1, workers):
        res, wall, load = _cli(base + ["--workers", str(w)], env)
        log(f"--workers {w}: {wall:.1f} s (load {load[0]:.2f} -> {load[1]:.2f})")
        results[w] = res
        out["calls"][f"workers_{w}"] = {"wall_s": wall, "load_1min_before_after": load}
    out["speedup"] = out["calls"]["workers_1"]["wall_s"] / out["calls"][f"workers_{workers}"]["wall_s"]
    out["target_speedup"] = 1.8
    out["identical_numbers"] = _strip(results[1]) == _strip(results[workers])
    out["differing_keys"] = sorted(k for k in set(results[1]) | set(results[workers])
                                   if _strip(results[1].get(k)) != _strip(results[workers].get(k)))
    out["outputs"] = {f"workers_{w}": r for w, r in results.items()}
    out["machine"] = machine()
    write_json("ensemble_grad_fanout", out, quick=quick)
    return out


def run_sweep(n_seeds: int = 4, ratios=(0.0593, 0.0762)):
    out = {"seeds": n_seeds, "kmp_ratios": list(ratios), "calls": {}}
    cache = tempfile.mkdtemp(prefix="jaxseep-sweep-vs-cell-")
    env = dict(os.environ, JAXSEEP_CACHE=cache)
    t_cells, cell_eps, loads = 0.0, {}, []
    for r in ratios:
        res, wall, load = _cli(["cell", "--seeds", str(n_seeds), "--kmp-ratio", str(r),
                                "--json", "--quiet"], dict(env, JAXSEEP_CACHE=tempfile.mkdtemp(
                                    prefix="jaxseep-cell-")))
        t_cells += wall
        loads.append(load)
        cell_eps[r] = res["eps_star_all"]
        log(f"cell --seeds {n_seeds} --kmp-ratio {r}: {wall:.1f} s")
    out["calls"]["cell_one_after_another"] = {"wall_s": t_cells, "load_1min_before_after": loads}
    res, wall, load = _cli(["sweep", "--dem", "--no-proxies", "--seeds", str(n_seeds),
                            "--kmp-ratio", ",".join(map(str, ratios)), "--json", "--quiet"],
                           env)
    log(f"sweep --dem --no-proxies: {wall:.1f} s")
    out["calls"]["sweep_dem"] = {"wall_s": wall, "load_1min_before_after": load,
                                 "workers": res["devices"]}
    out["speedup"] = t_cells / wall
    out["target_speedup"] = 1.6
    swept = res["values"]["eps_star"]  # seed x ratio
    out["identical_eps_star"] = all(
        [row[j] for row in swept] == cell_eps[r] for j, r in enumerate(ratios))
    if not out["identical_eps_star"]:
        log(f"ε* differ: sweep {swept}, cell {cell_eps}")
    out["sweep_output"] = res
    out["cell_eps_star"] = {str(r): v for r, v in cell_eps.items()}
    out["machine"] = machine()
    write_json("sweep_vs_cell", out)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 seeds")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--ratio", type=float, default=0.0762)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sweep", action="store_true", help="sweep --dem against cell --seeds")
    a = ap.parse_args(argv)
    if a.sweep:
        out = run_sweep()
        print(json.dumps({k: out[k] for k in ("speedup", "identical_eps_star", "calls")},
                         indent=1))
        return
    out = run(n_seeds=a.seeds, ratio=a.ratio, workers=a.workers, quick=a.quick)
    print(json.dumps({k: out[k] for k in ("speedup", "identical_numbers", "calls")}, indent=1))


if __name__ == "__main__":
    main()
