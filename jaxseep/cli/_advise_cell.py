"""``jaxseep advise --cell SEED --target-eps E``: the design answer for one cell without a
compression: ε* predicted from one relaxation at rest (:mod:`jaxseep.cell.predict`,
docs/theory.md §7) over the paper's ratios, the kmp (and kmm, rm) whose predicted ε* is ``E``,
the elasticities of ε* from the predictor's gradient, and the lever ranking of
:func:`jaxseep.analytic.advise` for the gap that fails first."""

from __future__ import annotations

import math

from jaxseep.cli._common import print_json, report

#: The levers of ε* reported (the predictor's design parameters).
EPS_LEVERS = ("kmp", "kmm", "rm", "rp", "rest_length")


def _check(args):
    if args.cell is None:
        raise ValueError("--cell: --target-eps needs --cell SEED (the cell whose ε* is "
                         "predicted)")
    if args.cell < 0:
        raise ValueError(f"--cell: a seed is a non-negative integer, got {args.cell}")
    if args.target_eps is None:
        raise ValueError("--target-eps: required with --cell (the ε* to design for)")
    if not (math.isfinite(args.target_eps) and 0.0 < args.target_eps < 1.0):
        raise ValueError(f"--target-eps: must lie strictly between 0 and 1, got "
                         f"{args.target_eps:g}")
    for name in ("kmp", "kmm", "rm", "rp", "rest_length"):
        if getattr(args, name, None) is not None:
            raise ValueError(f"--{name.replace('_', '-')}: not used with --cell (the cell's "
                             "own parameters are read from its rest state)")
    if getattr(args, "tension", 0.0) != 0.0:
        raise ValueError("--tension: not used with --cell (each gap's own pre-tension is read)")
    if getattr(args, "pore", 2) != 2:
        raise ValueError("--pore: the cell predictor is for the 2D cell's gaps (--pore 2)")
    step = args.step / 100.0
    if not 0 < step < 1:
        raise ValueError(f"--step: must be a percentage between 0 and 100, got {args.step:g}")
    return step


def advise_cell(args, levers, lever_line) -> int:
    """The ``--cell`` mode; ``levers`` and ``lever_line`` are ``jaxseep advise``'s (the gap's
    ranking is printed as the analytic mode prints it)."""
    step = _check(args)
    import jax
    import jax.numpy as jnp

    from jaxseep import analytic
    from jaxseep.cell import PAPER_TABLE, CellConfig, load_cell
    from jaxseep.cell.predict import kmp_for_eps_star, predict, predict_eps_star, rest_state
    LEVERS, _lever_line = levers, lever_line  # noqa: N806

    config = CellConfig()
    cell = load_cell(args.cell, config)
    rest = rest_state(cell, args.rest_ratio, cache=not args.no_cache)
    design = rest.design()
    kmm = design["kmm"]
    ratios = sorted(float(r) for r in PAPER_TABLE)
    paper = [float(PAPER_TABLE[r]) for r in sorted(PAPER_TABLE)]
    curve = [predict_eps_star(rest, r) for r in ratios]  # one compiled program for all calls
    target = float(args.target_eps)
    values, reached = {}, {}
    for lever in ("kmp", "kmm", "rm"):
        fixed = {} if lever == "kmp" else {"kmp": design["kmp"]}
        v, _, ok = kmp_for_eps_star(rest, target, lever=lever, **fixed)
        values[lever], reached[lever] = float(v), bool(ok)
    kmp = values["kmp"]
    at = predict(rest, kmp=kmp)
    theta = {n: jnp.asarray(design[n]) for n in EPS_LEVERS}
    theta["kmp"] = jnp.asarray(kmp)
    grad = jax.grad(lambda t: predict_eps_star(rest, **t))(theta)
    eps_elasticity = {n: float(grad[n]) * float(theta[n]) for n in EPS_LEVERS}
    probe = int(at.probe)
    gap = dict(kmp=kmp, kmm=kmm, rm=float(rest.rm[probe]), rp=float(rest.rp[probe]))
    advice = analytic.advise(analytic.Params(**gap), config.law, step)
    ranking = sorted(LEVERS, key=lambda n: -float(getattr(advice.step_gain, n)))
    converged = bool(at.converged) and reached["kmp"]
    if args.json:
        print_json(report("advise", args, {
            "law": config.law, "seed": args.cell, "rest_ratio": args.rest_ratio,
            "target_eps": target, "kmp": kmp, "kmp_ratio": kmp / kmm,
            "eps_star_predicted_at_kmp": float(at.eps_star), "lever_values": values,
            "lever_reached": reached,
            "eps_curve": {"ratios": ratios, "eps_star_predicted": [float(e) for e in curve],
                          "eps_star_paper": paper},
            "eps_star_elasticity": eps_elasticity, "critical_probe": probe,
            "gap": gap, "gap_advice": {
                "force": float(advice.force),
                "elasticity": {n: float(getattr(advice.elasticity, n)) for n in LEVERS},
                "step_gain": {n: float(getattr(advice.step_gain, n)) for n in LEVERS},
                "ranking": ranking},
            "step_percent": args.step}, converged=converged, units="cell",
            recipe=config.digest()))
        return 0
    print(f"seed {args.cell}: ε* predicted from one relaxation at rest (kmp/kmm = "
          f"{args.rest_ratio:g}, no compression; docs/theory.md §7)")
    print("  kmp/kmm    " + " ".join(f"{r:7.4f}" for r in ratios))
    print("  predicted  " + " ".join(f"{float(e):7.3f}" for e in curve))
    print("  paper      " + " ".join(f"{e:7.3f}" for e in paper))
    note = "" if reached["kmp"] else " (not reached within x8 of the rest's kmp)"
    print(f"for ε* = {target:g}: kmp >= {kmp:.4g} nN/µm^2 (kmp/kmm = {kmp / kmm:.4g}){note}; "
          f"predicted ε* there {float(at.eps_star):.3f}")
    for lever, unit in (("kmm", "nN/µm^2"), ("rm", "µm")):
        note = "" if reached[lever] else " (not reached within x8 of the rest's value)"
        print(f"  or, at the rest's kmp = {design['kmp']:.4g}: {lever} >= {values[lever]:.4g} "
              f"{unit}{note}")
    print("ε* elasticities there (dε*/d ln x, the predictor's gradient):")
    print("  " + ", ".join(f"{n} {eps_elasticity[n]:+.3f}" for n in EPS_LEVERS))
    print(f"levers of the first gap's max Fseep (probe {probe}; analytic.advise: the touching "
          f"gap of §1, {args.step:g}% change of one at a time; the gap's pre-tension, which "
          "makes kmm a lever, is in the ε* elasticities above):")
    for i, name in enumerate(ranking, 1):
        print(f"  {i}. {_lever_line(name, advice, step, gap['rp'])}")
    return 0
