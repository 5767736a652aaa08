"""``jaxseep figures`` and ``jaxseep advise``."""

import json

import pytest

from jaxseep.cli import main

BASE = ["--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e-6"]


def test_figures_only_writes_the_requested_files(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p.rsplit("/", 1)[-1] for p in out["files"]] == ["fig5.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig5.png"]
    assert (tmp_path / "fig5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figures_palette_png_is_small(tmp_path):
    from PIL import Image

    assert main(["figures", "--out", str(tmp_path), "--only", "5", "--palette"]) == 0
    with Image.open(tmp_path / "fig5.png") as image:
        assert image.mode == "P" and image.size == (2760, 1080)  # 9.2 x 3.6 in at 300 dpi


def test_figures_svg(tmp_path):
    assert main(["figures", "--out", str(tmp_path), "--only", "fig6", "--format", "svg"]) == 0
    assert (tmp_path / "fig6.svg").read_text().lstrip().startswith(("<?xml", "<svg"))


@pytest.mark.parametrize("args, needle", [
    (["--only", "3,x"], "--only"),
    (["--only", "10"], "no figure 10"),
    (["--format", "jpg"], "--format"),
])
def test_figures_bad_arguments_exit_2_with_one_line(tmp_path, capsys, args, needle):
    try:
        code = main(["figures", "--out", str(tmp_path / "x"), *args])
    except SystemExit as stop:  # argparse's own errors
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("args, needle", [
    (["--out", "{tmp}/file.txt"], "--out"),  # an existing file
    (["--out", "{tmp}/file.txt/x.png"], "--out"),  # a parent that is a file
    (["--out", "{tmp}/file.txt/x/out"], "--out"),
    (["--dpi", "1e308"], "--dpi"),
    (["--dpi", "1e-308"], "--dpi"),
    (["--dpi", "5"], "--dpi"),
    (["--dpi", "nan"], "--dpi"),
])
def test_figures_bad_out_or_dpi_is_refused_before_any_figure(tmp_path, capsys, monkeypatch,
                                                             args, needle):
    import jaxseep.plots

    monkeypatch.setattr(jaxseep.plots, "save_figures",
                        lambda *a, **k: pytest.fail("figures computed on a bad input"))
    (tmp_path / "file.txt").write_text("x")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    try:
        code = main(["figures", "--out", str(tmp_path / "x"), *args])
    except SystemExit as stop:  # argparse's own errors
        code = stop.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert (tmp_path / "file.txt").read_text() == "x" and not (tmp_path / "x").exists()


def test_advise_json_contract(capsys):
    assert main(["advise", *BASE, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("elasticity", "max_gain"):
        assert set(out[key]) == {"kmp", "kmm", "rm", "rp"}
    e = out["elasticity"]
    assert e["kmp"] + e["kmm"] == pytest.approx(1.0, abs=1e-10)
    assert e["rm"] + e["rp"] == pytest.approx(2.0, abs=1e-10)
    assert e["kmp"] == pytest.approx(2 / 3, rel=1e-10)  # 1/(1+c), c = 1/2 for equal radii
    assert out["max_gain"]["kmp"] == pytest.approx(3.0, rel=1e-10)  # (1+c)/c
    assert out["max_gain"]["kmm"] == pytest.approx(1.5, rel=1e-10)  # 1+c
    assert out["max_gain"]["rp"] is None  # C1: no bound in Rp
    assert out["max_gain"]["rm"] > 1 and out["best_rm"] / 1e-6 == pytest.approx(2.69, rel=0.01)
    assert out["ranking"][0] == "rp" and out["ranking"].index("kmp") < out["ranking"].index("kmm")


def test_advise_text_names_the_levers_and_limits(capsys):
    assert main(["advise", "--kmp", "1e3", "--kmm", "1e5", "--rm", "3e-6", "--rp", "1e-6",
                 "--step", "5"]) == 0
    text = capsys.readouterr().out
    assert "raising kmp by 5% raises max Fseep by" in text
    assert "lowering rm by 5%" in text  # soft contact: rm = 3 rp is past the optimum 1.58 rp
    assert "rigid-contact limit" in text and "rigid-membrane limit" in text
    assert "no bound" in text


def test_advise_bad_input_exits_2(capsys):
    assert main(["advise", *BASE, "--step", "150"]) == 2
    assert "--step" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(["advise", "--kmp", "-1", "--kmm", "1", "--rm", "1", "--rp", "1"])
    assert stop.value.code == 2


def test_advise_3d_pore(capsys):
    """With a pore of 4 particles a large rm opens the pore: still an optimal rm, below rp."""
    assert main(["advise", *BASE, "--pore", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pore"] == 4 and out["direction"]["rm"] == -1
    assert 0.3e-6 < out["best_rm"] < 1e-6 and out["max_gain"]["rm"] > 1.0
    small_probe = ["--kmp", "1", "--kmm", "1", "--rm", "1", "--rp", "0.1", "--pore", "6"]
    assert main(["advise", *small_probe]) == 2
    assert "passes without touching" in capsys.readouterr().err


def test_cli_lists_agree_with_the_library():
    from jaxseep import plots
    from jaxseep.cli import _figures as _cli

    assert tuple(sorted(plots.FIGURES)) == _cli._FIGURE_NUMBERS
    assert tuple(plots.FORMATS) == _cli._FORMATS
