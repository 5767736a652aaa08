"""Bit-for-bit check of the package's reshaping: ``jaxseep cell --json`` (and ``--grad``) for
seeds 0, 1 at kmp/kmm = 0.0593 and 0.0762, compared with the outputs of the code before it
(``benchmarks/results/reshape_check/before_*.json``, written by the landed version in a
separate worktree). ``python -m benchmarks.experiments.reshape_check [--from DIR]`` runs the
six commands with this checkout (or reads their outputs from ``DIR``) and writes
``benchmarks/results/reshape_check.json``: per run, which fields are identical and the largest
relative difference of the derivatives."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

RUNS = [("cell_0.0593_0", ["--kmp-ratio", "0.0593", "--seed", "0"]),
        ("cell_0.0593_1", ["--kmp-ratio", "0.0593", "--seed", "1"]),
        ("cell_0.0762_0", ["--kmp-ratio", "0.0762", "--seed", "0"]),
        ("cell_0.0762_1", ["--kmp-ratio", "0.0762", "--seed", "1"]),
        ("grad_0.0593_0", ["--kmp-ratio", "0.0593", "--seed", "0", "--grad"]),
        ("grad_0.0762_1", ["--kmp-ratio", "0.0762", "--seed", "1", "--grad"])]
EXACT = ("status", "eps_star", "seeped_particle", "gap", "steps", "max_plate_force",
         "eps_proxy", "eps_exact_same_run")


def _rel(a, b):
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def compare(before: dict, after: dict) -> dict:
    row = {k: before.get(k) == after.get(k) for k in EXACT if k in before}
    if "d_eps_proxy" in before:
        row["d_eps_proxy_max_rel_diff"] = max(
            _rel(before["d_eps_proxy"][k], after["d_eps_proxy"][k]) for k in before["d_eps_proxy"])
    return row


def run(source=None) -> dict:
    from benchmarks._common import results_dir, write_json

    ref = results_dir() / "reshape_check"
    rows = {}
    for name, argv in RUNS:
        if source is not None:
            after = json.loads((Path(source) / f"{name}.json").read_text())
        else:
            out = subprocess.run([sys.executable, "-m", "jaxseep", "cell", *argv, "--json",
                                  "--quiet"], capture_output=True, text=True, check=True,
                                 env=dict(os.environ))
            after = json.loads(out.stdout)
        before = json.loads((ref / f"before_{name}.json").read_text())
        rows[name] = compare(before, after)
    data = {"runs": rows,
            "all_exact": all(v for r in rows.values() for k, v in r.items() if k in EXACT),
            "max_rel_diff_of_derivatives": max(r.get("d_eps_proxy_max_rel_diff", 0.0)
                                               for r in rows.values())}
    write_json("reshape_check", data)
    return data


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="source", default=None,
                    help="read the six outputs from this folder instead of running them")
    print(json.dumps(run(ap.parse_args().source), indent=1))
