"""``jaxseep calibrate``: the parameter value that gives a target (optax, exact gradients).

Two modes, exactly one of them per call:

- ``--target-force F`` (analytic, docs/theory.md §1): the value of ``--param`` for which max Fseep = F,
  from ``--kmp --kmm --rm --rp`` (the value given for ``--param`` is the start);
- ``--target-eps E`` (DEM, docs/theory.md §2): the value of ``--param`` (kmp or kmm, in nN/µm^2) for which
  the default cell (``--seed``, ``--small``) first seeps at ε = E, by gradient steps on the
  event-time proxy (:func:`jaxseep.calibrate.calibrate_eps_star`), verified with the exact
  detector;
- ``--fit-table`` (DEM, docs/cell.md "Calibration to the paper's table"): two or more unstated
  parameters (``--params``) fitted to the paper's ``(kmp/kmm, ε*)`` table with the seed-mean
  exact ``ε*`` as objective (:func:`jaxseep.cell.fit_table`: a grid, a quadratic surrogate
  minimised by optax, verified on ``--verify-seeds`` seeds).
"""

from __future__ import annotations

from jaxseep.cli._common import (add_progress_options, cell_protocol, check_kmp_ratio,
                                 init_message, interrupt_watchdog, make_progress,
                                 refuse_inapplicable, remember_defaults,
                                 positive_float, print_json, report)


def _calibrate(args) -> int:
    with interrupt_watchdog():  # Ctrl-C: exit 130 at once, wherever it lands
        return _calibrate_any(args)


#: The options each mode uses; every other option given is refused naming the mode.
_ANALYTIC = ("kmp", "kmm", "rm", "rp", "law", "pore")
_DEM = ("kmp_ratio", "seed", "small", "window", "max_steps")
_FIT = ("params", "factors", "map_seeds", "verify_seeds", "workers", "table", "objective",
        "corrections", "recipe")


def _calibrate_any(args) -> int:
    if args.fit_table:
        refuse_inapplicable(args, "to --fit-table", _ANALYTIC + _DEM + ("param",))
        return _fit_table(args)
    if args.target_eps is not None:
        refuse_inapplicable(args, "to --target-eps (the cell's own kmm, radii and linear "
                            "law)", _ANALYTIC + _FIT)
    else:
        refuse_inapplicable(args, "to --target-force (the analytic calibration)",
                            _DEM + _FIT + ("tol", "plate_speed", "dt"))
    if (args.target_force is None) == (args.target_eps is None):
        raise ValueError("give exactly one of --target-force (analytic), --target-eps (DEM) "
                         "and --fit-table (DEM)")
    if args.tol is None:
        args.tol = 0.01
    if args.target_eps is not None:
        return _calibrate_eps(args)
    missing = [n for n in ("kmp", "kmm", "rm", "rp") if getattr(args, n) is None]
    if missing:
        raise ValueError("--target-force needs " + ", ".join(f"--{n}" for n in missing))
    from jaxseep import analytic
    from jaxseep.cli._analytic import params_from_args
    from jaxseep.calibrate import calibrate_max_seepage

    params = params_from_args(args)
    result = calibrate_max_seepage(params, args.target_force, args.param, args.law, pore=args.pore)
    if not result.converged:
        raise ValueError(f"the optimiser did not converge in {result.steps} steps (loss {result.loss:.3g})")
    value = result.values[args.param]
    fitted = analytic.Params(**{**params._asdict(), args.param: value})
    force = float(analytic.max_seepage(fitted, args.law, pore=args.pore).force)
    out = {
        "param": args.param,
        "value": value,
        "initial_value": getattr(args, args.param),
        "target_force": args.target_force,
        "force": force,
        "relative_error": force / args.target_force - 1.0,
        "kmp_ratio": (value if args.param == "kmp" else args.kmp) / (value if args.param == "kmm" else args.kmm),
        "steps": result.steps,
        "wall_time_s": result.wall_time_s,
    }
    if args.json:
        print_json(report("calibrate", args, out, converged=result.converged))
    else:
        print(f"{args.param} = {value:.10g} gives max Fseep = {force:.10g} "
              f"(target {args.target_force:.10g}, {result.steps} L-BFGS steps, {result.wall_time_s:.1f} s)")
    return 0


