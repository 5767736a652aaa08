"""What every subcommand shares: the parser class, option types, JSON output, progress and the
persistent compilation cache. Light: importing it imports neither jax nor matplotlib."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Optional

__all__ = ["Parser", "positive_float", "print_json", "report", "SCHEMA_VERSION", "ENVELOPE",
           "PROVENANCE", "provenance", "check_report", "Progress", "enable_compile_cache",
           "pore_count", "check_output_folder", "check_output_file", "check_input_file",
           "missing_cells", "init_message", "compact_seeds", "DPI", "DPI_RANGE", "dpi_value",
           "cell_protocol", "option_error", "check_kmp_ratio", "make_progress",
           "add_progress_options", "remember_defaults", "refuse_inapplicable",
           "process_seconds"]


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_args(self, args=None, namespace=None):
        """argparse's, with the words parsed kept as ``_command_line`` (the JSON's
        ``provenance.command_line``; not an input)."""
        words = list(sys.argv[1:] if args is None else args)
        parsed = super().parse_args(words, namespace)
        parsed._command_line = words
        return parsed


def positive_float(name: str):
    """argparse ``type=`` for a positive, finite number; the message names the option."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
        return value

    parse.__name__ = name
    return parse


#: The resolution [dots per inch] of every PNG the CLI writes (figures, sweep plots, the cell's
#: snapshot and force curve, ``cell init --png``).
DPI = 300

#: The ``--dpi`` values accepted: below 10 a figure is a few pixels wide, above 2400 one PNG
#: of a paper figure (9.2 x 3.6 in) is 190 megapixels, most of a gigabyte to draw.
DPI_RANGE = (10.0, 2400.0)


