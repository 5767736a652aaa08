"""DEM ensembles through the proxies: seeds x kmp ratios in one jitted, vmapped call
(:func:`jaxseep.sweep.sweep_cell`) against the same cells one after another
(:func:`jaxseep.cell.run_proxies`), and the same ensemble sharded over 4 forced CPU devices
(``XLA_FLAGS=--xla_force_host_platform_device_count=4``, a subprocess).

Throughput in cell-steps per second (engine steps of one cell, relaxation included), best of
``reps`` after a compiling run, interleaved. Reduced cell, plate at 0.25 µm/s. Writes
``results/proxies_ensemble.json``; ``--quick``: 2 seeds x 1 ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

_SHARDED = """
import json, time, jax
jax.config.update("jax_enable_x64", True)
from jaxseep import cell as jc
from jaxseep.cell import CellConfig
from jaxseep.sweep import sweep_cell
args = ({seeds}, {ratios})
kw = dict(config=CellConfig.small(), **{kw})
sweep_cell(*args, **kw)
best = 1e9
for _ in range({reps}):
    t0 = time.perf_counter(); r = sweep_cell(*args, **kw); best = min(best, time.perf_counter() - t0)
print(json.dumps({{"seconds": best, "devices": r.devices, "steps": int(r["steps"].sum()),
                  "eps_star": r["eps_star"].tolist()}}))
"""


def run(quick: bool = False, reps: int = 2) -> dict:
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from benchmarks._common import write_json
    from jaxseep.cell import CellConfig, load_cell
    from jaxseep import cell as P
    from jaxseep.sweep import sweep_cell

    seeds = [0, 1] if quick else [0, 1, 2, 3]
    ratios = [0.0762] if quick else [0.0593, 0.0762]
    kw = dict(plate_speed=0.25, eps_max=0.7)
    config = CellConfig.small()
    cells = {s: load_cell(s, config) for s in seeds}
    setups = [P.proxy_setup(cells[s], r, **kw) for s in seeds for r in ratios]

    def sequential():
        return [P.run_proxies(s) for s in setups]

    def ensemble():
        return sweep_cell(seeds, ratios, config=config, **kw)

    seq, ens = sequential(), ensemble()  # compile
    t = {"sequential": [], "ensemble": []}
    for _ in range(reps):
        t0 = time.perf_counter(); seq = sequential(); t["sequential"].append(time.perf_counter() - t0)
        t0 = time.perf_counter(); ens = ensemble(); t["ensemble"].append(time.perf_counter() - t0)
    steps_seq = sum((s.n_relax + int(r.intervals)) * s.check_every for s, r in zip(setups, seq))
    steps_ens = int(ens["steps"].sum())
    eps_seq = np.array([float(r.eps_exact) for r in seq]).reshape(len(seeds), len(ratios))
    out = {"cell": "CellConfig.small()", "seeds": seeds, "kmp_ratios": ratios, "protocol": kw,
           "seconds": {k: min(v) for k, v in t.items()},
           "cell_steps": {"sequential": steps_seq, "ensemble": steps_ens},
           "same_eps_star": bool(np.allclose(eps_seq, ens["eps_star"], rtol=1e-9,
                                             equal_nan=True))}
    out["cell_steps_per_s"] = {k: out["cell_steps"][k] / out["seconds"][k] for k in t}
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    code = _SHARDED.format(seeds=seeds, ratios=ratios, kw=kw, reps=reps)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=1200)
    if proc.returncode == 0:
        sh = json.loads(proc.stdout.strip().splitlines()[-1])
        out["sharded_4_cpu_devices"] = dict(sh, cell_steps_per_s=sh["steps"] / sh["seconds"],
                                            same_eps_star=bool(np.allclose(
                                                sh["eps_star"], ens["eps_star"], rtol=1e-9,
                                                equal_nan=True)))
    else:
        out["sharded_4_cpu_devices"] = {"error": proc.stderr[-1000:]}
    write_json("proxies_ensemble", out, quick=quick)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    r = run(a.quick)
    print(json.dumps({k: r[k] for k in ("seconds", "cell_steps_per_s", "same_eps_star")}, indent=1))
    print(json.dumps(r["sharded_4_cpu_devices"], indent=1)[:800])
