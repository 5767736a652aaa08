"""What every subcommand shares: the parser class, option types, JSON output, progress and the
persistent compilation cache. Light: importing it imports neither jax nor matplotlib."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

__all__ = ["Parser", "positive_float", "print_json", "Progress", "enable_compile_cache",
           "pore_count"]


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
    """A one-line progress bar on stderr, shown once a run has taken more than ``after`` s."""

    def __init__(self, enabled=True, after=2.0, stream=None):
        self.enabled = enabled
        self.after = after
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, stage, done, total):
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.t0
        if elapsed < self.after and not self.shown:
            return
        self.shown = True
        frac = min(1.0, done / max(total, 1))
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{stage[:34]:<34} [{bar:<30}] {100 * frac:5.1f}% {elapsed:6.1f}s")
        self.stream.flush()

    def close(self):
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

