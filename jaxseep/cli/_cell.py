"""``jaxseep cell``: the paper's cell under unconfined compression (docs/theory.md §2), and
``jaxseep cell init``: initialise (or fetch) the cell of a seed and save it.

Two subcommands with their own parsers: ``jaxseep cell [options]`` compresses and ``jaxseep cell
init --seed S --out FILE`` initialises; :func:`jaxseep.cli.main` routes ``cell init`` to the
second (registered as ``"cell init"``), so the compression needs no verb of its own.

Units everywhere (text and ``--json``): µm, s, nN; stiffnesses ``kmp``, ``kmm`` in nN/µm^2
(1 nN/µm^2 = 1e3 N/m^2).
"""

from __future__ import annotations

import math
from pathlib import Path

from jaxseep.cli._common import (DPI, add_progress_options, cell_protocol, make_progress,
                                 process_seconds, refuse_inapplicable, remember_defaults, check_input_file,
                                 check_kmp_ratio, check_output_file, check_output_folder,
                                 enable_compile_cache, init_message, positive_float, print_json,
                                 report)
from jaxseep.cli._common import interrupt_watchdog
from jaxseep.cli._outputs import lock_folder, locks_held, os_error, replaced_set, write_error

#: The most seeds one ``jaxseep cell --seeds N`` runs.
MAX_SEEDS = 4096
#: jaxseep.cell.RECIPES's names, here so that --help imports no jax (a test holds them equal).
RECIPE_NAMES = ("default", "paper")


def _config(args):
    from jaxseep.cell import CellConfig

    changes = {}
    if getattr(args, "law", None) and getattr(args, "cell_action", None) == "init":
        changes["law"] = args.law  # a cell initialised with that law (cached on disk)
    if getattr(args, "dim", 2) == 3:  # the 3D cell (docs/cell.md, "The 3D cell")
        if getattr(args, "small", False):
            return CellConfig.small(dim=3, **changes)
        return CellConfig.sphere(**changes)
    if getattr(args, "small", False):
        return CellConfig.small(**changes)
    name = getattr(args, "recipe", "default")
    if name != "default":  # a named recipe's packing and compression-time terms
        from jaxseep.cell import recipe

        return recipe(name).config.replace(**changes)
    return CellConfig(**changes)


def _seeds(args):
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be at least 1, got {args.seeds}")
        return list(range(args.seeds))
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    return [args.seed]


def _parameter_names() -> set:
    """The names ``--set`` and ``--ensemble-grad`` accept: engine parameters and the cell's
    radii and ring rest length."""
    from jaxseep.cell.loop import STATE_PARAMS
    from jaxseep.dem import Params

    return set(Params.__dataclass_fields__) | set(STATE_PARAMS)


def _recipe_theta(args) -> dict:
    """The compression-time values of ``--recipe NAME`` (docs/cell.md, "Recipes"), checked
    before any work: the named recipes are of the default 2D cell."""
    name = getattr(args, "recipe", "default")
    if name == "default":
        return {}
    if getattr(args, "small", False) or getattr(args, "dim", 2) != 2:
        raise ValueError(f"--recipe {name}: a recipe of the default 2D cell; not with --small "
                         f"or --dim 3")
    from jaxseep.cell import recipe

    return recipe(name).theta_dict


def _theta(args) -> dict:
    """``--set NAME=VALUE`` options as a dict, checked before any work."""
    names = _parameter_names()
    theta = {}
    for item in getattr(args, "set", []) or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise ValueError(f"--set: expected NAME=VALUE with NAME one of {sorted(names)}, "
                             f"got {item!r}")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"--set: {name} must be a number, got {value!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"--set: {name} must be positive and finite, got {value}")
        theta[name] = v
    return theta


