"""The CLI's output (its --json is the stable contract) and its errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from jaxseep import analytic
from jaxseep.cli import main

ARGS = ["--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"]


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_max_force_json_matches_the_library(law, capsys):
    assert main(["max-force", *ARGS, "--law", law, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outputs"] == ["force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"]
    m = analytic.max_seepage(analytic.Params(1e5, 1e5, 1e-6, 1e-6), law)
    for key in out["outputs"]:
        assert out[key] == pytest.approx(float(getattr(m, key)), rel=1e-15)


def test_max_force_text_output_names_the_maximum(capsys):
    assert main(["max-force", *ARGS]) == 0
    text = capsys.readouterr().out
    force = float(analytic.max_seepage(analytic.Params(1e5, 1e5, 1e-6, 1e-6)).force)
    assert "max Fseep" in text and f"{force:.10g}" in text


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["max-force", "--kmp", "-1", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"], "--kmp"),
        (["max-force", "--kmp", "1e5", "--kmm", "nan", "--rm", "1e-6", "--rp", "1e-6"], "--kmm"),
        (["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "abc", "--rp", "1e-6"], "--rm"),
        (["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6"], "--rp"),
        (["max-force", *ARGS, "--law", "cubic"], "--law"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_option(argv, fragment):
    proc = subprocess.run([sys.executable, "-m", "jaxseep", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0] and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_console_script_runs_the_default_example():
    proc = subprocess.run([sys.executable, "-m", "jaxseep", "max-force", *ARGS, "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    c, R = 0.5, 2.0  # kmp/kmm * Rp/(Rm + Rp), 1 + Rp/Rm: the closed form of the README
    expected = 1e5 * 1e-12 * 2 * c / (1 + c) * (R - R ** (1 / 3)) * np.sqrt(1 - R ** (-2 / 3))
    assert np.isclose(json.loads(proc.stdout)["force"], expected, rtol=1e-14)


def test_max_force_takes_a_3d_pore(capsys):
    assert main(["max-force", *ARGS, "--pore", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    m = analytic.max_seepage(analytic.Params(1e5, 1e5, 1e-6, 1e-6), "linear", pore=3)
    assert out["force"] == pytest.approx(float(m.force), rel=1e-15)


def test_bad_pore_exits_2():
    proc = subprocess.run([sys.executable, "-m", "jaxseep", "max-force", *ARGS, "--pore", "1"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--pore" in proc.stderr and "Traceback" not in proc.stderr


# --- sweep tables: one row per point, units in the column names, read by numpy.genfromtxt ----


def test_sweep_csv_loads_into_genfromtxt_with_named_columns(tmp_path, capsys):
    path = tmp_path / "map.csv"
    assert main(["sweep", "--kmp", "1e3:1e7:5", "--kmm", "1e5", "--rm", "1e-6", "--rp",
                 "2e-7:2e-6:4", "--output", "y", "--out", str(path)]) == 0
    assert str(path) in capsys.readouterr().out
    table = np.genfromtxt(path, names=True, delimiter=",")
    assert table.dtype.names == ("kmp_N_per_m2", "kmm_N_per_m2", "rm_m", "rp_m", "y_m",
                                 "converged")
    assert table.shape == (20,)  # one row per grid point
    kmp, rp = np.meshgrid(np.geomspace(1e3, 1e7, 5), np.geomspace(2e-7, 2e-6, 4), indexing="ij")
    np.testing.assert_array_equal(table["kmp_N_per_m2"], kmp.ravel())
    np.testing.assert_array_equal(table["rp_m"], rp.ravel())
    assert (table["kmm_N_per_m2"] == 1e5).all() and (table["converged"] == 1).all()
    for row in table[[0, 7, 19]]:  # each row is that point's solution, to the last bit
        m = analytic.max_seepage(analytic.Params(row["kmp_N_per_m2"], 1e5, 1e-6, row["rp_m"]))
        assert row["y_m"] == float(m.y)


def test_sweep_table_beside_a_plot_and_in_other_units(tmp_path, capsys):
    png, csv = tmp_path / "map.png", tmp_path / "t.csv"
    assert main(["sweep", "--kmp", "0.1:100:3", "--kmm", "10", "--rm", "0.15", "--rp", "0.35",
                 "--units", "um_nN", "--out", str(png), "--table", str(csv), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["files"] == {"plot": str(png), "table": str(csv)} and png.stat().st_size > 0
    table = np.genfromtxt(csv, names=True, delimiter=",")
    assert table.dtype.names[:4] == ("kmp_nN_per_um2", "kmm_nN_per_um2", "rm_um", "rp_um")
    np.testing.assert_array_equal(table["force_nN"], np.asarray(out["values"]["force"]))


def test_dem_sweep_table_has_one_row_per_member_and_nan_where_none(tmp_path):
    from jaxseep.sweep import SweepResult

    eps = np.array([[0.3, np.nan], [0.5, 0.6]])
    result = SweepResult(axes={"seed": np.array([0, 1]), "kmp_ratio": np.array([0.05, 0.07])},
                         values={"eps_star": eps, "seeped_before": np.array([[0, 1], [0, 0]],
                                                                             bool),
                                 "steps": np.array([[10, 20], [30, 40]])},
                         fixed={"plate_speed": 0.025, "dt": 0.01, "eps_max": 0.7,
                                "law": "linear"}, devices=1)
    path = result.write_csv(tmp_path / "dem.csv")
    table = np.genfromtxt(path, names=True, delimiter=",")
    assert table.dtype.names == ("seed", "kmp_ratio", "eps_star", "seeped_before", "steps",
                                 "plate_speed_um_per_s", "dt_s", "eps_max")
    np.testing.assert_array_equal(table["seed"], [0, 0, 1, 1])
    np.testing.assert_array_equal(table["kmp_ratio"], [0.05, 0.07, 0.05, 0.07])
    np.testing.assert_array_equal(table["eps_star"], eps.ravel())  # NaN where none
    np.testing.assert_array_equal(table["seeped_before"], [0, 1, 0, 0])
    assert (table["plate_speed_um_per_s"] == 0.025).all()
    with pytest.raises(ValueError, match="units"):
        result.to_table("SI")


@pytest.mark.parametrize(("argv", "option"), [
    (["--out", "map.txt"], "--out"), (["--table", "t.png"], "--table"),
    (["--out", "no/such/folder/map.csv"], "--out")])
def test_sweep_refuses_a_table_path_it_cannot_write(argv, option, capsys):
    assert main(["sweep", "--kmp", "1:10:3", "--kmm", "1", "--rm", "1", "--rp", "1",
                 *argv]) == 2
    err = capsys.readouterr().err
    assert option in err and len(err.strip().splitlines()) == 1


def test_enable_compile_cache_is_one_call_and_restores_cleanly(tmp_path):
    import jax

    import jaxseep

    keys = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")
    before = {k: getattr(jax.config, k) for k in keys}
    try:
        folder = jaxseep.enable_compile_cache(tmp_path / "xla")
        assert folder == tmp_path / "xla" and folder.is_dir()
        assert jax.config.jax_compilation_cache_dir == str(folder)
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.0  # every program
        assert jaxseep.enable_compile_cache() == folder  # a configured folder is kept
        with pytest.raises(ValueError, match="min_compile_time_s"):
            jaxseep.enable_compile_cache(tmp_path, min_compile_time_s=-1.0)
    finally:
        for k, v in before.items():
            jax.config.update(k, v)
