"""Independent members (seeds x parameter values, finite-difference runs, ...) over every CPU
core, or over the processes of a ``jax.distributed`` job.

XLA:CPU runs one small scan body on about one core, so an ensemble of single-cell runs uses a
multi-core machine only when the members run side by side, each in its own process owning one
CPU device. This module knows no experiment: a *member* is any picklable descriptor and ``fn``
a module-level function ``fn(member) -> result``.

- :func:`run_members`: the members over ``workers`` processes of this machine (default: its
  cores), or in this process (``workers=1``); results in member order, bit for bit those of
  ``[fn(m) for m in members]``.
- :class:`Workers`: the pool itself, to keep the workers (and their compiled programs) warm
  across several calls.
- :func:`distributed_members`: the same members shared among the ``N`` cooperating processes
  of a ``jax.distributed`` job (member ``i`` runs on process ``i mod N``), results gathered on
  every process; :func:`process_group` reads the process id, count and coordinator from the
  arguments, ``JAXSEEP_*`` or SLURM's variables.
- the *partial table* (``table=``, JSON lines): each finished member's result is appended as
  it arrives, so a rerun after a crash, a Ctrl-C or a failed process skips the finished members
  (:func:`read_table`).

docs/scale.md shows when to fan out (CPU) and when to batch with ``vmap`` (GPU).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import signal
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

__all__ = ["Workers", "run_members", "default_workers", "worker_xla_flags", "read_table",
           "member_key", "ProcessGroup", "process_group", "distributed_members", "MemberError",
           "WorkerLost"]

TABLE_FORMAT = "jaxseep.distribute/1"

#: the flags that keep one worker's XLA:CPU on one core (one thread per op)
_ONE_CORE_FLAGS = ("--xla_cpu_multi_thread_eigen=false", "intra_op_parallelism_threads=1")


class MemberError(RuntimeError):
    """A member's function raised in a worker; ``index`` and ``member`` name it, the message
    holds the worker's traceback (the original exception, when picklable, is the cause)."""

    def __init__(self, index: int, member: Any, text: str):
        super().__init__(f"member {index} ({member!r}) failed in its worker:\n{text}")
        self.index = index
        self.member = member


class WorkerLost(RuntimeError):
    """A worker process ended without answering: killed by a signal (``signal``, e.g. SIGKILL
    from the out-of-memory killer or ``kill -9``), or exited with ``exitcode``. ``index`` and
    ``member`` name the member it was running (``None`` while it was starting). The run stops;
    with a partial table the finished members are kept and a rerun runs the rest."""

    def __init__(self, name: str, exitcode: Optional[int], index=None, member=None):
        self.name, self.exitcode, self.index, self.member = name, exitcode, index, member
        self.signal = None
        if exitcode is not None and exitcode < 0:
            try:
                self.signal = signal.Signals(-exitcode).name
            except ValueError:
                self.signal = f"signal {-exitcode}"
        doing = (f"running member {index} ({member!r})" if index is not None
                 else "while starting")
        if self.signal is not None:
            how = f"was killed by {self.signal}"
            hint = "" if index is None else "; rerun with the same partial table to go on"
        else:
            how = f"exited with code {exitcode}"
            hint = ("" if index is not None else
                    " (its output above says why; a script that starts workers must guard its "
                    "top level with 'if __name__ == \"__main__\":', docs/scale.md)")
        super().__init__(f"workers: {name} {how} {doing}{hint}")


def default_workers() -> int:
    """The cores this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` elsewhere)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


def worker_xla_flags(flags: Optional[str] = None, *, one_core: bool = True) -> str:
    """``XLA_FLAGS`` for a worker: ``flags`` (default: this process's) without
    ``--xla_force_host_platform_device_count`` (a worker owns one CPU device) and, with
    ``one_core``, with XLA:CPU's thread pools held to one thread."""
    flags = os.environ.get("XLA_FLAGS", "") if flags is None else flags
    kept = [f for f in flags.split() if not f.startswith("--xla_force_host_platform_device_count")
            and not (one_core and (f.startswith("--xla_cpu_multi_thread_eigen")
                                   or f.startswith("intra_op_parallelism_threads")))]
    return " ".join(kept + (list(_ONE_CORE_FLAGS) if one_core else []))


def member_key(member: Any) -> str:
    """The default key of a member in a partial table: its canonical JSON (sorted keys), or
    ``repr`` where it is not JSON."""
    try:
        return json.dumps(member, sort_keys=True, allow_nan=True)
    except (TypeError, ValueError):
        return repr(member)


# ---------------------------------------------------------------------------------------------
# the partial table


def _fn_name(fn: Callable) -> str:
    return f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}"


