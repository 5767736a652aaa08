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

__all__ = ["Parser", "positive_float", "print_json", "Progress", "enable_compile_cache",
           "pore_count", "check_output_folder", "check_output_file", "check_input_file"]


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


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


def print_json(obj) -> None:
    print(json.dumps(obj, allow_nan=False))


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
        if done <= 0:
            text = (f"{stage[:34]:<34} compiling and running its first chunk (compilation: "
                    f"first run only) {now - self._phase_t0:5.1f}s")
        else:
            frac = min(1.0, done / max(total, 1))
            bar = "#" * int(30 * frac)
            text = f"{stage[:34]:<34} [{bar:<30}] {100 * frac:5.1f}% {elapsed:6.1f}s"
        self.stream.write(f"\r{text:<100}")
        self.stream.flush()

    def close(self):
        self._stop.set()
        with self._lock:
            self._state = None
            if self.shown:
                self.stream.write("\n")
                self.stream.flush()
                self.shown = False


def enable_compile_cache():
    """Persist XLA compilations under the cell cache folder (``$JAXSEEP_CACHE/xla``): the
    compression program takes seconds to compile, and a second ``jaxseep cell`` reuses it.
    Left alone if the user configured a cache already, or if ``$JAXSEEP_COMPILE_CACHE`` is
    ``0`` (the test suite sets it: its in-process CLI calls would otherwise turn the cache on
    for every later test, and jax 0.10.1 has crashed while writing one of those entries)."""
    import os

    import jax

    from jaxseep.cell import cache_dir

    if os.environ.get("JAXSEEP_COMPILE_CACHE", "1") == "0":
        return
    try:
        if jax.config.jax_compilation_cache_dir:
            return
        folder = cache_dir() / "xla"
        folder.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    except (OSError, AttributeError):
        pass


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
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{option}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: cannot write in {probe}")


def check_output_folder(path, option: str) -> None:
    """Refuse, before any work, an output folder that is a file or cannot be created or
    written (``ValueError`` naming ``option``)."""
    if path is None:
        return
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option}: {path} exists and is not a folder")
    if path.exists():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"{option}: cannot write in {path}")
        return
    _writable_ancestor(path / "x", option)


def check_output_file(path, option: str) -> None:
    """Refuse, before any work, an output file that is a folder or whose folder cannot be
    written (``ValueError`` naming ``option``)."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{option}: cannot overwrite {path}")
    _writable_ancestor(path, option)


def check_input_file(path, option: str, what: str) -> None:
    """Refuse a missing input file (``ValueError`` naming ``option`` and saying ``what`` it
    should hold)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{option}: {path} does not exist (expected {what})")
