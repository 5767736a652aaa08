"""``jaxseep sweep --dem``: the CLI's DEM sweep is :func:`jaxseep.sweep.sweep_cell`,
labelled, with the per-ratio ensemble statistics and the ε*-kmp/kmm figure; its errors are one
line naming the option, exit 2, nothing written."""

import contextlib
import hashlib
import io
import json
import warnings

from pathlib import Path

import numpy as np
import pytest

from jaxseep.cli import main
from jaxseep.cli._common import check_report

SEEDS, RATIOS = (0, 1), (0.0445, 0.0593)
# the default (shipped) cells at 40x the paper's plate speed: real ε* (0.09-0.29) in 3500 steps
# per member; one compilation shared by the CLI run and the direct call (about 50 s here)
KW = dict(plate_speed=1.0, eps_max=0.7)
ARGV = ["sweep", "--dem", "--seeds", "0-1", "--kmp-ratio", "0.0445,0.0593", "--plate-speed", "1"]


def run_cli(argv):
    """``main(argv)`` in-process: (exit code, stdout, stderr); argparse errors exit 2 too."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    from jaxseep.sweep import sweep_cell

    png = tmp_path_factory.mktemp("sweep_dem") / "eps_star.png"
    partial = png.with_name("members.jsonl")  # written too: provenance lists it
    rc, out, err = run_cli([*ARGV, "--json", "--out", str(png), "--partial", str(partial)])
    assert rc == 0, err
    direct = sweep_cell(SEEDS, RATIOS, **KW)
    return check_report(json.loads(out), "sweep"), direct, png


def _floats(values):
    return np.array([[np.nan if v is None else v for v in row] for row in values], float)


@pytest.mark.slow  # the module fixture: a DEM sweep through the CLI
def test_json_is_sweep_cell_called_directly(swept):
    out, direct, _ = swept
    assert list(out["axes"]) == ["seed", "kmp_ratio"]
    assert out["axes"]["seed"] == list(SEEDS) and out["axes"]["kmp_ratio"] == list(RATIOS)
    assert out["mode"] == "dem" and out["cell"] == "default" and out["devices"] >= 1
    assert out["n_members"] == len(SEEDS) * len(RATIOS)
    for key in ("eps_star", "eps_proxy", "eps_margin", "margin_max"):
        got = _floats(out["values"][key])
        assert got.shape == (len(SEEDS), len(RATIOS))
        np.testing.assert_array_equal(got, direct[key])  # the same numbers, bit for bit
    assert out["values"]["seeped_before"] == direct["seeped_before"].tolist()
    assert out["values"]["steps"] == direct["steps"].tolist()
    eps = direct["eps_star"]
    assert np.isfinite(eps).all() and np.all((eps > 0) & (eps < 0.7))  # real ε*, not held
    assert np.all(eps[:, 1] > eps[:, 0])  # ε* grows with kmp/kmm
    fixed = out["fixed"]
    assert fixed["plate_speed"] == 1.0 and fixed["eps_max"] == 0.7 and fixed["law"] == "linear"
    assert fixed["config"] == direct.fixed["config"]


def test_margin_max_says_why_the_margin_proxy_is_missing(swept):
    """``eps_margin`` is NaN exactly where the push never reached the touching gap's maximum:
    ``margin_max`` (always a number) is then below 1."""
    _, direct, _ = swept
    margin, peak = direct["eps_margin"], direct["margin_max"]
    assert np.isfinite(peak).all() and np.all(peak > 0)
    np.testing.assert_array_equal(np.isnan(margin), peak < 1)


def test_inputs_hold_the_values_in_force_and_the_recipe(swept):
    from jaxseep.cell import CellConfig

    out, direct, _ = swept
    inputs = out["inputs"]
    assert inputs["law"] == "linear" and inputs["pore"] == 2 and inputs["units"] == "um_nN"
    assert inputs["strategy"] == direct.fixed["strategy"] and inputs["dt"] == direct.fixed["dt"]
    assert inputs["seeds"] == [0, 1] and inputs["kmp_ratio"] == list(RATIOS)
    assert inputs["eps_max"] == 0.7 and inputs["plate_speed"] == 1.0
    assert out["provenance"]["recipe"] == CellConfig().digest()
    files = {f["path"]: f for f in out["provenance"]["files"]}
    assert set(files) == {out["files"]["plot"], str(Path(out["files"]["plot"]).with_name(
        "members.jsonl"))}
    for path, f in files.items():
        assert f["sha256"] == hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_json_ensemble_is_the_per_ratio_statistics_over_seeds(swept):
    out, direct, _ = swept
    ens = out["ensemble"]
    eps = direct["eps_star"]
    np.testing.assert_allclose(ens["mean"], eps.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(ens["std"], eps.std(axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_array_equal(ens["min"], eps.min(axis=0))
    np.testing.assert_array_equal(ens["max"], eps.max(axis=0))
    assert ens["n"] == [2, 2] and ens["n_held"] == [0, 0] and ens["n_seeped_before"] == [0, 0]
    assert out["paper"]["kmp_ratio"][0] == 0.0445 and out["paper"]["eps_star"][0] == 0.22


def test_plot_is_written(swept):
    out, _, png = swept
    assert out["files"]["plot"] == str(png)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_text_table_lists_every_seed_and_the_paper(swept, capsys):
    from jaxseep.cli._sweep import _print_table
    from jaxseep.cell import PAPER_TABLE

    _, direct, _ = swept
    _print_table(direct, direct.ensemble(), "default", dict(PAPER_TABLE))
    text = capsys.readouterr().out
    assert "seed 0" in text and "seed 1" in text and "mean" in text and "paper" in text
    assert f"{direct['eps_star'][0, 0]:.4f}" in text and "0.22" in text


def test_ensemble_counts_held_and_seeped_before_runs():
    from jaxseep.sweep import SweepResult

    eps = np.array([[0.2, np.nan, np.nan], [0.3, 0.5, np.nan], [0.4, np.nan, np.nan]])
    before = np.array([[False, True, False], [False, False, False], [False, False, True]])
    res = SweepResult(axes={"seed": np.arange(3), "kmp_ratio": np.array([0.05, 0.06, 0.07])},
                      values={"eps_star": eps, "seeped_before": before}, devices=1,
                      fixed={"eps_max": 0.7, "law": "linear", "plate_speed": 1.0, "config": "x"})
    ens = res.ensemble()
    np.testing.assert_allclose(ens["mean"][:2], [0.3, 0.5])
    np.testing.assert_allclose(ens["std"][:2], [0.1, 0.0])
    assert np.isnan(ens["mean"][2]) and np.isnan(ens["std"][2])
    assert ens["n"].tolist() == [3, 1, 0]
    assert ens["n_held"].tolist() == [0, 1, 2] and ens["n_seeped_before"].tolist() == [0, 1, 1]
    fig = res.plot()  # held runs at eps_max, seeped-before at 0; no paper overlay (custom cell)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "seed 0" in labels and not any("paper" in s for s in labels)
    assert any("held" in s for s in labels) and any("before" in s for s in labels)


def test_ratio_and_seed_lists():
    from jaxseep.cli._sweep import _ratio_list, _seed_list

    np.testing.assert_allclose(_ratio_list("0.0445:0.0762:4"), np.linspace(0.0445, 0.0762, 4))
    assert _ratio_list("0.0445,0.0593").tolist() == [0.0445, 0.0593]
    assert _ratio_list("0.05").tolist() == [0.05]
    assert _seed_list("4") == [0, 1, 2, 3]  # as `jaxseep cell --seeds 4`
    assert _seed_list("0-3") == [0, 1, 2, 3] and _seed_list("0,2,5-7") == [0, 2, 5, 6, 7]


ANALYTIC = ["--kmp", "1e3:1e5:3", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"]


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--dem", "--kmp", "1e5"], "--kmp"),
        (["--dem", "--rp", "1e-6"], "--rp"),
        (["--dem", "--pore", "3"], "--pore"),
        (["--dem", "--output", "y"], "--output"),
        ([*ANALYTIC, "--kmp-ratio", "0.05"], "--kmp-ratio"),
        ([*ANALYTIC, "--seeds", "0-1"], "--seeds"),
        ([*ANALYTIC, "--plate-speed", "1"], "--plate-speed"),
        ([*ANALYTIC, "--small"], "--small"),
        (["--kmp", "1e3:1e5:3", "--kmm", "1e5", "--rm", "1e-6"], "--rp"),
        (["--dem", "--kmp-ratio", "-0.05"], "--kmp-ratio"),
        (["--dem", "--kmp-ratio", "0"], "--kmp-ratio"),
        (["--dem", "--kmp-ratio", "0.05,abc"], "--kmp-ratio"),
        (["--dem", "--kmp-ratio", "0.05:0.07:1"], "--kmp-ratio"),
        (["--dem", "--kmp-ratio", "0.05,0.05"], "--kmp-ratio"),
        (["--dem", "--seed", "-1"], "--seed"),
        (["--dem", "--seeds", "3-1"], "--seeds"),
        (["--dem", "--seeds", "0", "--seed", "1"], "--seed"),
        (["--dem", "--eps-max", "1.5"], "--eps-max"),
        (["--dem", "--plate-speed", "-1"], "--plate-speed"),
        (["--dem", "--law", "cubic"], "--law"),
        # issue 18: refused before any cell loads (the step count, the stability bound)
        (["--dem", "--dt", "1e-12"], "--dt"),
        (["--dem", "--dt", "1e-300"], "--dt"),
        (["--dem", "--small", "--dt", "1e-12"], "--dt"),
        (["--dem", "--dt", "1"], "--dt"),
        (["--dem", "--plate-speed", "1e-20"], "--plate-speed"),
        (["--dem", "--kmp-ratio", "1e308:1e309:3"], "--kmp-ratio"),  # no numpy warning first
        (["--dem", "--kmp-ratio", "1e308:1.7e308:3"], "--kmp-ratio"),  # kmp overflows
        (["--dem", "--dpi", "1e308"], "--dpi"),
        # issue 29: plain compressions are a fan-out, and a DEM option
        (["--dem", "--no-proxies", "--strategy", "vmap"], "--no-proxies"),
        ([*ANALYTIC, "--no-proxies"], "--no-proxies"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_option(argv, option, tmp_path, monkeypatch):
    import jaxseep.cell
    import jaxseep.sweep

    def never(*a, **k):
        raise AssertionError("the sweep ran")

    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path / "cache"))  # only the shipped cells exist
    monkeypatch.setattr(jaxseep.sweep, "sweep_cell", never)
    monkeypatch.setattr(jaxseep.cell, "load_cell", never)  # no cell initialised either
    png = tmp_path / "map.png"
    with warnings.catch_warnings(record=True) as caught:  # pytest would hide them from stderr
        warnings.simplefilter("always")
        rc, out, err = run_cli(["sweep", *argv, "--out", str(png)])
    assert not caught, [str(w.message) for w in caught]
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and option in lines[0] and "Traceback" not in err, err
    assert out == "" and not png.exists()


@pytest.mark.parametrize("name", ["missing/eps.png", "eps.txt"])
def test_bad_plot_path_is_refused_before_the_run(name, tmp_path, monkeypatch):
    import jaxseep.sweep

    monkeypatch.setattr(jaxseep.sweep, "sweep_cell", lambda *a, **k: pytest.fail("the sweep ran"))
    rc, out, err = run_cli(["sweep", "--dem", "--out", str(tmp_path / name)])
    assert rc == 2 and "--out" in err and len(err.strip().splitlines()) == 1 and out == ""


@pytest.mark.parametrize("argv, missing", [(["--seeds", "0,99"], [99]),
                                           (["--small", "--seeds", "0-3"], [2, 3])])
def test_unshipped_seeds_are_initialised_first_after_one_message(argv, missing, tmp_path,
                                                                 monkeypatch):
    import jaxseep.cell
    import jaxseep.sweep

    class Swept(Exception):
        pass

    def sweep(*a, **k):
        raise Swept

    initialised = []
    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path / "cache"))  # only the shipped cells exist
    monkeypatch.setattr(jaxseep.cell, "load_cell", lambda s, *a, **k: initialised.append(s))
    monkeypatch.setattr(jaxseep.sweep, "sweep_cell", sweep)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(Swept):
        main(["sweep", "--dem", *argv, "--quiet", "--workers", "1",
              "--out", str(tmp_path / "map.png")])
    assert initialised == missing  # before the sweep, the unshipped ones only
    lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("jaxseep: initialising")]
    assert len(lines) == 1 and str(missing[-1]) in lines[0], err.getvalue()


@pytest.mark.slow  # two compressions of the small cell through each command
def test_no_proxies_gives_the_eps_star_of_jaxseep_cell_bit_for_bit(tmp_path, capsys):
    """``sweep --dem --no-proxies``: each member one plain compression, the ε* (and steps) of
    ``jaxseep cell --seeds N`` per seed; the values are ε* alone, the table and plot work."""
    png, csv = tmp_path / "eps.png", tmp_path / "eps.csv"
    common = ["--small", "--kmp-ratio", "0.0593", "--plate-speed", "0.25", "--quiet"]
    rc, out, err = run_cli(["sweep", "--dem", "--seeds", "0-1", *common, "--no-proxies",
                            "--workers", "1", "--json", "--out", str(png), "--table", str(csv)])
    assert rc == 0, err
    sweep = check_report(json.loads(out), "sweep")
    assert set(sweep["values"]) == {"eps_star", "seeped_before", "steps"}
    assert sweep["fixed"]["proxies"] is False and sweep["inputs"]["no_proxies"] is True
    rc, out, err = run_cli(["cell", "--seeds", "2", *common, "--json"])
    assert rc == 0, err
    cell = json.loads(out)
    assert [row[0] for row in sweep["values"]["eps_star"]] == cell["eps_star_all"]
    assert [row[0] for row in sweep["values"]["steps"]] == [r["steps"] for r in cell["runs"]]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = np.genfromtxt(csv, names=True, delimiter=",")
    assert "eps_proxy" not in table.dtype.names
    np.testing.assert_array_equal(table["eps_star"], cell["eps_star_all"])
    rc, out, err = run_cli(["sweep", "--dem", "--seeds", "0-1", *common, "--no-proxies",
                            "--workers", "1"])
    assert rc == 0, err
    assert "no proxies" in out and f"{cell['eps_star_all'][0]:.4f}" in out
