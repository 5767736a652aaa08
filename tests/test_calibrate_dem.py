"""DEM calibration: ``jaxseep calibrate --target-eps`` on the reduced cell, fast plate."""

import json

import pytest

from jaxseep.cli import main
from jaxseep.cli._common import check_report


@pytest.mark.slow
def test_calibrate_target_eps_cli(capsys):
    target = 0.40
    assert main(["calibrate", "--target-eps", str(target), "--small", "--plate-speed", "0.25",
                 "--json"]) == 0
    out = check_report(json.loads(capsys.readouterr().out), "calibrate")
    for key in ("param", "value", "kmp_ratio", "eps_star", "steps", "eps_proxy", "wall_time_s"):
        assert key in out
    assert out["param"] == "kmp" and out["kmp_ratio"] == pytest.approx(out["value"] / 10.0)
    assert abs(out["eps_proxy"] - target) <= 0.01 + 1e-12
    # verified by the exact detector (check resolution of this protocol: 0.011 in ε)
    assert out["status"] == "seeped" and abs(out["eps_star"] - target) < 0.03
    # the start (0.0762) seeps at about 0.477: a lower ε* needs a softer contact
    assert out["kmp_ratio"] < 0.0762
    assert 1 <= out["steps"] <= 10 and out["evaluations"] >= 1


def test_calibrate_modes_are_exclusive(capsys):
    with pytest.raises(SystemExit) as err:  # argparse: not allowed together
        main(["calibrate", "--target-eps", "0.4", "--target-force", "1e-8"])
    assert err.value.code == 2
    assert "not allowed" in capsys.readouterr().err
    assert main(["calibrate", "--target-force", "1e-8", "--kmp", "1e5"]) == 2
    assert "--kmm" in capsys.readouterr().err
    assert main(["calibrate", "--target-eps", "0.4", "--param", "rp"]) == 2
