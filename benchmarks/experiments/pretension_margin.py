"""The margin proxy before and after: the ε where the margin first reaches 1 against the exact
ε* of the same run, over the paper's six ratios and the shipped seeds (issue 21, point 4).

Before: today's margin (each probe's push over ``analytic.max_seepage`` of the touching gap,
docs/theory.md §1). After: the push over ``analytic.max_seepage_pretensioned`` of its gap's
actual pre-tension (:class:`jaxseep.cell.GapMargin`, docs/theory.md §6). Both are the softmax
mean over the probes (temperature 0.02) and come from one run per (seed, ratio) of
:mod:`benchmarks.experiments.pretension_measure` (its rows are reused). A run whose margin never
reaches 1 before the seepage is listed under ``no_crossing`` and left out of the error.

``nice -n 10 python -m benchmarks.experiments.pretension_margin [--seeds 0 1 ...]`` writes
``results/pretension_margin.json`` (resumable).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from benchmarks.experiments.pretension_measure import NAME as MEASURE, grid

NAME = "pretension_margin"
RATIOS = (0.0445, 0.0593, 0.0667, 0.0711, 0.0741, 0.0762)


def table(rows):
    out = {}
    for which in ("touching", "pretension"):
        per_ratio, errs = [], []
        for ratio in RATIOS:
            rs = [r for r in rows if r["kmp_ratio"] == ratio and r.get("eps_star") is not None]
            pairs = [(r[f"eps_margin_{which}"], r["eps_star"]) for r in rs]
            e = [m - s for m, s in pairs if m is not None]
            errs += e
            per_ratio.append(dict(
                kmp_ratio=ratio, seeds=[r["seed"] for r in rs],
                eps_star=[s for _, s in pairs], eps_margin=[m for m, _ in pairs],
                eps_star_mean=_mean([s for _, s in pairs]),
                eps_margin_mean=_mean([m for m, _ in pairs if m is not None]),
                no_crossing=sum(m is None for m, _ in pairs),
                mean_abs_error=_mean(np.abs(e)) if e else None,
                mean_error=_mean(e) if e else None))
        means = [p["eps_margin_mean"] for p in per_ratio if p["eps_margin_mean"] is not None]
        out[which] = dict(per_ratio=per_ratio, mean_abs_error=_mean(np.abs(errs)) if errs else None,
                          mean_error=_mean(errs) if errs else None, n=len(errs),
                          trend_rises=bool(len(means) > 1 and means[-1] > means[0]))
    return out


def _mean(v):
    v = [float(x) for x in v]
    return float(np.mean(v)) if v and all(math.isfinite(x) for x in v) else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    a = ap.parse_args(argv)
    from benchmarks._common import write_json

    rows = grid(NAME, a.seeds, RATIOS, also=(MEASURE,), summary=_summary)
    write_json(NAME, _summary(rows))


def _summary(rows):
    rows = [r for r in rows if r["kmp_ratio"] in RATIOS]
    return dict(description=__doc__.split("\n\n")[0], target_mae=0.05, table=table(rows),
                rows=rows)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        raise SystemExit(130)