def _table_files(table: Path) -> List[Path]:
    """The table and its per-process shards (``NAME.process-I-of-N.jsonl``)."""
    shards = sorted(table.parent.glob(f"{table.stem}.process-*{table.suffix}"))
    return ([table] if table.exists() else []) + shards


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _kind(value) -> str:
    """The JSON type of a value, ints and floats alike (a float field may hold an integral
    value; NaN and infinities are numbers, None stands for a missing number)."""
    if isinstance(value, dict):
        return "object"
    if isinstance(value, list):
        return "array"
    if value is None or _is_number(value):
        return "number"
    return {str: "string", bool: "boolean"}.get(type(value), type(value).__name__)


def _check_results(results: List[tuple]) -> None:
    """``ValueError`` naming ``FILE:LINE`` for a result unlike the table's others: of another
    JSON type than most; an object sharing none of the fields the others hold (``{}``); a field
    of another type than in most rows (a string where numbers are). An object lacking some of
    the others' fields is let through (a row of an older version, without a newer field): a
    consumer that needs them passes ``check``."""
    from collections import Counter

    if len(results) < 2:
        return
    kinds = Counter(_kind(r) for _, r in results)
    usual = kinds.most_common(1)[0][0]
    for line, r in results:
        if _kind(r) != usual:
            raise ValueError(f"table: {line}: the result is {_article(_kind(r))}; the table's "
                             f"{kinds[usual]} others are {usual}s; remove or fix the line (its "
                             "member then reruns)")
    if usual != "object":
        return
    fields: Dict[str, Counter] = {}
    for _, r in results:
        for k, v in r.items():
            fields.setdefault(k, Counter())[_kind(v)] += 1
    for line, r in results:
        others = {k for k, c in fields.items() if sum(c.values()) > (k in r)}
        if others and not (set(r) & others):
            shown = ", ".join(sorted(others)[:6]) + (", ..." if len(others) > 6 else "")
            raise ValueError(f"table: {line}: the result has none of the fields of the "
                             f"table's other results ({shown}); remove or fix the line (its "
                             "member then reruns)")
        for k, v in r.items():
            kind, count = fields[k].most_common(1)[0]
            if _kind(v) != kind and count > 1:
                raise ValueError(f"table: {line}: the result's {k!r} is {_article(_kind(v))}; "
                                 f"{count} other rows hold {_article(kind)} there")


def _article(kind: str) -> str:
    return ("an " if kind[0] in "aeiou" else "a ") + kind


def _cut_short(line: bytes, last: bool) -> bool:
    """The last line of the file, without its newline, that is a prefix of one of our rows
    (ASCII, an object opened): an append cut short by a killed writer."""
    return last and line.startswith(b"{") and line.isascii()


