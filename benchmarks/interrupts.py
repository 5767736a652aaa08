"""Ctrl-C at random times: SIGINT sent to real ``jaxseep calibrate --target-eps`` and
``jaxseep cell`` runs (the reduced cell, a fast plate: the cheapest options), 20 tries in all.

Each try must exit 130 with exactly one line on stderr (no traceback, no segfault, no other
exit code). A ``cell`` try runs with ``--checkpoint``; after the interrupt the same command
with ``--resume`` (or without it, when the interrupt came before the first checkpoint) must
finish with the ε* of an uninterrupted run (the first ``RESUMED`` tries: each costs a whole
compression), and every checkpoint left must be whole (verified by its SHA-256). The signal time is drawn uniformly from
``[0.5 s, T]`` (seeded; ``T`` covers start-up, the cell's loading, compilation and the
optimiser's host callbacks for ``calibrate``, the relaxation and the compression for
``cell``). A try that finished before its signal is recorded as such and does not count.

Per-try results are appended to ``results/interrupts.jsonl`` (a rerun skips the tries already
there); the summary goes to ``results/interrupts.json``. Run: ``nice python -m
benchmarks.interrupts [--quick]`` (``--quick``: 2 + 2 tries, to ``results/quick``).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import log, results_dir, write_json

CALIBRATE = ["calibrate", "--target-eps", "0.5", "--small", "--max-steps", "2", "--window",
             "1", "--plate-speed", "0.2"]
#: cell tries whose checkpoint is resumed to the end and compared with the uninterrupted ε*
#: (the others: the checkpoint is verified whole)
RESUMED = 1
CELL = ["cell", "--small", "--plate-speed", "0.5", "--eps-max", "0.6", "--quiet", "--json"]


def _jaxseep(args, **kw):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    # as from a terminal: a background job inherits SIGINT ignored, and Python keeps it so
    return subprocess.Popen([sys.executable, "-c", _LAUNCH, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


#: The child: SIGINT as from a terminal (a background job inherits it ignored), and
#: ``jaxseep.cli.main`` run under ``interrupt_watchdog`` (the one change to ``main`` this
#: benchmark assumes; ``calibrate`` installs the watchdog itself).
_LAUNCH = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler)\n"
           "from jaxseep.cli import main\n"
           "from jaxseep.cli._common import interrupt_watchdog\n"
           "with interrupt_watchdog():\n"
           "    code = main(sys.argv[1:])\n"
           "sys.exit(code)")


def _interrupt(args, at_s: float) -> dict:
    t0 = time.monotonic()
    proc = _jaxseep(args)
    try:
        proc.wait(timeout=at_s)
        finished_first = True
    except subprocess.TimeoutExpired:
        finished_first = False
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=600)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return {"at_s": at_s, "rc": None, "hung": True, "stderr": err[-2000:]}
    lines = err.strip().splitlines()
    return {"at_s": round(at_s, 2), "finished_before_signal": finished_first,
            "rc": proc.returncode, "stderr_lines": len(lines), "stderr": err[-2000:],
            "exit_s": round(time.monotonic() - t0 - at_s, 2),
            "clean": (proc.returncode == 130 and lines == ["jaxseep: interrupted"])}


def _eps_star(stdout: str):
    return json.loads(stdout)["eps_star"]


def _summary(done, reference) -> dict:
    tries = [d for d in done if d["try"] != "cell-reference"]
    hit = [d for d in tries if not d.get("finished_before_signal")]
    cells = [d for d in hit if d["try"].startswith("cell")]
    summary = {
        "tries": len(tries),
        "interrupted": len(hit),
        "exit_130_one_line": sum(bool(d.get("clean")) for d in hit),
        "tracebacks": sum("Traceback" in d.get("stderr", "") for d in hit),
        "segfaults": sum(d.get("rc") in (-11, 139) for d in tries),
        "hung": sum(bool(d.get("hung")) for d in tries),
        "other_exit": sorted({d.get("rc") for d in hit if not d.get("clean")}, key=str),
        "cell_resumed_identical": f"{sum(bool(d.get('resume_identical')) for d in cells)}"
                                  f"/{sum('resume_rc' in d for d in cells)}",
        "cell_checkpoint_whole": f"{sum(bool(d.get('checkpoint_whole')) for d in cells)}"
                                 f"/{sum(bool(d.get('checkpoint_existed')) for d in cells)}",
        "cell_reference_eps_star": reference,
        "commands": {"calibrate": CALIBRATE, "cell": CELL + ["--checkpoint", "FILE"]},
        "signal_window_s": {"calibrate": [0.5, 100.0], "cell": [0.5, 40.0]},
        "per_try": tries,
    }
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    n_cal, n_cell = (2, 2) if args.quick else (12, 8)
    out_dir = results_dir(args.quick)
    jsonl = out_dir / "interrupts.jsonl"
    done = [json.loads(x) for x in jsonl.read_text().splitlines()] if jsonl.exists() else []
    have = {d["try"] for d in done}
    rng = random.Random(args.seed)
    plan = [("calibrate", i, rng.uniform(0.5, 100.0)) for i in range(n_cal)]
    plan += [("cell", i, rng.uniform(0.5, 40.0)) for i in range(n_cell)]
    plan = sorted(plan, key=lambda p: (p[1], p[0]))  # calibrate-0, cell-0, calibrate-1, ...
    reference = next((d["eps_star"] for d in done if d["try"] == "cell-reference"), None)
    if reference is None:
        log("cell: the uninterrupted reference run")
        proc = _jaxseep(CELL)
        out, err = proc.communicate()
        assert proc.returncode == 0, err
        reference = _eps_star(out)
        done.append({"try": "cell-reference", "eps_star": reference})
        with open(jsonl, "a") as fh:
            fh.write(json.dumps(done[-1]) + "\n")
    for kind, i, at in plan:
        name = f"{kind}-{i}"
        if name in have:
            continue
        log(f"{name}: SIGINT at {at:.1f} s")
        with tempfile.TemporaryDirectory() as tmp:
            if kind == "calibrate":
                rec = _interrupt(CALIBRATE, at)
            else:
                ck = Path(tmp) / "run.npz"
                rec = _interrupt(CELL + ["--checkpoint", str(ck)], at)
                rec["checkpoint_existed"] = ck.exists()
                if ck.exists():  # whole and verified (its SHA-256), whatever the moment
                    from jaxseep.dem.io import CheckpointError, load_npz

                    try:
                        load_npz(ck, "checkpoint")
                        rec["checkpoint_whole"] = True
                    except CheckpointError as err:
                        rec["checkpoint_whole"] = False
                        rec["checkpoint_error"] = str(err)
                rec["leftover_temporaries"] = [p.name for p in Path(tmp).iterdir()
                                               if p.name != ck.name]
                if i < RESUMED:  # a full resumed run costs a whole compression
                    again = CELL + ["--checkpoint", str(ck)] + (["--resume"] if ck.exists()
                                                                else [])
                    proc = _jaxseep(again)
                    out, err = proc.communicate()
                    rec["resume_rc"] = proc.returncode
                    rec["resumed_eps_star"] = _eps_star(out) if proc.returncode == 0 else None
                    rec["resume_identical"] = rec["resumed_eps_star"] == reference
                    if proc.returncode != 0:
                        rec["resume_stderr"] = err[-2000:]
        rec["try"] = name
        log(f"{name}: rc {rec['rc']}, clean {rec.get('clean')}")
        done.append(rec)
        with open(jsonl, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        write_json("interrupts", _summary(done, reference), quick=args.quick)  # so far
    summary = _summary(done, reference)
    path = write_json("interrupts", summary, quick=args.quick)
    log(f"{summary['exit_130_one_line']}/{summary['interrupted']} interrupted runs exited 130 "
        f"with one line; {summary['segfaults']} segfaults; cell resumed identical "
        f"{summary['cell_resumed_identical']}; wrote {path}")
    return 0 if summary["exit_130_one_line"] == summary["interrupted"] else 1


if __name__ == "__main__":
    sys.exit(main())