def dpi_value(text: str) -> float:
    """argparse ``type=`` for ``--dpi``: a number in :data:`DPI_RANGE`."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    lo, hi = DPI_RANGE
    if not lo <= value <= hi:  # NaN fails too
        raise argparse.ArgumentTypeError(f"must lie in [{lo:g}, {hi:g}] dots per inch, got {text}")
    return value


dpi_value.__name__ = "dpi"


def print_json(obj) -> None:
    print(json.dumps(obj, allow_nan=False))


# ---------------------------------------------------------------------------------------------
# The one JSON schema of every ``--json`` (docs/cli.md)

#: Version of the envelope; bumped when a key changes meaning or disappears.
SCHEMA_VERSION = 1

#: The envelope's keys, in this order at the top of every ``--json`` object; every other
#: top-level key is an output, and ``outputs`` lists them.
ENVELOPE = ("schema", "command", "status", "converged", "law", "pore", "inputs", "units",
            "provenance", "outputs")

#: The keys of ``provenance`` (docs/cli.md): how the object was made, and the files written.
PROVENANCE = ("jaxseep", "commit", "commit_dirty", "python", "jax", "jaxlib", "command_line",
              "recipe", "files")

#: Options that steer the CLI, not the computation: left out of ``inputs``.
_NOT_INPUTS = {"func", "command", "json", "quiet", "cell_action", "progress_json", "_defaults",
               "_command_line"}

#: The dimension of every numeric key, by name (inputs and outputs share names and units).
_DIMS = {
    **dict.fromkeys(("kmp", "kmm", "k_membrane", "k_cytoplasm", "k_wall"), "stiffness"),
    **dict.fromkeys(("rm", "rp", "bond_rest", "y", "a_mp", "a_mm", "best_rm", "diameter",
                     "diameter_all", "width", "wall_y", "plate_y0", "adhesion_cutoff",
                     "mean_cc_overlap", "rest_length", "half_opening"),
                    "length"),
    **dict.fromkeys(("force", "f_mp", "f_resist", "target_force", "dem_force",
                     "analytic_force", "dem_force_held", "dem_force_seeped", "max_plate_force",
                     "membrane_tension", "min_bond_force", "load0", "tension"), "force"),
    **dict.fromkeys(("dt", "seep_time_s", "wall_time_s", "grad_wall_time_s", "total_seconds",
                     "seconds", "verify_time_s"), "time"),
    **dict.fromkeys(("plate_speed", "growth_rate"), "velocity"),
    **dict.fromkeys(("dashpot", "drag"), "damping"),
    "density": "density", "adhesion_k": "force/length", "cytoplasm_pressure": "force/length",
    "cytoskeleton_k": "force/length",
    "load_rate": "force/time", "direction": "1", "dpi": "1/inch", "step": "percent", "step_percent": "percent",
    **dict.fromkeys(("cos_beta", "relative_error", "kmp_ratio", "rtol", "tol", "grad_step",
                     "target_eps", "eps_max", "elasticity", "step_gain", "max_gain", "loss",
                     "history", "ratios", "targets", "map_means", "map_rms", "verify_means",
                     "verify_eps", "verify_rms", "verify_max_dev", "surrogate_rms", "rms",
                     "margin_max", "friction", "tangential_ratio",
                     "cytoskeleton_break_strain"), "1"),
}

#: Dimensions as unit strings. Analytic subcommands compute in the units of their inputs
#: (docs/cli.md: "length" is the unit of --rm/--rp, "force/length^2" that of --kmp/--kmm,
#: "force" = force/length^2 x length^2); the cell in µm, s, nN.
_SYSTEMS = {
    "inputs": {"stiffness": "force/length^2", "length": "length", "force": "force",
               "time": "s", "velocity": "length/s", "force/length": "force/length",
               "1": "1", "1/inch": "1/inch", "percent": "percent"},
    "cell": {"stiffness": "nN/um^2", "length": "um", "force": "nN", "time": "s",
             "velocity": "um/s", "damping": "nN s/um", "density": "nN s^2/um^3",
             "force/length": "nN/um", "force/time": "nN/s", "1": "1", "1/inch": "1/inch",
             "percent": "percent"},
}


def _dim(key: str):
    if key in _DIMS:
        return _DIMS[key]
    key = key.removeprefix("dem_").removeprefix("analytic_")  # three-particle: both sides
    if key in _DIMS:
        return _DIMS[key]
    if key.startswith(("eps", "d_eps")) or key.endswith(("_ratio", "_gain")):
        return "1"  # ε is plate travel / initial height; its derivatives are keyed below
    if key.endswith("_time_s") or key.endswith("_seconds"):
        return "time"
    return None


def _numeric(value) -> bool:
    """A number, a missing number (None), or a (nested) list of them."""
    if isinstance(value, (list, tuple)):
        return all(_numeric(v) for v in value)
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _unit_of(key: str, value, system: dict):
    """The unit (a string, or a dict mirroring a dict ``value``) of ``key``; None: not numeric
    (strings, flags, counts, indices) or unknown."""
    if isinstance(value, dict):
        own = _dim(key)
        if key.startswith("d_"):  # derivatives, keyed by the parameter
            sub = {k: _inverse(_unit_of(k, v, system)) for k, v in value.items()}
        elif key == "ensemble":  # statistics of ε* (dimensionless); n*: counts
            sub = {k: "1" for k in value if not k.startswith("n")}
        elif key.endswith(("_n_used", "_runs")) or key.startswith("n_"):  # counts per name
            sub = {}
        elif own is not None:  # one quantity per parameter (elasticities, timings)
            sub = {k: system.get(own, own) for k, v in value.items() if _numeric(v)}
        else:
            sub = {k: _unit_of(k, v, system) for k, v in value.items()}
        sub = {k: v for k, v in sub.items() if v is not None}
        return sub or None
    if not _numeric(value):
        return None
    dim = _dim(key)
    return None if dim is None else system.get(dim, dim)


def _inverse(unit):
    if unit is None:
        return None
    return "1" if unit == "1" else f"1/({unit})" if "/" in unit or " " in unit else f"1/{unit}"


def _plain(value):
    """JSON-ready: numpy scalars and arrays to Python, non-finite floats to None."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _git(root: Path, *cmd) -> Optional[str]:
    import subprocess

    try:
        done = subprocess.run(["git", "-C", str(root), *cmd], capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


_BUILD = None


def _build() -> dict:
    """The versions of this run, once per process: jaxseep's, the git commit of the checkout
    it runs from (``None`` for an installed copy, or where git is absent) and whether tracked
    files differ from it, Python's, jax's and jaxlib's (from the package metadata, without
    importing them)."""
    global _BUILD
    if _BUILD is None:
        import platform
        from importlib import metadata

        from jaxseep import __version__

        def version(name):
            try:
                return metadata.version(name)
            except metadata.PackageNotFoundError:
                return None

        root = Path(__file__).resolve().parents[2]  # jaxseep/cli/_common.py -> the checkout
        commit = dirty = None
        if (root / ".git").exists() and (root / "jaxseep" / "__init__.py").is_file():
            commit = _git(root, "rev-parse", "HEAD")
            if commit is not None:
                status = _git(root, "status", "--porcelain", "--untracked-files=no")
                dirty = None if status is None else bool(status)
        _BUILD = {"jaxseep": __version__, "commit": commit, "commit_dirty": dirty,
                  "python": platform.python_version(), "jax": version("jax"),
                  "jaxlib": version("jaxlib")}
    return dict(_BUILD)


def _file_paths(outputs: dict) -> list:
    """The paths a subcommand names as written: ``files`` (an object of paths, or a list),
    ``file`` and ``png`` (``cell init``)."""
    named = outputs.get("files")
    paths = list(named.values()) if isinstance(named, dict) else list(named or [])
    paths += [outputs[k] for k in ("file", "png") if isinstance(outputs.get(k), str)]
    return list(dict.fromkeys(str(p) for p in paths if isinstance(p, (str, os.PathLike))))


def provenance(args, *, recipe: Optional[str] = None, files=None) -> dict:
    """The envelope's ``provenance`` (docs/cli.md): the versions of :func:`_build`, the command
    line (recorded by :class:`Parser`; ``None`` when ``args`` was not parsed by it), the cell
    recipe's digest (``recipe``: :meth:`jaxseep.cell.CellConfig.digest`; ``None`` where no cell
    is involved) and every file of ``files`` that exists, with its size [bytes] and SHA-256."""
    import shlex

    argv = getattr(args, "_command_line", None)
    line = None
    if argv is not None:
        words = [*argv[0].split(" "), *argv[1:]] if argv else []  # "cell init": two words
        line = shlex.join(["jaxseep", *words])
    written = []
    for p in files or []:
        path = Path(p)
        if path.is_file():
            written.append({"path": str(p), "bytes": path.stat().st_size,
                            "sha256": _sha256(path)})
    return {**_build(), "command_line": line, "recipe": recipe, "files": written}


def report(command: str, args, outputs: dict, *, status=None, converged=None, law=None,
           pore=None, units: str = "inputs", in_force: Optional[dict] = None,
           recipe: Optional[str] = None, files=None) -> dict:
    """The ``--json`` object of ``command``: the envelope of :data:`ENVELOPE` followed by
    ``outputs`` (docs/cli.md). ``inputs`` are the parsed options with the values in force
    filled in (``in_force``: the value a run used where the option was left to a default
    decided later, e.g. the recipe's law and time step); ``units`` maps every numeric input
    and output key to its unit (``units``: ``"inputs"`` for the analytic subcommands,
    ``"cell"`` for µm, s, nN); ``provenance`` is :func:`provenance` with ``recipe`` and the
    files written (``files``; default: those the outputs name, :func:`_file_paths`). An output
    named like an envelope key (``status``, ``converged``, ``law``, ``pore``) supplies that
    key; an output ``units`` that is a string is the unit of ``value`` (``calibrate``)."""
    outputs = dict(outputs)
    system = _SYSTEMS[units]
    env = {"status": status, "converged": converged, "law": law, "pore": pore}
    for key in env:
        if key in outputs:
            given = outputs.pop(key)
            env[key] = given if env[key] is None else env[key]
    value_unit = outputs.pop("units", None)
    inputs = {k: _plain(v) for k, v in vars(args).items() if k not in _NOT_INPUTS}
    inputs.update({k: _plain(v) for k, v in (in_force or {}).items()})
    inputs = dict(sorted(inputs.items()))
    if env["law"] is None:
        env["law"] = inputs.get("law")
    if env["pore"] is None:
        env["pore"] = inputs.get("pore")
    outputs = {k: _plain(v) for k, v in outputs.items()}
    unit_map = {}
    for source in (inputs, outputs):
        for k, v in source.items():
            u = _unit_of(k, v, system)
            if u is not None:
                unit_map[k] = u
    if isinstance(value_unit, str) and "value" in outputs:
        unit_map["value"] = unit_map["initial_value"] = value_unit
    if "param" in outputs and "value" in outputs and "value" not in unit_map:
        unit_map["value"] = unit_map["initial_value"] = system[_DIMS[outputs["param"]]]
    name = command.replace(" ", "-")
    prov = provenance(args, recipe=recipe,
                      files=_file_paths(outputs) if files is None else files)
    return {"schema": f"jaxseep/{name}/{SCHEMA_VERSION}", "command": command,
            "status": env["status"] or "ok", "converged": _plain(env["converged"]),
            "law": env["law"], "pore": env["pore"], "inputs": inputs, "units": unit_map,
            "provenance": prov, "outputs": list(outputs), **outputs}


def _floats(value) -> bool:
    if isinstance(value, (list, tuple)):
        return any(_floats(v) for v in value)
    return isinstance(value, float)


def check_report(obj: dict, command: Optional[str] = None) -> dict:
    """Check a parsed ``--json`` object against the schema of docs/cli.md (``ValueError``
    naming the first violation): the envelope first and in order, ``outputs`` naming exactly
    the other keys, ``provenance`` with the keys of :data:`PROVENANCE` (versions, a commit of
    40 hex digits or null, the command line, a recipe digest or null, files with a SHA-256),
    and a unit in ``units`` for every number (float) of ``inputs`` and of the outputs (one
    level into objects). Returns ``obj``."""

    def need(ok, what):
        if not ok:
            raise ValueError(f"{obj.get('schema', '?')}: {what}")

    need(isinstance(obj, dict) and tuple(obj)[:len(ENVELOPE)] == ENVELOPE,
         f"the envelope {ENVELOPE} must come first, in order")
    cmd = obj["command"] if command is None else command
    need(obj["command"] == cmd, f"command {obj['command']!r} is not {cmd!r}")
    need(obj["schema"] == f"jaxseep/{cmd.replace(' ', '-')}/{SCHEMA_VERSION}", "schema name")
    need(isinstance(obj["status"], str) and obj["status"], "status: a non-empty string")
    need(obj["converged"] in (True, False, None), "converged: true, false or null")
    need(obj["law"] in ("linear", "hertz", None), "law: 'linear', 'hertz' or null")
    need(obj["pore"] is None or (isinstance(obj["pore"], int) and obj["pore"] >= 2),
         "pore: an integer >= 2 or null")
    prov = obj["provenance"]
    need(isinstance(prov, dict) and tuple(prov) == PROVENANCE,
         f"provenance: the keys {PROVENANCE}, in order")
    need(isinstance(prov["jaxseep"], str) and prov["jaxseep"], "provenance.jaxseep: a version")
    need(prov["commit"] is None or (isinstance(prov["commit"], str) and len(prov["commit"]) == 40
                                    and all(c in "0123456789abcdef" for c in prov["commit"])),
         "provenance.commit: 40 hex digits or null")
    need(prov["commit_dirty"] in ((None,) if prov["commit"] is None else (True, False, None)),
         "provenance.commit_dirty: true, false, or null (always null without a commit)")
    for key in ("python", "jax", "jaxlib"):
        need(prov[key] is None or isinstance(prov[key], str), f"provenance.{key}: a version")
    need(prov["command_line"] is None or (isinstance(prov["command_line"], str) and
                                          prov["command_line"].startswith("jaxseep ")),
         "provenance.command_line: 'jaxseep ...' or null")
    need(prov["recipe"] is None or (isinstance(prov["recipe"], str) and len(prov["recipe"]) == 64),
         "provenance.recipe: a SHA-256 digest or null")
    need(isinstance(prov["files"], list) and all(
        isinstance(f, dict) and tuple(f) == ("path", "bytes", "sha256")
        and isinstance(f["path"], str) and isinstance(f["bytes"], int) and f["bytes"] >= 0
        and isinstance(f["sha256"], str) and len(f["sha256"]) == 64 for f in prov["files"]),
         "provenance.files: a list of {path, bytes, sha256}")
    names = obj["outputs"]
    need(len(names) == len(set(names)) and set(obj) == set(ENVELOPE) | set(names),
         "outputs must name every key after the envelope, once")
    units = obj["units"]
    for source in (obj["inputs"], {k: obj[k] for k in names}):
        for key, value in source.items():
            if isinstance(value, dict):
                for sub, v in value.items():
                    need(not _floats(v) or sub in (units.get(key) or {}),
                         f"no unit for {key}.{sub}")
            else:
                need(not _floats(value) or isinstance(units.get(key), str),
                     f"no unit for {key}")
    return obj


class Progress:
    """A one-line progress bar on stderr for the phases of a run, from its first second.

    ``progress(stage, done, total)`` is called by the library (``done = 0`` when a phase
    starts); a background ticker redraws the line every ``tick`` seconds, so that the wait for
    the first chunk of a phase (which includes compiling it: the first run in a process only,
    or none with the persistent compilation cache) shows its elapsed time and says so. Nothing
    is drawn for a run shorter than ``after`` seconds."""

    def __init__(self, enabled=True, after=1.0, stream=None, tick=0.5):
        self.enabled = enabled
        self.after = after
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.shown = False
        self._state = None
        self._phase_t0 = self.t0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker = None
        if enabled:
            self._ticker = threading.Thread(target=self._tick, args=(tick,), daemon=True)
            self._ticker.start()

    def _tick(self, tick):
        while not self._stop.wait(tick):
            with self._lock:
                if self._state is not None:
                    self._draw(*self._state)

    def __call__(self, stage, done, total):
        if not self.enabled:
            return
        with self._lock:
            if self._state is None or self._state[0] != stage:
                self._phase_t0 = time.perf_counter()
            self._state = (stage, done, total)
            self._draw(stage, done, total)

    def _draw(self, stage, done, total):
        now = time.perf_counter()
        elapsed = now - self.t0
        if elapsed < self.after and not self.shown:
            return
        self.shown = True
        phase = now - self._phase_t0
        if total is None:  # a message: the stage itself, with the time it has run
            text = f"{stage[:80]:<80} {elapsed:6.1f}s"
        elif done <= 0:
            text = (f"{stage[:34]:<34} compiling and running its first chunk (compilation: "
                    f"first run only) {phase:5.1f}s")
        else:
            frac = min(1.0, done / max(total, 1))
            bar = "#" * int(30 * frac)
            eta = f" ETA {phase * (total - done) / done:5.0f}s" if done < total else ""
            text = f"{stage[:34]:<34} [{bar:<30}] {100 * frac:5.1f}% {elapsed:6.1f}s{eta}"
        self.stream.write(f"\r{text:<110}")
        self.stream.flush()

    def line(self, text):
        """A line of its own above the bar (a finished member, an optimiser step)."""
        if not self.enabled:
            return
        with self._lock:
            self.stream.write(f"\r{text:<110}\n")
            self.stream.flush()
            if self._state is not None:
                self._draw(*self._state)

    def close(self):
        self._stop.set()
        with self._lock:
            self._state = None
            if self.shown:
                self.stream.write("\n")
                self.stream.flush()
                self.shown = False


def make_progress(args):
    """The progress callback of a command (:mod:`jaxseep.progress`'s protocol): JSON lines on
    stderr with ``--progress-json`` (every call, plus a repeat every 5 s), else the one-line bar
    unless ``--quiet``. Close it at the end (``.close()``)."""
    if getattr(args, "progress_json", False):
        from jaxseep.progress import JsonLinesProgress

        prog = JsonLinesProgress(heartbeat_s=5.0)
        prog.line = lambda text: prog(text, 0, None)
        return prog
    return Progress(enabled=not getattr(args, "quiet", False))


def add_progress_options(p) -> None:
    """``--quiet`` and ``--progress-json`` of a long command."""
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--progress-json", action="store_true",
                   help="progress as JSON lines on stderr ({stage, done, total, elapsed_s, "
                   "eta_s}), for scripts")


