"""fit_table: two or more parameters fitted to a (kmp/kmm, ε*) table with the seed-mean exact ε*
as objective (grid, quadratic surrogate minimised by optax, exact verification), resumable."""

import json
import math

import numpy as np
import pytest

from jaxseep import cell as jc
from jaxseep.cli import main

KW = dict(plate_speed=0.25, eps_max=0.7)  # the fast plate of the proxy tests


def eps_of(r):
    """fit_table's convention: a run that held counts as eps_max, one that leaked first as 0."""
    return {"seeped": r.eps_star, "held": KW["eps_max"]}.get(r.status, 0.0)
RATIOS = (0.0762,)  # one ratio keeps the fit small; the surrogate is per ratio anyway
TARGETS = (0.45,)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    table = tmp_path_factory.mktemp("fit") / "runs.jsonl"
    r = jc.fit_table(("k_cytoplasm", "bond_rest"), factors=(0.8, 1.0, 1.25), ratios=RATIOS,
                     targets=TARGETS, map_seeds=(0,), verify_seeds=(0,),
                     config=jc.CellConfig.small(), workers=1, table=str(table),
                     optimizer_steps=100, **KW)
    return r, table


@pytest.mark.slow  # the module fixture: a whole (small) fit
def test_the_map_is_the_seed_mean_of_exact_runs_at_each_grid_point(fitted):
    r, _ = fitted
    cell = jc.load_cell(0, jc.CellConfig.small())
    theta = {"k_cytoplasm": r.grid["k_cytoplasm"][2], "bond_rest": r.grid["bond_rest"][0]}
    eps = [eps_of(jc.compress(cell, q, theta=theta, **KW)) for q in RATIOS]
    np.testing.assert_allclose(r.map_means[2][0], eps, rtol=1e-12)
    want = math.sqrt(np.mean((np.asarray(eps) - TARGETS) ** 2))
    assert r.map_rms[2][0] == pytest.approx(want, rel=1e-12)
    assert r.grid["bond_rest"][1] == pytest.approx(r.base["bond_rest"])
    assert r.plain_runs == 9 * len(RATIOS) + len(RATIOS)


def test_the_fit_lies_in_the_box_no_worse_than_the_best_grid_point_and_is_verified(fitted):
    r, _ = fitted
    for name in r.params:
        lo, hi = min(r.grid[name]), max(r.grid[name])
        assert lo * (1 - 1e-12) <= r.fitted[name] <= hi * (1 + 1e-12)
    assert r.surrogate_rms <= min(r.path["rms"]) + 1e-12
    assert r.grid_best["rms"] == pytest.approx(np.min(r.map_rms), rel=1e-12)
    assert r.path["rms"][-1] <= r.path["rms"][0] + 1e-12  # the optimiser went downhill
    cell = jc.load_cell(0, jc.CellConfig.small())
    eps = [eps_of(jc.compress(cell, q, theta=r.fitted, **KW)) for q in RATIOS]
    np.testing.assert_allclose(r.verify_means, eps, rtol=1e-12)
    dev = np.abs(np.asarray(eps) - TARGETS)
    assert r.verify_max_dev == pytest.approx(dev.max()) and r.within_tol == bool(dev.max() <= 0.03)


def test_a_rerun_with_the_same_table_runs_nothing(fitted, monkeypatch):
    r, table = fitted

    def boom(*a, **k):
        raise AssertionError("a finished run was run again")

    import jaxseep.cell._table_fit as tf

    monkeypatch.setattr(tf, "compress", boom)
    again = jc.fit_table(("k_cytoplasm", "bond_rest"), factors=(0.8, 1.0, 1.25), ratios=RATIOS,
                         targets=TARGETS, map_seeds=(0,), verify_seeds=(0,),
                         config=jc.CellConfig.small(), workers=1, table=str(table),
                         optimizer_steps=100, **KW)
    assert again.fitted == r.fitted and again.verify_means == r.verify_means


@pytest.mark.parametrize("kw,name", [(dict(params=("k_cytoplasm",)), "params"),
                                     (dict(params=("k_cytoplasm", "kmp")), "params"),
                                     (dict(factors=(0.5, 2.0)), "factors"),
                                     (dict(factors={"k_cytoplasm": (1, 2, 3)}), "factors"),
                                     (dict(targets=(0.2, 0.3)), "ratios"),
                                     (dict(map_seeds=()), "map_seeds")])
def test_bad_arguments_are_refused_before_any_run(kw, name, monkeypatch):
    import jaxseep.cell._table_fit as tf

    monkeypatch.setattr(tf, "load_cell", lambda *a, **k: pytest.fail("work started"))
    args = dict(params=("k_cytoplasm", "bond_rest"), ratios=RATIOS, targets=TARGETS)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        jc.fit_table(**args)


@pytest.mark.parametrize("argv,name", [(["--params", "k_cytoplasm"], "--params"),
                                       (["--factors", "1,2"], "--factors"),
                                       (["--factors", "k_cytoplasm=1,2,3"], "--factors"),
                                       (["--factors", "kmp=1,2,3;bond_rest=1,2,3"],
                                        "--factors"),
                                       (["--map-seeds", "0"], "--map-seeds"),
                                       (["--corrections", "-1"], "--corrections"),
                                       (["--small"], "--small")])
