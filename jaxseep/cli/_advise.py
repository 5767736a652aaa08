"""``jaxseep advise``: which design change raises the maximum seepage force most (the paper's
claims C1–C6 of docs/theory.md, made quantitative by :func:`jaxseep.analytic.advise`)."""

from __future__ import annotations

import math

from jaxseep.cli._common import positive_float, print_json, report

LEVERS = ("kmp", "kmm", "rm", "rp")


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _factor(gain: float) -> str:
    return f"{gain:.6g}x" if gain < 1.01 else f"{gain:.4g}x"


_LIMIT_NAMES = {"kmp": "the rigid-contact limit kmp -> inf, (14)",
                "kmm": "the rigid-membrane limit kmm -> inf, (12)"}


def _lever_line(name, advice, step, rp):
    e = float(getattr(advice.elasticity, name))
    d = float(getattr(advice.direction, name))
    verb = "raising" if d > 0 else "lowering"
    change = 100.0 * (float(getattr(advice.step_gain, name)) - 1.0)
    gain = float(getattr(advice.max_gain, name))
    effect = "raises" if change >= 0 else "lowers"  # a step can overshoot the optimal rm
    line = (f"{verb} {name} by {100 * step:g}% {effect} max Fseep by {abs(change):.3g}% "
            f"(elasticity {e:+.3f})\n       ")
    if name in _LIMIT_NAMES:
        line += f"{verb} {name} can at most raise it {_factor(gain)} ({_LIMIT_NAMES[name]})"
    elif name == "rm" and not math.isfinite(gain):
        line += (f"no optimum in rm/rp from 1e-4 to 1e4 x max(1, kmp/kmm): max Fseep keeps "
                 f"growing as rm {'grows' if d > 0 else 'shrinks'}")
    elif name == "rm":
        best = float(advice.best_rm)
        line += (f"the best rm is {best:.4g} (rm/rp = {best / rp:.3g}), {_factor(gain)} today's "
                 f"force; past it a larger rm lowers max Fseep (claims C2/C6 turn there)")
    else:
        line += ("no bound: max Fseep keeps growing with rp (C1, ~ rp for large rp); "
                 "rp is the cytoplasm particle size, which sets the cell's particle density")
    return line


PRETENSION_LEVERS = ("kmp", "kmm", "rm", "rp", "rest_length", "tension")


def _advise_pretensioned(args, step) -> int:
    """The open, pre-tensioned gap (docs/theory.md §6): elasticities of the maximum with
    respect to the six parameters at fixed tension, and the effect of a ``step`` change."""
    import jax
    import jax.numpy as jnp

    from jaxseep import analytic

    if getattr(args, "pore", 2) != 2:
        raise ValueError("--rest-length: the pre-tensioned gap is the 2D pair (--pore 2)")
    rest = 2.0 * args.rm if args.rest_length is None else args.rest_length
    p = analytic.PretensionParams(args.kmp, args.kmm, args.rm, args.rp, rest_length=rest,
                                  tension=args.tension)
    try:
        analytic.check_pretension_params(p)
    except ValueError as err:
        raise ValueError(f"--{str(err).split(':')[0].replace('_', '-')}:"
                         f"{str(err).split(':', 1)[1]}") from None
    m = analytic.max_seepage_pretensioned(p, args.law)
    force = float(m.force)
    if bool(m.passes):
        raise ValueError(f"--rest-length: the gap's free half-opening "
                         f"{float(m.half_opening):.4g} is at least rp: the probe passes "
                         "untouched (max Fseep = 0), eq. (27): close the gap")
    if not (math.isfinite(force) and force > 0):
        raise ValueError("the solver did not converge for these parameters")
    p = analytic.PretensionParams(*(jnp.asarray(float(v)) for v in p))
    grad = jax.grad(lambda q: jnp.log(analytic.max_seepage_pretensioned(q, args.law).force))(p)
    elasticity = {n: float(getattr(grad, n)) * float(getattr(p, n)) for n in PRETENSION_LEVERS}
    gains = {}
    for n in PRETENSION_LEVERS:
        v = float(getattr(p, n))
        d = 1.0 if elasticity[n] >= 0 else -1.0
        q = p._replace(**{n: v * (1.0 + d * step)})
        try:
            analytic.check_pretension_params(q)
            gains[n] = float(analytic.max_seepage_pretensioned(q, args.law).force) / force
        except ValueError:  # the step closes the gap past touching: out of the model
            gains[n] = None
    ranking = sorted(PRETENSION_LEVERS, key=lambda n: -(gains[n] or 0.0))
    if args.json:
        print_json(report("advise", args, {
            "law": args.law, "force": force, "half_opening": float(m.half_opening),
            "step_percent": args.step, "elasticity": elasticity, "step_gain": gains,
            "ranking": ranking}, converged=True))
        return 0
    print(f"max Fseep = {force:.4g} through the pre-tensioned gap ({args.law} contact law, "
          f"rest length {rest:.4g}, tension {args.tension:.4g}, free half-opening "
          f"{float(m.half_opening):.4g}; docs/theory.md §6; units of the inputs)")
    print(f"levers, most effective per percent first ({args.step:g}% change of one at a time, "
          "the others held, the tension included):")
    for i, n in enumerate(ranking, 1):
        verb = "raising" if elasticity[n] >= 0 else "lowering"
        if gains[n] is None:
            effect = "would close the gap past touching (outside the model)"
        else:
            effect = f"raises max Fseep by {100.0 * (gains[n] - 1.0):.3g}%"
        print(f"  {i}. {verb} {n} by {args.step:g}% {effect} (elasticity {elasticity[n]:+.3f})")
    return 0