def enable_compile_cache():
    """The persistent compilation cache for a CLI run (:func:`jaxseep.enable_compile_cache`):
    the compression program takes seconds to compile, and a second ``jaxseep cell`` reuses it.
    Off if ``$JAXSEEP_COMPILE_CACHE`` is ``0`` (the test suite sets it: its in-process CLI calls
    would otherwise turn the cache on for every later test, with every later test's programs
    written to it); a folder that cannot be created leaves it off."""
    if os.environ.get("JAXSEEP_COMPILE_CACHE", "1") == "0":
        return
    import jaxseep

    try:
        jaxseep.enable_compile_cache()
    except OSError:
        pass


def compact_seeds(seeds) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    out, run = [], []
    for s in sorted(seeds):
        if run and s == run[-1] + 1:
            run.append(s)
            continue
        if run:
            out.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
        run = [s]
    if run:
        out.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
    return ",".join(out)


def missing_cells(seeds, config, cache: bool = True) -> list:
    """Seeds whose initialised cell of ``config`` is neither shipped (package data) nor in the
    cache (all of them with ``cache=False``): :func:`jaxseep.cell.load_cell` computes those."""
    from jaxseep.cell import cache_dir
    from jaxseep.cell.store import cache_name, data_dir

    if not cache:
        return list(seeds)
    config = config.packing()  # a recipe's compression-time terms load its packing's cells
    folders = (data_dir(), cache_dir() / "cells")
    return [s for s in seeds if not any((f / cache_name(config, s)).exists() for f in folders)]


