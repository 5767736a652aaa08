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
    assert set(out) == {"force", "y", "a_mp", "a_mm", "f_mp", "f_resist", "cos_beta"}
    m = analytic.max_seepage(analytic.Params(1e5, 1e5, 1e-6, 1e-6), law)
    for key, value in out.items():
        assert value == pytest.approx(float(getattr(m, key)), rel=1e-15)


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
