"""``jaxseep three-particle``: its JSON contract and its errors."""

import json

import pytest

from jaxseep import analytic
from jaxseep.cli import main


def test_three_particle_json_prints_dem_force_beside_analytic_force(capsys):
    code = main(["three-particle", "--kmp", "5", "--kmm", "100", "--rm", "0.15", "--rp", "0.35",
                 "--law", "hertz", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    exact = float(analytic.max_seepage(analytic.Params(kmp=5.0, kmm=100.0, rm=0.15, rp=0.35),
                                       "hertz").force)
    assert out["analytic_force"] == pytest.approx(exact, rel=1e-12)
    assert abs(out["dem_force"] / exact - 1) < 0.01
    assert out["relative_error"] == pytest.approx(out["dem_force"] / exact - 1)
    assert out["law"] == "hertz" and out["steps"] > 0
    assert out["dem_force_held"] < out["dem_force_seeped"]


def test_three_particle_text_output(capsys):
    assert main(["three-particle", "--kmp", "100", "--kmm", "100", "--rm", "1", "--rp", "1"]) == 0
    text = capsys.readouterr().out
    assert "DEM" in text and "analytic" in text and "rel. err." in text


@pytest.mark.parametrize("argv, message", [
    (["--kmp", "-1", "--kmm", "1", "--rm", "1", "--rp", "1"], "--kmp: must be positive"),
    (["--kmp", "1", "--kmm", "x", "--rm", "1", "--rp", "1"], "--kmm: must be a number"),
    (["--kmp", "1", "--kmm", "1", "--rm", "1"], "--rp"),
    (["--kmp", "1", "--kmm", "1", "--rm", "1", "--rp", "1", "--law", "cubic"], "law"),
    (["--kmp", "1", "--kmm", "1", "--rm", "1", "--rp", "1", "--rtol", "0.5"], "--rtol"),
])
def test_three_particle_bad_input_exits_2_with_a_one_line_message(argv, message, capsys):
    try:
        code = main(["three-particle", *argv])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err
