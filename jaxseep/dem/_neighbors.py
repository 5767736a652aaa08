"""Neighbour lists: cell list -> fixed-capacity neighbour table with a skin.

A neighbour table ``idx`` of shape ``(K, N)`` (slot-major) lists, for each particle ``i``, the
particles ``j`` whose centres were closer than ``r_i + r_j + skin`` when the table was built;
empty slots hold ``i`` itself. It is a *full* list (each pair appears in both rows), so that forces are summed along the
row with gathers only: scatter-adds are slow on CPU.

Building goes through a uniform cell grid (cells of side ``2 r_max + skin``): particles are
sorted by cell, each cell keeps at most ``cell_capacity`` particles, and each particle tests
the ``3^dim`` cells around its own (see :func:`build`). Coordinates outside the grid are clipped
into its border cells, which keeps the search exact (clipping never separates two neighbours by
more than one cell) at the price of fuller border cells.

The grid is either static (``NeighborSpec.origin`` and ``shape``: part of the compiled program)
or *fitted* (``origin`` None, :meth:`NeighborSpec.fitted`): then ``shape`` is only the largest
grid, and the grid itself (its origin and cells per axis, the rule of
:meth:`NeighborSpec.for_state`) is data, fitted to a packing once by
:meth:`NeighborSpec.anchor` and carried by the state (``State.neighbor_grid``) through the runs
that start from it. Every packing of a recipe then runs the same compiled programs, and its
tables are those of the static grid fitted to it, slot for slot: a row lists its partners by
rank in their cell, then by the cell's offset (:func:`build`), so the order of a particle's
force sum depends on which cell each particle falls in, that is on the grid. If a cell or a row overflows, the table is
flagged (``overflow``) and the counts needed are recorded (``max_count``, ``max_cell``): the
driver then reallocates larger capacities and reruns the chunk, so a contact is never lost
silently.

Inside a run the table is rebuilt when ``2 max_i (|dx_i| + dr_i) > skin`` since the last build
(displacements ``dx`` and radius growth ``dr``): until then no pair can have come into contact
unseen. Tiny scenes skip all this and use the all-pairs table (:func:`all_pairs`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.dem._fusion import materialize

__all__ = ["NeighborSpec", "NeighborList", "all_pairs", "build", "update", "allocate",
           "cut_half_tables"]


@dataclasses.dataclass(frozen=True)
class NeighborSpec:
    """Static description of a neighbour list (hashable).

    ``skin`` [µm]; ``capacity`` K (slots per particle); ``cell_capacity`` (particles per cell);
    ``cell_size`` [µm], ``origin`` [µm] and ``shape`` (cells per axis) of the grid;
    ``half_capacity`` H: slots of the half tables (each pair once, see :class:`NeighborList`),
    0 for none (contacts then use the full table).

    ``origin`` None: a fitted grid (:meth:`fitted`); ``shape`` is then the largest grid the
    programs hold, and the grid in force is the state's ``neighbor_grid`` (:meth:`anchor`), or,
    for a state without one, the grid fitted to it at each build.
    """

    skin: float
    capacity: int
    cell_capacity: int
    cell_size: float
    origin: Optional[Tuple[float, ...]]
    shape: Tuple[int, ...]
    half_capacity: int = 0

    def __post_init__(self):
        if not (self.skin > 0):
            raise ValueError(f"skin: must be positive, got {self.skin}")
        if self.capacity < 1 or self.cell_capacity < 1:
            raise ValueError("capacity and cell_capacity must be at least 1")
        if self.origin is not None and len(self.origin) != len(self.shape):
            raise ValueError("origin and shape must have one entry per axis")
        if any(int(c) < 1 for c in self.shape):
            raise ValueError(f"shape: at least one cell per axis, got {self.shape}")

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    def grown(self, max_count: int, max_cell: int, max_half: int = 0) -> "NeighborSpec":
        """A spec large enough for the recorded counts, with head room (x1.25)."""
        capacity = self.capacity
        if max_count > capacity:
            capacity = max(int(math.ceil(1.25 * max_count)), capacity + 2)
        cell_capacity = self.cell_capacity
        if max_cell > cell_capacity:
            cell_capacity = max(int(math.ceil(1.25 * max_cell)), cell_capacity + 1)
        half = self.half_capacity
        if half and max_half > half:
            half = max(int(math.ceil(1.25 * max_half)), half + 1)
        return dataclasses.replace(self, capacity=capacity, cell_capacity=cell_capacity,
                                   half_capacity=half)

    def grown_for(self, counts) -> "NeighborSpec":
        """:meth:`grown` for the counts recorded by ``counts`` (a :class:`NeighborList`, or any
        object with ``max_count``, ``max_cell`` and ``max_half``; batched arrays are reduced)."""
        return self.grown(*(int(np.max(np.asarray(getattr(counts, f))))
                            for f in ("max_count", "max_cell", "max_half")))

    @classmethod
    def for_state(cls, state, *, skin: Optional[float] = None, margin: Optional[float] = None,
                  capacity: Optional[int] = None, cell_capacity: Optional[int] = None,
                  half_capacity: Optional[int] = None,
                  headroom: float = 1.25) -> "NeighborSpec":
        """A spec sized for ``state`` (concrete values): grid around the particles with a margin
        (default: a quarter of the extent plus one cell), capacities measured on ``state``
        times ``headroom`` unless given (``half_capacity=0``: no half tables). Cells are sized
        for ``radius_target`` (growth)."""
        r_max = float(np.max(np.maximum(np.asarray(state.radius),
                                        np.asarray(state.radius_target))))
        skin = 0.3 * r_max if skin is None else float(skin)
        cell_size = 2.0 * r_max + skin
        pos = [np.asarray(p) for p in state.pos]
        lo, shape = _fit_grid(pos, cell_size, margin)
        # size the capacities on the concrete state with NumPy (no compilation needed)
        alive = np.asarray(state.alive)
        cid = 0
        stride = 1
        for p, l, s in zip(pos, lo, shape):
            cid = cid + np.clip(np.floor((p - l) / cell_size).astype(np.int64), 0, s - 1) * stride
            stride *= s
        max_cell = int(np.bincount(np.asarray(cid)[alive]).max()) if alive.any() else 1
        max_count, max_half = _max_neighbor_count(pos, np.asarray(state.radius), alive, skin)
        if cell_capacity is None:
            cell_capacity = max(2, int(math.ceil(headroom * max_cell)))
        if capacity is None:
            capacity = max(2, int(math.ceil(headroom * max_count)))
        if half_capacity is None:
            half_capacity = min(int(capacity), max(2, int(math.ceil(headroom * max_half))))
        return cls(skin=skin, capacity=int(capacity), cell_capacity=int(cell_capacity),
                   cell_size=cell_size, origin=tuple(float(x) for x in lo), shape=shape,
                   half_capacity=int(half_capacity))

    @property
    def is_fitted(self) -> bool:
        """Whether the grid is fitted to each packing (:meth:`fitted`), not static."""
        return self.origin is None

    def fitted(self, shape: Tuple[int, ...]) -> "NeighborSpec":
        """This spec with a fitted grid of at most ``shape`` cells per axis: the grid is no
        longer part of the compiled programs, so packings that differ only in where their
        particles lie share them. The grid of a packing is the one :meth:`for_state` (default
        margin) would make for it, cut to ``shape`` where it is larger (the search stays
        exact: particles outside are clipped into the border cells)."""
        shape = tuple(int(c) for c in shape)
        if len(shape) != len(self.shape):
            raise ValueError(f"shape: one entry per axis ({len(self.shape)}), got {shape}")
        return dataclasses.replace(self, origin=None, shape=shape)

    def grid_of(self, state) -> np.ndarray:
        """The grid of ``state`` (concrete values) for this spec, as ``State.neighbor_grid``
        holds it: a ``(2, dim)`` array, row 0 the origin [µm], row 1 the cells per axis (whole
        numbers), in the state's floating type. A static grid is returned as it is; a fitted
        one is :meth:`for_state`'s rule on ``state``'s positions, cut to :attr:`shape`."""
        dtype = np.asarray(state.radius).dtype
        if self.origin is not None:
            return np.array([self.origin, self.shape], dtype)
        lo, shape = _fit_grid([np.asarray(p) for p in state.pos], self.cell_size)
        return np.array([lo, np.minimum(shape, self.shape)], dtype)

    def anchor(self, state):
        """``state`` with its fitted grid (:meth:`grid_of`) in ``neighbor_grid``: every table
        built for this spec from ``state`` and from the states a run carries it to is built on
        that grid, however far the particles move or whichever state a table is reallocated
        from. A static spec returns ``state`` unchanged."""
        if self.origin is not None:
            return state
        # device_put: no program compiled for the transfer (jnp.asarray would compile one)
        return state.replace(neighbor_grid=jax.device_put(self.grid_of(state)))


def _fit_grid(pos, cell_size, margin=None):
    """The grid around particles at ``pos`` (NumPy arrays per axis): their bounding box
    widened by ``margin`` (default: a quarter of the largest extent plus one cell) on every
    side; its lower corner and cells per axis."""
    lo = np.array([p.min() for p in pos])
    hi = np.array([p.max() for p in pos])
    if margin is None:
        margin = 0.25 * float(np.max(hi - lo)) + cell_size
    lo = lo - margin
    hi = hi + margin
    shape = tuple(int(max(1, math.ceil((h - l) / cell_size))) for l, h in zip(lo, hi))
    return lo, shape


def _fit_grid_traced(spec: NeighborSpec, pos):
    """:func:`_fit_grid` (default margin) on traced positions, cut to ``spec.shape``: the
    grid of a state that carries none."""
    lo = [jnp.min(p) for p in pos]
    hi = [jnp.max(p) for p in pos]
    extent = functools.reduce(jnp.maximum, [h - l for l, h in zip(lo, hi)])
    margin = 0.25 * extent + spec.cell_size
    origin = [l - margin for l in lo]
    cells = [jnp.clip(jnp.ceil(((h + margin) - o) / spec.cell_size), 1, s).astype(jnp.int32)
             for o, h, s in zip(origin, hi, spec.shape)]
    return origin, cells


def _grid(spec: NeighborSpec, state):
    """The grid a build uses: ``(origin, cells)`` per axis, Python numbers for a static
    spec, traced scalars for a fitted one (the state's ``neighbor_grid``, else fitted)."""
    if spec.origin is not None:
        return spec.origin, spec.shape
    grid = getattr(state, "neighbor_grid", None)
    if grid is None:
        return _fit_grid_traced(spec, state.pos)
    origin = [grid[0, a] for a in range(len(spec.shape))]
    cells = [grid[1, a].astype(jnp.int32) for a in range(len(spec.shape))]
    return origin, cells


def _max_neighbor_count(pos, radius, alive, skin, block=512):
    """Largest number of partners within ``r_i + r_j + skin``, and the largest number of them
    on either side of a particle along axis 0 (:func:`_owner`; NumPy, blocks of rows)."""
    pos = np.stack([np.asarray(p) for p in pos], axis=1)[alive]
    radius = radius[alive]
    n = len(radius)
    best = half = 0
    for start in range(0, n, block):
        d2 = ((pos[start:start + block, None, :] - pos[None, :, :]) ** 2).sum(-1)
        cut = radius[start:start + block, None] + radius[None, :] + skin
        near = d2 < cut * cut
        rows = np.arange(start, min(start + block, n))
        near[np.arange(len(rows)), rows] = False
        best = max(best, int(near.sum(axis=1).max()))
        x = pos[:, 0]
        ahead = (x[None, :] > x[rows, None]) | ((x[None, :] == x[rows, None]) &
                                                 (np.arange(n)[None, :] > rows[:, None]))
        half = max(half, int((near & ahead).sum(axis=1).max()),
                   int((near & ~ahead).sum(axis=1).max()))
    return max(best, 1), max(half, 1)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class NeighborList:
    """A neighbour table and the bookkeeping to know when to rebuild it.

    Slot-major layout (reductions over slots are then contiguous, vectorised adds):

    - ``idx`` (K, N) int32: ``idx[k, i]`` is the k-th neighbour of particle i; an empty slot
      holds ``i`` itself (its distance is 0 and it is masked by ``rsum``).
    - ``rsum`` (K, N): ``r_i + r_j`` at the build, -1 in empty slots (so the overlap is
      negative); ``reff`` (K, N): effective radius; ``kind`` (K, N) int32: ``t_i + t_j``
      (0 membrane-membrane, 1 membrane-cytoplasm, 2 cytoplasm-cytoplasm). Scenes without growth
      use these instead of gathering radii and types every step.
    - ``ref_pos`` / ``ref_radius`` / ``ref_alive``: positions, radii and activity at the last
      build (a particle activated since, e.g. by division, makes the table stale).
    - Half tables (``NeighborSpec.half_capacity`` H > 0; shape (0, N) otherwise): each pair once,
      in the row of its *owner*, the particle with the smaller coordinate along axis 0 at the
      build (ties: the smaller index; :func:`_owner`). ``half_idx``, ``half_rsum``,
      ``half_reff``, ``half_kind`` (H, N) as above; ``rev_flat`` (H, N) int32: for particle
      ``j``, the flat positions ``k N + i`` in the (H, N) half tables of the pairs owned by its
      partners ``i`` (``H N`` in empty slots). Contacts are computed once per pair on the half
      table and the reactions gathered through ``rev_flat``: no scatter.
    - ``max_count`` / ``max_cell``: largest row and cell occupancy seen (int32, sticky; cells are
      counted up to ``2 cell_capacity + 1``, enough for a reallocation to grow past an
      overflow); ``max_half``: largest half-table row (owned or reverse); ``overflow``: a build
      lost pairs (sticky); ``builds``: number of builds.
    """

    idx: jax.Array
    rsum: jax.Array
    reff: jax.Array
    kind: jax.Array
    ref_pos: Tuple[jax.Array, ...]
    ref_radius: jax.Array
    ref_alive: jax.Array
    max_count: jax.Array
    max_cell: jax.Array
    overflow: jax.Array
    builds: jax.Array
    half_idx: jax.Array
    half_rsum: jax.Array
    half_reff: jax.Array
    half_kind: jax.Array
    rev_flat: jax.Array
    max_half: jax.Array


def _slot_data(idx, state):
    """From a slot-major (K, N) table with ``N`` in empty slots: the table with empty slots
    pointing at their own row, and the pair data."""
    n = state.radius.shape[0]
    empty = idx >= n
    own = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32)[None, :], idx.shape)
    j = jnp.where(empty, own, idx).astype(jnp.int32)
    ri = state.radius[None, :]
    rj = state.radius[j.astype(jnp.uint32)]  # unsigned: no negative-index wrap
    rsum = jnp.where(empty, -1.0, ri + rj).astype(state.radius.dtype)
    reff = ri * rj / (ri + rj)
    kind = (state.ptype[None, :] + state.ptype[j.astype(jnp.uint32)]).astype(jnp.int32)
    return j, rsum, reff, kind