def test_the_cli_refuses_bad_fit_options_in_one_line(argv, name, capsys):
    code = main(["calibrate", "--fit-table", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and name in err[0]


def test_the_cli_fit_reports_the_envelope_and_the_map(monkeypatch, capsys, fitted):
    from jaxseep.cli._common import check_report

    r, _ = fitted
    import jaxseep.cell as cell_pkg

    monkeypatch.setattr(cell_pkg, "fit_table", lambda *a, **k: r)
    code = main(["calibrate", "--fit-table", "--json", "--quiet"])
    out = check_report(json.loads(capsys.readouterr().out), "calibrate")
    assert code == 0 and out["fitted"] == r.fitted and out["converged"] == r.within_tol
    assert out["units"]["fitted"] == {"k_cytoplasm": "nN/um^2", "bond_rest": "um"}


def test_the_default_recipe_is_the_config_as_it_is():
    assert jc.recipe("default").theta == () and jc.recipe("default").config == jc.CellConfig()


def _synthetic_fit(monkeypatch, objective, corrections, bias=0.02):
    """fit_table over a synthetic ε*: quadratic in the log parameters (the surrogate is exact on
    the map seed), the map seed 0 biased by ``-bias`` against the verification seeds (the bias a
    zeroth-order correction must remove). No compression runs."""
    import jaxseep.cell._table_fit as tf

    small = jc.CellConfig.small()
    cfg, _, p0, s0 = tf.prepare(jc.load_cell(0, small), RATIOS2[0], None, None)
    base = dict(zip(("k_cytoplasm", "bond_rest"),
                    (float(v) for v in tf.point_values(p0, s0, cfg.n_membrane,
                                                       ("k_cytoplasm", "bond_rest")))))

    def truth(seed, ratio, theta):
        a = math.log(theta.get("k_cytoplasm", base["k_cytoplasm"]) / base["k_cytoplasm"])
        b = math.log(theta.get("bond_rest", base["bond_rest"]) / base["bond_rest"])
        slope = 1.0 if ratio == RATIOS2[0] else 2.0
        return (0.4 + 0.3 * slope * a - 0.1 * b + 0.5 * a * a + 0.2 * b * b
                + (-bias if seed == 0 else bias * (seed - 1)))

    def member(m):
        config, seed, ratio, theta, protocol = m
        return {"eps_star": truth(seed, ratio, dict(theta)), "status": "seeped",
                "diameter": 16.0}

    monkeypatch.setattr(tf, "_table_member", member)
    r = jc.fit_table(("k_cytoplasm", "bond_rest"), factors=(0.8, 1.0, 1.25), ratios=RATIOS2,
                     targets=TARGETS2, map_seeds=(0,), verify_seeds=(1, 2), config=small,
                     workers=1, objective=objective, corrections=corrections,
                     optimizer_steps=400, **KW)
    return r, truth


RATIOS2, TARGETS2 = (0.0593, 0.0762), (0.40, 0.48)


def test_a_correction_by_the_verified_residual_removes_the_map_seeds_bias(monkeypatch):
    r, truth = _synthetic_fit(monkeypatch, "max", corrections=2)
    first, second = r.verified[0], r.verified[1]
    # the surrogate is exact on seed 0: its prediction misses the verification by the bias
    np.testing.assert_allclose(np.asarray(first["means"]) - first["predicted"], 0.02 + 0.01,
                               atol=1e-9)
    # corrected by that residual it predicts the verified means of the next point exactly
    np.testing.assert_allclose(second["predicted"], second["means"], atol=1e-9)
    assert second["max_dev"] < first["max_dev"]
    # and that point is the minimax of the verified means (a brute-force search in the box)
    lo, hi = math.log(0.8), math.log(1.25)
    grid = np.linspace(lo, hi, 201)
    best = min(max(abs(np.mean([truth(s, q, {"k_cytoplasm": r.base["k_cytoplasm"] * math.exp(a),
                                              "bond_rest": r.base["bond_rest"] * math.exp(b)})
                                 for s in (1, 2)]) - t) for q, t in zip(RATIOS2, TARGETS2))
               for a in grid for b in grid)
    assert second["max_dev"] == pytest.approx(best, abs=2e-3)
    # the reported point is the best verified one, its runs the ones reported
    k = int(np.argmin([v["max_dev"] for v in r.verified]))
    assert r.fitted == r.verified[k]["point"] and r.verify_max_dev == r.verified[k]["max_dev"]
    assert r.objective == "max" and r.plain_runs == 9 * 2 + 2 * 2 * len(r.verified)


def test_without_corrections_the_rms_fit_verifies_one_point(monkeypatch):
    r, _ = _synthetic_fit(monkeypatch, "rms", corrections=0)
    assert len(r.verified) == 1 and r.fitted == r.verified[0]["point"]
    assert r.surrogate_rms == pytest.approx(min(r.path["rms"]), rel=1e-12)
    assert r.verify_rms == pytest.approx(r.verified[0]["rms"], rel=1e-12)


@pytest.mark.parametrize("kw,name", [(dict(objective="mean"), "objective"),
                                     (dict(corrections=-1), "corrections")])
def test_a_bad_objective_or_correction_count_is_refused(kw, name, monkeypatch):
    import jaxseep.cell._table_fit as tf

    monkeypatch.setattr(tf, "load_cell", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(ValueError, match=name):
        jc.fit_table(("k_cytoplasm", "bond_rest"), ratios=RATIOS, targets=TARGETS, **kw)


def test_the_cli_fits_the_recipe_it_is_given_with_the_objective_and_corrections(
        monkeypatch, capsys, fitted):
    r, _ = fitted
    import jaxseep.cell as cell_pkg

    seen = {}

    def fake(*a, **k):
        seen.update(k)
        return r

    monkeypatch.setattr(cell_pkg, "fit_table", fake)
    code = main(["calibrate", "--fit-table", "--recipe", "paper", "--objective", "max",
                 "--corrections", "2", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and seen["config"] == jc.recipe("paper").config
    assert seen["objective"] == "max" and seen["corrections"] == 2
    assert out["inputs"]["recipe"] == "paper"
