"""``jaxseep calibrate``: the parameter value that gives a target (optax, exact gradients)."""

from __future__ import annotations

from jaxseep.cli import positive_float, print_json


def _calibrate(args) -> int:
    from jaxseep import analytic
    from jaxseep.analytic._cli import params_from_args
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
        print_json(out)
    else:
        print(f"{args.param} = {value:.10g} gives max Fseep = {force:.10g} "
              f"(target {args.target_force:.10g}, {result.steps} L-BFGS steps, {result.wall_time_s:.1f} s)")
    return 0


def register(subparsers) -> None:
    from jaxseep.analytic._cli import add_params_arguments

    p = subparsers.add_parser(
        "calibrate",
        help="find the parameter value that gives a target max seepage force",
        description="Gradient-based calibration (optax L-BFGS on exact derivatives): the value "
        "of --param for which max Fseep equals --target-force, the other parameters fixed. The "
        "value given for --param is the starting point.",
    )
    p.add_argument("--target-force", type=positive_float("target-force"), required=True,
                   help="the max seepage force to reach, in the units of the inputs")
    p.add_argument("--param", default="kmp", choices=("kmp", "kmm", "rm", "rp"),
                   help="the parameter to calibrate (default kmp)")
    add_params_arguments(p)
    p.set_defaults(func=_calibrate)
