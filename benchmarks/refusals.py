"""Bad inputs against the CLI and the files: every one refused cleanly, or the correct number.

Tried: each row of issue 18's table (the reported failures, rerun), a seeded fuzz of the CLI's
numeric options (NaN, inf, negatives, 0, 1e±308, subnormals, huge sizes, malformed ranges such
as ``1:2:inf``, missing, unwritable or wrong-kind paths, a mistyped ``--resume`` checkpoint)
and a seeded fuzz of a cell file (byte flips, truncations). Each CLI case runs in-process
(``jaxseep.cli.main``) with the entry points of long work (loading or initialising a cell, a
compression, a DEM sweep or calibration, the three-particle simulation, an analytic grid over
1e6 points) replaced by a sentinel that raises: a bad input must be refused *before* any of
them runs.

Verdicts: ``refused`` (exit 2, exactly one line on stderr, no traceback, naming the option or
file when the case says which), ``correct`` (exit 0 with finite numbers equal to the
high-precision reference, :mod:`jaxseep.analytic.reference`, to 1e-6 relative: for extreme but
valid inputs), ``traceback`` (an exception out of ``main``, or a traceback printed),
``silent`` (exit 0 with NaN/inf in the output, or a number that disagrees with the reference,
or long work started on a bad input), ``unclear`` (anything else: a refusal in more than one
line, one that does not name the option, another exit code). A cell-file case is ``refused``
(:class:`~jaxseep.dem.io.CheckpointError` naming the file), ``correct`` (the cell read back
identical) or a failure.

Writes ``results/refusals.json``: "N bad inputs tried, N refused cleanly (or answered
exactly), 0 tracebacks, 0 silent results" and every case that is not refused or correct.
Run: ``python -m benchmarks.refusals [--quick]`` (``--quick``: fewer fuzz cases).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import random
import re
import stat
import sys
import tempfile
from pathlib import Path

#: Values no option accepts (each case carries at least one of them, or one EXTREME value).
BAD = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e999", "-1", "-1e-300", "0", "-0",
       "0.0", "abc", "", "1e", "1,5", "0x10", "--", "1e5e5"]
#: Valid floats at the edges of float64: refused naming the option, or answered exactly.
EXTREME = ["1e308", "1.7976931348623157e308", "1e-308", "5e-324", "2.2250738585072014e-308",
           "1e200", "1e-200", "1e25", "1e-25", "1e150", "1e-150"]
#: Malformed ranges START:STOP:NUM.
RANGES = ["1:2:inf", "1:2:nan", "1:2:0", "1:2:-3", "1:2:1e9", "1:2:3.5", "1e3:1e7:1e9",
          "nan:2:3", "1:inf:3", "-1:2:3", "0:2:3", "1:2", "::", "1:2:3:4", "1e308:1e309:3",
          "1:2:1e100", "a:b:c", "1:2:99999999999999999999"]
#: Integers no size or seed option accepts.
BAD_INT = ["-1", "-5", "1e3", "nan", "inf", "1.5", "abc", "", "99999999999999999999999",
           "1000000000000", "1000000"]


class WorkStarted(RuntimeError):
    """Raised by a sentinel: long work began on the case's input."""


@contextlib.contextmanager
def sentinels():
    """Replace the entry points of long work by sentinels that raise :class:`WorkStarted`."""
    import jaxseep.calibrate as calibrate
    import jaxseep.cell as jc
    import jaxseep.dem as dem
    import jaxseep.sweep as sweep

    real_sweep = sweep.sweep_max_seepage

    def small_sweep(**kw):
        import numpy as np

        points = int(np.prod([np.size(kw.get(k, 1)) for k in ("kmp", "kmm", "rm", "rp")],
                             dtype=float))
        if points > 10**6:
            raise WorkStarted(f"an analytic grid of {points:.3g} points")
        return real_sweep(**kw)

    def stop(name):
        def raise_(*a, **k):
            raise WorkStarted(name)
        return raise_

    patches = [(jc, n, stop(f"cell.{n}")) for n in ("load_cell", "initialise_cell", "compress",
                                                    "ensemble_gradient", "proxy_setup")]
    import jaxseep.plots as plots

    patches += [(plots, "save_figures", stop("plots.save_figures")),
                (sweep, "sweep_cell", stop("sweep.sweep_cell")),
                (sweep, "sweep_max_seepage", small_sweep),
                (calibrate, "calibrate_eps_star", stop("calibrate.calibrate_eps_star")),
                (dem, "three_particle_seepage", stop("dem.three_particle_seepage"))]
    saved = [(m, n, getattr(m, n)) for m, n, _ in patches if hasattr(m, n)]
    try:
        for m, n, f in patches:
            if hasattr(m, n):
                setattr(m, n, f)
        yield
    finally:
        for m, n, f in saved:
            setattr(m, n, f)