def init_message(seeds, config, cache: bool = True, stream=None) -> list:
    """Say on stderr, before the wait, that the cells of ``seeds`` that are neither shipped
    nor cached will be initialised first (how many, how many steps, about how long), the one
    message of ``cell``, ``sweep --dem`` and ``calibrate --target-eps``. Returns those seeds."""
    from jaxseep.cell import DEFAULT_SEEDS, CellConfig, cache_dir

    missing = missing_cells(seeds, config, cache)
    if not missing:
        return missing
    default = config.packing().digest() == CellConfig().digest()
    steps = (config.growth_time + config.relax_time + config.settle_time) / config.dt
    particles = config.n_membrane + 2 * config.n_cytoplasm  # the cytoplasm divides once
    # measured: the default 2D cells 5.6-17.6 s each (benchmarks/results/cell_data.json); the
    # default 3D cell 40 s of CPU for a first one, compilation included, and 75-150 s of wall
    # time on a loaded 2-core machine
    each = ("40-90 s" if config.dim == 3 else "5-20 s") if particles > 500 else \
        "a few seconds"
    where = (f"shipped: seeds {compact_seeds(DEFAULT_SEEDS)}" if default else
             "none shipped for this recipe")
    n = len(missing)
    text = (f"jaxseep: initialising {n} cell{'s' if n > 1 else ''} first (seed"
            f"{'s' if n > 1 else ''} {compact_seeds(missing)}; {where}"
            + (f"; not in the cache {cache_dir() / 'cells'}" if cache else "; --no-cache")
            + f"): growth, division and adhesion, about {steps:,.0f} steps of {particles} "
            f"particles each, about {each} per cell on an idle CPU core (up to a minute more "
            f"for the first run's compilation, and several times longer on a busy machine)"
            + ("; cached for later runs" if cache else ""))
    print(text, file=stream or sys.stderr, flush=True)
    return missing


