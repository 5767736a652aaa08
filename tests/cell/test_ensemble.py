"""The derivative of the seed-mean ε* with a 95% interval over the seeds: shared-seed central
differences and SPSA of the exact ε*, from the API and the CLI. (The proxy and hybrid
estimators are tested in test_proxies.py, beside the differentiated program they share.)"""

import json
import math

import numpy as np
import pytest

from jaxseep import cell as jc
from jaxseep.cli import main

RATIO = 0.0762
KW = dict(plate_speed=0.25, eps_max=0.7)  # the fast plate of the proxy tests


@pytest.fixture(scope="module")
def cells():
    return [jc.load_cell(s, jc.CellConfig.small()) for s in (0, 1)]


@pytest.fixture(scope="module")
def fd(cells):
    return jc.ensemble_gradient(cells, RATIO, ("kmp",), estimator="fd", rel_step=0.1, **KW)


def test_fd_is_the_mean_of_each_seeds_shared_packing_difference(cells, fd):
    h = fd.steps["kmp"]
    kmp = fd.values["kmp"]
    assert kmp == pytest.approx(RATIO * cells[0].config.kmm) and h == pytest.approx(0.1 * kmp)
    hi = jc.compress(cells[0], RATIO, theta={"kmp": kmp + h}, **KW).eps_star
    lo = jc.compress(cells[0], RATIO, theta={"kmp": kmp - h}, **KW).eps_star
    assert fd.per_seed["kmp"][0] == pytest.approx((hi - lo) / (2 * h), rel=1e-12)
    assert fd.d_eps_star_mean["kmp"] == pytest.approx(np.mean(fd.per_seed["kmp"]))
    lo95, hi95 = fd.ci95["kmp"]
    assert lo95 < fd.d_eps_star_mean["kmp"] < hi95 and fd.n_used["kmp"] == 2
    assert fd.plain_runs == 2 * (1 + 2)  # the point and two shifted runs per seed


def test_spsa_with_one_parameter_and_direction_is_central_differences(cells, fd):
    sp = jc.ensemble_gradient(cells, RATIO, ("kmp",), estimator="spsa", rel_step=0.1,
                              n_directions=1, **KW)
    np.testing.assert_allclose(sp.per_seed["kmp"], fd.per_seed["kmp"], rtol=1e-12)
    assert sp.plain_runs == fd.plain_runs


def test_hybrid_ci95_is_the_control_variate_estimate_and_variance():
    rng = np.random.default_rng(3)
    x = rng.normal(size=40)
    y = 2.0 * x + 0.1 * rng.normal(size=40) + 1.0
    k = 10
    m, (lo, hi), rho = jc.ensemble.hybrid_ci95(list(y[:k]), list(x[:k]), list(x))
    beta = rho * y[:k].std(ddof=1) / x[:k].std(ddof=1)
    assert m == pytest.approx(y[:k].mean() + beta * (x.mean() - x[:k].mean()), rel=1e-12)
    assert rho == pytest.approx(np.corrcoef(x[:k], y[:k])[0, 1], rel=1e-12)
    # the interval of K paired seeds shrinks by sqrt(1 - (1 - K/N) rho^2) against plain FD's
    _, (plo, phi), _ = jc.ensemble.mean_ci95(y[:k])
    from scipy.stats import t
    ratio = (hi - lo) / (phi - plo)
    want = math.sqrt(1 - (1 - k / 40) * rho ** 2) * t.ppf(0.975, k - 2) / t.ppf(0.975, k - 1)
    assert ratio == pytest.approx(want, rel=1e-10) and ratio < 0.6
    assert abs(m - 1.0 - 2.0 * x.mean()) < abs(y[:k].mean() - 1.0 - 2.0 * x.mean()) + 0.05
    assert math.isnan(jc.ensemble.hybrid_ci95([1.0, 2.0], [1.0, 2.0], [1.0, 2.0, 3.0])[1][0])


def test_the_cli_offers_every_estimator_of_the_library():
    from jaxseep.cli import build_parser

    act = next(a for a in build_parser()._subparsers._group_actions[0].choices["cell"]._actions
               if "--estimator" in a.option_strings)
    assert tuple(act.choices) == jc.ESTIMATORS


def test_mean_ci95_is_the_student_t_interval():
    m, (lo, hi), n = jc.ensemble.mean_ci95([1.0, 2.0, 3.0, None, math.nan])
    assert n == 3 and m == 2.0 and hi - m == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3))
    assert math.isnan(jc.ensemble.mean_ci95([1.0])[1][0])


@pytest.mark.parametrize("kw,name", [(dict(estimator="x"), "estimator"),
                                     (dict(wrt=("nope",)), "wrt"),
                                     (dict(rel_step=0.9), "rel_step"),
                                     (dict(estimator="hybrid", n_fd=5), "n_fd"),
                                     (dict(estimator="proxy", proxy_kind="x"), "proxy_kind")])
def test_bad_arguments_are_refused_before_any_run(cells, kw, name):
    args = dict(wrt=("kmp",))
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        jc.ensemble_gradient(cells, RATIO, **args, **KW)