_NONFINITE = re.compile(r"(?<![A-Za-z_])(nan|inf|infinity)(?![A-Za-z_])", re.I)


def run_cli(argv):
    """``(exit code, stdout, stderr, exception or None)`` of ``jaxseep.cli.main(argv)``."""
    from jaxseep.cli import main

    out, err = io.StringIO(), io.StringIO()
    exc = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's own refusals
            code = e.code
        except BaseException as e:  # noqa: BLE001 - a traceback: what this looks for
            code, exc = None, e
    return code, out.getvalue(), err.getvalue(), exc


def _reference_force(argv):
    """max Fseep from mpmath for a ``max-force`` case, or None. Computed for the scaled
    problem (kmm = rm = 1: the force is kmm rm^2 times a function of kmp/kmm and rp/rm for
    both laws), at 40 digits, else 120, else 320 (kmp/kmm far from 1 needs them)."""
    import mpmath

    from jaxseep.analytic import reference

    vals = dict(zip(argv[1::2], argv[2::2]))
    try:
        kw = {k: mpmath.mpf(vals[f"--{k}"]) for k in ("kmp", "kmm", "rm", "rp")}
        pore = int(vals.get("--pore", "2"))
    except (KeyError, ValueError):
        return None
    if pore != 2:
        return None
    n = 1.5 if vals.get("--law") == "hertz" else 1
    for dps in (40, 120, 320):
        try:
            with mpmath.workdps(dps):
                g = reference.max_seepage(kw["kmp"] / kw["kmm"], 1, 1, kw["rp"] / kw["rm"], n=n,
                                          dps=dps)[0]
                return float(g * kw["kmm"] * kw["rm"] ** 2)
        except Exception:  # noqa: BLE001 - try more digits, else the case is unverified
            continue
    return None


def judge(case, result) -> dict:
    """The verdict of one CLI case (see the module docstring)."""
    code, out, err, exc = result
    lines = [x for x in err.strip().splitlines() if x.strip()]
    rec = {"argv": case["argv"], "code": code}
    if isinstance(exc, WorkStarted):
        if case.get("names") == "work":  # a valid input: the work is meant to start
            return dict(rec, verdict="correct", note=f"accepted: {exc}")
        return dict(rec, verdict="silent", why=f"long work started: {exc}")
    if exc is not None:
        return dict(rec, verdict="traceback", why=f"{type(exc).__name__}: {exc}"[:300])
    if "Traceback" in err or "Traceback" in out:
        return dict(rec, verdict="traceback", why=err[-300:])
    if code == 2:
        names = case.get("names")
        if len(lines) == 1 and (not names or any(n in lines[0] for n in names)):
            return dict(rec, verdict="refused", message=lines[0][:200])
        return dict(rec, verdict="unclear", why=f"exit 2 with {len(lines)} stderr lines: "
                    f"{err[-300:]}")
    if code == 0:
        if _NONFINITE.search(out):
            return dict(rec, verdict="silent", why=f"non-finite output: {out[:300]}")
        if case["argv"][0] == "max-force":
            ref = _reference_force(case["argv"])
            try:
                got = json.loads(out)["force"]
            except (ValueError, KeyError, TypeError):
                return dict(rec, verdict="unclear", why=f"unreadable output: {out[:300]}")
            if ref is None:
                return dict(rec, verdict="unclear", why="no reference value")
            if not math.isclose(got, ref, rel_tol=1e-6):
                return dict(rec, verdict="silent", why=f"force {got!r}, exact {ref!r}")
            return dict(rec, verdict="correct", force=got)
        return dict(rec, verdict="unclear", why=f"exit 0 on a bad input: {out[:300]}")
    return dict(rec, verdict="unclear", why=f"exit {code}: {err[-300:]}")


def _tmp_paths(tmp: Path) -> dict:
    (tmp / "file.txt").write_text("x")
    (tmp / "folder").mkdir(exist_ok=True)
    ro = tmp / "readonly"
    ro.mkdir(exist_ok=True)
    os.chmod(ro, stat.S_IRUSR | stat.S_IXUSR)
    if os.geteuid() == 0:  # root writes in a read-only folder: not a bad input then
        ro = tmp / "file.txt" / "x"
    return {"file": str(tmp / "file.txt"), "folder": str(tmp / "folder"),
            "missing_dir": str(tmp / "no" / "such" / "dir" / "x.npz"),
            "readonly": str(ro / "x.npz"), "readonly_dir": str(ro / "out"),
            "missing_ck": str(tmp / "mistyped-checkpoint.npz"),
            "file_as_dir": str(tmp / "file.txt" / "x.png")}