def _advise(args) -> int:
    from jaxseep import analytic
    from jaxseep.cli._analytic import params_from_args

    if getattr(args, "cell", None) is not None or getattr(args, "target_eps", None) is not None:
        from jaxseep.cli._advise_cell import advise_cell

        return advise_cell(args, LEVERS, _lever_line)
    if getattr(args, "no_cache", False):
        raise ValueError("--no-cache: with --cell SEED only (the rest state of a cell)")
    for name in ("kmp", "kmm", "rm", "rp"):
        if getattr(args, name) is None:
            raise ValueError(f"--{name}: required (or give --cell SEED --target-eps E)")
    step = args.step / 100.0
    if not 0 < step < 1:
        raise ValueError(f"--step: must be a percentage between 0 and 100, got {args.step:g}")
    if args.rest_length is not None or args.tension != 0.0:
        return _advise_pretensioned(args, step)
    params = params_from_args(args)
    pore = getattr(args, "pore", 2)
    advice = analytic.advise(params, args.law, step, pore=pore)
    if not math.isfinite(float(advice.force)):
        raise ValueError("the solver did not converge for these parameters")
    if float(advice.force) == 0.0:
        raise ValueError("the probe is smaller than the pore and passes without touching "
                         "(max Fseep = 0): there is no force to raise")
    ranking = sorted(LEVERS, key=lambda n: -float(getattr(advice.step_gain, n)))
    if args.json:
        print_json(report("advise", args, {
            "law": args.law,
            "pore": pore,
            "force": float(advice.force),
            "step_percent": args.step,
            "elasticity": {n: float(getattr(advice.elasticity, n)) for n in LEVERS},
            "direction": {n: int(getattr(advice.direction, n)) for n in LEVERS},
            "step_gain": {n: float(getattr(advice.step_gain, n)) for n in LEVERS},
            "max_gain": {n: _finite_or_none(getattr(advice.max_gain, n)) for n in LEVERS},
            "best_rm": _finite_or_none(advice.best_rm),
            "ranking": ranking,
        }, converged=True))
        return 0
    where = "" if pore == 2 else f", pore of {pore} membrane particles"
    print(f"max Fseep = {float(advice.force):.4g} ({args.law} contact law{where}, "
          "units of the inputs)")
    print(f"levers, most effective per percent first ({args.step:g}% change of one at a time):")
    for i, name in enumerate(ranking, 1):
        print(f"  {i}. {_lever_line(name, advice, step, args.rp)}")
    print(f"  scaling kmp and kmm together by {args.step:g}% raises max Fseep by exactly "
          f"{args.step:g}% (C5), without bound")
    return 0


def register(subparsers) -> None:
    from jaxseep.cli._analytic import add_params_arguments

    a = subparsers.add_parser(
        "advise",
        help="which design change raises the maximum seepage force most",
        description="Design advisor (the paper's claims C1-C6 of docs/theory.md made quantitative): "
        "the elasticity of max Fseep with respect to kmp, kmm, rm, rp, the effect of a --step "
        "percent change of each, and how far "
        "each lever can raise max Fseep before its limit case (or the optimal radius) caps it.",
    )
    add_params_arguments(a, required=False)
    a.add_argument("--step", type=positive_float("step"), default=10.0,
                   help="size of the change of each lever, in percent (default 10)")
    a.add_argument("--rest-length", type=positive_float("rest-length"), default=None,
                   help="rest length L0 of the spring between the two membrane particles "
                   "[length] (default 2 rm, the paper's): the open, pre-tensioned gap of "
                   "docs/theory.md section 6")
    a.add_argument("--tension", type=float, default=0.0,
                   help="outward pull T0 of the rest of the ring on each membrane particle "
                   "[force] (default 0); with --rest-length it sets the free half-opening "
                   "L0/2 + T0/(kmm rm) - rm")
    a.add_argument("--cell", type=int, default=None, metavar="SEED",
                   help="the default 2D cell of this seed: ε* predicted from one relaxation at "
                   "rest (no compression; docs/theory.md section 7) with --target-eps")
    a.add_argument("--target-eps", type=float, default=None, metavar="E",
                   help="with --cell: the kmp (and kmm, rm) whose predicted ε* is E")
    a.add_argument("--rest-ratio", type=positive_float("rest-ratio"), default=0.0762,
                   help="with --cell: kmp/kmm of the one relaxation (default 0.0762)")
    a.add_argument("--no-cache", action="store_true",
                   help="with --cell: relax the cell again (read and write no stored rest "
                   "state; the shipped seeds' rests at 0.0762 are otherwise read)")
    a.set_defaults(func=_advise)
