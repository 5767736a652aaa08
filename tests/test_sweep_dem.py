"""DEM ensembles in jaxseep.sweep: seeds x ratios in one vmapped call, sharded."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEEDS, RATIOS = (0, 1), (0.0593, 0.0762)
KW = dict(plate_speed=0.25, eps_max=0.7)

SCRIPT = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
from jaxseep.cell import CellConfig
from jaxseep.sweep import sweep_cell
r = sweep_cell({seeds}, {ratios}, config=CellConfig.small(), **{kw})
print(json.dumps({{"devices": r.devices, "n_jax": len(jax.devices()),
                  "eps_star": r["eps_star"].tolist(), "eps_proxy": r["eps_proxy"].tolist()}}))
"""


@pytest.fixture(scope="module")
def unsharded():
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import sweep_cell

    return sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), **KW)


@pytest.mark.slow  # a long module: scheduled among the first (tests/conftest.py)
def test_ensemble_matches_one_run_at_a_time(unsharded):
    from jaxseep.cell import CellConfig, load_cell
    from jaxseep import cell as P

    r = unsharded
    assert r["eps_star"].shape == (2, 2) and list(r.axes) == ["seed", "kmp_ratio"]
    for i, s in enumerate(SEEDS):
        cell = load_cell(s, CellConfig.small())
        for j, ratio in enumerate(RATIOS):
            one = P.run_proxies(P.proxy_setup(cell, ratio, **KW))
            np.testing.assert_allclose(r["eps_star"][i, j], float(one.eps_exact), rtol=1e-9)
            np.testing.assert_allclose(r["eps_proxy"][i, j], float(one.eps_event), rtol=1e-7)
    assert np.all(r["eps_star"][:, 1] > r["eps_star"][:, 0])  # ε* grows with kmp/kmm
    assert np.all(r["steps"] > 0)


def test_sharded_over_four_cpu_devices_gives_the_same_numbers(unsharded):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    code = SCRIPT.format(seeds=list(SEEDS), ratios=list(RATIOS), kw=KW)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["devices"] == 4 and out["n_jax"] == 4
    np.testing.assert_allclose(out["eps_star"], unsharded["eps_star"], rtol=1e-9)
    np.testing.assert_allclose(out["eps_proxy"], unsharded["eps_proxy"], rtol=1e-7)
