"""Saving and loading states: npz checkpoints (verified on load) and extended XYZ frames.

A checkpoint is an ``.npz`` file holding every :class:`~jaxseep.dem.State` field (per-axis
fields as ``pos_0``, ``pos_1``, ...), a format tag, the dimension and particle count, optional
user metadata (JSON) and a SHA-256 digest of all arrays. :func:`load_state` refuses a file that
is not a jaxseep checkpoint, is truncated or corrupt (digest mismatch), or does not match the
expected particle count, dimension or metadata, with a ``ValueError`` saying which.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import zipfile
from typing import Optional

import jax.numpy as jnp
import numpy as np

from jaxseep.dem._state import MEMBRANE, State

__all__ = ["save_state", "load_state", "write_xyz"]

_FORMAT = "jaxseep.dem.state/1"
_PER_AXIS = ("pos", "vel", "force", "mobile", "load_dir")


def _arrays(state: State) -> dict:
    out = {}
    for field in dataclasses.fields(State):
        value = getattr(state, field.name)
        if field.name in _PER_AXIS:
            for a, v in enumerate(value):
                out[f"{field.name}_{a}"] = np.asarray(v)
        else:
            out[field.name] = np.asarray(value)
    return out


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_state(path, state: State, *, meta: Optional[dict] = None) -> str:
    """Write ``state`` to ``path`` (``.npz``) atomically; ``meta`` is any JSON-able dict
    (e.g. the scene and parameters that produced it). Returns the path written."""
    arrays = _arrays(state)
    header = {"format": _FORMAT, "dim": state.dim, "n": state.n, "meta": meta or {},
              "sha256": _digest(arrays)}
    path = os.fspath(path)
    if not path.endswith(".npz"):
        path += ".npz"
    tmp = path + ".tmp.npz"
    np.savez(tmp, __header__=np.asarray(json.dumps(header)), **arrays)
    os.replace(tmp, path)
    return path


def load_state(path, *, n: Optional[int] = None, dim: Optional[int] = None,
               meta: Optional[dict] = None) -> State:
    """Read a checkpoint written by :func:`save_state`, verifying its integrity and, where
    given, that it has ``n`` particles, ``dim`` axes and the ``meta`` entries given."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ValueError(f"checkpoint: no such file {path!r}") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"checkpoint: {path!r} is not a readable npz file ({err})") from None
    if "__header__" not in contents:
        raise ValueError(f"checkpoint: {path!r} is not a jaxseep state checkpoint")
    header = json.loads(str(contents.pop("__header__")))
    if header.get("format") != _FORMAT:
        raise ValueError(f"checkpoint: {path!r} has format {header.get('format')!r}, "
                         f"expected {_FORMAT!r}")
    if _digest(contents) != header.get("sha256"):
        raise ValueError(f"checkpoint: {path!r} is corrupt (its arrays do not match the "
                         "digest written with them)")
    if n is not None and header["n"] != n:
        raise ValueError(f"checkpoint: {path!r} holds {header['n']} particles, expected {n}")
    if dim is not None and header["dim"] != dim:
        raise ValueError(f"checkpoint: {path!r} is {header['dim']}D, expected {dim}D")
    for key, value in (meta or {}).items():
        if header["meta"].get(key) != value:
            raise ValueError(f"checkpoint: {path!r} has {key} = {header['meta'].get(key)!r}, "
                             f"expected {value!r}")
    d = header["dim"]
    fields = {}
    for field in dataclasses.fields(State):
        if field.name in _PER_AXIS:
            fields[field.name] = tuple(jnp.asarray(contents[f"{field.name}_{a}"])
                                       for a in range(d))
        else:
            fields[field.name] = jnp.asarray(contents[field.name])
    return State(**fields)


def write_xyz(path, state: State, *, append: bool = True, comment: str = "") -> None:
    """Append (or write) one extended-XYZ frame of the active particles (OVITO reads it):
    species ``M``/``C`` (membrane, cytoplasm), position (z = 0 in 2D), radius, velocity."""
    alive = np.asarray(state.alive)
    pos = [np.asarray(p)[alive] for p in state.pos]
    vel = [np.asarray(v)[alive] for v in state.vel]
    while len(pos) < 3:
        pos.append(np.zeros_like(pos[0]))
        vel.append(np.zeros_like(vel[0]))
    radius = np.asarray(state.radius)[alive]
    species = np.where(np.asarray(state.ptype)[alive] == MEMBRANE, "M", "C")
    lines = [str(len(radius)),
             f'Properties=species:S:1:pos:R:3:radius:R:1:vel:R:3 Time={float(state.time)!r}'
             + (f' Comment="{comment}"' if comment else "")]
    for i in range(len(radius)):
        lines.append(f"{species[i]} {pos[0][i]:.10g} {pos[1][i]:.10g} {pos[2][i]:.10g} "
                     f"{radius[i]:.10g} {vel[0][i]:.10g} {vel[1][i]:.10g} {vel[2][i]:.10g}")
    with open(path, "a" if append else "w") as fh:
        fh.write("\n".join(lines) + "\n")