def _table_rows(path: Path):
    """``(line number, row)`` of the member rows of one table file; every malformed line is a
    ``ValueError`` naming ``FILE:LINE`` and what was expected there."""
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise ValueError(f"table: {path} is a folder, not a partial table (a .jsonl file)") \
            from None
    except OSError as err:
        raise ValueError(f"table: {path}: cannot read it ({err.strerror})") from None
    lines = data.split(b"\n")
    header_seen = False
    for n, raw in enumerate(lines, 1):
        last = n == len(lines)  # the bytes after the last newline (nothing when it ends one)
        if not raw.strip():
            continue
        where = f"table: {path}:{n}"
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"{where}: not text (binary bytes); expected one JSON object per "
                             "line: the header, then one row per finished member") from None
        try:
            row = json.loads(text)
        except json.JSONDecodeError:
            if _cut_short(raw, last):
                continue  # an append cut short: that member reruns
            raise ValueError(f"{where}: not JSON; expected one JSON object per line") from None
        if not isinstance(row, dict):
            raise ValueError(f"{where}: {text.strip()[:40]!r} is not a row; expected a JSON "
                             'object {"key": ..., "result": ...}')
        if "format" in row:
            if n != 1 or header_seen:
                raise ValueError(f"{where}: a header inside the table; it belongs on line 1")
            header_seen = True
            yield n, row
            continue
        if not isinstance(row.get("key"), str) or "result" not in row:
            raise ValueError(f"{where}: not a member row; expected an object with a string "
                             '"key" and a "result"')
        if "index" in row and not (isinstance(row["index"], int)
                                   and not isinstance(row["index"], bool) and row["index"] >= 0):
            raise ValueError(f"{where}: \"index\" must be a non-negative integer, got "
                             f"{row['index']!r}")
        if "seconds" in row and not _is_number(row["seconds"]):
            raise ValueError(f"{where}: \"seconds\" must be a number, got {row['seconds']!r}")
        yield n, row


def read_table(table, fn: Optional[Callable] = None, *,
               check: Optional[Callable] = None) -> Dict[str, Any]:
    """``{key: result}`` of the finished members in the partial table ``table`` and its
    per-process shards (:func:`distributed_members`).

    A last line cut short by a killed process is ignored (that member reruns). Every other
    malformed line is a ``ValueError`` naming ``FILE:LINE`` and what was expected there, and
    the file is left as it is: a line that is not UTF-8 text or not JSON, JSON that is not an
    object (``5``, ``null``, ``true``), a row without a string ``"key"`` and a ``"result"``, a
    header not on line 1, a table written for a function other than ``fn``, and a result unlike
    the table's others (another JSON type than most; an object with none of their fields, as
    ``"result": {}``; a field of another type than in most rows).
    ``check(result)``, when given, is called on each result; a ``ValueError``, ``TypeError`` or
    ``KeyError`` from it is refused the same way, naming the line."""
    table = Path(table)
    done: Dict[str, Any] = {}
    results: List[tuple] = []
    for path in _table_files(table):
        for n, row in _table_rows(path):
            if "format" in row:
                if row["format"] != TABLE_FORMAT:
                    raise ValueError(f"table: {path}: format {row['format']!r}, expected "
                                     f"{TABLE_FORMAT!r}")
                if fn is not None and row.get("function") != _fn_name(fn):
                    raise ValueError(f"table: {path} holds results of {row.get('function')!r}, "
                                     f"not of {_fn_name(fn)!r}; give another file")
                continue
            line = f"{path}:{n}"
            if check is not None:
                try:
                    check(row["result"])
                except (ValueError, TypeError, KeyError) as err:
                    raise ValueError(f"table: {line}: not a result of this table: {err}") \
                        from None
            results.append((line, row["result"]))
            done[row["key"]] = row["result"]
    _check_results(results)
    return done


