"""Bad input to the CLI is refused before any work: one line naming the option, exit 2, never a
traceback, never exit 0 with a non-finite number."""

import pytest

from jaxseep.cli import main

REFUSED = [
    (["sweep", "--kmp", "1:2:inf", "--kmm", "1", "--rm", "1", "--rp", "1"], "--kmp"),
    (["sweep", "--kmp", "1e3:1e7:1e9", "--kmm", "1", "--rm", "1", "--rp", "1"], "--kmp"),
    (["sweep", "--kmp", "1e3:1e7:1e5", "--kmm", "1", "--rm", "1", "--rp", "1:2:1e5"], "grid"),
    (["sweep", "--dem", "--kmp-ratio", "1:2:inf"], "--kmp-ratio"),
    (["sweep", "--dem", "--seeds", "1000000"], "--seeds"),
    (["cell", "--small", "--seeds", "1000000000000"], "--seeds"),
    (["cell", "--small", "--grad", "--grad-window", "-1"], "--grad-window"),
    (["cell", "--small", "--checkpoint", "{tmp}/none.npz", "--resume"], "--checkpoint"),
    (["cell", "--small", "--checkpoint", "{tmp}"], "--checkpoint"),
    (["cell", "--small", "--out", "{tmp}/file.txt"], "--out"),
    (["cell", "init", "--small", "--out", "{tmp}"], "--out"),
    (["cell", "--small", "--dt", "1e-12"], "dt"),
    (["max-force", "--kmp", "1e5", "--kmm", "1e5", "--rm", "1e-6", "--rp", "1e308", "--json"],
     "rp"),
]


@pytest.mark.parametrize("argv,name", REFUSED, ids=[" ".join(a[:4]) for a, _ in REFUSED])
def test_bad_input_is_refused_in_one_line_naming_the_option(argv, name, tmp_path, capsys):
    (tmp_path / "file.txt").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and name in err and "Traceback" not in err