def all_pairs(state) -> NeighborList:
    """The all-pairs table of a tiny scene: row i lists every j != i; never rebuilt."""
    n = state.n
    j = np.arange(n)
    rows = np.stack([np.delete(j, i) for i in range(n)]).reshape(n, max(n - 1, 0))
    if n == 1:
        rows = np.full((1, 1), 1)
    idx, rsum, reff, kind = _slot_data(jnp.asarray(rows, jnp.int32).T, state)
    zero = jnp.zeros((), jnp.int32)
    return NeighborList(idx=idx, rsum=rsum, reff=reff, kind=kind, ref_pos=tuple(state.pos),
                        ref_radius=state.radius, ref_alive=state.alive,
                        max_count=jnp.asarray(n - 1, jnp.int32),
                        max_cell=zero, overflow=jnp.zeros((), bool), builds=zero,
                        **_no_half(state))


def _no_half(state):
    n = state.radius.shape[0]
    empty_i = jnp.zeros((0, n), jnp.int32)
    empty_f = jnp.zeros((0, n), state.radius.dtype)
    return dict(half_idx=empty_i, half_rsum=empty_f, half_reff=empty_f, half_kind=empty_i,
                rev_flat=empty_i, max_half=jnp.zeros((), jnp.int32))


def _owner(pos, idx):
    """Whether particle ``i`` owns each pair ``(i, idx[k, i])`` of a slot-major table: it has
    the smaller coordinate along axis 0 (ties: the smaller index). Exactly one of the two
    particles of a pair owns it; along one axis, a particle's neighbours split about evenly
    between the two sides (a hex packing: 3 and 3), so the half tables are about half as
    wide as the full one."""
    n = idx.shape[1]
    own = jnp.arange(n, dtype=jnp.int32)[None, :]
    x = pos[0]
    xj = x[idx.astype(jnp.uint32)]
    return (idx != own) & ((xj > x[None, :]) | ((xj == x[None, :]) & (idx > own)))