MAX_FORCE = ["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"]


def table_rows(tmp: Path) -> list:
    """Issue 18's table, one case per reported command (the file and interrupt rows are the
    file fuzz here and ``benchmarks/interrupts.py``)."""
    p = _tmp_paths(tmp)
    mf = ["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6"]
    rows = [
        (mf + ["--rp", "1e308"], ["rp"]),
        (["max-force", "--kmp", "1e5", "--kmm", "1e-308", "--rm", "1e-6", "--rp", "1e-6"],
         ["kmm", "kmp"]),
        (["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e200", "--rp", "1e200"],
         ["kmm", "rm", "rp"]),
        (["max-force", "--kmp", "1", "--kmm", "1", "--rm", "1", "--rp", "1e25"], ["rp"]),
        (["max-force", "--kmp", "1", "--kmm", "1", "--rm", "1", "--rp", "1e25", "--json"],
         ["rp"]),
        (["sweep", "--kmp", "1:2:inf", "--kmm", "1", "--rm", "1", "--rp", "1"], ["--kmp"]),
        (["sweep", "--dem", "--kmp-ratio", "1:2:inf"], ["--kmp-ratio"]),
        (["cell", "--small", "--dt", "1e-12"], ["dt"]),
        (["sweep", "--kmp", "1e3:1e7:1e9", "--kmm", "1", "--rm", "1", "--rp", "1"], ["--kmp"]),
        (["sweep", "--kmp", "1e3:1e7:1e5", "--kmm", "1e3:1e7:1e5", "--rm", "1", "--rp", "1"],
         ["grid", "points"]),
        (["cell", "--seeds", "1000000000000"], ["--seeds"]),
        (["sweep", "--dem", "--seeds", "1000000"], ["--seeds"]),
        (["cell", "--small", "--out", p["file"]], ["--out"]),
        (["cell", "--small", "--out", p["readonly_dir"]], ["--out"]),
        (["cell", "--small", "--checkpoint", p["folder"]], ["--checkpoint"]),
        # a missing folder is created: the run starts (the sentinel), correctly
        (["cell", "--small", "--checkpoint", p["missing_dir"]], "work"),
        (["cell", "--small", "--out", p["missing_dir"]], "work"),
        (["cell", "--small", "--checkpoint", p["readonly"]], ["--checkpoint"]),
        (["cell", "init", "--small", "--out", p["folder"]], ["--out"]),
        (["cell", "init", "--small", "--out", p["readonly"]], ["--out"]),
        (["sweep", "--kmp", "1:2:3", "--kmm", "1", "--rm", "1", "--rp", "1", "--out",
          p["file_as_dir"]], ["--out"]),
        (["cell", "--small", "--checkpoint", p["missing_ck"], "--resume"], ["--checkpoint"]),
        (["cell", "--small", "--grad", "--grad-window", "-1"], ["--grad-window"]),
    ]
    return [{"kind": "table", "argv": a, "names": n} for a, n in rows]


