"""Every ``--json`` has one schema (docs/cli.md): the envelope of
:data:`jaxseep.cli._common.ENVELOPE` first, then the outputs that ``outputs`` lists, with a unit
for every numeric input and output. One test per subcommand, each on its cheapest inputs."""

import contextlib
import io
import json

import numpy as np
import pytest

from jaxseep.cli import main
from jaxseep.cli._common import ENVELOPE, SCHEMA_VERSION, check_report

ARGS = ["--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"]
ANALYTIC_UNITS = {"kmp": "force/length^2", "kmm": "force/length^2", "rm": "length",
                  "rp": "length"}
CELL_UNITS = {"kmp": "nN/um^2", "kmm": "nN/um^2", "diameter": "um", "plate_speed": "um/s",
              "dt": "s"}


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue())


def check_envelope(out: dict, command: str) -> dict:
    """The schema of docs/cli.md (:func:`jaxseep.cli._common.check_report`); returns ``units``."""
    assert check_report(out, command) is out
    return out["units"]


def test_max_force_json_states_inputs_law_pore_units_and_convergence():
    out = run(["max-force", *ARGS, "--law", "hertz", "--pore", "3", "--json"])
    units = check_envelope(out, "max-force")
    assert out["law"] == "hertz" and out["pore"] == 3
    assert out["status"] == "ok" and out["converged"] is True
    assert out["inputs"] == {"kmp": 1e5, "kmm": 1e5, "rm": 1e-6, "rp": 1e-6, "law": "hertz",
                             "pore": 3}
    assert ANALYTIC_UNITS.items() <= units.items()
    assert units["force"] == "force" and units["y"] == "length" and units["cos_beta"] == "1"


def test_max_force_json_says_when_the_probe_passes_without_touching():
    out = run(["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-7",
               "--pore", "6", "--json"])
    check_envelope(out, "max-force")
    assert out["force"] == 0.0 and out["status"] == "no_contact"


def test_advise_json_has_the_envelope():
    out = run(["advise", *ARGS, "--json"])
    units = check_envelope(out, "advise")
    assert units["elasticity"] == dict.fromkeys(("kmp", "kmm", "rm", "rp"), "1")
    assert units["best_rm"] == "length" and units["step"] == "percent"


def test_sweep_json_has_the_envelope_and_the_axes_units(tmp_path):
    table = tmp_path / "map.csv"
    out = run(["sweep", "--kmp", "1e3:1e7:3", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6",
               "--json", "--out", str(table)])
    units = check_envelope(out, "sweep")
    assert out["converged"] is True and out["status"] == "ok"
    assert out["inputs"]["kmp"] == pytest.approx([1e3, 1e5, 1e7])
    assert units["axes"] == {"kmp": "force/length^2"}
    assert units["fixed"] == {"kmm": "force/length^2", "rm": "length", "rp": "length"}
    assert units["values"]["force"] == "force"
    assert out["files"] == {"table": str(table)}


def test_calibrate_json_has_the_envelope():
    out = run(["calibrate", "--target-force", "5e-8", *ARGS, "--json"])
    units = check_envelope(out, "calibrate")
    assert out["converged"] is True
    assert units["value"] == units["initial_value"] == "force/length^2"
    assert units["target_force"] == units["force"] == "force"


def test_figures_json_has_the_envelope(tmp_path):
    out = run(["figures", "--out", str(tmp_path), "--only", "5", "--json"])
    units = check_envelope(out, "figures")
    assert out["law"] is None and out["pore"] is None and out["converged"] is None
    assert units["seconds"] == {"fig5": "s"} and units["dpi"] == "1/inch"


def test_three_particle_json_has_the_envelope():
    out = run(["three-particle", "--kmp", "5", "--kmm", "100", "--rm", "0.15", "--rp", "0.35",
               "--rtol", "0.09", "--json"])
    units = check_envelope(out, "three-particle")
    held, seeped = out["dem_force_held"], out["dem_force_seeped"]
    assert out["converged"] is (seeped - held <= 0.09 * seeped)
    assert units["dem_force"] == units["analytic_force"] == "force"
    assert units["dem_y"] == "length" and units["relative_error"] == "1"


def test_cell_init_json_has_the_envelope(tmp_path):
    out = run(["cell", "init", "--seed", "0", "--out", str(tmp_path / "c.npz"), "--json",
               "--quiet"])
    units = check_envelope(out, "cell init")
    assert out["law"] == "linear" and out["pore"] == 2 and out["status"] == "ok"
    assert units["diameter"] == "um" and units["membrane_tension"] == "nN"


def test_the_schema_check_catches_a_missing_unit_and_a_stray_key():
    out = run(["max-force", *ARGS, "--json"])
    assert tuple(out)[:len(ENVELOPE)] == ENVELOPE and out["schema"].endswith(f"/{SCHEMA_VERSION}")
    bad = dict(out, units={k: v for k, v in out["units"].items() if k != "force"})
    with pytest.raises(ValueError, match="no unit for force"):
        check_report(bad)
    with pytest.raises(ValueError, match="outputs"):
        check_report(dict(out, extra=1.0))
    with pytest.raises(ValueError, match="envelope"):
        check_report({k: out[k] for k in reversed(out)})
