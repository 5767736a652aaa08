"""Files of the cell experiment: the cache and package data of initialised cells, cell files and
compression checkpoints, all in the verified container of :mod:`jaxseep.dem.io`."""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.cell._build import Cell, initialise_cell
from jaxseep.cell._config import CellConfig, float_dtype
from jaxseep.cell._loop import _built_neighbors, concat_records
from jaxseep.dem import CYTOPLASM, MEMBRANE, NeighborSpec, Params, cast_floats, make_state
from jaxseep.dem.io import CheckpointError, flatten_tree, load_npz, save_npz, unflatten_tree

__all__ = ["cache_dir", "data_dir", "cache_name", "load_cell", "save_cell", "load_cell_file",
           "save_checkpoint", "load_checkpoint"]


def cache_dir() -> Path:
    """On-disk cache of initialised cells: ``$JAXSEEP_CACHE`` or ``~/.cache/jaxseep``."""
    root = os.environ.get("JAXSEEP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "jaxseep"


def data_dir() -> Path:
    """The package data folder of the shipped cells."""
    return Path(__file__).resolve().parents[1] / "data"


def cache_name(config: CellConfig, seed: int) -> str:
    """The file name of a cell of ``config`` and ``seed`` in the cache and the package data."""
    return f"cell-{config.digest()[:16]}-seed{int(seed)}.npz"


def load_cell(seed: int = 0, config: Optional[CellConfig] = None, *, cache: bool = True,
              progress=None, dtype=None) -> Cell:
    """The initialised cell of ``seed`` and ``config``: from the package data (default cells,
    :data:`DEFAULT_SEEDS`), else from the on-disk cache (:func:`cache_dir`), else computed by
    :func:`initialise_cell` and written to the on-disk cache (``cache=False``: no cache).

    ``dtype``: the cell is simulated in float64 (``ValueError`` naming ``dtype`` if jax runs in
    float32) unless ``dtype="float32"`` (:func:`float_dtype`). A cache entry that cannot be
    read is moved aside (``*.corrupt``) with a :class:`UserWarning` and regenerated; a damaged
    package-data file raises :class:`jaxseep.dem.io.CheckpointError` (reinstall jaxseep)."""
    config = CellConfig() if config is None else config
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: must be a non-negative integer, got {seed!r}")
    float_dtype(dtype)  # refuse a float32 trap before any work
    if config != config.packing():  # compression-time terms: this recipe's packing, then them
        cell = load_cell(seed, config.packing(), cache=cache, progress=progress, dtype=dtype)
        return dataclasses.replace(cell, config=config)
    if cache:
        name = cache_name(config, seed)
        shipped = data_dir() / name
        if shipped.exists():
            return load_cell_file(shipped, config=config, seed=seed, dtype=dtype)
        found = read_cache_entry(
            cache_dir() / "cells" / name, "regenerating the cell",
            lambda path: load_cell_file(path, config=config, seed=seed, dtype=dtype))
        if found is not None:
            return found
    cell = initialise_cell(seed, config, progress=progress, dtype=dtype)
    if cache:
        folder = cache_dir() / "cells"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            save_cell(folder / cache_name(config, seed), cell)
        except OSError:
            pass  # a read-only home: the cell is still returned
    return cell


def read_cache_entry(path: Path, then: str, read, stacklevel: int = 3):
    """``read(path)`` of an on-disk cache entry, or None if there is none; an entry that cannot
    be read (:class:`CheckpointError`) is moved aside (``*.<pid>.corrupt``) with a
    :class:`UserWarning` saying so and what happens ``then``, and None is returned."""
    if not path.exists():
        return None
    try:
        return read(path)
    except CheckpointError as err:
        aside = path.with_name(f"{path.name}.{os.getpid()}.corrupt")
        os.replace(path, aside)
        warnings.warn(f"{err}; moved it aside to {aside} and {then}", UserWarning,
                      stacklevel=stacklevel)
        return None


def save_cell(path, cell) -> Path:
    """Write an initialised :class:`Cell` (state, stages, measurements) to ``path``
    atomically, in the verified container of :func:`jaxseep.dem.io.save_npz`."""
    meta = {"config": cell.config.digest(), "seed": cell.seed,
            "config_fields": cell.config.as_dict(),
            "summary": {k: cell.summary()[k] for k in ("diameter", "width", "membrane_tension",
                                                       "min_bond_force", "cytoplasm_pressure",
                                                       "mean_cc_overlap", "leaked")},
            "steps": cell.steps, "wall_time_s": cell.wall_time_s,
            "stages": list(cell.stages)}
    arrays = flatten_tree("state", cell.state)
    for k, name in enumerate(cell.stages):
        *coords, alive = cell.stages[name]  # x, y (, z), r
        arrays[f"stage{k}_xyr"] = np.stack(coords).astype(np.float32)
        arrays[f"stage{k}_alive"] = np.asarray(alive, bool)
    return save_npz(path, "cell", meta, arrays)


def load_cell_file(path, *, config=None, seed: Optional[int] = None, dtype=None) -> Cell:
    """Read a cell written by :func:`save_cell`; ``config`` and ``seed``, if given, must match
    the file's (else :class:`CheckpointError`); ``dtype`` as for :func:`load_cell`."""
    dt = float_dtype(dtype)
    expect = {}
    if config is not None:
        expect["config"] = config.digest()
    if seed is not None:
        expect["seed"] = int(seed)
    meta, arrays = load_npz(path, "cell", expect)
    try:
        cfg = CellConfig(**meta["config_fields"])
        if cfg.digest() != meta["config"]:
            raise CheckpointError(f"{path}: the stored recipe does not match its digest")
        like, _ = _initial_state_like(cfg)
        state = cast_floats(unflatten_tree("state", arrays, like, path, strict_dtype=False), dt)
        stages = {}
        for k, name in enumerate(meta["stages"]):
            xyr = arrays[f"stage{k}_xyr"].astype(np.float64)
            stages[name] = (*xyr, arrays[f"stage{k}_alive"])
        return Cell(config=cfg, seed=int(meta["seed"]), state=state, stages=stages,
                    steps=int(meta.get("steps", 0)), wall_time_s=0.0, **meta["summary"])
    except CheckpointError:
        raise
    except Exception as err:  # a header of the right digest but not a cell's layout
        raise CheckpointError(f"{path}: not a valid cell file ({type(err).__name__}: {err})"
                              ) from None


def _initial_state_like(cfg):
    """A state of the right structure, shapes and dtypes for ``cfg`` (no random placement),
    its leaves host zeros: only traced for its shapes, so that reading a cell compiles
    nothing."""
    like = jax.eval_shape(lambda: _state_like(cfg))
    return jax.tree.map(lambda a: np.zeros(a.shape, a.dtype), like), None


def _state_like(cfg):
    if cfg.dim == 3:
        from jaxseep.cell._build3d import state_like_3d
        return state_like_3d(cfg)
    nm, n = cfg.n_membrane, cfg.n
    zeros = np.zeros(n)
    ptype = np.concatenate([np.full(nm, MEMBRANE), np.full(n - nm, CYTOPLASM)])
    ring = np.arange(nm)
    partners = np.stack([(ring - 1) % nm, (ring + 1) % nm], axis=1)
    return make_state((jnp.asarray(zeros), jnp.asarray(zeros)), np.ones(n), ptype,
                      bond_partner=partners, bond_rest=np.ones((nm, 2)),
                      mobile=(np.ones(n), np.ones(n)))




def save_checkpoint(path, *, meta, scene, state, nbrs, params, done, count, records,
                    relax_steps) -> Path:
    """Save a compression in progress (after a compiled chunk): everything needed to continue
    it exactly, atomically (:func:`jaxseep.dem.io.save_npz`: a killed run leaves the previous
    checkpoint whole; its temporaries are removed by the next write). The folder is created
    if missing."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    spec = dataclasses.asdict(scene.neighbors)
    arrays = {}
    arrays.update(flatten_tree("state", state))
    arrays.update(flatten_tree("nbrs", nbrs))
    arrays.update(flatten_tree("params", params))
    arrays["done"] = np.asarray(done)
    arrays["count"] = np.asarray(count)
    for name, a in concat_records(records).items():
        arrays[f"rec_{name}"] = a
    header = dict(meta, neighbors=spec, relax_steps=int(relax_steps))
    return save_npz(path, "checkpoint", header, arrays)


def load_checkpoint(path, *, meta, like_state, scene):
    """Read a checkpoint of the run described by ``meta`` (every key must match). Returns
    ``(scene, state, nbrs, params, (done, count, records), relax_steps)``."""
    fmeta, arrays = load_npz(path, "checkpoint", meta)
    spec_d = dict(fmeta["neighbors"])
    if spec_d["origin"] is not None:  # a static grid (a checkpoint from before fitted grids)
        spec_d["origin"] = tuple(spec_d["origin"])
        like_state = like_state.replace(neighbor_grid=None)
    spec_d["shape"] = tuple(spec_d["shape"])
    spec = NeighborSpec(**spec_d)
    scene = scene.replace(neighbors=spec)
    state = unflatten_tree("state", arrays, like_state, path)
    nbrs = unflatten_tree("nbrs", arrays, _built_neighbors(spec, state), path)
    like_params = jax.tree.map(lambda x: np.asarray(x, np.asarray(like_state.radius).dtype),
                               Params())
    params = unflatten_tree("params", arrays, like_params, path)
    records = [{k[4:]: v for k, v in arrays.items() if k.startswith("rec_")}]
    start = (jnp.asarray(arrays["done"]), jnp.asarray(arrays["count"]), records)
    return scene, state, nbrs, params, start, int(fmeta["relax_steps"])
