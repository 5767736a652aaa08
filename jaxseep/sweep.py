"""Vectorised sweeps over parameter grids, sharded over every available device.

``sweep_max_seepage(kmp=..., kmm=..., rm=..., rp=...)`` takes each parameter as a scalar or a 1D
array of values (an axis of the grid), solves every point of the grid in one jitted call and
returns a :class:`SweepResult`: the axes by name and every output as an array over them.

The batch axis is sharded with ``jax.sharding``: a one-axis :class:`~jax.sharding.Mesh` named
``"batch"`` over ``jax.devices()`` and a :class:`~jax.sharding.NamedSharding` that splits the
flattened grid across it, so the same call uses every GPU of a host, or every host of a
``jax.distributed`` job. On CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` makes four
devices to test it with; results are identical to the unsharded run.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
from typing import Callable, Dict, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxseep import analytic
from jaxseep.analytic import Params, check_law, check_params, get_pore
from jaxseep.results import Result

__all__ = ["SweepResult", "batch_mesh", "shard_map_batch", "shard_tree_batch", "sweep_max_seepage",
           "sweep_cell"]

_OUTPUTS = tuple(f for f in analytic.MaxSeepage._fields)


@dataclasses.dataclass(frozen=True, repr=False)
class SweepResult(Result):
    """A labelled grid: ``axes[name]`` are the swept values, ``values[out]`` has one dimension per axis."""

    axes: Dict[str, np.ndarray]
    values: Dict[str, np.ndarray]
    fixed: Dict[str, float]
    devices: int

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    def to_json(self) -> dict:
        """Plain lists, for ``json.dumps`` (non-finite values become ``None``)."""

        def clean(a):
            a = np.asarray(a)
            if a.dtype.kind in "iub":  # counts and flags stay integers / booleans
                return a.tolist()
            a = a.astype(float)
            return np.where(np.isfinite(a), a, np.nan).tolist()

        out = {
            "axes": {k: np.asarray(v).tolist() for k, v in self.axes.items()},
            "fixed": self.fixed,
            "devices": self.devices,
            "values": {k: clean(v) for k, v in self.values.items()},
        }
        return _nan_to_none(out)

    @property
    def is_cell_sweep(self) -> bool:
        """A DEM ensemble of :func:`sweep_cell` (axes ``seed`` and ``kmp_ratio``)."""
        return list(self.axes) == ["seed", "kmp_ratio"]

    def ensemble(self, output: str = "eps_star", over: str = "seed") -> Dict[str, np.ndarray]:
        """Statistics of ``values[output]`` over the axis ``over`` (default: the seeds of a DEM
        sweep), one entry per point of the other axes: ``mean``, ``std`` (sample standard
        deviation, ``ddof=1``; 0 for one value), ``min``, ``max`` over the finite values and
        ``n`` (how many were finite; NaN statistics where none). For a DEM sweep also
        ``n_held`` (no seepage up to ``eps_max``: ``ε* >= eps_max``, not averaged) and
        ``n_seeped_before`` (seeped before the compression), as
        :func:`jaxseep.cell.eps_star_summary` counts them."""
        names = list(self.axes)
        if over not in names:
            raise ValueError(f"over: not an axis of this sweep; choose from {names}")
        if output not in self.values:
            raise ValueError(f"output: unknown output {output!r}; choose from {list(self.values)}")
        axis = names.index(over)
        data = np.asarray(self.values[output], dtype=float)
        ok = np.isfinite(data)
        n = ok.sum(axis=axis)
        with np.errstate(invalid="ignore", divide="ignore"):
            filled = np.where(ok, data, 0.0)
            mean = np.where(n > 0, filled.sum(axis=axis) / np.maximum(n, 1), np.nan)
            dev = np.where(ok, data - np.expand_dims(mean, axis), 0.0)
            var = (dev ** 2).sum(axis=axis) / np.maximum(n - 1, 1)
            std = np.where(n > 1, np.sqrt(var), np.where(n == 1, 0.0, np.nan))
            lo = np.where(n > 0, np.min(np.where(ok, data, np.inf), axis=axis), np.nan)
            hi = np.where(n > 0, np.max(np.where(ok, data, -np.inf), axis=axis), np.nan)
        out = {"mean": mean, "std": std, "min": lo, "max": hi, "n": n}
        if "seeped_before" in self.values:
            before = np.asarray(self.values["seeped_before"], bool)
            out["n_held"] = (~ok & ~before).sum(axis=axis)
            out["n_seeped_before"] = before.sum(axis=axis)
        return out

    def to_table(self, units: Optional[str] = None) -> Dict[str, np.ndarray]:
        """The sweep as a tidy table: one row per grid point (C order of the axes), one column
        per input and output, named with its unit (``kmp_N_per_m2``, ``rm_m``, ``force_N``;
        dimensionless names bare: ``cos_beta``, ``eps_star``, ``kmp_ratio``). Flags become 0/1,
        NaN marks a missing value (e.g. ``eps_star`` of a run that held).

        Analytic sweeps (:func:`sweep_max_seepage`) list all four parameters on every row, the
        fixed ones repeated; the theory holds in any consistent units, and ``units`` names the
        ones the inputs were given in: ``"SI"`` (default: N, m) or ``"um_nN"`` (nN, µm). A DEM
        sweep (:func:`sweep_cell`) is in µm, s, nN: ``seed``, ``kmp_ratio``, its values and the
        protocol (``plate_speed_um_per_s``, ``dt_s``, ``eps_max``); ``units`` must be None or
        ``"um_nN"``. ``ValueError`` naming ``units`` otherwise."""
        system = "um_nN" if self.is_cell_sweep else (units or "SI")
        if system not in _TABLE_UNITS or (self.is_cell_sweep and units not in (None, "um_nN")):
            allowed = "'um_nN'" if self.is_cell_sweep else "'SI' or 'um_nN'"
            raise ValueError(f"units: expected {allowed}, got {units!r}")
        tokens = _TABLE_UNITS[system]
        shape = tuple(np.size(v) for v in self.axes.values())
        grids = np.meshgrid(*(np.asarray(v) for v in self.axes.values()), indexing="ij")
        columns = {}

        def put(name, data):
            dim = _COLUMN_DIMS.get(name)
            data = np.asarray(data)
            if data.dtype.kind == "b":
                data = data.astype(int)
            columns[f"{name}_{tokens[dim]}" if dim else name] = np.broadcast_to(
                data, shape).ravel()

        if self.is_cell_sweep:
            for name, grid in zip(self.axes, grids):
                put(name, grid)
        else:
            for name in Params._fields:
                put(name, grids[list(self.axes).index(name)] if name in self.axes
                    else self.fixed[name])
        for name, data in self.values.items():
            put(name, data)
        for name in ("plate_speed", "dt", "eps_max"):
            if name in self.fixed:
                put(name, float(self.fixed[name]))
        return columns

    def write_csv(self, path, units: Optional[str] = None):
        """Write :meth:`to_table` as CSV (a header line of column names, then one line per
        point; floats in their shortest round-trip form, ``nan`` where missing) that
        ``numpy.genfromtxt(path, names=True, delimiter=",")`` reads back; the file is
        replaced atomically (a temporary file renamed over it). Returns the
        :class:`pathlib.Path` written."""
        from jaxseep.dem.io import write_atomic

        table = self.to_table(units)
        cols = list(table.values())
        lines = [",".join(table)]
        for row in zip(*cols):
            lines.append(",".join(repr(int(v)) if isinstance(v, (np.integer, int)) else
                                  repr(float(v)) for v in row))
        return write_atomic(path, "\n".join(lines) + "\n")

    def plot(self, output: Optional[str] = None, ax=None, *, paper=None, **kwargs):
        """A line (one axis) or a log–log colour map (two axes) of ``values[output]``; for a DEM
        sweep (:func:`sweep_cell`), ``ε*`` against ``kmp/kmm``: each seed, the ensemble mean ±
        std, held and seeped-before runs marked, and the paper's table (docs/theory.md §2) overlaid when
        the sweep used the paper's default cell (``paper``: None = that rule, False = never, or
        a ``{ratio: ε*}`` dict). ``output`` defaults to ``"force"`` (analytic) or
        ``"eps_star"`` (DEM)."""
        from jaxseep.plots.sweep import sweep_figure

        return sweep_figure(self, output, ax=ax, paper=paper, **kwargs)


#: Dimension of each table column, by the name of its parameter or output (None: dimensionless
#: or a count), and the header token of each dimension per unit system.
_COLUMN_DIMS = {"kmp": "stiffness", "kmm": "stiffness", "rm": "length", "rp": "length",
                "y": "length", "a_mp": "length", "a_mm": "length", "force": "force",
                "f_mp": "force", "f_resist": "force", "plate_speed": "velocity", "dt": "time"}
_TABLE_UNITS = {"SI": {"stiffness": "N_per_m2", "length": "m", "force": "N", "time": "s",
                       "velocity": "m_per_s"},
                "um_nN": {"stiffness": "nN_per_um2", "length": "um", "force": "nN",
                          "time": "s", "velocity": "um_per_s"}}


def _nan_to_none(obj):
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_to_none(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def batch_mesh(devices: Optional[Sequence] = None) -> Mesh:
    """A one-axis mesh named ``"batch"`` over ``devices`` (default: all of ``jax.devices()``)."""
    devices = list(jax.devices() if devices is None else devices)
    return Mesh(np.array(devices), ("batch",))


def shard_map_batch(fn: Callable, *arrays, mesh: Optional[Mesh] = None):
    """Apply a batched, jitted ``fn`` to ``arrays`` with the batch axis split over ``mesh``.

    Pads the batch to a multiple of the device count (repeating the first entry), places each
    array with ``NamedSharding(mesh, PartitionSpec("batch"))``, calls ``fn`` (pass a
    ``jax.jit``-ed function, created once, so that repeated sweeps reuse its compilation) and
    strips the padding from every output leaf. ``fn`` maps arrays of shape ``(B, ...)`` to a
    pytree of arrays with leading dimension ``B``; XLA partitions it along the batch.
    """
    placed, n = shard_tree_batch(list(arrays), mesh)
    out = fn(*placed)
    return jax.tree_util.tree_map(lambda x: x[:n], out)


def _axis(name, value):
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise ValueError(f"{name}: give a scalar or a 1D array of values, got shape {arr.shape}")
    return arr


def sweep_max_seepage(*, kmp, kmm, rm, rp, law="linear", pore=2, outputs: Sequence[str] = ("force", "converged"),
                      devices: Optional[Sequence] = None) -> SweepResult:
    """Max seepage force (docs/theory.md §1) over the grid spanned by the 1D parameters; sharded batch.

    Example: ``sweep_max_seepage(kmp=np.logspace(3, 7, 200), kmm=1e5, rm=1e-6,
    rp=np.linspace(0.2e-6, 3e-6, 100))`` returns ``values["force"]`` of shape ``(200, 100)``.
    """
    law = check_law(law)
    pore = get_pore(pore)
    for o in outputs:
        if o not in _OUTPUTS:
            raise ValueError(f"outputs: unknown output {o!r}; choose from {_OUTPUTS}")
    given = {"kmp": _axis("kmp", kmp), "kmm": _axis("kmm", kmm), "rm": _axis("rm", rm), "rp": _axis("rp", rp)}
    for name, values in given.items():  # each axis on its own (names the axis) ...
        check_params(Params(**{k: (values if k == name else 1.0) for k in Params._fields}))
    # ... then the grid's corners: the ratios and the force scale are monotone in each axis,
    # so a grid whose corners are valid holds no point the solver would refuse
    ends = [(float(np.min(v)), float(np.max(v))) for v in given.values()]
    for corner in itertools.product(*ends):
        try:
            check_params(Params(*corner))
        except ValueError as exc:
            raise ValueError(f"{exc} (at the grid's corner kmp={corner[0]:.3g}, "
                             f"kmm={corner[1]:.3g}, rm={corner[2]:.3g}, rp={corner[3]:.3g})"
                             ) from None
    axes = {k: v for k, v in given.items() if v.ndim == 1}
    fixed = {k: float(v) for k, v in given.items() if v.ndim == 0}
    shape = tuple(len(v) for v in axes.values())
    grids = np.meshgrid(*axes.values(), indexing="ij") if axes else []
    flat = {k: g.ravel() for k, g in zip(axes, grids)}
    n = int(np.prod(shape)) if shape else 1
    columns = [flat[k] if k in flat else np.full(n, given[k]) for k in Params._fields]
    mesh = batch_mesh(devices)
    out = shard_map_batch(_jitted_kernel(law, pore, tuple(outputs)), *columns, mesh=mesh)
    values = {o: np.asarray(v).reshape(shape) for o, v in zip(outputs, out)}
    if "converged" in values and not values["converged"].all():
        import warnings

        warnings.warn(f"sweep_max_seepage: {int((~values['converged']).sum())} grid points did not converge",
                      analytic.SeepageWarning, stacklevel=2)
    return SweepResult(axes=axes, values=values, fixed=fixed, devices=int(mesh.devices.size))


def _jitted_kernel(law, pore, outputs):
    return functools.partial(_kernel, law=law, pore=pore, outputs=outputs)


@functools.partial(jax.jit, static_argnames=("law", "pore", "outputs"))
def _kernel(kmp, kmm, rm, rp, *, law, pore, outputs):
    m = analytic.max_seepage(Params(kmp, kmm, rm, rp), law, pore=pore)
    return tuple(getattr(m, o) for o in outputs)


# ---------------------------------------------------------------------------------------------
# DEM ensembles: seeds x kmp ratios in one jitted, vmapped, sharded call


def shard_tree_batch(tree, mesh: Optional[Mesh] = None):
    """Pad every leaf of ``tree`` along its leading (batch) axis to a multiple of the mesh's
    device count (repeating the first member) and place it with
    ``NamedSharding(mesh, PartitionSpec("batch"))``. Returns ``(placed_tree, n)``."""
    mesh = batch_mesh() if mesh is None else mesh
    n_dev = mesh.devices.size
    leaves = jax.tree_util.tree_leaves(tree)
    n = int(np.shape(leaves[0])[0])
    pad = (-n) % n_dev
    sharding = NamedSharding(mesh, PartitionSpec("batch"))

    def place(a):
        a = jnp.asarray(a)
        if pad:
            a = jnp.concatenate([a, jnp.repeat(a[:1], pad, axis=0)], axis=0)
        return jax.device_put(a, sharding)

    return jax.tree_util.tree_map(place, tree), n


#: how :func:`sweep_cell` runs its members
STRATEGIES = ("auto", "fanout", "vmap")


def _cell_strategy(strategy, devices, fanout_options) -> str:
    """``"vmap"`` (one batched program, sharded over the devices) where batching pays: a GPU
    or TPU backend, or several devices given or forced; else ``"fanout"`` (one member at a
    time per CPU core: XLA:CPU runs one cell's scan on about one core). See docs/scale.md."""
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: expected one of {STRATEGIES}, got {strategy!r}")
    if strategy == "vmap" and fanout_options:
        raise ValueError(f"{fanout_options[0]}: an option of the fan-out; the vmap strategy "
                         "runs one batched program (give strategy='fanout' or 'auto')")
    if strategy != "auto":
        return strategy
    if fanout_options:
        return "fanout"
    if devices is not None:
        return "vmap"
    return "vmap" if jax.default_backend() != "cpu" or len(jax.devices()) > 1 else "fanout"


def _cell_member(member) -> dict:
    """One member of a fanned-out :func:`sweep_cell`: ``(seed, kmp_ratio, config, setup_kw)``
    -> the proxies' outputs as plain floats (:func:`jaxseep.cell.run_proxies`)."""
    from jaxseep import cell as P

    seed, ratio, config, setup_kw = member
    setup = P.proxy_setup(P.load_cell(seed, config), ratio, **dict(setup_kw))
    res = P.run_proxies(setup)
    return {"eps_exact": float(res.eps_exact), "eps_event": float(res.eps_event),
            "eps_margin": float(res.eps_margin), "margin_max": float(res.margin_max),
            "seeped_before": bool(res.seeped_before),
            "intervals": int(res.intervals), "n_relax": int(setup.n_relax),
            "check_every": int(setup.check_every), "plate_speed": float(setup.plate_speed),
            "dt": float(setup.params.dt)}


def _cell_member_exact(member) -> dict:
    """One member of a fanned-out :func:`sweep_cell` with ``proxies=False``: ``(seed,
    kmp_ratio, config, protocol_kw)`` -> the plain compression's outcome as plain values
    (:func:`jaxseep.cell.compress` under ``Protocol(**protocol_kw)``, the run and the numbers of
    ``jaxseep cell``): ``eps_exact`` (NaN unless it seeped during the compression),
    ``seeped_before``, ``steps`` (engine steps, relaxation included) and the protocol in force."""
    from jaxseep import cell as P

    seed, ratio, config, protocol_kw = member
    res = P.compress(P.load_cell(seed, config), ratio, P.Protocol(**dict(protocol_kw)))
    return {"eps_exact": float("nan") if res.eps_star is None else float(res.eps_star),
            "seeped_before": res.status == "seeped_before_compression",
            "steps": int(res.steps), "check_every": int(res.protocol.check_every),
            "plate_speed": float(res.plate_speed), "dt": float(res.dt)}


def _cell_key(member) -> str:
    seed, ratio, config, setup_kw = member
    return json.dumps({"seed": seed, "kmp_ratio": ratio, "config": config.digest()[:16],
                       "protocol": dict(setup_kw)}, sort_keys=True)


def _cell_key_exact(member) -> str:
    """The partial-table key of an exact-only member: :func:`_cell_key`'s fields and
    ``"run": "exact"``, so that no row of a proxies run stands for it (nor the reverse)."""
    return json.dumps({**json.loads(_cell_key(member)), "run": "exact"}, sort_keys=True)


def _cell_seed(member):
    return member[0]


def _fanout(seeds, ratios, config, setup_kw, workers, table, group, progress, proxies=True):
    """The members seed-major through :mod:`jaxseep.distribute`; a seed's ratios go to one
    worker while it has any left (its programs are compiled once there). ``proxies=False``:
    each member is one plain compression (:func:`_cell_member_exact`)."""
    from jaxseep import distribute

    kw = tuple(sorted((k, v) for k, v in setup_kw.items() if v is not None))
    members = [(s, float(r), config, kw) for s in seeds for r in ratios]
    fn, key = (_cell_member, _cell_key) if proxies else (_cell_member_exact, _cell_key_exact)
    opts = dict(table=table, key=key, progress=progress)
    if group is not None:
        out = distribute.distributed_members(fn, members, group,
                                             workers=1 if workers is None else workers, **opts)
        n_dev = group.num_processes
    else:
        n = distribute.default_workers() if workers is None else workers
        if not isinstance(n, distribute.Workers):
            n = min(n, len(members)) if isinstance(n, int) and not isinstance(n, bool) else n
        out = distribute.run_members(fn, members, workers=n, group=_cell_seed, **opts)
        n_dev = n.n if isinstance(n, distribute.Workers) else n
    shape = (len(seeds), len(ratios))

    def col(name, dtype=float):  # a member of an older partial table lacks margin_max: NaN
        return np.asarray([m.get(name, np.nan) for m in out], dtype).reshape(shape)

    before = col("seeped_before", bool)
    first = out[0]
    proto = {"plate_speed": first["plate_speed"], "check_every": first["check_every"],
             "dt": first["dt"]}
    columns = {"eps_star": "eps_exact"}
    if proxies:
        columns.update(eps_proxy="eps_event", eps_margin="eps_margin", margin_max="margin_max")
        steps = ((col("n_relax", np.int64) + col("intervals", np.int64))
                 * col("check_every", np.int64))
    else:
        steps = col("steps", np.int64)
    values = {name: np.where(before, np.nan, col(field)) for name, field in columns.items()}
    values.update(seeped_before=before, steps=steps)
    return values, proto, int(n_dev)


def sweep_cell(seeds: Sequence[int], kmp_ratios: Sequence[float], *, config=None,
               devices: Optional[Sequence] = None, strategy: str = "auto", workers=None,
               table=None, processes=None, progress=None, proxies: bool = True,
               **setup_kw) -> SweepResult:
    """``ε*`` of the cell (docs/theory.md §2) over seeds x kmp/kmm ratios (docs/scale.md).

    Two strategies, the same table: ``"vmap"``, every member in one jitted, vmapped program
    (:func:`jaxseep.cell.proxies.run_ensemble`), the batch axis sharded over ``devices`` (default: all)
    with the one-axis ``"batch"`` mesh; ``"fanout"``, one member at a time
    (:func:`jaxseep.cell.run_proxies`) on each of ``workers`` processes of this machine, one CPU
    core and device each (:func:`jaxseep.distribute.run_members`; default: every core;
    ``workers=1``: in this process), bit for bit the members run one after another here.
    ``"auto"`` (default): vmap on a GPU/TPU backend or with several (or given) devices, else
    fan-out; ``workers``, ``table`` or ``processes`` given choose the fan-out. ``processes``: a
    :class:`jaxseep.distribute.ProcessGroup` (:func:`jaxseep.distribute.process_group` reads
    it from options or ``JAXSEEP_*`` / SLURM variables; None: this process alone): the fan-out
    shared by the processes of a ``jax.distributed`` job, member ``i`` (seed-major) on process
    ``i mod N``, the table gathered on every process. ``table``: a partial table (JSON lines)
    of finished members (fan-out): a rerun skips them. ``progress(done, total)`` after each
    member (fan-out).

    Returns a :class:`SweepResult` with axes ``seed`` and ``kmp_ratio`` and values
    ``eps_star`` (the exact detector, NaN when no seepage up to ``eps_max`` or when the cell
    seeped before the compression, as all proxies then), ``eps_proxy`` (event-time proxy),
    ``eps_margin`` (margin proxy: the ε where the push on a probe first reaches the touching
    gap's maximum, docs/theory.md §5; NaN when it never does, which in the default cell is
    nearly always, since its gaps are open: docs/theory.md §6), ``margin_max`` (the largest
    smooth ratio push / maximum of the run, always a number: how close the margin came to 1),
    ``seeped_before`` and ``steps`` (engine steps run by each member); ``fixed`` holds
    the protocol (``plate_speed``, ``check_every``, ``eps_max``, ``law``, ``dt``), the cell
    recipe's digest ``config`` and ``wall_time_s``. :meth:`SweepResult.ensemble` gives the
    per-ratio mean/std/min/max over the seeds, :meth:`SweepResult.plot` the ε*-kmp/kmm
    figure. ``config``: a :class:`jaxseep.cell.CellConfig` (default: the paper's cell);
    ``setup_kw``: :func:`jaxseep.cell.proxy_setup` options (``plate_speed``, ``eps_max``,
    ``law``, ``dt``, ...). The CLI: ``jaxseep sweep --dem``.

    ``proxies=False`` asks for ``ε*`` alone and runs only that: each member is one plain
    compression (:func:`jaxseep.cell.compress`, the exact detector and the plate force, no
    proxy), under the protocol of ``setup_kw`` (now :class:`jaxseep.cell.Protocol` fields
    only: ``plate_speed``, ``eps_max``, ``law``, ``dt``, ``relax_time``, ``check_every``,
    ``chunk_intervals``, ...), stopping at the first seepage. Its ``eps_star`` is bit for bit
    ``jaxseep cell --seeds N --kmp-ratio R``'s per seed (``eps_star_all``, the same runs) and
    the same as the proxies' exact detector; the values are ``eps_star``, ``seeped_before``
    and ``steps`` only (no ``eps_proxy``, ``eps_margin``, ``margin_max``), ``steps`` counting,
    as ``jaxseep cell`` does, the steps to the first seepage (a proxies run may go on until its
    proxies fire too, so its ``steps`` can be larger); ``fixed["proxies"]`` says which run made
    the table. Exact-only members are keyed apart from proxies members in a partial table
    ``table`` (and written by another function: a table of the other kind is refused, a
    ``ValueError`` naming ``table``). It is a fan-out: ``strategy="auto"`` then means
    ``"fanout"``, and ``strategy="vmap"`` or ``devices`` (options of the batched proxies
    program) with ``proxies=False`` raise ``ValueError`` naming them, as do the proxy-only
    options ``proxy`` and ``stop_early``.
    """
    import time

    from jaxseep import cell as P
    from jaxseep.cell import CellConfig, load_cell

    seeds = [int(s) for s in seeds]
    ratios = _axis("kmp_ratios", kmp_ratios).reshape(-1)
    if not seeds or ratios.size == 0:
        raise ValueError("sweep_cell: give at least one seed and one ratio")
    config = CellConfig() if config is None else config
    if not isinstance(proxies, (bool, np.bool_)):
        raise ValueError(f"proxies: True or False, got {proxies!r}")
    proxies = bool(proxies)
    if not proxies:
        if strategy == "vmap":
            raise ValueError("proxies: proxies=False runs plain compressions fanned out; the "
                             "vmap strategy is the batched proxies program (give "
                             "strategy='fanout' or 'auto', or proxies=True)")
        if devices is not None:
            raise ValueError("devices: an option of the vmap strategy (the batched proxies "
                             "program); not with proxies=False")
        for name in ("proxy", "stop_early"):
            if name in setup_kw:
                raise ValueError(f"{name}: an option of the proxies' run; not with "
                                 "proxies=False")
        if strategy == "auto":
            strategy = "fanout"
    from jaxseep import distribute

    group = processes
    if group is not None and not isinstance(group, distribute.ProcessGroup):
        raise ValueError(f"processes: a jaxseep.distribute.ProcessGroup, got {group!r}")
    given = [name for name, v in (("workers", workers), ("table", table), ("processes", group))
             if v is not None]
    how = _cell_strategy(strategy, devices, given)
    from jaxseep.cell.loop import resolve_protocol

    skip = ("chunk_intervals", "proxy", "stop_early") if proxies else ()
    eps_max = resolve_protocol(**{k: v for k, v in setup_kw.items()
                                  if k not in skip}).eps_max  # ValueError naming a field
    t0 = time.perf_counter()
    if how == "fanout":
        values, proto, n_dev = _fanout(seeds, ratios, config, setup_kw, workers, table, group,
                                       progress, proxies)
        fixed = {**proto, "eps_max": float(eps_max), "law": setup_kw.get("law") or config.law,
                 "wall_time_s": time.perf_counter() - t0, "config": config.digest()[:16],
                 "strategy": "fanout", "proxies": proxies}
        return SweepResult(axes={"seed": np.asarray(seeds), "kmp_ratio": ratios},
                           values=values, fixed=fixed, devices=n_dev)
    cells = {s: load_cell(s, config) for s in seeds}
    setups = [P.proxy_setup(cells[s], float(r), **setup_kw) for s in seeds for r in ratios]
    mesh = batch_mesh(devices)
    n = len(setups)
    setups_padded = setups + [setups[0]] * ((-n) % mesh.devices.size)
    res = P.proxies.run_ensemble(setups_padded, place=lambda tree: shard_tree_batch(tree, mesh)[0])
    res = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], res)
    shape = (len(seeds), ratios.size)
    before = res.seeped_before
    exact = np.where(before, np.nan, res.eps_exact)
    steps = (setups[0].n_relax + res.intervals) * setups[0].check_every
    values = {"eps_star": exact.reshape(shape),
              "eps_proxy": np.where(before, np.nan, res.eps_event).reshape(shape),
              "eps_margin": np.where(before, np.nan, res.eps_margin).reshape(shape),
              "margin_max": np.where(before, np.nan, res.margin_max).reshape(shape),
              "seeped_before": res.seeped_before.reshape(shape),
              "steps": np.asarray(steps).reshape(shape)}
    fixed = {"plate_speed": setups[0].plate_speed, "check_every": setups[0].check_every,
             "eps_max": float(eps_max), "law": setup_kw.get("law") or config.law,
             "dt": float(setups[0].params.dt),
             "wall_time_s": time.perf_counter() - t0, "config": config.digest()[:16],
             "strategy": "vmap", "proxies": True}
    return SweepResult(axes={"seed": np.asarray(seeds), "kmp_ratio": ratios}, values=values,
                       fixed=fixed, devices=int(mesh.devices.size))