def pore_count(text: str) -> int:
    """argparse ``type=`` for ``--pore``: the number of membrane particles around the gap."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 2, got {text!r}") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"must be an integer >= 2, got {n}")
    return n



def _writable_ancestor(path: Path, option: str) -> None:
    """``ValueError`` naming ``option`` unless the run can create the file ``path`` (its
    missing folders included): checked by doing it (:mod:`jaxseep.cli._outputs`)."""
    from jaxseep.cli._outputs import probe_output_file

    probe_output_file(path, option)


def check_output_folder(path, option: str) -> None:
    """Refuse, before any work, an output folder that is empty (``""``), a file, or cannot be
    created or written (``ValueError`` naming ``option``, one line). Checked by what the run
    will do: a file is created and removed there (or the folder itself, if missing), so a
    name too long, a read-only or virtual file system (``/proc``, as root too) is refused
    here, not after the work (:func:`jaxseep.cli._outputs.probe_output_folder`)."""
    from jaxseep.cli._outputs import probe_output_folder

    probe_output_folder(path, option)


def check_output_file(path, option: str) -> None:
    """Refuse, before any work, an output file that is empty (``""``), a folder, or cannot be
    written in its folder (``ValueError`` naming ``option``, one line). Checked by what the
    run will do: the file (if new) and a temporary of the atomic writers' name length are
    created and removed (:func:`jaxseep.cli._outputs.probe_output_file`)."""
    from jaxseep.cli._outputs import probe_output_file

    probe_output_file(path, option)


def check_input_file(path, option: str, what: str) -> None:
    """Refuse a missing, empty-named, folder or unreadable input file (``ValueError`` naming
    ``option`` and saying ``what`` it should hold, one line)."""
    from jaxseep.cli._outputs import probe_input_file

    probe_input_file(path, option, what)


class interrupt_watchdog:
    """``with interrupt_watchdog(): <work>``: Ctrl-C (SIGINT) ends the command at once with
    the one line ``message`` on stderr and exit 130, wherever it lands; SIGTERM (``kill``, a
    batch system's time limit) the same way with ``term_message`` and exit 143 (128 + 15).

    Raising ``KeyboardInterrupt`` at the next bytecode (Python's default) is not enough, all
    measured: it waits for a long compiled call to return (minutes during ``calibrate
    --target-eps``); landing in a garbage-collector callback of jax it is printed as "Exception
    ignored" and dropped (``jaxseep cell`` then ran to the end, exit 0); and the interpreter's
    shutdown after it segfaulted in 2 of 4 interrupted ``calibrate`` runs. SIGTERM's default
    ends the process with no message at all. So inside the block both signals only record
    themselves (a handler that never raises) and a thread woken by them
    (``signal.set_wakeup_fd``) writes the line, releases the output folders' locks
    (:func:`jaxseep.cli._outputs.lock_folder`) and ends the process (``os._exit``, no
    interpreter shutdown). Every file is written atomically, so the last checkpoint and the
    partial table are whole, and a ``--out`` folder without its JSON reads as an incomplete run
    (the next run into it puts the earlier complete set back). A signal that is ignored
    (``SIG_IGN``: a background job) stays ignored. No-op outside the main thread."""

    def __init__(self, message: str = "jaxseep: interrupted",
                 term_message: str = "jaxseep: terminated (SIGTERM)"):
        self.message = message
        self.term_message = term_message
        self._exiting = threading.Lock()
        self._fds = None
        self._previous = None

    def __enter__(self):
        import signal

        if threading.current_thread() is not threading.main_thread():
            return self
        caught = [s for s in (signal.SIGINT, signal.SIGTERM)
                  if signal.getsignal(s) != signal.SIG_IGN]
        if not caught:
            return self
        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            wakeup = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except (ValueError, OSError):
            os.close(r)
            os.close(w)
            return self
        handlers = {s: signal.signal(s, lambda signum, frame: None) for s in caught}
        self._previous = (wakeup, handlers)
        self._fds = (r, w)
        threading.Thread(target=self._watch, args=(r, int(signal.SIGINT), int(signal.SIGTERM)),
                         daemon=True).start()
        return self

    def _watch(self, r, sigint, sigterm):
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data:
                return
            if sigint in data:
                self._exit_now()
            if sigterm in data:
                self._exit_now(self.term_message, 143)

    def __exit__(self, exc_type, exc, tb):
        import signal

        if self._fds is not None:
            wakeup, handlers = self._previous
            try:
                for signum, handler in handlers.items():
                    signal.signal(signum, handler)
                signal.set_wakeup_fd(wakeup)
            except (ValueError, OSError):
                pass
            r, w = self._fds
            os.close(w)  # the watcher's read returns b"" and it ends
            self._fds = None
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self._exit_now()
        return False

    def _exit_now(self, message=None, code=130):
        if not self._exiting.acquire(blocking=False):
            threading.Event().wait()  # the other thread is ending the process
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os.write(2, ((self.message if message is None else message) + "\n").encode())
        try:
            from jaxseep.cli._outputs import release_locks

            release_locks()
        except Exception:  # noqa: BLE001 (ending anyway; a lock left is taken over later)
            pass
        os._exit(code)


#: The CLI's options for the fields of :class:`jaxseep.cell.Protocol` (and ``theta['dt']``,
#: given as ``--set dt=...``): a protocol's ``ValueError`` names its field, the refusal the option.
PROTOCOL_OPTIONS = {"plate_speed": "--plate-speed", "dt": "--dt", "eps_max": "--eps-max",
                    "theta['dt']": "--set dt", "law": "--law", "max_steps": "--max-steps",
                    "chunk_intervals": "--frame-every"}


def option_error(exc: ValueError, options=None) -> ValueError:
    """``exc`` with the library's parameter names (``dt``, ``plate_speed or dt``, ...) at the
    start of its message replaced by the CLI's options (``PROTOCOL_OPTIONS`` or ``options``)."""
    names = dict(PROTOCOL_OPTIONS, **(options or {}))
    text = str(exc)
    head, sep, rest = text.partition(": ")
    if not sep:
        return exc
    words = head.split(" or ")
    if all(w in names for w in words):
        return ValueError(" or ".join(names[w] for w in words) + ": " + rest)
    return exc


_IMPORTED = time.perf_counter()


def process_seconds() -> float:
    """Seconds since this process started (the wait a user sees, Python's and jax's start-up
    included): from ``/proc`` on Linux, else since this module was imported."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - _IMPORTED


def remember_defaults(parser) -> None:
    """Keep ``parser``'s defaults in its namespace (``_defaults``), for
    :func:`refuse_inapplicable`."""
    parser.set_defaults(_defaults={a.dest: a.default for a in parser._actions
                                   if a.dest not in ("help", "_defaults")})


def refuse_inapplicable(args, mode: str, dests) -> None:
    """Refuse (``ValueError`` naming the option and ``mode``) every option of ``dests`` given a
    value other than its default: an option that ``mode`` would ignore is never ignored without
    a word. The parser must have called :func:`remember_defaults`."""
    defaults = getattr(args, "_defaults", {})
    for dest in dests:
        if dest in defaults and getattr(args, dest, None) != defaults[dest]:
            raise ValueError(f"--{dest.replace('_', '-')}: does not apply {mode}")


def cell_protocol(config, *, theta=None, **fields):
    """The :class:`jaxseep.cell.Protocol` of a cell command (``fields``: its options' values,
    None for the default), checked against the recipe ``config`` before any cell is loaded
    (:meth:`jaxseep.cell.Protocol.check`); a ``ValueError`` names the CLI's option."""
    from jaxseep.cell import Protocol

    try:
        protocol = Protocol(**{k: v for k, v in fields.items() if v is not None})
        protocol.check(config, theta)
    except ValueError as exc:
        raise option_error(exc) from None
    return protocol


def check_kmp_ratio(ratios, config, option: str = "--kmp-ratio") -> None:
    """Refuse kmp/kmm values whose kmp = ratio x ``config.kmm`` is not a finite float64
    (``ValueError`` naming ``option``). ``ratios``: a number, a sequence, or None."""
    if ratios is None:
        return
    for r in (ratios if isinstance(ratios, (list, tuple)) else [ratios]):
        if not math.isfinite(float(r) * float(config.kmm)):
            raise ValueError(f"{option}: kmp = {float(r):.3g} x kmm is not representable in "
                             "float64")