def test_the_cli_reports_the_mean_derivative_its_interval_and_cost(capsys, fd):
    code = main(["cell", "--small", "--seeds", "2", "--kmp-ratio", str(RATIO), "--plate-speed",
                 "0.25", "--ensemble-grad", "kmp", "--grad-step", "0.1", "--json", "--quiet",
                 "--workers", "1"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["d_eps_star_mean"]["kmp"] == pytest.approx(fd.d_eps_star_mean["kmp"], rel=1e-12)
    assert out["d_eps_star_mean_ci95"]["kmp"] == pytest.approx(list(fd.ci95["kmp"]), rel=1e-12)
    assert out["ensemble_grad_plain_runs"] == 6  # 2 at the point and 4 shifted


def test_set_changes_a_parameter_for_the_same_packing_and_is_echoed(capsys, cells):
    code = main(["cell", "--small", "--kmp-ratio", str(RATIO), "--plate-speed", "0.25",
                 "--set", "k_cytoplasm=0.3", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    ref = jc.compress(cells[0], RATIO, theta={"k_cytoplasm": 0.3}, **KW)
    assert code == 0 and out["theta"] == {"k_cytoplasm": 0.3}
    assert out["eps_star"] == ref.eps_star


def test_ensemble_gradient_at_a_recipes_point_shifts_from_its_values(cells, fd):
    kc = 1.2 * cells[0].config.k_cytoplasm
    g = jc.ensemble_gradient(cells[:1], RATIO, ("kmp",), rel_step=0.1,
                             theta={"k_cytoplasm": kc}, **KW)
    kmp, h = g.values["kmp"], g.steps["kmp"]
    hi = jc.compress(cells[0], RATIO, theta={"k_cytoplasm": kc, "kmp": kmp + h}, **KW).eps_star
    lo = jc.compress(cells[0], RATIO, theta={"k_cytoplasm": kc, "kmp": kmp - h}, **KW).eps_star
    assert g.per_seed["kmp"][0] == pytest.approx((hi - lo) / (2 * h), rel=1e-12)
    assert g.eps_star[0] == jc.compress(cells[0], RATIO, theta={"k_cytoplasm": kc},
                                        **KW).eps_star
    with pytest.raises(ValueError, match="theta"):
        jc.ensemble_gradient(cells, RATIO, ("kmp",), estimator="proxy",
                             theta={"k_cytoplasm": kc}, **KW)


def test_the_cli_names_the_library_recipes_and_refuses_them_off_the_default_cell(capsys):
    from jaxseep.cli import build_parser

    act = next(a for a in build_parser()._subparsers._group_actions[0].choices["cell"]._actions
               if "--recipe" in a.option_strings)
    assert tuple(act.choices) == tuple(jc.RECIPES)
    for name in (n for n in jc.RECIPES if n != "default"):
        code = main(["cell", "--small", "--recipe", name, "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "--recipe" in err[0]
    with pytest.raises(ValueError, match="recipe"):
        jc.recipe("nope")


@pytest.mark.slow
def test_fanned_out_ensemble_gradients_are_the_same_numbers_bit_for_bit(cells, fd, tmp_path):
    """The shifted compressions over two worker processes give the in-process estimate exactly,
    and a rerun with the partial table runs nothing."""
    table = tmp_path / "runs.jsonl"
    fan = jc.ensemble_gradient(cells, RATIO, ("kmp",), estimator="fd", rel_step=0.1,
                               workers=2, table=table, **KW)
    assert fan.per_seed == fd.per_seed and fan.d_eps_star_mean == fd.d_eps_star_mean
    assert fan.eps_star == fd.eps_star and fan.plain_runs == fd.plain_runs
    lines = table.read_text().splitlines()
    again = jc.ensemble_gradient(cells, RATIO, ("kmp",), estimator="fd", rel_step=0.1,
                                 workers=2, table=table, **KW)
    assert again.per_seed == fd.per_seed and table.read_text().splitlines() == lines


@pytest.mark.slow
def test_the_cli_fans_out_every_compression_and_prints_the_same_numbers(capsys):
    """`--workers 2` runs the seeds' compressions at the point on the workers beside the
    shifted ones (base_runs), and prints what `--workers 1` prints, bit for bit."""
    argv = ["cell", "--small", "--seeds", "2", "--kmp-ratio", str(RATIO), "--plate-speed",
            "0.25", "--ensemble-grad", "kmp", "--grad-step", "0.1", "--json", "--quiet"]
    outs = []
    for w in ("1", "2"):
        assert main(argv + ["--workers", w]) == 0
        outs.append(json.loads(capsys.readouterr().out))

    def numbers(o):
        runs = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in o["runs"]]
        keep = {k: v for k, v in o.items()
                if k not in ("runs", "provenance", "wall_time_s", "inputs", "outputs")}
        return keep, runs

    assert numbers(outs[0]) == numbers(outs[1])
    assert outs[1]["ensemble_grad_plain_runs"] == 6  # 2 at the point + 4 shifted, all fanned