class _Appender:
    """Appends one JSON line per finished member (one ``write`` each, flushed and synced), the
    header first when the file is new."""

    def __init__(self, path: Path, fn: Callable):
        self.path = path
        new = not path.exists() or path.stat().st_size == 0
        if not path.parent.is_dir():
            raise ValueError(f"table: folder {str(path.parent)!r} does not exist")
        if not new:  # a line cut short at the end (a killed writer): drop it, that member reruns
            with open(path, "rb+") as fh:
                data = fh.read()
                if not data.endswith(b"\n"):
                    fh.truncate(data.rfind(b"\n") + 1)
        self.fh = open(path, "a")
        if new or path.stat().st_size == 0:
            self._write({"format": TABLE_FORMAT, "function": _fn_name(fn)})

    def _write(self, row):
        self.fh.write(json.dumps(row, allow_nan=True) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def add(self, index, key, result, seconds):
        self._write({"key": key, "index": index, "result": result, "seconds": round(seconds, 3)})

    def close(self):
        self.fh.close()


def _json_result(result):
    """A result as the table stores and returns it (the JSON round trip; floats exactly)."""
    try:
        return json.loads(json.dumps(result, allow_nan=True))
    except (TypeError, ValueError) as err:
        raise TypeError(f"fn: with a table, results must be JSON values (dicts, lists, numbers, "
                        f"strings, bools, None): {err}") from None


# ---------------------------------------------------------------------------------------------
# the worker processes


def _worker_init(core: Optional[int], xla_flags: str, jax_config: dict):
    """Runs first in a fresh (spawned) worker: one core, one CPU device, the parent's jax
    configuration. Before the first computation: XLA reads ``XLA_FLAGS`` when its CPU client
    starts."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if core is not None:
        try:
            os.sched_setaffinity(0, {core})
        except (AttributeError, OSError):  # pragma: no cover (not Linux)
            pass
    os.environ["XLA_FLAGS"] = xla_flags
    os.environ["JAX_PLATFORMS"] = jax_config.get("jax_platforms") or "cpu"
    import jax

    for name, value in jax_config.items():
        if value is not None:
            jax.config.update(name, value)


#: how often a worker looks whether its parent is still there [s]
PARENT_POLL_S = 0.5


def _exit_with_parent(parent: int, every_s: float = PARENT_POLL_S) -> None:
    """End this worker at once when its parent is gone (killed, or crashed): a worker must not
    go on through the members still queued for a parent that cannot take the results, nor hold
    the caller's stdout and stderr open. ``parent`` is the pid the parent gave when it started
    the worker, not ``os.getppid()`` read here: a parent killed while the worker was still
    starting (importing jax) already reads as pid 1 or a subreaper, and would be taken for
    the parent. Checked once now, then every ``every_s`` seconds by a daemon thread."""
    import threading

    if os.getppid() != parent:
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(every_s)
        os._exit(1)

    threading.Thread(target=watch, name="jaxseep-parent-watch", daemon=True).start()


def _worker_main(parent, core, xla_flags, jax_config, tasks, results):
    _exit_with_parent(parent)  # first: before the seconds of jax's import
    _worker_init(core, xla_flags, jax_config)
    results.put(("ready", os.getpid(), None, 0.0))
    while True:
        task = tasks.get()
        if task is None:
            return
        index, fn, member = task
        t0 = time.perf_counter()
        try:
            out = fn(member)
            payload = pickle.dumps(out)
            results.put(("ok", index, payload, time.perf_counter() - t0))
        except BaseException as err:  # noqa: BLE001 (sent to the parent, which raises)
            text = traceback.format_exc()
            try:
                exc = pickle.dumps(err)
            except Exception:  # noqa: BLE001
                exc = None
            results.put(("error", index, (text, exc), time.perf_counter() - t0))


_SESSION_CACHE: list = []


def _session_cache() -> str:
    """A compilation cache folder for the workers of this process's pools, removed when this
    process exits: a second pool (a second sweep) loads what the first compiled."""
    if not _SESSION_CACHE:
        import atexit
        import shutil
        import tempfile

        folder = tempfile.mkdtemp(prefix="jaxseep-xla-")
        atexit.register(shutil.rmtree, folder, True)
        _SESSION_CACHE.append(folder)
    return _SESSION_CACHE[0]


def _parent_jax_config(cache: Optional[str]) -> dict:
    import jax

    cfg = {"jax_enable_x64": bool(jax.config.jax_enable_x64), "jax_platforms": "cpu"}
    if cache:
        cfg["jax_compilation_cache_dir"] = str(cache)
        cfg["jax_persistent_cache_min_compile_time_secs"] = float(
            jax.config.jax_persistent_cache_min_compile_time_secs)
    return cfg


class Workers:
    """A pool of ``n`` spawned worker processes, each pinned to one core of this machine
    (``pin``) with one CPU device and XLA held to one thread (``one_core``,
    :func:`worker_xla_flags`), the parent's ``jax_enable_x64``, and a persistent compilation
    cache shared by the workers (``compilation_cache``: a folder; default the parent's
    ``jax_compilation_cache_dir`` if set, else a temporary folder removed when this process
    exits;
    ``False``: none), so a program one worker compiled is loaded, not recompiled, by the
    others. A worker keeps its compiled programs across members and calls of :meth:`map`.

    Use as a context manager (``with Workers(2) as pool: pool.map(fn, members)``); the workers
    start on first use. Ctrl-C in the parent terminates them (``KeyboardInterrupt`` is
    re-raised once they are gone). ``n`` defaults to :func:`default_workers`."""

    def __init__(self, n: Optional[int] = None, *, pin: bool = True, one_core: bool = True,
                 compilation_cache=None, start_timeout: float = 600.0):
        n = default_workers() if n is None else n
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
            raise ValueError(f"workers: a positive integer, got {n!r}")
        self.n = n
        self.pin = bool(pin)
        self.one_core = bool(one_core)
        self._cache_arg = compilation_cache
        self._procs: list = []
        self._tasks: list = []
        self._results = None
        self.start_timeout = float(start_timeout)

    # -- life cycle
    def _cache_dir(self) -> Optional[str]:
        if self._cache_arg is False:
            return None
        if self._cache_arg is not None:
            Path(self._cache_arg).mkdir(parents=True, exist_ok=True)
            return str(self._cache_arg)
        import jax

        if jax.config.jax_compilation_cache_dir:
            return str(jax.config.jax_compilation_cache_dir)
        return _session_cache()

    def start(self, wait: bool = True) -> "Workers":
        """Spawn the workers (nothing if they run). ``wait``: return once every worker has
        imported jax and answered (a :class:`RuntimeError` after ``start_timeout`` s);
        ``False``: return at once, so the caller's own preparation overlaps the workers'
        start (members sent meanwhile wait in their queues; a worker that dies starting is
        a :class:`WorkerLost` in :meth:`map`)."""
        if self._procs:
            return self
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # jax is not fork-safe
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        cfg = _parent_jax_config(self._cache_dir())
        flags = worker_xla_flags(one_core=self.one_core)
        self._results = ctx.Queue()
        try:
            for k in range(self.n):
                q = ctx.Queue()
                core = cores[k % len(cores)] if (self.pin and cores) else None
                p = ctx.Process(target=_worker_main,
                                args=(os.getpid(), core, flags, cfg, q, self._results),
                                daemon=True, name=f"jaxseep-worker-{k}")
                p.start()
                self._procs.append(p)
                self._tasks.append(q)
            for _ in range(self.n if wait else 0):
                self._get(self.start_timeout)
        except BaseException:
            self.terminate()
            raise
        return self

    def _get(self, timeout: float, running: Optional[Dict[int, tuple]] = None):
        """The next message from the workers; a worker found dead meanwhile is a
        :class:`WorkerLost` naming it, its member (``running``: worker -> (index, member)) and
        the signal that ended it."""
        import queue

        deadline = time.monotonic() + timeout
        while True:
            try:
                return self._results.get(timeout=0.5)
            except queue.Empty:
                dead = [(w, p) for w, p in enumerate(self._procs) if not p.is_alive()]
                if dead:
                    w, proc = dead[0]
                    index, member = (running or {}).get(w, (None, None))
                    raise WorkerLost(proc.name, proc.exitcode, index, member)
                if time.monotonic() > deadline:
                    raise RuntimeError("workers: no answer in time")

    def terminate(self):
        """Stop every worker now (what Ctrl-C does)."""
        for p in self._procs:
            if p.is_alive():
                p.terminate()
        for p in self._procs:
            p.join(timeout=10)
            if p.is_alive():  # pragma: no cover
                p.kill()
                p.join(timeout=5)
        self._procs, self._tasks = [], []
        self._results = None

    def close(self):
        """Let the workers finish and exit."""
        for q in self._tasks:
            q.put(None)
        for p in self._procs:
            p.join(timeout=30)
        self.terminate()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None:
            self.close()
        else:
            self.terminate()

    # -- work
    def map(self, fn: Callable, members: Sequence, *, group: Optional[Callable] = None,
            on_result: Optional[Callable] = None) -> list:
        """``[fn(m) for m in members]``, run in the workers, in member order. ``group(member)``
        (hashable): members of one group go to the worker that started the group while it has
        any left (programs compiled for one group, e.g. one packing's static shapes, are reused
        there); groups start in member order; a worker with none left takes from another's.
        ``on_result(index, result, seconds)`` is called in the parent as each member finishes.
        A member that raises stops the run: the others are terminated and :class:`MemberError`
        is raised."""
        members = list(members)
        if not members:
            return []
        self.start()
        groups: Dict[Any, List[int]] = {}
        for i, m in enumerate(members):
            groups.setdefault(group(m) if group is not None else i, []).append(i)
        queues = list(groups.values())  # in order of first member
        current: Dict[int, List[int]] = {}
        results: list = [None] * len(members)
        busy: Dict[int, int] = {}

        def next_for(w):
            q = current.get(w)
            if not q:
                q = next((g for g in queues if g and all(g is not c for c in current.values())),
                         None) or max(queues, key=len, default=None)
                current[w] = q
            return q.pop(0) if q else None

        try:
            for w in range(self.n):
                i = next_for(w)
                if i is None:
                    break
                busy[i] = w
                self._tasks[w].put((i, fn, members[i]))
            while busy:
                kind, i, payload, seconds = self._get(
                    math.inf, {w: (j, members[j]) for j, w in busy.items()})
                if kind == "ready":
                    continue
                w = busy.pop(i)
                if kind == "error":
                    text, exc = payload
                    try:
                        cause = pickle.loads(exc) if exc is not None else None
                    except Exception:  # noqa: BLE001 (its class is not importable here)
                        cause = None
                    raise MemberError(i, members[i], text) from cause
                results[i] = pickle.loads(payload)
                if on_result is not None:
                    on_result(i, results[i], seconds)
                j = next_for(w)
                if j is not None:
                    busy[j] = w
                    self._tasks[w].put((j, fn, members[j]))
        except BaseException:
            self.terminate()
            raise
        return results


# ---------------------------------------------------------------------------------------------
# the one entry point for a machine


def _check_members(fn, members, key, table):
    """The members and their keys (without a table: their positions, so members need not be
    JSON or have distinct reprs)."""
    if not callable(fn):
        raise ValueError(f"fn: must be callable, got {fn!r}")
    members = list(members)
    if table is None:
        return members, [str(i) for i in range(len(members))]
    keys = [key(m) for m in members]
    if len(set(keys)) != len(keys):
        raise ValueError("members: two members have the same key; give distinct members "
                         "(or a key function)")
    return members, keys


def run_members(fn: Callable, members: Iterable, *, workers=None, table=None,
                key: Callable = member_key, group: Optional[Callable] = None,
                progress: Optional[Callable] = None, check: Optional[Callable] = None,
                **pool_kw) -> list:
    """``[fn(m) for m in members]`` over ``workers`` processes of this machine, in member order
    and bit for bit what this process would compute (each member on one CPU device).

    ``fn``: a module-level (picklable) function; ``members``: picklable descriptors.
    ``workers``: an int (default :func:`default_workers`; ``1`` runs in this process) or a
    :class:`Workers` pool kept by the caller (``pool_kw`` are :class:`Workers` options).
    ``table``: a partial table (JSON lines, :func:`read_table`) — members already in it are not
    rerun, each new result is appended as it arrives; results are then returned as the table
    holds them (JSON values: a tuple comes back a list). ``key(member) -> str`` names a member
    there (default :func:`member_key`); ``group``: see :meth:`Workers.map`. ``progress(done,
    total)`` after each member. ``check(result)``: what a result read from the table must be
    (:func:`read_table`). Raises ``ValueError`` naming the argument before any work."""
    members, keys = _check_members(fn, members, key, table)
    done = read_table(table, fn, check=check) if table is not None else {}  # and its shards
    todo = [i for i, k in enumerate(keys) if k not in done]
    results: list = [done.get(k) for k in keys]
    appender = _Appender(Path(table), fn) if table is not None and todo else None
    count = {"n": len(members) - len(todo)}

    def finished(i, result, seconds):
        if appender is not None:
            result = _json_result(result)
            appender.add(i, keys[i], result, seconds)
        results[i] = result
        count["n"] += 1
        if progress is not None:
            progress(count["n"], len(members))

    try:
        if not todo:
            pass
        elif isinstance(workers, Workers):
            workers.map(fn, [members[i] for i in todo], group=group,
                        on_result=lambda j, r, s: finished(todo[j], r, s))
        else:
            n = default_workers() if workers is None else workers
            if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                raise ValueError(f"workers: a positive integer or a Workers pool, got {workers!r}")
            if n == 1 or len(todo) == 1:
                for i in todo:
                    t0 = time.perf_counter()
                    finished(i, fn(members[i]), time.perf_counter() - t0)
            else:
                with Workers(min(n, len(todo)), **pool_kw) as pool:
                    pool.map(fn, [members[i] for i in todo], group=group,
                             on_result=lambda j, r, s: finished(todo[j], r, s))
    finally:
        if appender is not None:
            appender.close()
    return results


# ---------------------------------------------------------------------------------------------
# jax.distributed: N cooperating processes


@dataclasses.dataclass(frozen=True)
class ProcessGroup:
    """One process's place in a multi-process job: ``process_id`` in ``[0, num_processes)``
    and the coordinator ``HOST:PORT`` (process 0's host) of ``jax.distributed``."""

    process_id: int
    num_processes: int
    coordinator: Optional[str]

    def share(self, n: int) -> List[int]:
        """This process's members of ``n``: ``i`` with ``i mod num_processes == process_id``."""
        return list(range(self.process_id, n, self.num_processes))


def process_group(process_id=None, num_processes=None, coordinator=None,
                  environ=None) -> Optional[ProcessGroup]:
    """The process group from the arguments, else ``JAXSEEP_PROCESS_ID``,
    ``JAXSEEP_NUM_PROCESSES``, ``JAXSEEP_COORDINATOR``, else, when a coordinator is given
    (``coordinator`` or ``JAXSEEP_COORDINATOR``), SLURM's ``SLURM_PROCID`` and ``SLURM_NTASKS``
    (so the batch script itself, which SLURM gives the same variables, stays one process).
    None for one process. ``ValueError`` naming the setting for bad values."""
    env = dict(os.environ if environ is None else environ)
    if not (coordinator or env.get("JAXSEEP_COORDINATOR")):
        env.pop("SLURM_PROCID", None)
        env.pop("SLURM_NTASKS", None)

    def pick(value, *names):
        if value is not None:
            return value, names[0]
        for name in names[1:]:
            if env.get(name) not in (None, ""):
                return env[name], name
        return None, names[0]

    pid, pid_name = pick(process_id, "process_id", "JAXSEEP_PROCESS_ID", "SLURM_PROCID")
    num, num_name = pick(num_processes, "num_processes", "JAXSEEP_NUM_PROCESSES", "SLURM_NTASKS")
    coord, _ = pick(coordinator, "coordinator", "JAXSEEP_COORDINATOR")
    try:
        num = None if num is None else int(num)
    except (TypeError, ValueError):
        raise ValueError(f"{num_name}: an integer, got {num!r}") from None
    try:
        pid = None if pid is None else int(pid)
    except (TypeError, ValueError):
        raise ValueError(f"{pid_name}: an integer, got {pid!r}") from None
    if num is None and pid is None:
        return None
    if num is None or num < 1:
        raise ValueError(f"{num_name}: give the number of processes (>= 1), got {num!r}")
    if pid is None or not 0 <= pid < num:
        raise ValueError(f"{pid_name}: must lie in [0, {num}), got {pid!r}")
    if num == 1:
        return None
    if not coord or ":" not in str(coord):
        raise ValueError("coordinator: give HOST:PORT of process 0 (or set JAXSEEP_COORDINATOR)")
    host, _, port = str(coord).rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"coordinator: HOST:PORT with a port in 1..65535, got {coord!r}")
    return ProcessGroup(pid, num, str(coord))


_GATHERS = [0]  # calls of _gather_bytes in this process: every process makes the same calls


def _gather_bytes(blob: bytes, group: "ProcessGroup", timeout_s: float) -> List[bytes]:
    """Every process's ``blob``, in process order, through the key-value store of
    ``jax.distributed``'s coordination service (no collective: a process that finishes first
    waits up to ``timeout_s`` for the others, however long their members take)."""
    from jax._src import distributed  # the client multihost_utils uses too

    client = distributed.global_state.client
    if client is None:
        raise RuntimeError("jax.distributed is not initialised")
    _GATHERS[0] += 1
    prefix = f"jaxseep.distribute/gather-{_GATHERS[0]}"
    client.key_value_set_bytes(f"{prefix}/{group.process_id}", blob)
    ms = int(min(timeout_s, 2 ** 31 / 1000 - 1) * 1000)
    return [client.blocking_key_value_get_bytes(f"{prefix}/{k}", ms)
            for k in range(group.num_processes)]


def distributed_members(fn: Callable, members: Iterable, group: ProcessGroup, *,
                        table=None, key: Callable = member_key, workers=1,
                        initialize: bool = True, progress: Optional[Callable] = None,
                        gather_timeout: float = 7 * 24 * 3600.0, **pool_kw) -> list:
    """``[fn(m) for m in members]`` computed by the ``group.num_processes`` processes of a
    ``jax.distributed`` job together: every process calls this with the same members; process
    ``p`` runs members ``i`` with ``i mod N == p`` (:func:`run_members` with ``workers``), and
    the results are gathered through the job's coordination service (its key-value store; a
    process that finishes first waits up to ``gather_timeout`` seconds for the others) so every
    process returns the full list in member order, bit for bit a single process's.

    ``initialize``: call ``jax.distributed.initialize(group.coordinator, N, p)`` first (CPU
    collectives: gloo) unless already initialised. ``table``: each process appends to its own
    shard ``NAME.process-P-of-N.jsonl`` beside ``NAME`` (a shared folder); every shard is read
    on a rerun, so a rerun of the failed process alone, or of the whole job, skips the
    finished members. Raises ``ValueError`` naming the argument before any work."""
    import jax

    if not isinstance(group, ProcessGroup):
        raise ValueError(f"group: a ProcessGroup (see process_group), got {group!r}")
    members, keys = _check_members(fn, members, key, table)
    shard = None
    if table is not None:
        table = Path(table)
        shard = table.with_name(f"{table.stem}.process-{group.process_id}-of-"
                                f"{group.num_processes}{table.suffix or '.jsonl'}")
        done = read_table(table, fn, check=pool_kw.get("check"))  # every process's shard
    else:
        done = {}
    if initialize and not jax.distributed.is_initialized():
        try:  # for the caller's own collectives on CPU; the gather below needs none
            jax.config.update("jax_cpu_collectives_implementation", "gloo")
        except (AttributeError, ValueError):  # pragma: no cover (older jax)
            pass
        jax.distributed.initialize(coordinator_address=group.coordinator,
                                   num_processes=group.num_processes,
                                   process_id=group.process_id)
    mine = group.share(len(members))
    mine_todo = [i for i in mine if keys[i] not in done]
    if shard is not None and not mine_todo:
        ran = {}
    else:
        out = run_members(fn, [members[i] for i in mine_todo], workers=workers, table=shard,
                          key=key, progress=progress, **pool_kw)
        ran = dict(zip((keys[i] for i in mine_todo), out))
    local = {keys[i]: (done[keys[i]] if keys[i] in done else ran[keys[i]]) for i in mine}
    every: Dict[str, Any] = {}
    for blob in _gather_bytes(pickle.dumps(local), group, gather_timeout):
        every.update(pickle.loads(blob))
    return [every[k] for k in keys]
