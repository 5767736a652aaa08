"""Checkpoints round-trip exactly and bad ones are refused; XYZ frames are well formed."""

import numpy as np
import pytest

from jaxseep import dem
from jaxseep.dem import io

from _dem_scenes import mini_cell


def test_checkpoint_round_trips_every_field_and_resumed_run_equals_uninterrupted(tmp_path):
    state = mini_cell()
    scene = dem.make_scene(state, law="linear", integrator="verlet", bonds=True)
    params = dem.Params(kmp=20.0, kmm=50.0, k_membrane=50.0, k_cytoplasm=20.0, dt=1.0)
    params = params.replace(dt=0.3 * float(dem.critical_dt(scene, params, state)))
    whole = dem.run(scene, params, state, 200, chunk_steps=100)
    half = dem.run(scene, params, state, 100, chunk_steps=100)
    path = io.save_state(tmp_path / "half", half.state, meta={"scene": "mini"})
    loaded = io.load_state(path, n=state.n, dim=2, meta={"scene": "mini"})
    for a, b in zip(jax_leaves(loaded), jax_leaves(half.state)):
        np.testing.assert_array_equal(a, b)
    resumed = dem.run(scene, params, loaded, 100, chunk_steps=100)
    for a, b in zip(resumed.state.pos, whole.state.pos):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def jax_leaves(tree):
    import jax

    return [np.asarray(x) for x in jax.tree.leaves(tree)]


def test_corrupt_or_mismatched_checkpoints_are_refused(tmp_path):
    state = mini_cell()
    path = io.save_state(tmp_path / "s.npz", state, meta={"kmp": 1.0})
    with pytest.raises(ValueError, match="particles"):
        io.load_state(path, n=state.n + 1)
    with pytest.raises(ValueError, match="kmp"):
        io.load_state(path, meta={"kmp": 2.0})
    data = dict(np.load(path))
    data["pos_0"] = data["pos_0"] + 1.0
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    with pytest.raises(ValueError, match="corrupt"):
        io.load_state(bad)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="corrupt or truncated"):
        io.load_state(junk)
    with pytest.raises(ValueError, match="no such file"):
        io.load_state(tmp_path / "missing.npz")


def test_xyz_frame_lists_active_particles(tmp_path):
    state = mini_cell()
    path = tmp_path / "t.xyz"
    io.write_xyz(path, state)
    io.write_xyz(path, state, append=True)
    lines = path.read_text().splitlines()
    assert lines[0] == str(state.n) and "Properties=species:S:1:pos:R:3" in lines[1]
    assert len(lines) == 2 * (state.n + 2)
    assert lines[2].split()[0] == "Mg" and len(lines[2].split()) == 14


def test_writers_of_the_same_file_at_once_leave_one_whole_file(tmp_path):
    """Parallel jobs filling one cache: every writer renames its own temporary file into place,
    so the file read afterwards is one writer's whole file and no temporary file is left."""
    import threading

    path = tmp_path / "shared.npz"
    payloads = [np.full(200_000, k, np.float64) for k in range(6)]
    threads = [threading.Thread(target=io.save_npz, args=(path, "test", {"k": k}, {"a": a}))
               for k, a in enumerate(payloads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    meta, arrays = io.load_npz(path, "test")
    np.testing.assert_array_equal(arrays["a"], payloads[meta["k"]])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared.npz"]