def _half_tables(spec: NeighborSpec, state, idx, limit=None):
    """The half tables of the full table ``idx`` (K, N) (empty slots: own index); ``limit``:
    only the first ``limit`` of their ``spec.half_capacity`` rows filled (see :func:`build`)."""
    n = idx.shape[1]
    H = spec.half_capacity
    owned = _owner(state.pos, idx)
    lower = (idx != jnp.arange(n, dtype=jnp.int32)[None, :]) & ~owned
    half_rows, n_owned = _compact(idx, owned, H)
    rev_src, n_lower = _compact(idx, lower, H)
    if limit is not None:  # the rows from the limit on: empty
        filled = jnp.arange(H, dtype=jnp.int32)[:, None] < limit
        half_rows = jnp.where(filled, half_rows, n)
        rev_src = jnp.where(filled, rev_src, n)
    half_idx, half_rsum, half_reff, half_kind = _slot_data(half_rows, state)
    # the slot of j in the half row of its owner i: the one k with half_idx[k, i] == j
    j = jnp.arange(n, dtype=jnp.int32)[None, :]
    src = jnp.minimum(rev_src, n - 1).astype(jnp.uint32)
    slot = jnp.zeros(rev_src.shape, jnp.int32)
    for k in range(1, H):
        slot = slot + k * (half_idx[k][src] == j)
    rev_flat = jnp.where(rev_src < n, slot * n + rev_src, H * n).astype(jnp.int32)
    max_half = jnp.maximum(jnp.max(n_owned), jnp.max(n_lower)).astype(jnp.int32)
    return dict(half_idx=half_idx, half_rsum=half_rsum, half_reff=half_reff,
                half_kind=half_kind, rev_flat=rev_flat, max_half=max_half)


