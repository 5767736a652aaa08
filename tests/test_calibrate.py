"""Calibration through optax: hits analytic targets exactly; refuses unreachable ones."""

import json
import subprocess
import sys

import jax.numpy as jnp
import optax
import pytest

from jaxseep import analytic
from jaxseep.calibrate import calibrate_max_seepage, fit
from jaxseep.cli import main

P = analytic.Params(1e5, 1e5, 1e-6, 1e-6)


@pytest.mark.parametrize(("param", "target"), [("kmp", 5e-8), ("rp", 1e-7)])
def test_calibrated_parameter_reaches_the_target_force(param, target):
    r = calibrate_max_seepage(P, target, param, "hertz")
    assert r.converged and r.steps < 30
    q = analytic.Params(**{**P._asdict(), **r.values})
    assert abs(float(analytic.max_seepage(q, "hertz").force) / target - 1) < 1e-10


def test_targets_beyond_the_limit_case_are_refused():
    bound = float(analytic.max_seepage_rigid_contact(P).force)
    with pytest.raises(ValueError, match="^target_force: .* out of reach by changing kmp"):
        calibrate_max_seepage(P, 1.01 * bound, "kmp")
    with pytest.raises(ValueError, match="^param: "):
        calibrate_max_seepage(P, 1e-8, "mass")
    with pytest.raises(ValueError, match="^target_force: must be positive"):
        calibrate_max_seepage(P, -1.0)


def test_any_optax_optimiser_runs_the_same_loop():
    target = 5e-8
    loss = lambda v: (jnp.log(analytic.max_seepage(analytic.Params(v["kmp"], 1e5, 1e-6, 1e-6)).force) - jnp.log(target)) ** 2
    r = fit(loss, {"kmp": 1e5}, optimizer=optax.adam(0.2), max_steps=400, loss_tol=1e-20)
    assert r.converged
    lbfgs = fit(loss, {"kmp": 1e5})
    assert abs(r.values["kmp"] / lbfgs.values["kmp"] - 1) < 1e-8
    # the linear law inverts in closed form: c/(1+c) = F/F_rigid_contact
    frac = target / float(analytic.max_seepage_rigid_contact(P).force)
    c = frac / (1 - frac)
    assert abs(lbfgs.values["kmp"] / (c * 1e5 * 2) - 1) < 1e-10  # c = (kmp/kmm) Rp/(Rm+Rp)


def test_calibrate_cli(capsys):
    assert main(["calibrate", "--target-force", "5e-8", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["param"] == "kmp" and abs(out["relative_error"]) < 1e-10
    assert abs(out["kmp_ratio"] - out["value"] / 1e5) < 1e-12
    proc = subprocess.run([sys.executable, "-m", "jaxseep", "calibrate", "--target-force", "1", "--kmp", "1e5", "--kmm", "1e5",
                           "--rm", "1e-6", "--rp", "1e-6"], capture_output=True, text=True)
    assert proc.returncode == 2 and "out of reach" in proc.stderr and "Traceback" not in proc.stderr
