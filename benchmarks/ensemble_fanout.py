"""A seeds x ratios DEM sweep on every core of this machine: the fan-out
(:mod:`jaxseep.distribute`, one worker process per core) against the same members one at a
time in one process.

The work: :func:`jaxseep.sweep.sweep_cell` on the default (paper's) cell, the shipped seeds
``0..S-1`` x the paper's kmp/kmm ratios (``jaxseep.cell.PAPER_TABLE``), the CLI's protocol
(plate 0.025 µm/s, ε up to 0.7): every member runs until its seepage.

- ``one_at_a_time``: ``sweep_cell(..., workers=1)``, every member in this process in turn
  (its compiled programs kept by jit's cache, as ``jaxseep cell`` would across seeds).
- ``fanout``: ``sweep_cell(..., workers=Workers(W))``, the same members on ``W`` worker
  processes (default: the cores), each pinned to one core with one CPU device and XLA:CPU on
  one thread, a seed's ratios kept on one worker, a persistent compilation cache shared by the
  workers (a fresh folder: nothing compiled before this run).

The members run in blocks of ``W`` seeds, the two modes alternating block by block (so a change
in the machine's load hits both alike); compilation counts in both (each compiles every seed's
programs once). Throughput: cell-steps (engine steps summed over members) per second of wall
time. The ε* (and every other output) of each member must be identical, bit for bit.

Then ``warm_start``: one member run by a fresh worker with the fan-out's compilation cache
against a fresh worker without one (the second worker of a pool loads, not recompiles, what
the first compiled), and ``pin``: one member per worker fanned out with and without pinning
(programs loaded from the cache).

Resumable: each mode's members are appended to a partial table in ``results/ensemble_fanout/``
(a rerun skips the finished ones); ``--walls-from-log LOG`` takes each block's wall time from
the log of the interrupted run. Writes
``results/ensemble_fanout.json``. Full run (8 x 6): about 25 min of both cores here.
``--seeds S --ratios R`` for a smaller run (the first R of the paper's ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from benchmarks._common import log, machine, results_dir, write_json  # noqa: E402

PROTOCOL = dict(plate_speed=0.025, eps_max=0.7)
OUTPUTS = ("eps_star", "eps_proxy", "eps_margin", "seeped_before", "steps")


def _block(seeds, ratios, config, workers, table, protocol):
    from jaxseep.sweep import sweep_cell

    t0 = time.perf_counter()
    r = sweep_cell(seeds, ratios, config=config, workers=workers, table=table, **protocol)
    return r, time.perf_counter() - t0


def _same(a, b) -> bool:
    return all(np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True)
               for k in OUTPUTS)


def _table_seconds(table) -> float:
    if not os.path.exists(table):
        return 0.0
    total = 0.0
    with open(table) as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            total += float(row.get("seconds", 0.0))
    return total


def _timed_member(seed, ratio, config, cache, protocol, pin=True):
    from jaxseep.distribute import Workers
    from jaxseep.sweep import _cell_member

    kw = tuple(sorted(protocol.items()))
    member = (seed, float(ratio), config, kw)
    times = {}
    with Workers(1, compilation_cache=cache, pin=pin) as pool:
        for label in ("first", "second"):
            got = {}
            pool.map(_cell_member, [member], on_result=lambda i, r, s: got.update(s=s))
            times[label] = got["s"]
    return times


def _walls_from_log(path) -> dict:
    """``{(tuple(seeds), mode): (wall_s, load_1min)}`` from the log lines of an earlier run."""
    import re

    pat = re.compile(r"seeds \[([0-9, ]+)\]: (one_at_a_time|fanout) ([0-9.]+) s .*load ([0-9.]+)")
    out = {}
    with open(path) as fh:
        for line in fh:
            m = pat.search(line)
            if m:
                seeds = tuple(int(x) for x in m.group(1).split(","))
                out[(seeds, m.group(2))] = (float(m.group(3)), float(m.group(4)))
    return out


def run(quick: bool = False, n_seeds: int = 8, n_ratios: int = 6, workers: int = None,
        out_dir=None, extras: bool = True, walls_log=None) -> dict:
    """``walls_log``: the log of an earlier, interrupted run of the same sweep: its members
    are read from the partial tables and each block's wall time from its log line."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxseep.cell import PAPER_TABLE, CellConfig
    from jaxseep.distribute import Workers, default_workers

    config = CellConfig.small() if quick else CellConfig()
    protocol = dict(plate_speed=1.0, eps_max=0.7) if quick else dict(PROTOCOL)
    if quick:
        n_seeds, n_ratios = 1, 2
    workers = default_workers() if workers is None else workers
    seeds = list(range(n_seeds))
    ratios = sorted(PAPER_TABLE)[:n_ratios]
    directory = results_dir(quick) if out_dir is None else out_dir
    work = os.path.join(directory, "ensemble_fanout")
    os.makedirs(work, exist_ok=True)
    walls = {"one_at_a_time": 0.0, "fanout": 0.0}
    tag = f"{'small' if quick else 'default'}_{n_seeds}x{n_ratios}_w{workers}"
    cache = tempfile.mkdtemp(prefix="jaxseep-xla-fanout-")
    logged = _walls_from_log(walls_log) if walls_log else None
    resumed = any(os.path.exists(os.path.join(work, f"{tag}_{m}.jsonl")) for m in walls)
    load0 = os.getloadavg()
    t_all = time.perf_counter()
    log(f"ensemble_fanout: {n_seeds} seeds x {n_ratios} ratios, {workers} workers; load "
        f"{load0[0]:.1f}")
    blocks, results = [], {"one_at_a_time": [], "fanout": []}
    with Workers(workers, compilation_cache=cache) as pool:
        for b in range(0, n_seeds, workers):
            block = seeds[b:b + workers]
            for mode in ("fanout", "one_at_a_time") if (b // workers) % 2 else (
                    "one_at_a_time", "fanout"):
                table = os.path.join(work, f"{tag}_{mode}.jsonl")
                before = _table_seconds(table)
                r, wall = _block(block, ratios, config, pool if mode == "fanout" else 1,
                                 table, protocol)
                load_now = os.getloadavg()[0]
                if logged is not None:
                    wall, load_now = logged[(tuple(block), mode)]
                walls[mode] += wall
                results[mode].append(r)
                blocks.append({"seeds": block, "mode": mode, "wall_s": wall,
                               "member_seconds_new": _table_seconds(table) - before,
                               "cell_steps": int(np.sum(r["steps"])),
                               "load_1min": load_now})
                log(f"ensemble_fanout: seeds {block}: {mode} {wall:.1f} s "
                    f"({int(np.sum(r['steps'])):,} cell-steps); load {load_now:.1f}")
    steps = {m: int(sum(np.sum(r["steps"]) for r in rs)) for m, rs in results.items()}
    identical = all(_same(a, b) for a, b in zip(results["one_at_a_time"], results["fanout"]))
    eps = np.concatenate([np.asarray(r["eps_star"], float) for r in results["fanout"]])
    rate = {m: steps[m] / walls[m] if walls[m] > 0 else float("nan") for m in walls}
    out = {
        "cell": config.digest()[:16] + (" (small)" if quick else " (default: the paper's)"),
        "seeds": seeds, "kmp_ratios": ratios, "protocol": protocol, "workers": workers,
        "members": n_seeds * n_ratios,
        "wall_s": walls, "cell_steps": steps, "cell_steps_per_s": rate,
        "speedup_cell_steps_per_s": rate["fanout"] / rate["one_at_a_time"],
        "target_speedup": 1.8,
        "identical_outputs_per_member": identical,
        "eps_star": [[None if not np.isfinite(v) else float(v) for v in row] for row in eps],
        "blocks": blocks,
        "resumed_from_partial_tables": resumed,
        "block_walls_from_log": bool(logged),
    }
    log(f"ensemble_fanout: one at a time {rate['one_at_a_time']:,.0f}, fan-out "
        f"{rate['fanout']:,.0f} cell-steps/s: {out['speedup_cell_steps_per_s']:.2f}x; "
        f"identical: {identical}")
    if extras:
        seed, ratio = seeds[0], ratios[0]
        warm = _timed_member(seed, ratio, config, cache, protocol)
        fresh = tempfile.mkdtemp(prefix="jaxseep-xla-empty-")
        cold = _timed_member(seed, ratio, config, fresh, protocol)
        shutil.rmtree(fresh, ignore_errors=True)
        out["warm_start"] = {
            "member": [seed, ratio],
            "what": "one member in a fresh one-worker pool: first call (compile or load) and "
                    "second call (programs warm), with the fan-out's cache and with an empty one",
            "shared_cache_s": warm, "empty_cache_s": cold,
            "first_call_saving_s": cold["first"] - warm["first"]}
        log(f"ensemble_fanout: warm start: first member {warm['first']:.1f} s with the shared "
            f"cache, {cold['first']:.1f} s with an empty one (second call "
            f"{warm['second']:.1f} / {cold['second']:.1f} s)")
        if workers >= 2 and len(seeds) >= workers:
            pin = {}
            block = seeds[:workers]
            for label, flag in (("unpinned", False), ("pinned", True)):
                with Workers(workers, compilation_cache=cache, pin=flag) as pool:
                    from jaxseep.sweep import sweep_cell

                    t0 = time.perf_counter()
                    sweep_cell(block, ratios[:1], config=config, workers=pool, **protocol)
                    pin[label] = time.perf_counter() - t0
                log(f"ensemble_fanout: pin A/B: {label} {pin[label]:.1f} s")
            out["pin"] = {"members": [block, ratios[:1]], "wall_s": pin,
                          "what": "the same block fanned out, programs loaded from the cache, "
                                  "workers pinned to one core each or free"}
    shutil.rmtree(cache, ignore_errors=True)
    out["load_average"] = {"start": list(load0), "end": list(os.getloadavg())}
    out["note"] = ("2 cores shared with other jobs: see load_average and each block's "
                   "load_1min; one run")
    out["wall_time_s"] = time.perf_counter() - t_all
    out["machine"] = machine()
    write_json("ensemble_fanout", out, quick=quick, directory=directory)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the small cell, 1 seed x 2 ratios")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--ratios", type=int, default=6)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-extras", action="store_true", help="skip warm_start and pin")
    ap.add_argument("--walls-from-log", default=None, metavar="LOG",
                    help="resume an interrupted run: members from the partial tables, each "
                    "block's wall time from this log of the earlier run")
    a = ap.parse_args(argv)
    run(quick=a.quick, n_seeds=a.seeds, n_ratios=a.ratios, workers=a.workers,
        extras=not a.no_extras, walls_log=a.walls_from_log)


if __name__ == "__main__":
    main()
