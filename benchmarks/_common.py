"""Shared helpers of the benchmark suites: machine description, timing, JSON output."""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib():
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def _cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count()


def machine() -> dict:
    """A description of the machine and the software stack the numbers were measured on."""
    import numpy

    info = {
        "date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": _cpu_model(),
        "cores": _cores(),
        "memory_gib": _memory_gib(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
    }
    try:
        import jax
        import jaxlib

        info["jax"] = jax.__version__
        info["jaxlib"] = jaxlib.__version__
        info["jax_backend"] = jax.default_backend()
        info["jax_devices"] = [str(d) for d in jax.devices()]
    except ImportError:  # pragma: no cover
        pass
    for mod in ("scipy", "mpmath"):
        try:
            info[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return info


def machine_line(info: dict | None = None) -> str:
    """One line for tables: CPU, cores, memory, versions, date."""
    m = info or machine()
    return (
        f"{m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB; jax {m.get('jax', '?')}, "
        f"numpy {m['numpy']}; {m['date_utc']}"
    )


def _block(out):
    try:
        import jax

        return jax.block_until_ready(out)
    except ImportError:  # pragma: no cover
        return out


def timeit(fn, *, repeats: int = 5, warmup: int = 1, min_time: float = 0.0) -> dict:
    """Time ``fn()`` (its result blocked on, so asynchronous JAX work is counted).

    ``warmup`` untimed calls first (compilation), then ``repeats`` timed calls, each call repeated
    in a loop until it lasts at least ``min_time`` seconds (for very fast functions). Returns
    seconds per call: ``min``, ``median``, ``max``, and ``repeats``; report ``min`` on a noisy
    machine (it is the least disturbed run), ``median`` alongside.
    """
    for _ in range(warmup):
        _block(fn())
    times = []
    for _ in range(repeats):
        n = 0
        t0 = time.perf_counter()
        while True:
            _block(fn())
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        times.append(dt / n)
    return {
        "min": min(times),
        "median": statistics.median(times),
        "max": max(times),
        "repeats": repeats,
    }


def _clean(obj):
    """Make ``obj`` JSON-safe: numpy scalars/arrays to Python, non-finite floats to strings."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if np is not None:
        if isinstance(obj, np.ndarray):
            return _clean(obj.tolist())
        if isinstance(obj, np.generic):
            return _clean(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj


def write_json(name: str, data: dict, *, directory: Path | None = None) -> Path:
    """Write ``data`` (plus ``machine()`` unless present) to ``results/<name>.json``, atomically."""
    directory = Path(directory) if directory is not None else RESULTS
    directory.mkdir(parents=True, exist_ok=True)
    data = dict(data)
    data.setdefault("machine", machine())
    path = directory / f"{name}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_clean(data), indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)
    return path


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)