def _ensemble_wrt(args) -> tuple:
    """``--ensemble-grad`` names, checked before any work."""
    if getattr(args, "ensemble_grad", None) is None:
        refuse_inapplicable(args, "without --ensemble-grad",
                            ("estimator", "grad_step", "plateau", "fd_seeds", "workers"))
        return ()
    names = _parameter_names()
    wrt = tuple(n.strip() for n in args.ensemble_grad.split(",") if n.strip())
    if not wrt:
        raise ValueError("--ensemble-grad: give one or more parameter names, e.g. kmp")
    bad = [n for n in wrt if n not in names]
    if bad:
        raise ValueError(f"--ensemble-grad: unknown parameter(s) {bad or wrt}; use "
                         f"{sorted(names)}")
    if args.seeds is None or args.seeds < 2:
        raise ValueError("--ensemble-grad needs --seeds N with N >= 2 (the interval is over "
                         "seeds)")
    if not 0 < args.grad_step < 0.5:
        raise ValueError(f"--grad-step must lie in (0, 0.5), got {args.grad_step}")
    k = args.fd_seeds
    if k is not None and (args.estimator != "hybrid" or not 3 <= k <= args.seeds):
        raise ValueError(f"--fd-seeds: with --estimator hybrid, from 3 to --seeds "
                         f"({args.seeds}), got {k}")
    if args.estimator == "hybrid" and args.seeds < 3:
        raise ValueError("--estimator hybrid needs --seeds N with N >= 3")
    if args.plateau and args.estimator != "fd":
        raise ValueError(f"--plateau: for --estimator fd, not {args.estimator}")
    return wrt


def _regime_summaries(out, results) -> None:
    """``regime`` (docs/cell.md, "The load-bearing cell"): each run's diagnostics at ε = 0.1,
    0.3, 0.5 and its push exponents, in place of the regime observer's per-check records."""
    from jaxseep.cell.measurements import regime_summary

    summaries = []
    for r in results:
        if r.status == "seeped_before_compression" or not len(r.eps):
            summaries.append(None)
            continue
        summaries.append(regime_summary(r.records, gap=r.gap))
    regime_keys = {"sigma_xx", "sigma_yy", "sigma_xy", "pressure", "area", "tension",
                   "perimeter", "height", "laplace", "drop_force", "gap_push", "stress_overflow"}
    for holder in [out] + list(out.get("runs", [])):
        recs = holder.get("records")
        if isinstance(recs, dict):
            for k in [k for k in recs if k in regime_keys or k.startswith("sigma_")]:
                del recs[k]
            if not recs:
                del holder["records"]
    out["regime"] = summaries[0] if len(results) == 1 else summaries


def _observers(args) -> tuple:
    """The observers of ``--observer MODULE:NAME`` (each an observer instance, or a class or
    function that makes one when called with no argument), imported before any work."""
    import importlib

    out = []
    for spec in args.observer or ():
        module, sep, name = spec.partition(":")
        if not (sep and module and name):
            raise ValueError(f"--observer: expected MODULE:NAME, got {spec!r}")
        try:
            obj = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"--observer: cannot import {spec!r} ({exc})") from None
        if isinstance(obj, type) or (callable(obj) and not hasattr(obj, "check")):
            try:
                obj = obj()
            except TypeError as exc:
                raise ValueError(f"--observer: {spec!r} takes arguments ({exc}); give an "
                                 "observer instance or a class without arguments") from None
        if not hasattr(obj, "check"):
            raise ValueError(f"--observer: {spec!r} is not a jaxseep.cell.Observer")
        out.append(obj)
    return tuple(out)


def _load(args, s, config, bar, label):
    """The cell of seed ``s`` (or of ``--cell FILE``)."""
    from jaxseep.cell import load_cell, load_cell_file

    if args.cell:
        return load_cell_file(args.cell)
    return load_cell(s, config, cache=not args.no_cache,
                     progress=lambda st, d, t, label=label: bar(label + "init " + st, d, t))


