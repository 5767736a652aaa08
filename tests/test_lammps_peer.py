"""The LAMMPS peer of benchmarks/dem_speed.py: its input files (always), and its trajectory
against the NumPy reference of the same physics (only where LAMMPS is found: LAMMPS_VENV, see
benchmarks/_lammps_peer.py; skipped otherwise, as in CI)."""

import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def mods():
    sys.path.insert(0, ROOT)
    try:
        from benchmarks import _lammps_peer, dem_speed
    finally:
        sys.path.remove(ROOT)
    return _lammps_peer, dem_speed


@pytest.fixture(scope="module")
def system(mods):
    _, ds = mods
    state, pk = ds.cell_like_system()
    pk["dt"] = 0.02  # below half the critical step of this system (0.033 there)
    return state, pk


KN = ((1, 1, 7.5), (1, 2, 0.63), (2, 2, 3.5))  # k_pair * Reff: 100 * 0.075, 6 * 0.105, 20 * 0.175


def test_inputs(mods, system, tmp_path):
    lp, _ = mods
    state, pk = system
    lp.write_inputs(str(tmp_path), state, pk, 10, skin=0.105, contact="granular")
    script = (tmp_path / "in.cell").read_text()
    for a, b, kn in KN:
        line = next(s for s in script.splitlines() if s.startswith(f"pair_coeff {a} {b} "))
        assert float(line.split()[4]) == pytest.approx(kn, rel=1e-15)
        assert "damping velocity" in line and "linear_nohistory 0.0 0.0" in line
    path, ext = lp.write_inputs(str(tmp_path), state, pk, 10, skin=0.105)  # contact="hybrid"
    script = open(path).read()
    data = (tmp_path / "data.cell").read_text()
    assert "1055 atoms" in data and "155 bonds" in data and "1 bond types" in data
    # pair_style hybrid gran/hooke kn NULL gamman NULL 0.0 0 (x3), gamman = dashpot / meff
    style = next(s for s in script.splitlines() if s.startswith("pair_style ")).split()
    assert style[1] == "hybrid" and style[2::7] == ["gran/hooke"] * 3
    m = {1: np.pi * 0.15**2, 2: np.pi * 0.35**2}
    for k, (a, b, kn) in enumerate(KN):
        assert float(style[3 + 7 * k]) == pytest.approx(kn, rel=1e-15)
        meff = m[a] * m[b] / (m[a] + m[b])
        assert float(style[5 + 7 * k]) * meff == pytest.approx(pk["dashpot"], rel=1e-14)
        assert style[7 + 7 * k] == "0.0"  # no friction
        assert f"pair_coeff {a} {b} gran/hooke {k + 1}" in script
    kb = float(next(s for s in script.splitlines() if s.startswith("bond_coeff 1 ")).split()[2])
    assert kb == pytest.approx(100.0 * 0.15 / 4, rel=1e-15)  # E = K (r - r0)^2
    assert ext > 0  # every bond stretched: the harmonic bond is then the engine's law
    assert "neighbor 0.105 bin" in script and "timestep 0.02" in script


def test_trajectory_matches_numpy(mods, system):
    lp, ds = mods
    if not lp.lammps_available():
        pytest.skip("LAMMPS not found (optional peer: LAMMPS_VENV, see benchmarks/_lammps_peer.py)")
    state, pk = system
    n = 20
    ref = ds.numpy_dense_steps(state, pk, n)
    for contact in ("hybrid", "granular"):
        x, y, info = lp.lammps_trajectory(state, pk, n, skin=0.105, contact=contact)
        assert info["steps"] == n and min(info["min_bond_extension"]) > 0
        assert max(np.max(np.abs(x - ref[0])), np.max(np.abs(y - ref[1]))) < 1e-12, contact
