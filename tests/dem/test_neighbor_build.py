"""The neighbour build against brute force: both compaction strategies, overflow counts."""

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


@pytest.mark.parametrize("max_selects", [2048, 0])  # select chain, matmul + scatter
def test_build_lists_exactly_the_pairs_within_the_cutoff(max_selects, monkeypatch):
    state = _packing()
    spec = dem.NeighborSpec.for_state(state)
    monkeypatch.setattr(_neighbors._compact, "__defaults__", (max_selects,))
    nb = jax.jit(lambda s: _neighbors.build(spec, s))(state)
    idx = np.asarray(nb.idx)
    rows = [set(idx[:, i]) - {i} for i in range(state.n)]
    assert rows == _brute_rows(state, spec.skin)
    assert int(nb.max_count) == max(len(s) for s in rows) and not bool(nb.overflow)
    # rows list their partners in candidate order, then point at themselves
    for i in range(state.n):
        k = len(rows[i])
        assert np.all(idx[k:, i] == i)


@pytest.mark.parametrize("max_selects", [2048, 0])
def test_build_flags_overflow_with_the_counts_a_reallocation_needs(max_selects, monkeypatch):
    state = _packing(seed=1)
    spec = dem.NeighborSpec.for_state(state)
    small = dataclasses.replace(spec, capacity=2, cell_capacity=1)
    monkeypatch.setattr(_neighbors._compact, "__defaults__", (max_selects,))
    nb = jax.jit(lambda s: _neighbors.build(small, s))(state)
    full = jax.jit(lambda s: _neighbors.build(spec, s))(state)
    assert bool(nb.overflow)
    assert int(nb.max_count) <= int(full.max_count)  # pairs lost in full cells are not counted
    # cell occupancy is counted up to 2 cell_capacity + 1: enough to grow past the overflow
    assert int(nb.max_cell) == min(int(full.max_cell), 2 * small.cell_capacity + 1)
    grown = small.grown(int(nb.max_count), int(nb.max_cell))
    assert grown.cell_capacity > small.cell_capacity and grown.capacity > small.capacity
