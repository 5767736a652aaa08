"""Fit of an unstated DEM parameter to a (kmp/kmm, ε*) table: reduced cell, fast plate,
one seed, two ratios, one optimiser step."""

import dataclasses
import math

import jax
import numpy as np
import pytest

from jaxseep.calibrate import TableFit, fit_eps_table
from jaxseep.cell import CellConfig, compress, load_cell
from jaxseep import cell as P

jax.config.update("jax_enable_x64", True)

KW = dict(plate_speed=0.25, eps_max=0.7)
RATIOS = [0.0593, 0.0762]
# the start (k_cytoplasm = 0.245) seeps at about 0.31 and 0.47 here: these targets need a
# softer cytoplasm
TARGETS = [0.40, 0.55]


@pytest.fixture(scope="module")
def table_fit():
    return fit_eps_table("k_cytoplasm", ratios=RATIOS, targets=TARGETS, seeds=[0],
                         config=CellConfig.small(), max_steps=1, **KW)


def test_fit_moves_towards_the_table(table_fit):
    r = table_fit
    assert isinstance(r, TableFit) and r.param == "k_cytoplasm" and r.start == 0.245
    assert r.steps == 1 and r.evaluations == 2 and len(r.history) == 1
    # the loss of the first step is the mean square of the start's proxies
    start = np.asarray(r.eps_proxy_start, float)
    assert r.history[0] == pytest.approx(np.mean((start - TARGETS) ** 2), rel=1e-12)
    assert r.rms_proxy_start == pytest.approx(math.sqrt(r.history[0]), rel=1e-12)
    # one Gauss-Newton step: a softer cytoplasm, the proxy closer to the targets
    assert r.value < r.start
    assert r.rms_proxy < r.rms_proxy_start
    assert r.rms_exact is not None and r.rms_exact < r.rms_exact_start


def test_exact_eps_star_is_compress_at_the_fitted_value(table_fit):
    r = table_fit
    cell = load_cell(0, CellConfig.small())
    fitted = dataclasses.replace(cell, config=cell.config.replace(k_cytoplasm=r.value))
    ref = compress(fitted, RATIOS[1], **KW)
    assert r.status[0][1] == ref.status == "seeped"
    assert r.eps_star[0][1] == ref.eps_star
    # and the proxy lies within about one check interval below it
    setup = P.proxy_setup(cell, RATIOS[1], **KW)
    assert -1e-9 <= r.eps_star[0][1] - r.eps_proxy[0][1] <= 2 * setup.eps_per_interval


@pytest.mark.slow  # one more compile (the plain windowed run)
def test_window_derivative_in_k_cytoplasm_matches_finite_differences():
    cell = load_cell(0, CellConfig.small())
    setup = P.proxy_setup(cell, 0.0762, **KW)
    pt = {"k_cytoplasm": 0.245}
    g = P.eps_proxy_grad(setup, ("k_cytoplasm",), theta=pt, window=2)  # the fit's programs
    cut = g.values["cut"]
    # the windowed proxy is smooth only on small scales: central differences converge to the
    # derivative as the step shrinks (on the regenerated reduced cell: 1.3e-3 off at 1e-7,
    # 8e-7 at 1e-9), and at 1e-9 the rounding of eps (~1e-16) is still far below 1e-4
    h = 1e-9 * pt["k_cytoplasm"]
    hi = P.run_proxies(setup, {"k_cytoplasm": pt["k_cytoplasm"] + h}, theta0=pt, cut=cut)
    lo = P.run_proxies(setup, {"k_cytoplasm": pt["k_cytoplasm"] - h}, theta0=pt, cut=cut)
    fd = (float(hi.eps_event) - float(lo.eps_event)) / (2 * h)
    assert g.d_eps_proxy["k_cytoplasm"] == pytest.approx(fd, rel=1e-4)


@pytest.mark.parametrize("kw, name", [
    (dict(param="kmp"), "param"),
    (dict(ratios=[0.05, 0.06], targets=[0.3]), "targets"),
    (dict(ratios=[0.05, -0.06], targets=[0.3, 0.4]), "ratios"),
    (dict(ratios=[0.05], targets=[0.9]), "targets"),
    (dict(ratios=[0.05]), "ratios"),
    (dict(seeds=[]), "seeds"),
    (dict(init=-1.0), "init"),
    (dict(max_steps=0), "max_steps"),
    (dict(window=0), "window"),
    (dict(eps_max=1.5), "eps_max"),
])
def test_bad_inputs_name_the_argument(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        fit_eps_table(**kw)