def fuzz_cases(seed: int, n: int, tmp: Path) -> list:
    """``n`` seeded cases: a command with valid options, one (or two) of them replaced by a
    bad or extreme value, a malformed range or a bad path."""
    rng = random.Random(seed)
    p = _tmp_paths(tmp)
    paths = [p["file"], p["folder"], p["missing_dir"], p["readonly"], p["file_as_dir"]]
    cases = []
    while len(cases) < n:
        kind = rng.choice(["max-force", "max-force", "advise", "calibrate-force",
                           "three-particle", "sweep", "sweep-dem", "cell", "cell-paths",
                           "calibrate-eps", "figures"])
        if kind in ("max-force", "advise", "calibrate-force", "three-particle"):
            vals = {"--kmp": "1e5", "--kmm": "1e5", "--rm": "1e-6", "--rp": "1e-6"}
            bad = rng.sample(sorted(vals), rng.choice([1, 1, 2]))
            pool = EXTREME if kind == "max-force" and rng.random() < 0.5 else BAD
            for k in bad:
                vals[k] = rng.choice(pool)
            head = {"max-force": ["max-force"], "advise": ["advise"],
                    "calibrate-force": ["calibrate", "--target-force", "1e-8"],
                    "three-particle": ["three-particle"]}[kind]
            argv = head + [x for kv in vals.items() for x in kv]
            if kind == "max-force" and rng.random() < 0.3:
                argv += ["--law", "hertz"]
            if kind != "three-particle" and rng.random() < 0.2:
                argv += ["--pore", rng.choice(["1", "0", "-2", "nan", "1e9", "2.5"])]
            if kind != "three-particle" and (pool is EXTREME or rng.random() < 0.5):
                argv += ["--json"]
            names = [k.lstrip("-") for k in bad]
            if pool is EXTREME:  # every extreme value must be refused naming ITS option or
                names = None     # answered exactly; a ratio may name the other parameter
        elif kind == "sweep":
            vals = {"--kmp": "1e3:1e7:5", "--kmm": "1e5", "--rm": "1e-6", "--rp": "1e-6"}
            k = rng.choice(sorted(vals))
            vals[k] = rng.choice(RANGES + BAD)
            argv = ["sweep"] + [x for kv in vals.items() for x in kv]
            names = [k, "grid"]
        elif kind == "sweep-dem":
            opt, val = rng.choice([("--kmp-ratio", rng.choice(RANGES + BAD)),
                                   ("--seeds", rng.choice(BAD_INT)),
                                   ("--plate-speed", rng.choice(BAD)),
                                   ("--eps-max", rng.choice(BAD + ["1", "2", "1e308"])),
                                   ("--dt", rng.choice(BAD + ["1e-300", "1e-12"]))])
            argv = ["sweep", "--dem", opt, val, "--quiet"]
            names = [opt.lstrip("-")]
        elif kind == "cell":
            opt, val = rng.choice([("--kmp-ratio", rng.choice(BAD + ["1e308", "1e-308"])),
                                   ("--seeds", rng.choice(BAD_INT)),
                                   ("--seed", rng.choice(BAD_INT[:8])),
                                   ("--plate-speed", rng.choice(BAD + ["1e308"])),
                                   ("--eps-max", rng.choice(BAD + ["1", "1.5"])),
                                   ("--dt", rng.choice(BAD + ["1e-300", "1e-12", "1e308"])),
                                   ("--grad-window", rng.choice(["-1", "-100", "nan", "x"])),
                                   ("--grad-step", rng.choice(BAD + ["0.5", "2"]))])
            argv = ["cell", "--small", "--quiet", opt, val]
            if opt == "--grad-window":
                argv.append("--grad")
            if opt == "--grad-step":
                argv += ["--seeds", "2", "--ensemble-grad", "kmm"]
            names = [opt.lstrip("-")]
        elif kind == "cell-paths":
            opt = rng.choice(["--out", "--checkpoint", "--resume", "init"])
            if opt == "--resume":
                argv = ["cell", "--small", "--quiet", "--checkpoint",
                        rng.choice([p["missing_ck"], p["folder"], p["file_as_dir"]]), "--resume"]
                names = ["--checkpoint", "--resume"]
            elif opt == "init":
                argv = ["cell", "init", "--small", "--quiet", "--out",
                        rng.choice([p["folder"], p["file_as_dir"], p["readonly"]]),
                        "--seed", rng.choice(["0", "-1"])]
                names = ["--out", "--seed"]
            else:  # an existing file as the folder, a folder as the checkpoint, a file as a folder
                bad = {"--out": [p["file"], p["file_as_dir"], p["readonly_dir"]],
                       "--checkpoint": [p["folder"], p["file_as_dir"], p["readonly"]]}[opt]
                argv = ["cell", "--small", "--quiet", opt, rng.choice(bad)]
                names = [opt]
        elif kind == "calibrate-eps":
            opt, val = rng.choice([("--target-eps", rng.choice(BAD + ["0.95", "1", "1e308"])),
                                   ("--seed", rng.choice(BAD_INT[:8])),
                                   ("--max-steps", rng.choice(BAD_INT[:8])),
                                   ("--window", rng.choice(BAD_INT[:8])),
                                   ("--tol", rng.choice(BAD)),
                                   ("--plate-speed", rng.choice(BAD)),
                                   ("--kmp-ratio", rng.choice(BAD + ["1e308"])),
                                   ("--dt", rng.choice(BAD + ["1e-300"]))])
            argv = ["calibrate", "--small"]
            argv += ([opt, val] if opt == "--target-eps" else ["--target-eps", "0.5", opt, val])
            names = [opt.lstrip("-").replace("-", "_"), opt.lstrip("-")]
        else:  # figures
            opt, val = rng.choice([("--dpi", rng.choice(BAD + ["1e308", "1e-308"])),
                                   ("--only", rng.choice(["0", "10", "x", "3,x", "-3", ""])),
                                   ("--out", rng.choice([p["file"], p["file_as_dir"],
                                                         p["readonly_dir"]]))])
            argv = ["figures", "--out", p["folder"], opt, val]
            names = [opt.lstrip("-")]
            if opt == "--out":  # an existing file: refused naming --out or the path
                names = ["--out", "exists", "File exists"]
        cases.append({"kind": kind, "argv": argv, "names": names})
    return cases


