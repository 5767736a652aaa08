"""DEM ensembles in jaxseep.sweep: seeds x ratios in one vmapped call, sharded."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEEDS, RATIOS = (0, 1), (0.0593, 0.0762)
KW = dict(plate_speed=0.25, eps_max=0.7)

SCRIPT = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
from jaxseep.cell import CellConfig
from jaxseep.sweep import sweep_cell
r = sweep_cell({seeds}, {ratios}, config=CellConfig.small(), **{kw})
print(json.dumps({{"devices": r.devices, "n_jax": len(jax.devices()),
                  "eps_star": r["eps_star"].tolist(), "eps_proxy": r["eps_proxy"].tolist()}}))
"""


@pytest.fixture(scope="module")
def unsharded():
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import sweep_cell

    return sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), **KW)


@pytest.mark.slow  # a long module: scheduled among the first (tests/conftest.py)
def test_ensemble_matches_one_run_at_a_time(unsharded):
    from jaxseep.cell import CellConfig, load_cell
    from jaxseep import cell as P

    r = unsharded
    assert r["eps_star"].shape == (2, 2) and list(r.axes) == ["seed", "kmp_ratio"]
    for i, s in enumerate(SEEDS):
        cell = load_cell(s, CellConfig.small())
        for j, ratio in enumerate(RATIOS):
            one = P.run_proxies(P.proxy_setup(cell, ratio, **KW))
            np.testing.assert_allclose(r["eps_star"][i, j], float(one.eps_exact), rtol=1e-9)
            np.testing.assert_allclose(r["eps_proxy"][i, j], float(one.eps_event), rtol=1e-7)
    assert np.all(r["eps_star"][:, 1] > r["eps_star"][:, 0])  # ε* grows with kmp/kmm
    assert np.all(r["steps"] > 0)


def test_sharded_over_four_cpu_devices_gives_the_same_numbers(unsharded):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    code = SCRIPT.format(seeds=list(SEEDS), ratios=list(RATIOS), kw=KW)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["devices"] == 4 and out["n_jax"] == 4
    np.testing.assert_allclose(out["eps_star"], unsharded["eps_star"], rtol=1e-9)
    np.testing.assert_allclose(out["eps_proxy"], unsharded["eps_proxy"], rtol=1e-7)


# ---------------------------------------------------------------------------------------------
# proxies=False: the members are plain compressions (issue 29), the ε* of jaxseep.cell.compress


def _compressions():
    from jaxseep.cell import CellConfig, compress, load_cell

    return [[compress(load_cell(s, CellConfig.small()), r, **KW) for r in RATIOS] for s in SEEDS]


@pytest.fixture(scope="module")
def exact_only(tmp_path_factory):
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import sweep_cell

    table = tmp_path_factory.mktemp("exact_only") / "members.jsonl"
    r = sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), workers=1, table=str(table),
                   proxies=False, **KW)
    return r, table


@pytest.mark.slow  # four compressions of the small cell, then four more to compare
def test_exact_only_members_are_compress_bit_for_bit(exact_only):
    r, _ = exact_only
    assert set(r.values) == {"eps_star", "seeped_before", "steps"}
    assert r.fixed["proxies"] is False and r.fixed["strategy"] == "fanout"
    for i, row in enumerate(_compressions()):
        for j, c in enumerate(row):
            assert c.status == "seeped"
            assert r["eps_star"][i, j] == c.eps_star  # bit for bit
            assert r["steps"][i, j] == c.steps and not r["seeped_before"][i, j]
    stats = r.ensemble()
    assert stats["n"].tolist() == [2, 2] and stats["n_held"].tolist() == [0, 0]
    table = r.to_table()
    assert "eps_proxy" not in table and table["eps_star"].tolist() == r["eps_star"].ravel().tolist()


@pytest.mark.slow  # two worker processes, each compiling the compression
def test_exact_only_over_two_workers_is_the_same_table(exact_only):
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import sweep_cell

    two = sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), workers=2, proxies=False, **KW)
    assert two.devices == 2
    np.testing.assert_array_equal(two["eps_star"], exact_only[0]["eps_star"])
    np.testing.assert_array_equal(two["steps"], exact_only[0]["steps"])


def test_partial_table_keys_tell_exact_only_members_from_proxies_members():
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import _cell_key, _cell_key_exact

    member = (0, 0.0593, CellConfig.small(), tuple(sorted(KW.items())))
    assert _cell_key(member) != _cell_key_exact(member)
    assert json.loads(_cell_key_exact(member))["run"] == "exact"
    assert "run" not in json.loads(_cell_key(member))


@pytest.mark.slow  # uses the exact-only fixture's table
def test_a_table_of_one_kind_is_refused_by_a_run_of_the_other(exact_only, monkeypatch):
    from jaxseep import cell as P
    from jaxseep.cell import CellConfig
    from jaxseep.sweep import sweep_cell

    _, table = exact_only
    monkeypatch.setattr(P, "run_proxies", lambda *a, **k: pytest.fail("a member ran"))
    with pytest.raises(ValueError, match="table"):
        sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), workers=1, table=str(table), **KW)
    # the same run again reads every member from the table: nothing reruns
    monkeypatch.setattr(P, "compress", lambda *a, **k: pytest.fail("a member reran"))
    again = sweep_cell(SEEDS, RATIOS, config=CellConfig.small(), workers=1, table=str(table),
                       proxies=False, **KW)
    np.testing.assert_array_equal(again["eps_star"], exact_only[0]["eps_star"])


@pytest.mark.parametrize("kw, name", [
    (dict(proxies="no"), "proxies"),
    (dict(proxies=False, strategy="vmap"), "proxies"),
    (dict(proxies=False, devices=["cpu"]), "devices"),
    (dict(proxies=False, stop_early=False), "stop_early"),
    (dict(proxies=False, proxy=None), "proxy"),
    (dict(proxies=False, plate_speed=-1.0), "plate_speed"),
    (dict(proxies=False, relax_tme=1.0), "relax_tme"),
])
def test_exact_only_bad_input_is_refused_before_any_work(kw, name, monkeypatch):
    import jaxseep.cell
    from jaxseep.sweep import sweep_cell

    monkeypatch.setattr(jaxseep.cell, "load_cell", lambda *a, **k: pytest.fail("a cell loaded"))
    with pytest.raises(ValueError, match=name):
        sweep_cell(SEEDS, RATIOS, config=jaxseep.cell.CellConfig.small(), workers=1, **kw)
