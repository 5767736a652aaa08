"""``jaxseep cell`` and ``jaxseep cell init``: JSON contract, files, errors."""

import json

import numpy as np
import pytest

from jaxseep import cell as jc
from jaxseep.cli import main
from jaxseep.cli._common import check_report


@pytest.fixture(autouse=True)
def cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path_factory.getbasetemp() / "jaxseep-cache"))


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cell_json_and_files(capsys, tmp_path):
    code, out, err = run(capsys, "cell", "--small", "--kmp-ratio", "0.0762", "--eps-max", "0.2",
                         "--json", "--quiet", "--out", str(tmp_path), "--xyz")
    assert code == 0, err
    d = check_report(json.loads(out), "cell")  # the one schema of docs/cli.md
    for key in ("eps_star", "diameter", "n_membrane", "n_cytoplasm", "steps", "wall_time_s",
                "seeped_particle", "kmp", "kmm", "status", "kmp_ratio"):
        assert key in d
    assert d["n_membrane"] == 60 and d["n_cytoplasm"] == 136
    assert d["kmp"] == pytest.approx(0.0762 * d["kmm"])
    assert d["stiffness_units"] == "nN/um^2"
    assert (d["eps_star"] is None) == (d["status"] != "seeped")
    for name in ("cell_snapshot.png", "cell_force.png", "cell_force.csv", "cell_result.json",
                 "cell_trajectory.xyz", "cell_trajectory.npz"):
        assert (tmp_path / name).stat().st_size > 100
    from jaxseep.dem import io

    frames = io.read_xyz(tmp_path / "cell_trajectory.xyz")
    assert len(frames) >= 3 and all(len(f["radius"]) == 196 for f in frames)
    ase_io = pytest.importorskip("ase.io")  # what OVITO and ASE users open it with
    atoms = ase_io.read(tmp_path / "cell_trajectory.xyz", index=":")
    assert len(atoms) == len(frames)
    assert set(atoms[0].get_chemical_symbols()) == {"Mg", "C"}
    assert sum(k == "membrane" for k in atoms[0].arrays["kind"]) == 60
    plate = [float(a.info["plate_y"]) for a in atoms]
    assert plate[0] >= plate[-1] and plate[1] > plate[-1]  # the plate descends
    meta, traj = io.load_npz(tmp_path / "cell_trajectory.npz", "trajectory")
    assert traj["x"].shape == (len(frames), 196)
    csv = np.loadtxt(tmp_path / "cell_force.csv", delimiter=",", skiprows=1)
    assert csv.shape[1] == 4 and np.all(np.diff(csv[:, 1]) > 0)


def test_cell_seeds_json(capsys):
    code, out, err = run(capsys, "cell", "--small", "--seeds", "2", "--kmp-ratio", "0.0762",
                         "--eps-max", "0.05", "--json", "--quiet")
    assert code == 0, err
    d = json.loads(out)
    for key in ("eps_star_mean", "eps_star_std", "eps_star_all", "status_all", "runs"):
        assert key in d
    assert len(d["eps_star_all"]) == 2 and d["seeds"] == [0, 1]


def test_cell_text_output(capsys):
    code, out, err = run(capsys, "cell", "--small", "--eps-max", "0.05", "--quiet")
    assert code == 0 and "kmp/kmm = 0.0762" in out and "D = " in out


def test_cell_init(capsys, tmp_path):
    from jaxseep.cell import CellConfig

    f = tmp_path / "c.npz"
    code, out, err = run(capsys, "cell", "init", "--small", "--seed", "0", "--out", str(f),
                         "--json", "--quiet")
    assert code == 0, err
    d = json.loads(out)
    assert d["n_membrane"] == 60 and d["file"] == str(f)
    cell = jc.load_cell_file(f, config=CellConfig.small(), seed=0)
    assert cell.diameter == pytest.approx(d["diameter"])


@pytest.mark.parametrize("argv, msg", [
    (["cell", "--kmp-ratio", "-1"], "kmp-ratio"),
    (["cell", "--eps-max", "1.5", "--small"], "eps-max"),
    (["cell", "--resume", "--small"], "--checkpoint"),
    (["cell", "--seeds", "0", "--small"], "--seeds"),
    (["cell", "init"], "--out"),
])
def test_cell_errors(capsys, argv, msg):
    with pytest.raises(SystemExit) as exc:
        code = main(argv)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_grad_text_names_the_proxys_derivative_apart_from_eps_stars():
    """``--grad`` prints the derivative of one trajectory's proxy: named ε_proxy, never dε*/d
    or a bare dε/d that reads as the finite-difference derivative of ε* beside it."""
    from jaxseep.cli._cell import _grad_text

    text = _grad_text({"eps_proxy": 0.61, "d_eps_proxy": {"kmp": 0.293, "kmm": -0.02, "rm": 1.5},
                       "grad_window": 2, "grad_wall_time_s": 3.0})
    assert "dε_proxy/dkmp = 0.293" in text and "dε_proxy/dRm = 1.5" in text
    assert "dε*/" not in text and "dε/" not in text


def test_a_recipe_on_the_default_packings_announces_no_initialisation(tmp_path, monkeypatch):
    """``--recipe paper`` compresses the shipped default packings: no seed 0-7 is missing, an
    unshipped seed is announced once (the message names the shipped seeds)."""
    import io

    from jaxseep import cell as jc
    from jaxseep.cli._common import init_message, missing_cells

    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path / "cache"))  # only the shipped cells
    config = jc.recipe("paper").config
    assert config != config.packing()
    assert missing_cells(range(8), config) == []
    err = io.StringIO()
    assert init_message(range(8), config, stream=err) == [] and err.getvalue() == ""
    assert init_message([0, 40], config, stream=err) == [40]
    assert "shipped: seeds 0-7" in err.getvalue()
