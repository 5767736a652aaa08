"""The predictor's inverse against the kmp/kmm of its one relaxation (docs/theory.md §7): the
kmp for ε* = 0.5 on seed 0 from rest states relaxed at several ratios, against the calibrated
value of ``results/proxies_calibrate_default.json`` (``jaxseep calibrate --target-eps 0.5``).
Whether relaxing nearer the answer helps the design answer.

    python -m benchmarks.experiments.predict_rest_ratio [--ratios 0.0762,0.0593,0.0588]

Writes ``results/predict_rest_ratio.json``.
"""

from __future__ import annotations

import argparse
import json


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratios", default="0.0762,0.0593,0.0588")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import RESULTS, write_json
    from jaxseep.cell import CellConfig, load_cell
    from jaxseep.cell.predict import kmp_for_eps_star, rest_state

    calibrated = json.loads((RESULTS / "proxies_calibrate_default.json").read_text())
    kmp_cal = float(calibrated["value"])
    cell = load_cell(a.seed, CellConfig())
    rows = []
    for ratio in (float(r) for r in a.ratios.split(",")):
        rest = rest_state(cell, ratio, cache=False)
        kmp, eps, ok = kmp_for_eps_star(rest, 0.5)
        rows.append({"rest_ratio": ratio, "kmp": float(kmp), "eps_star_there": float(eps),
                     "reached": bool(ok), "relative_to_calibrate": float(kmp) / kmp_cal - 1})
        print(json.dumps(rows[-1]), flush=True)
    write_json("predict_rest_ratio", {"seed": a.seed, "target_eps": 0.5,
                                      "calibrate_kmp": kmp_cal, "rows": rows})


if __name__ == "__main__":
    main()
