"""The neighbour build against brute force, its compaction against NumPy, overflow counts."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import dem
from jaxseep.dem import _neighbors


def _packing(n=300, seed=0):
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] * 0.62
    g = g + rng.normal(scale=0.05, size=g.shape)
    r = np.where(rng.random(n) < 0.2, 0.15, 0.35)
    t = np.where(r < 0.2, dem.MEMBRANE, dem.CYTOPLASM)
    return dem.make_state((g[:, 0], g[:, 1]), r, t)


def _brute_rows(state, skin):
    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    d2 = (x[:, None] - x[None]) ** 2 + (y[:, None] - y[None]) ** 2
    near = d2 < (r[:, None] + r[None] + skin) ** 2
    np.fill_diagonal(near, False)
    return [set(np.flatnonzero(row)) for row in near]


def test_build_lists_exactly_the_pairs_within_the_cutoff():
    state = _packing()
    spec = dem.NeighborSpec.for_state(state)
    nb = jax.jit(lambda s: _neighbors.build(spec, s))(state)
    idx = np.asarray(nb.idx)
    rows = [set(idx[:, i]) - {i} for i in range(state.n)]
    assert rows == _brute_rows(state, spec.skin)
    assert int(nb.max_count) == max(len(s) for s in rows) and not bool(nb.overflow)
    # rows list their partners in candidate order, then point at themselves
    for i in range(state.n):
        k = len(rows[i])
        assert np.all(idx[k:, i] == i)


def test_build_flags_overflow_with_the_counts_a_reallocation_needs():
    state = _packing(seed=1)
    spec = dem.NeighborSpec.for_state(state)
    small = dataclasses.replace(spec, capacity=2, cell_capacity=1)
    nb = jax.jit(lambda s: _neighbors.build(small, s))(state)
    full = jax.jit(lambda s: _neighbors.build(spec, s))(state)
    assert bool(nb.overflow)
    assert int(nb.max_count) <= int(full.max_count)  # pairs lost in full cells are not counted
    # cell occupancy is counted up to 2 cell_capacity + 1: enough to grow past the overflow
    assert int(nb.max_cell) == min(int(full.max_cell), 2 * small.cell_capacity + 1)
    grown = small.grown(int(nb.max_count), int(nb.max_cell))
    assert grown.cell_capacity > small.cell_capacity and grown.capacity > small.capacity


@pytest.mark.parametrize("m_total, capacity", [(5, 3), (32, 8), (36, 8), (70, 12), (108, 40)])
def test_compact_keeps_the_accepted_candidates_in_order_and_counts_them(m_total, capacity):
    # word boundaries (32, 64), rows fuller than the capacity and empty rows are all exercised
    n = 200
    rng = np.random.default_rng(m_total)
    cand = rng.integers(0, n, (m_total, n)).astype(np.int32)
    density = rng.choice([0.0, 0.1, 0.5, 1.0], size=n)
    accept = rng.random((m_total, n)) < density[None, :]
    rows, count = jax.jit(lambda c, a: _neighbors._compact(c, a, capacity))(cand, accept)
    rows, count = np.asarray(rows), np.asarray(count)
    for i in range(n):
        kept = cand[accept[:, i], i]
        assert count[i] == len(kept)
        k = min(len(kept), capacity)
        np.testing.assert_array_equal(rows[:k, i], kept[:k])
        assert np.all(rows[k:, i] == n)


def test_half_tables_hold_each_pair_once_and_point_back_at_it():
    state = _packing(seed=2)
    spec = dem.NeighborSpec.for_state(state)
    assert 0 < spec.half_capacity < spec.capacity
    nb = jax.jit(lambda s: _neighbors.build(spec, s))(state)
    n = state.n
    half = np.asarray(nb.half_idx)
    rev = np.asarray(nb.rev_flat)
    owned = {(i, int(j)) for i in range(n) for j in half[:, i] if j != i}
    pairs = {(i, j) for i, row in enumerate(_brute_rows(state, spec.skin)) for j in row}
    assert {tuple(sorted(p)) for p in owned} == {tuple(sorted(p)) for p in pairs}
    assert len(owned) == len(pairs) // 2  # each pair once
    for j in range(n):  # every pair owned by a partner i is found at its slot in i's row
        found = {(int(f) % n, j) for f in rev[:, j] if f < half.size}
        assert all(half[int(f) // n, int(f) % n] == j for f in rev[:, j] if f < half.size)
        assert found == {(i, jj) for (i, jj) in owned if jj == j}
    assert not bool(nb.overflow) and int(nb.max_half) <= spec.half_capacity


def test_half_table_forces_equal_full_table_forces_and_overflow_grows_it():
    state = _packing(seed=3)
    state = state.replace(vel=tuple(jnp.asarray(np.random.default_rng(0).normal(size=state.n))
                                    for _ in range(2)))
    scene = dem.make_scene(state, law="hertz", dashpot=True)
    full = scene.replace(neighbors=dataclasses.replace(scene.neighbors, half_capacity=0))
    params = dem.Params(dashpot=0.3)
    f_half = dem.total_force(scene, params, state, _neighbors.build(scene.neighbors, state))
    f_full = dem.total_force(full, params, state, _neighbors.build(full.neighbors, state))
    scale = max(float(np.max(np.abs(f))) for f in f_full)
    for a, b in zip(f_half, f_full):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-13 * scale)
    small = dataclasses.replace(scene.neighbors, half_capacity=1)
    nb = _neighbors.build(small, state)
    assert bool(nb.overflow) and int(nb.max_half) > 1
    assert small.grown_for(nb).half_capacity >= int(nb.max_half)


def test_a_build_with_a_lower_half_limit_is_the_table_of_that_capacity():
    state = _packing(seed=12)
    state = state.replace(vel=tuple(jnp.asarray(np.random.default_rng(1).normal(size=state.n))
                                    for _ in range(2)))
    scene = dem.make_scene(state, law="hertz", dashpot=True)
    spec = scene.neighbors
    H, n = spec.half_capacity, state.n
    wide = dataclasses.replace(spec, half_capacity=H + 4)
    build = jax.jit(_neighbors.build, static_argnums=0)
    nb = build(spec, state)
    nw = build(wide, state, jnp.int32(H))
    assert np.asarray(nw.half_idx).shape == (H + 4, n)
    assert np.all(np.asarray(nw.half_idx)[H:] == np.arange(n))  # the rows beyond: empty
    cut = dem.cut_half_tables(nw, H)
    _assert_same_tables(cut, nb)
    for k in ("half_rsum", "half_reff", "half_kind"):
        np.testing.assert_array_equal(np.asarray(getattr(cut, k)), np.asarray(getattr(nb, k)))
    params = dem.Params(dashpot=0.3)
    for a, b in zip(dem.total_force(scene, params, state, cut),
                    dem.total_force(scene, params, state, nb)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # the limit, not the rows, is the capacity that overflows
    low = build(wide, state, jnp.int32(1))
    assert bool(low.overflow) and int(low.max_half) == int(nb.max_half) > 1
    _assert_same_tables(dem.cut_half_tables(low, 1),
                        _neighbors.build(dataclasses.replace(spec, half_capacity=1), state))
    # batched: the cut keeps the member axis
    both = jax.vmap(lambda s: _neighbors.build(wide, s, H))(dem.stack_trees([state, state]))
    _assert_same_tables(jax.tree.map(lambda x: x[1], dem.cut_half_tables(both, H)), nb)


def _tables(nb):
    return {k: np.asarray(getattr(nb, k)) for k in
            ("idx", "rsum", "reff", "kind", "half_idx", "rev_flat", "max_count", "max_cell",
             "max_half", "overflow")}


def _assert_same_tables(a, b):
    ta, tb = _tables(a), _tables(b)
    for k in ta:
        np.testing.assert_array_equal(ta[k], tb[k], err_msg=k)


def _moved(state, seed, scale=0.2, shift=(0.37, -0.21)):
    rng = np.random.default_rng(seed)
    return state.replace(pos=tuple(p + s + scale * rng.standard_normal(state.n)
                                   for p, s in zip(state.pos, shift)))


def test_fitted_grid_builds_the_tables_of_the_static_grid_fitted_to_the_anchor():
    state = _packing(seed=4)
    static = dem.NeighborSpec.for_state(state)
    fitted = static.fitted(tuple(s + 7 for s in static.shape))
    anchored = fitted.anchor(state)
    np.testing.assert_array_equal(np.asarray(anchored.neighbor_grid),
                                  [static.origin, static.shape])
    build = jax.jit(_neighbors.build, static_argnums=0)
    _assert_same_tables(build(fitted, anchored), build(static, state))
    # the anchor travels with the state: after the particles moved (some out of the grid), a
    # table is still built on the anchored grid, not on one fitted to the new positions
    moved = _moved(anchored, 5)
    _assert_same_tables(build(fitted, moved), build(static, moved.replace(neighbor_grid=None)))
    refit = dem.NeighborSpec.for_state(moved)
    assert refit.origin != static.origin
    rows = np.asarray(build(fitted, moved).idx)
    other = np.asarray(build(refit, moved.replace(neighbor_grid=None)).idx)
    # same pairs, but another grid lists them in another order (the order of the force sums)
    assert [set(c) for c in rows.T] == [set(c) for c in other.T]
    assert not np.array_equal(rows, other)


def test_packings_of_one_fitted_spec_share_one_compiled_build():
    a, b = _packing(seed=6), _moved(_packing(seed=7), 8, scale=0.05, shift=(1.3, 0.4))
    spec_a, spec_b = dem.NeighborSpec.for_state(a), dem.NeighborSpec.for_state(b)
    assert spec_a.origin != spec_b.origin
    shape = tuple(max(x, y) + 2 for x, y in zip(spec_a.shape, spec_b.shape))
    sizes = {f: max(getattr(spec_a, f), getattr(spec_b, f))
             for f in ("capacity", "cell_capacity", "half_capacity")}
    fa = dataclasses.replace(spec_a, **sizes).fitted(shape)
    fb = dataclasses.replace(spec_b, **sizes).fitted(shape)
    assert fa == fb and hash(fa) == hash(fb)
    build = jax.jit(lambda spec, s: _neighbors.build(spec, s), static_argnums=0)
    nb_a, nb_b = build(fa, fa.anchor(a)), build(fb, fb.anchor(b))
    assert build._cache_size() == 1  # one program for both packings
    _assert_same_tables(nb_a, _neighbors.build(dataclasses.replace(spec_a, **sizes), a))
    _assert_same_tables(nb_b, _neighbors.build(dataclasses.replace(spec_b, **sizes), b))


def test_a_state_without_anchor_is_fitted_at_the_build_and_vmap_keeps_each_members_grid():
    states = [_packing(seed=9), _moved(_packing(seed=9), 10, scale=0.03, shift=(2.1, 0.9))]
    statics = [dem.NeighborSpec.for_state(s, half_capacity=8) for s in states]
    fitted = statics[0].fitted((40, 40))
    for s, st in zip(states, statics):  # traced fit: the grid NumPy fits, cut to the shape
        _assert_same_tables(jax.jit(lambda x: _neighbors.build(fitted, x))(s),
                            _neighbors.build(st, s))
    batch = dem.stack_trees([fitted.anchor(s) for s in states])
    nb = jax.vmap(lambda s: _neighbors.build(fitted, s))(batch)
    for m, (s, st) in enumerate(zip(states, statics)):
        _assert_same_tables(jax.tree.map(lambda x: x[m], nb), _neighbors.build(st, s))


def test_a_fitted_grid_cut_to_its_shape_still_finds_every_pair():
    state = _packing(seed=11)
    static = dem.NeighborSpec.for_state(state)
    half = tuple(c // 2 for c in static.shape)
    cut = static.fitted(half)
    anchored = cut.anchor(state)
    assert np.asarray(anchored.neighbor_grid)[1].tolist() == list(half)
    build = jax.jit(_neighbors.build, static_argnums=0)
    nb = build(cut, anchored)
    for _ in range(8):  # the border cells fill up: grown as the driver grows them
        if not bool(nb.overflow):
            break
        cut = cut.grown_for(nb)
        nb = build(cut, anchored)
    assert cut.is_fitted and cut.shape == half and cut.cell_capacity > static.cell_capacity
    rows = [set(np.asarray(nb.idx)[:, i]) - {i} for i in range(state.n)]
    assert rows == _brute_rows(state, static.skin) and not bool(nb.overflow)


def test_a_static_spec_leaves_the_state_alone_and_bad_grids_are_refused():
    state = _packing(seed=12)
    static = dem.NeighborSpec.for_state(state)
    assert static.anchor(state) is state and not static.is_fitted
    assert static.fitted(static.shape).is_fitted
    with pytest.raises(ValueError, match="shape"):
        static.fitted((3,))
    with pytest.raises(ValueError, match="shape"):
        static.fitted((0, 4))
