"""The membrane mesh of the 3D cell (docs/cell.md, "The 3D cell"): an icosphere, a regular
icosahedron whose faces are subdivided ``k`` times (each triangle into four) and whose vertices
are projected onto the unit sphere.

Its ``10 * 4**k + 2`` vertices are the membrane particles, its edges the springs of the tensile
law (docs/theory.md eq. (5)) and its triangles the pores (the 3D pore of ``n = 3`` particles of
docs/theory.md). Pure numpy, deterministic: the same ``k`` gives the same arrays, bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

__all__ = ["SphereMesh", "icosphere", "icosphere_subdivisions", "ICOSPHERE_COUNTS"]

#: Vertex counts of the icosphere for k = 0 .. 5 subdivisions.
ICOSPHERE_COUNTS = tuple(10 * 4 ** k + 2 for k in range(6))


@dataclasses.dataclass(frozen=True)
class SphereMesh:
    """A closed triangulated unit sphere.

    - ``vertices`` (V, 3): points on the unit sphere.
    - ``triangles`` (T, 3) int: vertex indices, counter-clockwise seen from outside (the normal
      ``(b - a) x (c - a)`` points outward).
    - ``edges`` (E, 2) int: each edge once, ``i < j``.
    - ``neighbors`` (V, 6) int: the vertices joined to each vertex by an edge, padded with ``V``
      (the 12 vertices of the icosahedron have 5 neighbours, the others 6).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    neighbors: np.ndarray

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    def edge_lengths(self) -> np.ndarray:
        """Length of every edge on the unit sphere (chords)."""
        v = self.vertices
        return np.linalg.norm(v[self.edges[:, 1]] - v[self.edges[:, 0]], axis=1)


def _icosahedron():
    t = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
                  [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                  [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], int)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _subdivide(v, f):
    """Each triangle into four, the new vertices at the edge midpoints projected to the sphere."""
    verts = list(v)
    mid = {}

    def midpoint(a, b):
        key = (a, b) if a < b else (b, a)
        if key not in mid:
            p = v[a] + v[b]
            verts.append(p / np.linalg.norm(p))
            mid[key] = len(verts) - 1
        return mid[key]

    out = []
    for a, b, c in f:
        ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
        out += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
    return np.array(verts), np.array(out, int)


@functools.lru_cache(maxsize=8)
def icosphere(subdivisions: int) -> SphereMesh:
    """The icosphere of ``subdivisions`` (0 .. 5) levels on the unit sphere (module docstring).

    Raises ``ValueError`` naming ``subdivisions`` outside 0 .. 5."""
    if not isinstance(subdivisions, (int, np.integer)) or not 0 <= subdivisions <= 5:
        raise ValueError(f"subdivisions: must be an integer in 0..5, got {subdivisions!r}")
    v, f = _icosahedron()
    for _ in range(int(subdivisions)):
        v, f = _subdivide(v, f)
    # orient every triangle outward (the sphere is centred on the origin)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    f[flip] = f[flip][:, [0, 2, 1]]
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    nv = len(v)
    nbr = np.full((nv, 6), nv, int)
    fill = np.zeros(nv, int)
    for i, j in e:
        nbr[i, fill[i]] = j
        fill[i] += 1
        nbr[j, fill[j]] = i
        fill[j] += 1
    for arr in (v, f, e, nbr):
        arr.setflags(write=False)
    return SphereMesh(vertices=v, triangles=f, edges=e, neighbors=nbr)


def icosphere_subdivisions(n_vertices: int) -> int:
    """The subdivision level ``k`` of the icosphere with ``n_vertices = 10 * 4**k + 2``
    (:data:`ICOSPHERE_COUNTS`); ``ValueError`` naming ``n_membrane`` otherwise."""
    if n_vertices not in ICOSPHERE_COUNTS:
        raise ValueError(f"n_membrane: a 3D cell's membrane is an icosphere of 10 * 4**k + 2 "
                         f"particles, one of {ICOSPHERE_COUNTS}; got {n_vertices!r}")
    return ICOSPHERE_COUNTS.index(n_vertices)