def _calibrate_eps(args) -> int:
    from jaxseep.calibrate import calibrate_eps_star
    from jaxseep.cell import CellConfig, load_cell

    if args.param not in ("kmp", "kmm"):
        raise ValueError(f"--target-eps calibrates kmp or kmm, not {args.param}")
    if not args.target_eps < 0.95:
        raise ValueError(f"--target-eps must lie in (0, 0.95), got {args.target_eps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    if args.window < 1:
        raise ValueError(f"--window must be a positive number of chunks, got {args.window}")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps must be a positive integer, got {args.max_steps}")
    config = CellConfig.small() if args.small else CellConfig()
    check_kmp_ratio(args.kmp_ratio, config)
    protocol = cell_protocol(config, plate_speed=args.plate_speed, dt=args.dt,
                             eps_max=min(0.95, args.target_eps + 0.25))
    init_message([args.seed], config)
    bar = make_progress(args)
    try:
        cell = load_cell(args.seed, config,
                         progress=lambda st, d, t: bar(f"seed {args.seed}: init {st}", d, t))
        ratio0 = 0.0762 if args.kmp_ratio is None else args.kmp_ratio  # the start

        def step(stage, done, total):
            if stage.startswith("step "):
                bar.line(stage)
                stage = f"optimiser ({args.param})"
            bar(stage, done, total)

        bar(f"optimiser ({args.param}): first proxy run compiling", 0, args.max_steps)
        r = calibrate_eps_star(args.target_eps, args.param, cell=cell, kmp_ratio=args.kmp_ratio,
                               window=args.window, tol=args.tol, max_steps=args.max_steps,
                               protocol=protocol, progress=step)
    finally:
        bar.close()
    out = dict(r.as_dict(), seed=args.seed, small=bool(args.small),
               units={"kmp": "nN/um^2", "kmm": "nN/um^2"}[args.param],
               plate_speed=args.plate_speed)
    if args.json:
        print_json(report("calibrate", args, out, units="cell",
                          in_force={"law": config.law, "kmp_ratio": ratio0,
                                    "dt": config.dt if args.dt is None else args.dt,
                                    "tol": 0.01 if args.tol is None else args.tol},
                          recipe=config.digest()))
        return 0
    exact = "none up to eps_max" if r.eps_star is None else f"{r.eps_star:.4f}"
    print(f"{r.param} = {r.value:.6g} nN/µm^2 (kmp/kmm = {r.kmp_ratio:.5g}): event-time proxy "
          f"ε = {r.eps_proxy:.4f}, exact ε* = {exact} (target {r.target_eps:.4f}); "
          f"{r.steps} optimizer steps, {r.evaluations} proxy runs, {r.wall_time_s:.1f} s")
    return 0


def _factors(text: str, names: tuple):
    """``--factors``: ``F,F,F`` for every parameter, or ``NAME=F,F,F;NAME=F,F,F`` (each its
    own), checked before any work."""
    def numbers(part):
        try:
            fs = [float(f) for f in part.split(",")]
        except ValueError:
            raise ValueError(f"--factors: comma-separated numbers, got {text!r}") from None
        if len(fs) < 3 or not all(0 < f < 1e3 for f in fs):  # NaN fails too
            raise ValueError(f"--factors: three or more positive factors per parameter, "
                             f"got {text!r}")
        return fs

    if "=" not in text:
        return numbers(text)
    out = {}
    for item in text.split(";"):
        name, _, part = item.partition("=")
        if name.strip() not in names:
            raise ValueError(f"--factors: {name.strip()!r} is not one of --params {names}")
        out[name.strip()] = numbers(part)
    if set(out) != set(names):
        raise ValueError(f"--factors: give factors for every one of --params {names}")
    return out


def _fit_table(args) -> int:
    from jaxseep.cli._common import check_output_file

    from jaxseep.cell import FIT_PARAMS as allowed

    names = tuple(n.strip() for n in args.params.split(",") if n.strip())
    if len(names) < 2 or len(set(names)) != len(names) or not set(names) <= set(allowed):
        raise ValueError(f"--params: two or more distinct names of {', '.join(allowed)}, "
                         f"got {args.params!r}")
    factors = _factors(args.factors, names)
    for opt, n in (("--map-seeds", args.map_seeds), ("--verify-seeds", args.verify_seeds)):
        if not 1 <= n <= 64:
            raise ValueError(f"{opt}: from 1 to 64 seeds, got {n}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: a positive integer, got {args.workers}")
    if not 0 <= args.corrections <= 10:
        raise ValueError(f"--corrections: from 0 to 10, got {args.corrections}")
    tol = 0.03 if args.tol is None else args.tol
    if args.small:
        raise ValueError("--fit-table fits a recipe's full cell (--recipe), not --small")
    if args.table:
        check_output_file(args.table, "--table")
    from jaxseep.cell import fit_table, recipe

    config = recipe(args.recipe).config  # the factors count from its packing's values
    cell_protocol(config, plate_speed=args.plate_speed, dt=args.dt)
    init_message(sorted(set(range(args.map_seeds)) | set(range(args.verify_seeds))), config)
    bar = make_progress(args)
    try:
        bar("fit-table runs (workers start and compile first)", 0, 1)
        r = fit_table(names, factors=factors, map_seeds=tuple(range(args.map_seeds)),
                      verify_seeds=tuple(range(args.verify_seeds)), config=config, tol=tol,
                      plate_speed=args.plate_speed, dt=args.dt, workers=args.workers,
                      table=args.table, objective=args.objective,
                      corrections=args.corrections,
                      progress=lambda d, t: bar("fit-table runs ", d, t))
    finally:
        bar.close()
    out = r.as_dict()
    if args.json:
        print_json(report("calibrate", args, out, units="cell", converged=r.within_tol,
                          in_force={"law": config.law, "tol": tol,
                                    "dt": config.dt if args.dt is None else args.dt},
                          recipe=config.digest(),
                          files=[args.table] if args.table else []))
        return 0
    fitted = ", ".join(f"{n} = {v:.4g}" for n, v in r.fitted.items())
    best_of = f", the best of {len(r.verified)} verified points" if len(r.verified) > 1 else ""
    print(f"fitted {fitted} (surrogate rms {r.surrogate_rms:.4f}{best_of}); exact ε* over "
          f"{len(r.verify_seeds)} seeds: rms {r.verify_rms:.4f}, largest deviation "
          f"{r.verify_max_dev:.4f} ({'within' if r.within_tol else 'NOT within'} ±{tol:g}), "
          f"means {'rise' if r.increasing else 'do not rise'} with kmp/kmm; "
          f"{r.plain_runs} compressions")
    for ratio, target, m in zip(r.ratios, r.targets, r.verify_means):
        print(f"  kmp/kmm = {ratio:.4g}: ε* mean {m:.4f}, paper {target:.2f}")
    return 0


def register(subparsers) -> None:
    from jaxseep.cli._analytic import add_params_arguments
    from jaxseep.cli._cell import RECIPE_NAMES

    p = subparsers.add_parser(
        "calibrate",
        help="find the parameter value that gives a target max seepage force or ε*",
        description="Gradient-based calibration (optax). --target-force: the value of --param "
        "for which max Fseep equals the target (L-BFGS on exact derivatives), the other "
        "parameters fixed; the value given for --param is the starting point. --target-eps: "
        "the kmp (or kmm) for which the default cell first seeps at that ε (Gauss-Newton steps "
        "on the event-time proxy, verified with the exact detector).",
    )
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--target-force", type=positive_float("target-force"), default=None,
                        help="the max seepage force to reach, in the units of the inputs")
    target.add_argument("--target-eps", type=positive_float("target-eps"), default=None,
                        help="DEM: the ε at which the default cell should first seep")
    target.add_argument("--fit-table", action="store_true",
                        help="DEM: fit --params to the paper's (kmp/kmm, ε*) table (seed means)")
    p.add_argument("--param", default="kmp", choices=("kmp", "kmm", "rm", "rp"),
                   help="the parameter to calibrate (default kmp; --target-eps: kmp or kmm)")
    add_params_arguments(p, required=False, json_flag=False)
    dem = p.add_argument_group("DEM (--target-eps)")
    dem.add_argument("--kmp-ratio", type=positive_float("kmp-ratio"), default=None,
                     help="starting kmp/kmm (default 0.0762)")
    dem.add_argument("--seed", type=int, default=0, help="packing seed (default 0)")
    dem.add_argument("--small", action="store_true", help="the reduced cell")
    dem.add_argument("--plate-speed", type=positive_float("plate-speed"), default=0.025,
                     help="plate speed [µm/s] (default 0.025)")
    dem.add_argument("--dt", type=positive_float("dt"), default=None, help="time step [s]")
    dem.add_argument("--window", type=int, default=2,
                     help="chunks (of 250 steps) differentiated before the event (default 2)")
    dem.add_argument("--tol", type=positive_float("tol"), default=None,
                     help="--target-eps: stop when the proxy is within this of the target "
                     "(default 0.01); --fit-table: the largest deviation of a seed mean from "
                     "the table that counts as reached (default 0.03)")
    dem.add_argument("--max-steps", type=int, default=10, help="optimizer steps (default 10)")
    fit = p.add_argument_group("DEM (--fit-table)")
    fit.add_argument("--params", default="k_cytoplasm,bond_rest", metavar="NAME,NAME[,...]",
                     help="the parameters to fit (two or more of k_cytoplasm, bond_rest, "
                     "k_membrane, drag; default k_cytoplasm,bond_rest)")
    fit.add_argument("--factors", default="k_cytoplasm=0.85,1,1.15;bond_rest=0.5,1,2",
                     metavar="F,F,F | NAME=F,F,F;NAME=F,F,F",
                     help="the grid: each parameter times these factors, one list for all or "
                     "one per parameter (default k_cytoplasm=0.85,1,1.15;bond_rest=0.5,1,2)")
    fit.add_argument("--map-seeds", type=int, default=2, metavar="N",
                     help="seeds 0..N-1 run at every grid point (default 2)")
    fit.add_argument("--verify-seeds", type=int, default=8, metavar="N",
                     help="seeds 0..N-1 run at the fitted values (default 8)")
    fit.add_argument("--recipe", default="default", choices=RECIPE_NAMES,
                     help="the recipe whose packings and compression terms are fitted (default "
                     "default); the factors count from its packing's values")
    fit.add_argument("--objective", choices=("rms", "max"), default="rms",
                     help="what the fit minimises: the rms of the seed means' deviations from "
                     "the table, or the largest (default rms)")
    fit.add_argument("--corrections", type=int, default=0, metavar="N",
                     help="re-minimise the surrogate N times, each corrected by the last "
                     "verification's residual and verified again (default 0)")
    fit.add_argument("--workers", type=int, default=None,
                     help="worker processes (default: the cores)")
    fit.add_argument("--table", default=None, metavar="FILE",
                     help="a partial table (JSON lines) of the runs: a rerun resumes from it")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_progress_options(p)
    p.set_defaults(func=_calibrate)
    remember_defaults(p)
