"""The open, pre-tensioned gap simulated: the three-particle DEM scene with the spring's rest
length ``L0 > 2 Rm`` against ``analytic.max_seepage_pretensioned`` (docs/theory.md §6).

Both laws, ``kmp/kmm`` = 0.05, 1 and 20, two free half-spacings ``X0 = L0/2`` = 1.08 Rm (the
shipped cell's gaps at rest) and 1.3 Rm; the cell's radii (Rm 0.15, Rp 0.35 µm), kmm = 100
nN/µm². The DEM measures the largest held constant push by the quasi-static staircase and
multisection of :func:`jaxseep.dem.three_particle_seepage` (bracket ``rtol`` 1e-3), without the
analytic solution. Target: within 1%.

``nice -n 10 python -m benchmarks.experiments.pretension_dem_check`` writes
``results/pretension_dem_check.json``; rows already there are kept (resumable).
"""

from __future__ import annotations

import json

RM, RP, KMM = 0.15, 0.35, 100.0
RATIOS = (0.05, 1.0, 20.0)
HALF_SPACINGS = (1.08, 1.3)  # X0/Rm
LAWS = ("linear", "hertz")
NAME = "pretension_dem_check"


def main():
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import RESULTS, log, write_json
    from jaxseep import analytic, dem

    path = RESULTS / f"{NAME}.json"
    rows = json.loads(path.read_text())["rows"] if path.exists() else []
    done = {(r["law"], r["kmp_ratio"], r["x0_over_rm"]) for r in rows}
    for law in LAWS:
        for ratio in RATIOS:
            for x0 in HALF_SPACINGS:
                if (law, ratio, x0) in done:
                    continue
                l0 = 2.0 * x0 * RM
                kmp = ratio * KMM
                m = dem.three_particle_seepage(kmp, KMM, RM, RP, law, rest_length=l0)
                exact = analytic.max_seepage_pretensioned(
                    analytic.PretensionParams(kmp, KMM, RM, RP, rest_length=l0), law)
                touching = analytic.max_seepage(analytic.Params(kmp, KMM, RM, RP), law)
                row = dict(law=law, kmp_ratio=ratio, x0_over_rm=x0, rest_length_um=l0,
                           dem_force_nN=m.force, dem_held_nN=m.force_held,
                           dem_seeped_nN=m.force_seeped, analytic_nN=float(exact.force),
                           touching_gap_nN=float(touching.force),
                           rel_error=m.force / float(exact.force) - 1.0,
                           held_le_exact=m.force_held <= float(exact.force) * (1 + 1e-12),
                           seeped_ge_exact=m.force_seeped >= float(exact.force) * (1 - 1e-12),
                           dem_y_um=m.y, analytic_y_um=float(exact.y), steps=m.steps,
                           holds=m.holds, wall_time_s=m.wall_time_s)
                rows.append(row)
                log(json.dumps({k: row[k] for k in ("law", "kmp_ratio", "x0_over_rm",
                                                    "dem_force_nN", "analytic_nN",
                                                    "rel_error")}))
                write_json(NAME, _summary(rows))
    write_json(NAME, _summary(rows))


def _summary(rows):
    worst = max((abs(r["rel_error"]) for r in rows), default=float("nan"))
    return dict(description=__doc__.split("\n\n")[0], target_rel_error=0.01,
                max_abs_rel_error=worst, all_within_target=bool(worst < 0.01),
                n=len(rows), rows=rows)


if __name__ == "__main__":
    main()
