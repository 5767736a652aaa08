"""Smoke tests of the benchmark harness: the analytic and the DEM-ensemble suites end to end at
a tiny size (< 20 s each)."""

import json
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

pytest.importorskip("mpmath")
pytest.importorskip("scipy")


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, ROOT)
    try:
        from benchmarks import analytic_speed_accuracy
    finally:
        sys.path.remove(ROOT)
    return analytic_speed_accuracy


@pytest.mark.slow
def test_analytic_suite_tiny(bench, tmp_path):
    # n_speed = n_acc + 4 corners: the speed part reuses the kernels compiled for accuracy
    res = bench.run(quick=True, out_dir=tmp_path, n_acc=4, n_speed=8, n_grad=3, n_loop=3,
                    processes=1, rounds=1)
    data = json.loads((tmp_path / "analytic_speed_accuracy.json").read_text())
    assert (tmp_path / "analytic_speed_accuracy.png").stat().st_size > 10_000
    assert data["machine"]["cores"] >= 1 and "jax" in data["machine"]
    for key in ("f64_max_rel_err_force<=1e-12", "f64_all_finite", "f64_all_converged",
                "f32_all_finite", "f32_max_rel_err_force<=1e-5"):
        assert data["checks"][key], key
    labels = {r["label"] for r in res["pareto"]}
    assert {"jaxseep Hertz f64", "closed form (linear) f64", "NumPy grid 1e2"} <= labels
    assert all(r["seconds_per_solve"] > 0 for r in res["pareto"])
    assert "| jaxseep Hertz f64 |" in bench.tables(data)


def test_entry_point_lists_suites():
    import subprocess

    out = subprocess.run([sys.executable, "-m", "benchmarks", "--list"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "analytic_speed_accuracy" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "benchmarks", "--only", "no_such_suite"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2


@pytest.mark.slow
def test_dem_ensemble_suite_tiny(tmp_path):
    sys.path.insert(0, ROOT)
    try:
        from benchmarks import dem_ensemble
    finally:
        sys.path.remove(ROOT)
    assert len(set(dem_ensemble.members(32))) == 32  # distinct (seed, ratio) members
    res = dem_ensemble.run(quick=True, out_dir=tmp_path, batch_sizes=(2,), n_steps=25,
                           rounds=1, relax_time=0.01, shared_rebuild=True)
    data = json.loads((tmp_path / "dem_ensemble.json").read_text())
    assert (tmp_path / "dem_ensemble.png").stat().st_size > 10_000
    row = data["rows"][0]
    assert row["B"] == 2 and row["cell_steps"] == 50 and row["flags_all_zero"]
    for mode in ("sequential", "batched", "batched_shared_rebuild"):
        assert row[mode]["cell_steps_per_s_best"] > 0
    reb = row["rebuilds"]  # batched: each member rebuilds when it alone would
    assert reb["batched_per_member"] == reb["sequential_per_member"]
    # shared rebuild: every member rebuilds at each rebuild step
    assert reb["batched_shared_rebuild_tables_built"] == 2 * reb[
        "batched_shared_rebuild_rebuild_steps"]
    assert reb["batched_shared_rebuild_rebuild_steps"] >= max(reb["sequential_per_member"])
    assert row["plate_force_max_rel_diff_batched_vs_sequential"] < 1e-9
    assert row["plate_force_max_rel_diff_batched_shared_rebuild_vs_sequential"] < 1e-9
    assert "not measured" in data["gpu"] and res["machine"]["cores"] >= 1


def test_gpu_script_tiny_on_cpu(tmp_path):
    """benchmarks/gpu.py at its tiny size: both sections run and write their numbers."""
    sys.path.insert(0, ROOT)
    try:
        from benchmarks import gpu
    finally:
        sys.path.remove(ROOT)
    res = gpu.run(tiny=True, out_dir=tmp_path)
    data = json.loads((tmp_path / "gpu.json").read_text())
    assert data["tiny"] and data["backend"] == res["backend"]
    assert "analytic_error" not in data and "dem_error" not in data, data
    for row in data["analytic"]:
        assert row["solves_per_s"] > 0 and row["converged"] == row["N"], row
    dem = data["dem"]
    assert [r["B"] for r in dem["rows"]] == [2] and dem["one_cell"]["flags"] == 0
    for row in dem["rows"]:
        assert row["flags_all_zero"] and row["cell_steps_per_s"] > 0, row
        # member 0 of the batch is the single-cell run: the same steps from the same start
        assert row["member0_position_max_rel_diff"] < 1e-12, row