def _cell_ids(spec: NeighborSpec, pos, origin, cells):
    """Per-axis cell coordinates (clipped into the grid of ``origin`` and ``cells`` per axis,
    :func:`_grid`) and the linear cell id (strides of ``spec.shape``)."""
    coords = []
    cid = 0
    stride = 1
    for a, (o, c_max, s) in enumerate(zip(origin, cells, spec.shape)):
        c = jnp.floor((pos[a] - o) / spec.cell_size).astype(jnp.int32)
        c = jnp.clip(c, 0, c_max - 1)
        coords.append(c)
        cid = cid + c * stride
        stride *= s
    return coords, cid


_WORD_BITS = 24  # sums of distinct powers of two below 2^24 are exact in float32


def _compact(cand, accept, capacity: int):
    """The accepted candidates of each column of ``cand`` (M, N), in candidate order, in the
    first rows of a (capacity, N) table (``N`` elsewhere), and the accepted count per column.

    Each column's acceptance is packed into ``ceil(M / 24)`` bit words by one small matrix
    product with powers of two (exact in float32; on XLA:CPU a product is a kernel of its own,
    so the words are computed once, where a chain of shifts fused into its consumer was
    re-evaluated for every slot). Slot ``k`` then holds the ``(k+1)``-th set bit: its word from
    the running population counts, its position by a binary search on the population count of
    the bits below it. All of it elementwise over ``(capacity, N)``: no scatter, no sort.
    """
    m_total, n = cand.shape
    n_words = -(-m_total // _WORD_BITS)
    m = np.arange(m_total)
    weights = np.zeros((n_words, m_total), np.float32)
    weights[m // _WORD_BITS, m] = 2.0 ** (m % _WORD_BITS)
    words = jnp.dot(jnp.asarray(weights), accept.astype(jnp.float32),
                    precision=jax.lax.Precision.HIGHEST).astype(jnp.uint32)  # (W, N)
    counts = [jax.lax.population_count(w).astype(jnp.int32) for w in words]
    count = sum(counts)
    k = jnp.arange(capacity, dtype=jnp.int32)[:, None]
    word = jnp.zeros((capacity, n), jnp.uint32)
    rank = jnp.broadcast_to(k, (capacity, n))  # rank of slot k's bit within its word
    base = jnp.zeros((capacity, n), jnp.int32)
    before = jnp.zeros((n,), jnp.int32)
    for w in range(n_words):
        here = (k >= before[None, :]) & (k < (before + counts[w])[None, :])
        word = jnp.where(here, words[w][None, :], word)
        rank = jnp.where(here, k - before[None, :], rank)
        base = jnp.where(here, _WORD_BITS * w, base)
        before = before + counts[w]
    bit = jnp.zeros((capacity, n), jnp.int32)  # the largest b with rank set bits below b
    for step in (16, 8, 4, 2, 1):
        mid = bit + step
        below = jax.lax.population_count(
            word & ((jnp.uint32(1) << mid.astype(jnp.uint32)) - jnp.uint32(1)))
        bit = jnp.where(below.astype(jnp.int32) <= rank, mid, bit)
    # picks and rows computed once (without the boundary the slot search runs inside every
    # gather that reads the table; benchmarks/dem_kernels.py times the build)
    true = count[0] >= 0
    picks = materialize(jnp.where(k < count[None, :], base + bit, m_total), true)
    rows = jnp.take_along_axis(cand, jnp.minimum(picks, m_total - 1), axis=0)
    return materialize(jnp.where(picks < m_total, rows, n).astype(jnp.int32), true), count


def build(spec: NeighborSpec, state, half_limit=None) -> NeighborList:
    """Build the neighbour table of ``state`` from scratch (jittable; shapes fixed by
    ``spec``).

    ``half_limit`` (an int or a traced int32 scalar, at most ``spec.half_capacity``): the half
    tables hold what those of capacity ``half_limit`` hold, in the same slots (their rows from
    ``half_limit`` on stay empty, a row needing more slots is an overflow), so that one
    compiled build serves every capacity up to ``spec.half_capacity``; the first
    ``half_limit`` rows (and ``rev_flat`` with ``half_limit * N`` in its empty slots) are then
    the tables of that capacity.

    Written for XLA:CPU, where reductions fused with their producers, scatters of many
    elements, concatenations inside fusions and ``while`` loops of small kernels are what cost:
    particles are sorted by cell; a particle's rank in its cell is counted from the sorted ids
    (equal ids are contiguous); one scatter of N entries fills the slot-major cell table; the
    ``3^dim C`` candidates of every particle are tested at once; and the accepted ones are
    compacted into the first slots of their row through bit words (:func:`_compact`; candidate
    order, so a row's order does not depend on the capacity). Candidates come by rank in their
    cell (particle index order), then by the cell's offset around the particle's own: a row's
    order, and so the order of the force sums, depends on the grid (:meth:`NeighborSpec.anchor`
    keeps a packing's grid fixed through its runs).
    """
    pos, radius, alive = state.pos, state.radius, state.alive
    n = radius.shape[0]
    dim = len(pos)
    n_cells = spec.n_cells
    C, K = spec.cell_capacity, spec.capacity
    origin, grid_cells = _grid(spec, state)
    coords, cid = _cell_ids(spec, pos, origin, grid_cells)
    cid = jnp.where(alive, cid, n_cells)  # inactive particles go to a dummy cell
    # sort by cell with one packed integer key (a single-operand sort is several times faster
    # on CPU than argsort's two-operand sort)
    if (n_cells + 1) * n < 2**31:
        key = cid.astype(jnp.int32) * n + jnp.arange(n, dtype=jnp.int32)
    else:
        key = cid.astype(jnp.int64) * n + jnp.arange(n, dtype=jnp.int64)
    key = jnp.sort(key)
    order = (key % n).astype(jnp.int32)
    sorted_cid = (key // n).astype(jnp.int32)
    # rank in the cell = equal ids among the previous 2C sorted ones (enough to size a
    # reallocation when a cell overflows)
    look = 2 * C
    shifted = jnp.concatenate([jnp.full((look,), -1, jnp.int32), sorted_cid])
    rank = jnp.zeros((n,), jnp.int32)
    for back in range(1, look + 1):
        rank = rank + (shifted[look - back:look - back + n] == sorted_cid)
    live = sorted_cid < n_cells
    max_cell = jnp.max(jnp.where(live, rank + 1, 0)).astype(jnp.int32)
    # slot-major cell table (C, n_cells + 1); column n_cells is the empty dummy cell
    dest = jnp.where(live & (rank < C), rank * (n_cells + 1) + sorted_cid, C * (n_cells + 1))
    table = jnp.full((C * (n_cells + 1),), n, jnp.int32).at[dest].set(
        order, mode="drop", unique_indices=True).reshape(C, n_cells + 1)
    strides = np.cumprod((1,) + spec.shape[:-1])
    cells = []
    for off in itertools.product((-1, 0, 1), repeat=dim):
        ok = True
        lin = 0
        for a in range(dim):
            c = coords[a] + off[a]
            ok = ok & (c >= 0) & (c < grid_cells[a])
            lin = lin + c * int(strides[a])
        cells.append(jnp.where(ok, lin, n_cells))
    cells = jnp.stack(cells, axis=0).astype(jnp.uint32)  # unsigned gathers: no index wrap
    cand = table[:, cells].reshape(-1, n)  # (3^dim C, N)
    own = jnp.arange(n, dtype=jnp.int32)
    safe = jnp.minimum(cand, n - 1).astype(jnp.uint32)
    d2 = sum((pos[a][safe] - pos[a][None, :]) ** 2 for a in range(dim))
    cut = radius[None, :] + radius[safe] + spec.skin
    accept = (cand < n) & (cand != own[None, :]) & (d2 < cut * cut) & alive[None, :]
    rows, row_count = _compact(cand, accept, K)
    max_count = jnp.max(row_count).astype(jnp.int32)
    idx, rsum, reff, kind = _slot_data(rows, state)
    overflow = (max_count > K) | (max_cell > C)
    half = _half_tables(spec, state, idx, half_limit) if spec.half_capacity else _no_half(state)
    if spec.half_capacity:
        limit = spec.half_capacity if half_limit is None else half_limit
        overflow = overflow | (half["max_half"] > limit)
    return NeighborList(idx=idx, rsum=rsum, reff=reff, kind=kind, ref_pos=tuple(pos),
                        ref_radius=radius, ref_alive=alive, max_count=max_count,
                        max_cell=max_cell, overflow=overflow,
                        builds=jnp.ones((), jnp.int32), **half)


def allocate(spec: Optional[NeighborSpec], state, half_limit=None) -> NeighborList:
    """The neighbour list of ``state`` for ``spec`` (all pairs when ``spec`` is None;
    ``half_limit`` as :func:`build`)."""
    if spec is None:
        return all_pairs(state)
    return build(spec, state, half_limit)


def cut_half_tables(nbrs: NeighborList, capacity: int) -> NeighborList:
    """The table of half-table capacity ``capacity`` from ``nbrs``, built with that
    ``half_limit`` and more rows (:func:`build`): its half tables cut to their first
    ``capacity`` rows, ``rev_flat``'s empty slots renumbered (host-side: no compiled program;
    leading batch axes are kept)."""
    rows, n = np.shape(nbrs.half_idx)[-2:]
    if rows == capacity:
        return nbrs
    rev = np.asarray(nbrs.rev_flat)
    cut = dict(rev_flat=np.where(rev >= rows * n, capacity * n, rev).astype(rev.dtype))
    for f in ("half_idx", "half_rsum", "half_reff", "half_kind"):
        cut[f] = np.asarray(getattr(nbrs, f))
    cut = {f: jax.device_put(np.ascontiguousarray(a[..., :capacity, :])) for f, a in cut.items()}
    return dataclasses.replace(nbrs, **cut)


def is_stale(spec: NeighborSpec, nbrs: NeighborList, state):
    """Whether a contact could have appeared unseen since the build: ``2 max_i (|dx_i| + dr_i)
    > skin`` (displacement ``dx_i`` and radius growth ``dr_i`` since the build; a pair's gap
    shrinks by at most ``|dx_i| + |dx_j| + dr_i + dr_j``), or a particle was activated or
    deactivated since the build. One reduction (a particle whose activity changed counts as
    infinitely far moved)."""
    pos, radius, alive = state.pos, state.radius, state.alive
    disp2 = sum((p - r) ** 2 for p, r in zip(pos, nbrs.ref_pos))
    grown = radius - nbrs.ref_radius
    reach = jnp.sqrt(disp2) + jnp.where(grown > 0, grown, 0.0)
    reach = jnp.where(alive != nbrs.ref_alive, jnp.inf, jnp.where(alive, reach, 0.0))
    return 2.0 * jnp.max(reach) > spec.skin


def rebuild(spec: NeighborSpec, nbrs: NeighborList, state) -> NeighborList:
    """A fresh build, carrying the sticky counters of ``nbrs``."""
    new = build(spec, state)
    return dataclasses.replace(
        new, max_count=jnp.maximum(new.max_count, nbrs.max_count),
        max_cell=jnp.maximum(new.max_cell, nbrs.max_cell),
        max_half=jnp.maximum(new.max_half, nbrs.max_half),
        overflow=new.overflow | nbrs.overflow, builds=nbrs.builds + 1)


def update(spec: Optional[NeighborSpec], nbrs: NeighborList, state) -> NeighborList:
    """Rebuild ``nbrs`` if particles of ``state`` moved or grew by more than the skin allows
    since the last build (jittable). Under ``vmap`` the ``cond`` becomes a select that builds
    every step: batched runs use :func:`update_batched` instead."""
    if spec is None:
        return nbrs
    return jax.lax.cond(is_stale(spec, nbrs, state), lambda: rebuild(spec, nbrs, state),
                        lambda: nbrs)


def update_batched(spec: Optional[NeighborSpec], nbrs: NeighborList, state) -> NeighborList:
    """:func:`update` for an ensemble (leading batch axis on every leaf): one un-batched
    ``cond`` rebuilds every member's table when any member's is stale."""
    if spec is None:
        return nbrs
    stale = jax.vmap(lambda nb, s: is_stale(spec, nb, s))(nbrs, state)
    return jax.lax.cond(jnp.any(stale),
                        lambda: jax.vmap(lambda nb, s: rebuild(spec, nb, s))(nbrs, state),
                        lambda: nbrs)