def _compress(args) -> int:
    import numpy as np

    from jaxseep.cell import compress, eps_star_summary

    if not args.out:
        refuse_inapplicable(args, "without --out", ("xyz",))
    if not args.xyz:
        refuse_inapplicable(args, "without --xyz", ("frame_every",))
    if not args.grad:
        refuse_inapplicable(args, "without --grad", ("grad_window",))
    if args.resume and not args.checkpoint:
        raise ValueError("--resume needs --checkpoint FILE")
    window = getattr(args, "grad_window", None)
    if window is not None and window < 0:
        raise ValueError(f"--grad-window must be non-negative, got {window}")
    if args.seeds is not None and args.seeds > MAX_SEEDS:
        raise ValueError(f"--seeds: at most {MAX_SEEDS} seeds in one run (each seed that is not "
                         f"shipped or cached takes minutes to initialise), got {args.seeds}")
    every = args.frame_every
    if every < 25 or every % 25:
        raise ValueError(f"--frame-every: a positive multiple of 25 steps, got {every}")
    chunking = {"chunk_intervals": every // 25} if args.xyz and every != 2000 else {}
    theta = _recipe_theta(args)
    theta.update(_theta(args))  # --set wins over the recipe's values
    wrt = _ensemble_wrt(args)
    if args.workers is not None:
        if not wrt or args.estimator not in ("fd", "spsa"):
            raise ValueError("--workers: for --ensemble-grad with --estimator fd or spsa")
        if not 1 <= args.workers <= 256:
            raise ValueError(f"--workers: from 1 to 256, got {args.workers}")
    if wrt and theta and args.estimator in ("proxy", "hybrid"):
        raise ValueError(f"--estimator {args.estimator}: differentiates at the default recipe's "
                         f"own point; not with --recipe or --set")
    if args.dim == 3 and (wrt or getattr(args, "grad", False)):
        raise ValueError("--dim 3: --grad and --ensemble-grad are for the 2D cell")
    check_output_folder(args.out, "--out")
    lock_folder(args.out, "--out")  # one run at a time into a folder (released at the end)
    if args.checkpoint:
        check_output_file(args.checkpoint, "--checkpoint")
        if args.resume:
            check_input_file(args.checkpoint, "--checkpoint", "a checkpoint to resume from")
    enable_compile_cache()
    file_cell = None
    if args.cell:
        if args.seeds is not None or args.small or args.no_cache:
            raise ValueError("--cell: runs the cell of the file; not with --seeds, --small or "
                             "--no-cache")
        check_input_file(args.cell, "--cell", "a cell file (jaxseep cell init --out FILE)")
        from jaxseep.cell import load_cell_file

        try:
            file_cell = load_cell_file(args.cell)
        except Exception as exc:  # the file's own verification: one line naming it
            raise ValueError(f"--cell: {args.cell} is not a readable cell file ({exc})") from None
        if file_cell.config.dim != args.dim:
            raise ValueError(f"--dim: {args.cell} holds a {file_cell.config.dim}D cell")
        config = file_cell.config
        args.seed = int(file_cell.seed) if file_cell.seed is not None else 0
    else:
        config = _config(args)
    check_kmp_ratio(args.kmp_ratio, config)
    protocol = cell_protocol(config, theta=theta, law=args.law, plate_speed=args.plate_speed,
                             dt=args.dt, eps_max=args.eps_max, **chunking)
    observers = _observers(args)
    if args.diagnostics:
        if config.dim != 2:
            raise ValueError("--diagnostics: the regime observer is for the 2D cell")
        from jaxseep.cell import CellRegime

        observers = observers + (CellRegime(config.n_membrane, every=4),)
    seeds = _seeds(args)
    if args.checkpoint and len(seeds) > 1:
        raise ValueError("--checkpoint works with a single --seed")
    if getattr(args, "grad", False) and len(seeds) > 1:
        raise ValueError("--grad works with a single --seed")
    if file_cell is None:
        init_message(seeds, config, cache=not args.no_cache)
    bar = make_progress(args)
    results = []
    cells = []
    # the runs at the point join the shifted ones on the workers when nothing but their
    # JSON contract is asked of them (no observer, checkpoint, figure or trajectory)
    fan_out = (bool(wrt) and args.estimator in ("fd", "spsa") and args.workers != 1
               and file_cell is None and not observers and not args.checkpoint
               and not args.out)
    pool = None
    if fan_out:
        from jaxseep.distribute import Workers, default_workers

        n_workers = default_workers() if args.workers is None else args.workers
        if n_workers > 1:  # started now: the workers import jax while the cells load here
            pool = Workers(n_workers).start(wait=False)
    try:
        for s in seeds:
            label = f"seed {s}: " if len(seeds) > 1 else ""
            cell = file_cell if file_cell is not None else _load(args, s, config, bar, label)
            cells.append(cell)
            if fan_out:
                continue
            res = compress(cell, args.kmp_ratio, protocol, observers=observers,
                           checkpoint=args.checkpoint, resume=args.resume,
                           trajectory=bool(args.xyz and args.out), theta=theta,
                           progress=lambda st, d, t, label=label: bar(label + st, d, t))
            results.append(res)
        if wrt:
            from jaxseep.cell import ensemble_gradient

            eg = ensemble_gradient(cells, args.kmp_ratio, wrt, estimator=args.estimator,
                                   theta=theta or None,
                                   rel_step=args.grad_step, check_plateau=args.plateau,
                                   n_fd=args.fd_seeds,
                                   base=None if fan_out else results, progress=bar,
                                   protocol=protocol,
                                   workers=pool if pool is not None else args.workers)
            if fan_out:
                results = [_RunRecord(d) for d in eg.base_runs]
        if pool is not None:
            pool.close()
    finally:
        if pool is not None:
            pool.terminate()  # after close: nothing left; on an error or Ctrl-C: stop them
        bar.close()
    wall = process_seconds()  # the wait: start-up, loading and compiling included
    first = results[0]
    if len(results) == 1:
        out = first.as_dict()
        out["wall_time_s"] = wall
    else:
        summ = eps_star_summary(results)
        out = {"eps_star": summ["eps_star_mean"], **summ,
               "diameter": float(np.mean([r.diameter for r in results])),
               "diameter_all": [r.diameter for r in results],
               "n_membrane": first.n_membrane, "n_cytoplasm": first.n_cytoplasm,
               "steps": int(sum(r.steps for r in results)), "wall_time_s": wall,
               "seeped_particle": [r.seeped_particle for r in results],
               "status_all": [r.status for r in results],
               "kmp": first.kmp, "kmm": first.kmm, "kmp_ratio": first.kmp_ratio,
               "stiffness_units": "nN/um^2", "seeds": seeds,
               "runs": [r.as_dict() for r in results]}
    out["law"] = args.law or config.law
    out["dim"] = config.dim
    if config.dim == 3:  # the pores are the membrane's triangles: name their particles
        out.update(_triangles(config, results))
    if theta:
        out["theta"] = theta
    from jaxseep.cell.recipes import COMPRESSION_TERMS

    terms = {k: getattr(config, k) for k in COMPRESSION_TERMS if getattr(config, k) is not None}
    if terms:  # the recipe's load-bearing terms in force (docs/cell.md, "The load-bearing cell")
        out["compression_terms"] = terms
    out["recipe_name"] = getattr(args, "recipe", "default")
    if wrt:
        out.update(eg.as_dict())
        # every compression of the call, those at the point included, wherever they ran
        out["ensemble_grad_plain_runs"] = eg.plain_runs + (0 if fan_out else len(results))
    if args.diagnostics:  # the regime's summary, not its per-check records
        _regime_summaries(out, results)
    if getattr(args, "grad", False):  # the event-time proxy and its derivatives
        out.update(_grad(cells[0], args, protocol))
    statuses = {r.status for r in results}

    def as_report(outputs, files=None):  # the one object of --json and cell_result.json
        return report("cell", args, outputs, pore=2 if config.dim == 2 else 3, units="cell",
                      status=statuses.copy().pop() if len(statuses) == 1 else "mixed",
                      in_force={"law": out["law"], "dt": first.dt}, recipe=config.digest(),
                      files=files)

    files = {}
    unwritten = None  # a write OSError (a full disk): raised once the result is printed
    if args.out:
        try:  # the earlier run's files are put back whole if a write fails
            with replaced_set(Path(args.out), CELL_FILES):
                files = _write_outputs(Path(args.out), results, cells, out, xyz=args.xyz,
                                       as_report=as_report)
            out["files"] = files
        except OSError as err:
            unwritten = write_error(err, "--out", args.out)
    if args.json:
        print_json(as_report(out))
        if unwritten is not None:
            raise unwritten
        return 0
    for r in results:
        where = ("" if r.gap is None else
                 f"membrane triangle {r.gap} (particles "
                 f"{', '.join(map(str, _triangle_of(config, r.gap)))})" if config.dim == 3
                 else f"membrane gap {r.gap}-{(r.gap + 1) % r.n_membrane}")
        head = (f"ε* = {r.eps_star:.4f} (particle {r.seeped_particle}, {where}, "
                f"t = {r.seep_time_s:.1f} s)"
                if r.status == "seeped" else
                "seeped before compression (the cell cannot hold its cytoplasm at this kmp)"
                if r.status == "seeped_before_compression" else
                f"no seepage up to ε = {float(r.eps[-1]) if len(r.eps) else 0.0:.3f}")
        print(f"seed {r.seed}: kmp/kmm = {r.kmp_ratio:.4g} (kmp = {r.kmp:.4g}, kmm = "
              f"{r.kmm:.4g} nN/µm^2), D = {r.diameter:.2f} µm: {head}; {r.steps} steps")
    if len(results) > 1:
        m, s = out["eps_star_mean"], out["eps_star_std"]
        txt = "no seepage" if m is None else f"{m:.4f} ± {s:.4f}"
        print(f"ensemble of {len(results)} seeds: ε* = {txt} (mean ± std over seeped runs; "
              f"{out['n_held']} held, {out['n_seeped_before']} seeped before compression)")
    for k, v in files.items():
        print(f"wrote {k}: {v}")
    if "eps_proxy" in out:
        print(_grad_text(out))
    if wrt:
        for name in wrt:
            m, (lo, hi) = eg.d_eps_star_mean[name], eg.ci95[name]
            print(f"dε*/d{name} (mean over {eg.n_used[name]} seeds, {args.estimator}) = {m:.4g}"
                  f", 95% interval [{lo:.4g}, {hi:.4g}] per unit of {name}")
        more = f" and {eg.grad_runs} differentiated runs" if eg.grad_runs else ""
        print(f"ensemble gradient: {eg.plain_runs} compressions{more}")
    print(f"wall time {wall:.1f} s")
    if unwritten is not None:
        raise unwritten
    return 0


#: the files of a ``cell --out`` run (:func:`_write_outputs`), ``cell_result.json`` last
CELL_FILES = ("cell_snapshot.png", "cell_force.png", "cell_force.csv", "cell_trajectory.xyz",
              "cell_trajectory.npz", "cell_result.json")


def _watched(command):
    """``command(args)`` under the interrupt watchdog (SIGINT: exit 130, SIGTERM: 143, one line,
    wherever it lands), the output folders' locks released at the end, and an ``OSError`` of a
    write (a checkpoint on a full disk) one line naming the file."""

    def run(args) -> int:
        with interrupt_watchdog(), locks_held():
            try:
                return command(args)
            except OSError as err:
                raise os_error(err, "cell") from None

    run.__name__ = run.__qualname__ = command.__name__
    run.__doc__ = command.__doc__
    return run


def _triangle_of(config, index):
    """The three membrane particles of triangle ``index`` of a 3D cell (None for no index)."""
    if index is None or index < 0:
        return None
    from jaxseep.cell.detect import membrane_triangles

    return [int(v) for v in membrane_triangles(config.n_membrane)[index]]


class _RunRecord:
    """A compression run on a worker, as its JSON contract (:meth:`Compression.as_dict`): the
    attributes the output reads, and ``as_dict``."""

    def __init__(self, d: dict):
        self._d = dict(d)
        self.__dict__.update(d)

    @property
    def eps(self):
        return [self._d["eps_end"]]

    def as_dict(self) -> dict:
        return dict(self._d)


def _triangles(config, results) -> dict:
    """The ``--dim 3`` keys of the JSON: ``triangle`` (index of the pore passed, as ``gap``) and
    ``triangle_particles`` (its three membrane particles), per run for an ensemble."""
    if len(results) == 1:
        r = results[0]
        return {"triangle": r.gap, "triangle_particles": _triangle_of(config, r.gap)}
    return {"triangle": [r.gap for r in results],
            "triangle_particles": [_triangle_of(config, r.gap) for r in results]}


def _write_outputs(out: Path, results, cells, summary, xyz=False, as_report=None) -> dict:
    """Write the run's files into ``out``, each atomically (:func:`jaxseep.dem.io.atomic_path`),
    its ``cell_result.json`` last: the JSON of an earlier run there is removed first, so a
    folder without ``cell_result.json`` holds an incomplete run. Temporaries left by a killed
    earlier writer are removed. ``cell_result.json`` holds ``as_report(summary, files)``: the
    object of ``--json`` (envelope, provenance with the other files' SHA-256), its ``files``
    naming the files written before it; ``summary`` alone when ``as_report`` is None."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    from jaxseep.cell.measurements import contact_load
    from jaxseep.dem import io, plate_position
    from jaxseep.plots import cell as plots

    out.mkdir(parents=True, exist_ok=True)
    io.clean_stale_temporaries(out)
    marker = out / "cell_result.json"
    marker.unlink(missing_ok=True)
    files = {}
    first = results[0]
    dim3 = first.state.dim == 3
    if dim3:
        from jaxseep.plots import cell3d

        fig = cell3d.snapshot(first)
    else:
        fig = plots.snapshot(first)
    files["snapshot"] = str(out / "cell_snapshot.png")
    with io.atomic_path(files["snapshot"]) as tmp:
        fig.savefig(tmp, dpi=DPI)
    fig = plots.force_curve(results if len(results) <= 8 else results[:8],
                            labels=[f"seed {r.seed}" for r in results[:8]])
    files["force_curve"] = str(out / "cell_force.png")
    with io.atomic_path(files["force_curve"]) as tmp:
        fig.savefig(tmp, dpi=DPI)
    rows = ["seed,eps,plate_force_nN,time_s"]
    for r in results:
        rows.extend(f"{r.seed},{e:.6g},{f:.6g},{t:.6g}"
                    for e, f, t in zip(r.eps, r.plate_force, r.time))
    files["force_csv"] = str(io.write_atomic(out / "cell_force.csv", "\n".join(rows) + "\n"))
    if xyz:
        import numpy as np

        frames = [cells[0].state] + list(first.frames)
        if int(np.asarray(frames[-1].step)) != int(np.asarray(first.state.step)):
            frames.append(first.state)  # the last state (at the first seepage), once
        files["xyz"] = str(out / "cell_trajectory.xyz")
        if dim3:  # the seeped particle marked (1) in a per-particle column
            mark = np.zeros(first.state.n)
            if first.status == "seeped":
                mark[first.seeped_particle] = 1.0
            values, value_name = mark, "seeped"
        else:
            values, value_name = [contact_load(s, first.params) for s in frames], "contact_load"
        io.write_xyz(files["xyz"], frames, values=values, value_name=value_name,
                     info=[{"plate_y": float(plate_position(first.params, s.time))}
                           for s in frames])
        files["trajectory_npz"] = str(out / "cell_trajectory.npz")
        io.save_npz(files["trajectory_npz"], "trajectory",
                    {"kmp_ratio": first.kmp_ratio, "seed": first.seed,
                     "diameter": first.diameter, "units": "um, s"},
                    {"time": np.array([float(np.asarray(s.time)) for s in frames]),
                     "x": np.stack([np.asarray(s.pos[0]) for s in frames]),
                     "y": np.stack([np.asarray(s.pos[1]) for s in frames]),
                     **({"z": np.stack([np.asarray(s.pos[2]) for s in frames])} if dim3
                        else {}),
                     "radius": np.stack([np.asarray(s.radius) for s in frames]),
                     "alive": np.stack([np.asarray(s.alive) for s in frames])})
    body = {k: v for k, v in summary.items() if k != "files"}
    if as_report is not None:
        body = as_report(dict(body, files=dict(files)), list(files.values()))
    files["json"] = str(marker)
    io.write_atomic(marker, json.dumps(body, indent=1, allow_nan=False))
    return files


def _init(args) -> int:
    from jaxseep.cell import initialise_cell, load_cell, save_cell

    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    check_output_file(args.out, "--out")
    check_output_file(args.png, "--png")
    enable_compile_cache()
    config = _config(args)
    init_message([args.seed], config, cache=not args.no_cache)
    bar = make_progress(args)
    try:
        if args.no_cache:
            cell = initialise_cell(args.seed, config, progress=lambda s, d, t: bar(s, d, t))
        else:
            cell = load_cell(args.seed, config, progress=lambda s, d, t: bar(s, d, t))
    finally:
        bar.close()
    path = save_cell(args.out, cell)
    out = dict(cell.summary(), file=str(path), config=config.digest()[:16],
               steps=cell.steps, wall_time_s=cell.wall_time_s)
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        from jaxseep.plots import cell as plots

        from jaxseep.dem.io import atomic_path

        Path(args.png).parent.mkdir(parents=True, exist_ok=True)  # as save_cell does --out's
        with atomic_path(args.png) as tmp:
            if config.dim == 3:
                from jaxseep.plots import cell3d

                cell3d.snapshot(cell).savefig(tmp, dpi=DPI)
            else:
                plots.stages(cell).savefig(tmp, dpi=DPI)
        out["png"] = str(args.png)
    if args.json:
        print_json(report("cell init", args, out, pore=2 if config.dim == 2 else 3, units="cell",
                          law=config.law, in_force={"law": config.law}, recipe=config.digest(),
                          status="leaked" if cell.leaked else "ok"))
        return 0
    print(f"cell seed {cell.seed}: D = {cell.diameter:.3f} µm (width {cell.width:.3f} µm), "
          f"{cell.n_membrane} membrane + {cell.n_cytoplasm} cytoplasm particles, "
          f"membrane tension {cell.membrane_tension:.4g} nN, cytoplasm pressure "
          f"{cell.cytoplasm_pressure:.4g} nN/µm, leaked {cell.leaked}")
    print(f"wrote {path}")
    return 0


def _common(p):
    p.add_argument("--law", default=None, choices=("linear", "hertz"),
                   help="contact law: linear (15) or hertz (17) (default: linear). A "
                   "compression switches the shared (linear) cell to it and relaxes it first; "
                   "'init --law' initialises a cell with it")
    p.add_argument("--small", action="store_true",
                   help="a reduced cell (60 membrane, 136 cytoplasm particles; with --dim 3: "
                   "162 membrane, 48 cytoplasm) for quick looks")
    p.add_argument("--dim", type=int, default=2, choices=(2, 3),
                   help="2: the paper's cell (a ring); 3: the 3D cell, a membrane on an "
                   "icosphere whose triangles are the pores (docs/cell.md, 'The 3D cell'); "
                   "the JSON then names the triangle passed (default 2)")
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write the cell cache (initialise from scratch)")
    add_progress_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cell",
        help="the paper's cell under compression: ε* at a kmp/kmm ('cell init': initialise one)",
        description="Compress the paper's cell (docs/theory.md §2) between a wall and a descending "
        "plate and report ε*, the compression ratio at the first seepage of a cytoplasm "
        "particle through the membrane. Units: µm, s, nN; kmp and kmm in nN/µm^2.",
        epilog="subcommand: 'jaxseep cell init --seed S --out FILE' initialises the cell of a "
        "seed and saves it ('jaxseep cell init --help').",
    )
    p.add_argument("--kmp-ratio", type=positive_float("kmp-ratio"), default=0.0762,
                   help="kmp/kmm, membrane-cytoplasm over membrane tensile stiffness "
                   "(default 0.0762)")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0, help="packing seed (default 0)")
    seeds.add_argument("--seeds", type=int, default=None,
                       help="an ensemble of seeds 0..N-1: mean and spread of ε*")
    p.add_argument("--out", default=None,
                   help="folder for the snapshot PNG, the plate-force curve (PNG, CSV) and "
                   "cell_result.json, written last: a folder without it holds an incomplete run")
    p.add_argument("--cell", default=None, metavar="FILE",
                   help="compress the cell of this file (written by 'jaxseep cell init --out "
                   "FILE') instead of a shipped or cached seed")
    p.add_argument("--observer", action="append", default=[], metavar="MODULE:NAME",
                   help="also run this observer (a jaxseep.cell.Observer, or a class making one "
                   "without arguments) at every check; its records appear in the JSON as "
                   "'records' (repeat for several)")
    p.add_argument("--diagnostics", action="store_true",
                   help="2D: also measure the cell's regime during the compression (the "
                   "cytoplasm's stress tensor and anisotropy, the ring tension and perimeter, the "
                   "pressure against 2N/h, the plate force against the drop law, the exponent of "
                   "the critical gap's push); the JSON's 'regime' (docs/cell.md)")
    p.add_argument("--xyz", action="store_true",
                   help="with --out: also write the trajectory (initial cell, every compiled "
                   "chunk, the seepage) as extended XYZ (OVITO) and npz")
    p.add_argument("--eps-max", type=positive_float("eps-max"), default=0.7,
                   help="stop at this ε if no seepage (default 0.7)")
    p.add_argument("--plate-speed", type=positive_float("plate-speed"), default=0.025,
                   help="plate speed [µm/s] (default 0.025, the paper's)")
    p.add_argument("--dt", type=positive_float("dt"), default=None,
                   help="time step [s] (default: the cell's, 0.01)")
    p.add_argument("--checkpoint", default=None,
                   help="save the run after every chunk to this npz file")
    p.add_argument("--resume", action="store_true",
                   help="with --checkpoint: continue from it (same result as uninterrupted)")
    p.add_argument("--grad", action="store_true",
                   help="also the event-time proxy of ε* (eps_proxy) and its derivatives "
                   "d_eps_proxy with respect to kmp, kmm, rm (forward mode through the scan)")
    p.add_argument("--grad-window", type=int, default=2,
                   help="with --grad: differentiate the last N chunks (of 250 steps) before "
                   "the event (chunked truncation; 0: the whole run) (default 2)")
    p.add_argument("--recipe", default="default", choices=RECIPE_NAMES,
                   help="a named recipe of the 2D cell (docs/cell.md, 'Recipes'): default "
                   "(CellConfig()), paper (the default packings with a cytoskeleton; docs/cell.md, "
                   "'The load-bearing cell'); its compression-time values are echoed in the JSON as "
                   "theta, --set overrides them")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="another value of a traced parameter for the same packings (repeat "
                   "for several): an engine parameter (k_cytoplasm, k_membrane, drag, kmm, ... "
                   "in nN, µm, s units) or rm, rp, bond_rest [µm]; echoed in the JSON as theta")
    p.add_argument("--ensemble-grad", default=None, metavar="NAME[,NAME...]",
                   help="with --seeds N >= 2: the derivative of the seed-mean ε* with respect "
                   "to these parameters (per unit), with a 95%% interval over the seeds, from "
                   "the exact ε* of the same packings at shifted values")
    p.add_argument("--estimator", default="fd", choices=("fd", "spsa", "proxy", "hybrid"),
                   help="with --ensemble-grad: shared-seed central differences (fd, 2 runs "
                   "per parameter and seed), simultaneous perturbation with antithetic pairs "
                   "(spsa, 2 runs per direction and seed), the differentiable proxy's "
                   "derivative (proxy, one differentiated run per seed; misses the switches "
                   "of the critical site), or the proxy as a control variate of the finite "
                   "differences on the first --fd-seeds seeds (hybrid) (default fd; "
                   "docs/cell.md, 'Ensemble gradients')")
    p.add_argument("--fd-seeds", type=int, default=None, metavar="K",
                   help="with --estimator hybrid: the seeds (the first K) that also get "
                   "finite differences (default half, at least 3)")
    p.add_argument("--grad-step", type=positive_float("grad-step"), default=0.05,
                   help="with --ensemble-grad: the step as a fraction of each value "
                   "(default 0.05)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with --ensemble-grad (fd, spsa): run the shifted compressions over N "
                   "processes (default: one per core; 1: in this process), the same numbers "
                   "bit for bit")
    p.add_argument("--plateau", action="store_true",
                   help="with --ensemble-grad --estimator fd: repeat at half the step and say "
                   "whether the estimate has a plateau")
    p.add_argument("--frame-every", type=int, default=2000, metavar="STEPS",
                   help="with --xyz: a frame every STEPS time steps, a multiple of 25 (default "
                   "2000; the run is compiled in chunks of this length)")
    _common(p)
    p.set_defaults(func=_watched(_compress), cell_action=None)
    remember_defaults(p)
    q = subparsers.add_parser(  # no help=: 'jaxseep --help' lists 'cell'; 'cell --help' says init
        "cell init",
        description="Initialise the cell of a seed (growth, division, adhesion; docs/cell.md) "
        "and save it (npz); from the package data or the cache when it is there (identical "
        "bits), else computed (a message says how long that takes) and cached.")
    q.add_argument("--seed", type=int, default=0, help="packing seed (default 0)")
    q.add_argument("--out", required=True, help="npz file to write")
    q.add_argument("--png", default=None, help="also draw the initialisation stages here")
    _common(q)
    q.set_defaults(func=_watched(_init), cell_action="init")


def _grad(cell, args, protocol) -> dict:
    """The ``--grad`` part of ``jaxseep cell --json``: ``eps_proxy`` and ``d_eps_proxy`` (keyed
    by kmp, kmm, rm; per nN/µm^2 and per µm), the margin proxy, the window and the cost."""
    window = getattr(args, "grad_window", 2)  # checked before any work, in _compress
    from jaxseep.cell import eps_proxy_grad, proxy_setup

    setup = proxy_setup(cell, args.kmp_ratio, protocol)
    g = eps_proxy_grad(setup, ("kmp", "kmm", "rm"), window=window or None)
    out = g.as_dict()
    out["grad_window"] = window or None
    # the first compression chunk differentiated (None: the whole run, relaxation included)
    cut = out["grad_values"].pop("cut", -1)
    out["grad_window_first_chunk"] = cut if cut >= 0 else None
    for value, derivs in (("eps_proxy", "d_eps_proxy"), ("eps_margin", "d_eps_margin")):
        if out[value] is None:  # no crossing up to eps_max: no value, so no derivative
            out[derivs] = {k: None for k in out[derivs]}
    out["grad_units"] = {"kmp": "1/(nN/um^2)", "kmm": "1/(nN/um^2)", "rm": "1/um"}
    return out


def _grad_text(out: dict) -> str:
    e = out["eps_proxy"]
    if e is None:
        return "event-time proxy: no crossing up to eps_max (no derivative)"
    d = out["d_eps_proxy"]
    # named for the proxy, not ε*: the derivative of one trajectory's smooth proxy, which the
    # finite differences of ε* (--ensemble-grad, "dε*/d...") need not match
    return (f"event-time proxy ε_proxy = {e:.4f}: dε_proxy/dkmp = {d['kmp']:.4g} per nN/µm^2, "
            f"dε_proxy/dkmm = {d['kmm']:.4g} per nN/µm^2, dε_proxy/dRm = {d['rm']:.4g} per µm "
            f"(this trajectory's proxy; window {out['grad_window']} chunks, "
            f"{out['grad_wall_time_s']:.1f} s)")