def file_cases(seed: int, n: int, tmp: Path) -> list:
    """Verdicts of ``n`` seeded damaged copies of a cell file (single-bit flips at random
    positions, truncations) read with :func:`jaxseep.cell.load_cell_file`."""
    import numpy as np

    from jaxseep import cell as jc
    from jaxseep.dem.io import CheckpointError

    good = tmp / "cell.npz"
    ref = jc.load_cell(0)
    jc.save_cell(good, ref)
    data = good.read_bytes()
    rng = random.Random(seed)
    bad = tmp / "damaged.npz"
    out = []
    for i in range(n):
        b = bytearray(data)
        if i % 4 == 3:
            cut = rng.randrange(len(data))
            b = b[:cut]
            what = f"truncated to {cut} of {len(data)} bytes"
        else:
            pos = rng.randrange(len(data))
            b[pos] ^= 1 << rng.randrange(8)
            what = f"bit flip at byte {pos}"
        bad.write_bytes(bytes(b))
        try:
            back = jc.load_cell_file(bad, config=jc.CellConfig(), seed=0)
        except CheckpointError as err:
            ok = str(bad) in str(err)
            out.append({"kind": "cell-file", "case": what,
                        "verdict": "refused" if ok else "unclear", "message": str(err)[:200]})
            continue
        except BaseException as err:  # noqa: BLE001
            out.append({"kind": "cell-file", "case": what, "verdict": "traceback",
                        "why": f"{type(err).__name__}: {err}"[:300]})
            continue
        same = (all(np.array_equal(np.asarray(a), np.asarray(r)) for a, r in
                    zip(jax_leaves(back.state), jax_leaves(ref.state)))
                and back.summary() == ref.summary())
        out.append({"kind": "cell-file", "case": what,
                    "verdict": "correct" if same else "silent",
                    "why": None if same else "read back a different cell without an error"})
    return out


def jax_leaves(tree):
    import jax

    return jax.tree.leaves(tree)


def run_all(seed: int = 18, n_fuzz: int = 400, n_files: int = 200, tmp=None) -> dict:
    """Every case: the table, the CLI fuzz and the file fuzz; returns the summary."""
    with contextlib.ExitStack() as stack:
        if tmp is None:
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        os.environ.setdefault("JAXSEEP_COMPILE_CACHE", "0")
        os.environ["JAXSEEP_CACHE"] = str(tmp / "cache")
        cases = table_rows(tmp) + fuzz_cases(seed, n_fuzz, tmp)
        records = []
        with sentinels():
            for case in cases:
                records.append(dict(judge(case, run_cli(case["argv"])), kind=case["kind"]))
        records += file_cases(seed, n_files, tmp)
        os.chmod(tmp / "readonly", stat.S_IRWXU)
    counts = {v: sum(r["verdict"] == v for r in records)
              for v in ("refused", "correct", "traceback", "silent", "unclear")}
    n = len(records)
    line = (f"{n} bad inputs tried, {counts['refused'] + counts['correct']} refused cleanly "
            f"({counts['refused']} refused, {counts['correct']} answered exactly), "
            f"{counts['traceback']} tracebacks, {counts['silent']} silent results"
            + (f", {counts['unclear']} unclear" if counts["unclear"] else ""))
    return {"summary": line, "tried": n, **counts, "seed": seed,
            "by_kind": {k: {v: sum(r["verdict"] == v for r in records if r["kind"] == k)
                            for v in counts} for k in sorted({r["kind"] for r in records})},
            "table": [r for r in records if r["kind"] == "table"],
            "failures": [r for r in records if r["verdict"] not in ("refused", "correct")],
            "correct": [r for r in records if r["verdict"] == "correct"][:50]}


def main(argv=None) -> int:
    from benchmarks._common import log, write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=18)
    args = ap.parse_args(argv)
    res = run_all(args.seed, *((60, 40) if args.quick else (400, 200)))
    path = write_json("refusals", res, quick=args.quick)
    log(res["summary"])
    for r in res["failures"][:40]:
        log(f"  {r['verdict']}: {' '.join(map(str, r.get('argv', [r.get('case')])))}: "
            f"{r.get('why', '')[:160]}")
    log(f"wrote {path}")
    return 0 if res["traceback"] == res["silent"] == res["unclear"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
