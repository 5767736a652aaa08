"""DEM cost against particle count: neighbour list vs all pairs.

A 2D packing of cytoplasm-type disks (radius 0.35 µm, hexagonal lattice jittered, slightly
overlapped) with linear contacts and global damping, velocity Verlet; steps per second after
compilation for about 1k, 4k and 16k particles on the neighbour-list path, and on the all-pairs
path where its N^2 memory allows (up to ~4k here). Writes ``results/dem_scaling.json``.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np


def packing(n_target: int, radius: float = 0.35, seed: int = 0):
    side = int(math.ceil(math.sqrt(n_target)))
    spacing = 1.9 * radius
    i, j = np.meshgrid(np.arange(side), np.arange(side))
    x = spacing * (i + 0.5 * (j % 2)).ravel()[:n_target]
    y = spacing * math.sqrt(3) / 2 * j.ravel()[:n_target]
    rng = np.random.default_rng(seed)
    return x + rng.normal(0, 0.02 * radius, x.shape), y + rng.normal(0, 0.02 * radius, y.shape), radius


def _steps_per_s(scene, params, state, n_steps, repeats):
    import jax

    from jaxseep import dem

    res = dem.run(scene, params, state, n_steps, chunk_steps=n_steps)  # compile + warm up
    jax.block_until_ready(res.state.pos)
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = dem.run(scene, params, res.state, n_steps, chunk_steps=n_steps)
        jax.block_until_ready(res.state.pos)
        best = max(best, n_steps / (time.perf_counter() - t0))
    return best


def run(quick: bool = False) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxseep import dem

    try:
        from benchmarks._common import log, machine, write_json
    except ImportError:  # run as a script
        from _common import log, machine, write_json

    sizes = (1024, 4096) if quick else (1024, 4096, 16384)
    all_pairs_max = 1024 if quick else 4096
    n_steps = 100 if quick else 300
    repeats = 2 if quick else 3
    rows = []
    for n in sizes:
        x, y, r = packing(n)
        state = dem.make_state((x, y), np.full(n, r), np.full(n, dem.CYTOPLASM))
        params = dem.Params(kmp=10.0, kmm=10.0, k_membrane=10.0, k_cytoplasm=1.0, drag=1e-3,
                            density=2e-3, dt=1.0)
        for path in ("neighbour list", "all pairs"):
            if path == "all pairs" and n > all_pairs_max:
                continue
            scene = dem.make_scene(state, law="linear", integrator="verlet", drag=True,
                                   neighbors="auto" if path == "neighbour list" else None)
            dt = 0.3 * float(dem.critical_dt(scene, params, state))
            sps = _steps_per_s(scene, params.replace(dt=dt), state, n_steps, repeats)
            rows.append({"n": n, "path": path, "steps_per_s": sps, "particle_steps_per_s": sps * n})
            log(f"dem_scaling: {n} particles, {path}: {sps:,.0f} steps/s ({sps * n:.3g} particle-steps/s)")
    out = {"rows": rows, "n_steps": n_steps, "repeats": repeats, "machine": machine()}
    write_json("dem_scaling", out, quick=quick)
    return out


if __name__ == "__main__":
    run(quick="--quick" in sys.argv)
