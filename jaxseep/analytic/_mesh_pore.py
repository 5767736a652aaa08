"""The probe on a triangle of a pre-tensioned membrane mesh, docs/theory.md §8 eq. (33)–(40).

A probe of radius ``rp`` is pushed with a force ``F`` along the normal through the centroid of
one triangle of a flat triangular mesh of membrane particles (radius ``rm``, edge spacing ``s``
at rest). Every mesh edge is a tensile spring of law (5) with rest length ``L0`` (tension only,
as the cell's springs), pre-tensioned to ``T0`` at the spacing ``s = L0 + 2 T0/(kmm rm)`` (33)
(``s = 2 X0`` of (20)). Membrane particles that come closer than ``2 rm`` repel by the contact law
with stiffness ``kmm`` (the cell's ``k_membrane``). The *patch*:

- ``"mesh"``: the triangle's three vertices (ring A, at ``s/sqrt(3)`` from the axis) and the
  three across its edges (ring B, at ``2 s/sqrt(3)``) move in the mesh plane; the vertices
  bonded to them (rings C and D) are held at their rest positions: the rest of the mesh under
  tension;
- ``"wide"``: ring C (``sqrt(7/3) s``, six vertices) moves too, the rings bonded to it are held
  (the boundary one ring further out, to measure the boundary's effect);
- ``"triangle"``: the triangle alone, its three springs, each vertex pulled outwards by the
  constant force ``sqrt(3) T0`` that holds it open (the rest of the mesh as a constant pull,
  as §6 does for the 2D gap): the 3D ring of §4 with the ring radius ``s/sqrt(3)``, exactly
  ``max_seepage(pore=3)`` at ``L0 = 2 rm, T0 = 0``.

Every vertex is held along the normal (the rest of the membrane and the cytoplasm behind it
carry the axial reaction, as in §4). The probe touches every patch particle within
``rm + rp``. The patch has the symmetry of the triangle (D3, the C3 rotations and three
mirrors): the displacements are a combination of its invariant modes, one radial mode per ring
A and B and two per ring C (34). In reduced units (lengths ``rm``, forces ``kmm rm^2``) the
elastic energy ``U(q, Y)`` of the springs and contacts is a function of those mode amplitudes
``q`` and the probe height ``Y`` (35); the equilibrium at height ``Y`` is ``dU/dq = 0`` (36) and
the push it holds ``F(Y) = -dU/dY`` (37). The maximum push is where

    S(Y) = dF/dY = -(U_YY - U_Yq U_qq^-1 U_qY) = 0                             (38), (39)

along the branch. It is located by following the branch from first contact down to the mesh
plane on a grid (continuation, a Newton solve of (36) per point), then by a safeguarded Newton
iteration on (38) in the grid interval around the largest push. The derivatives of the
result with respect to the parameters come from the implicit function theorem applied to the
system (36), (38), i.e. (39), never from the iterations.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.analytic._params import check_law, nondimensional, scales
from jaxseep.analytic._pretension import (PretensionParams, _base, _reduced_opening,
                                          check_pretension_params)
from jaxseep.analytic._root import bracketed_newton_step
from jaxseep.analytic._solve import _nan_gradient_unless, _warn_unconverged
from jaxseep.contact import PowerLaw

__all__ = ["MeshPoreSeepage", "max_seepage_mesh_pore", "check_mesh_pore_params", "MESH_PATCHES"]

#: The patches of the model (module docstring).
MESH_PATCHES = ("mesh", "wide", "triangle")

_GRID = 96  # points of the branch followed from first contact to the mesh plane
_NEWTON = 8  # Newton steps of (36) per grid point (warm started from the previous one)
_POLISH = 60  # iterations of the safeguarded Newton iteration on (38)


class MeshPoreSeepage(NamedTuple):
    """The configuration of maximum seepage force through a mesh triangle, input units.

    Attributes:
        force: max push ``F`` [force] the triangle holds, (37)–(39); 0 where the probe passes.
        y: probe height above the mesh plane at the maximum [length].
        a_inner: outward radial displacement of each triangle vertex (ring A) [length].
        a_outer: outward radial displacement of each vertex across an edge (ring B) [length]
            (0 for the ``"triangle"`` patch).
        f_inner: contact force between the probe and one triangle vertex [force].
        f_outer: contact force between the probe and one ring-B vertex [force].
        f_ring: contact force between the probe and one ring-C vertex [force].
        contacts: number of membrane particles the probe touches at the maximum.
        spacing: the mesh's edge spacing at rest ``s = L0 + 2 T0/(kmm rm)`` [length], (33).
        passes: the probe passes the triangle untouched, ``rp <= s/sqrt(3) - rm`` (40).
        converged: ``True`` where the solve converged on valid parameters to a smooth maximum.
    """

    force: jax.Array
    y: jax.Array
    a_inner: jax.Array
    a_outer: jax.Array
    f_inner: jax.Array
    f_outer: jax.Array
    f_ring: jax.Array
    contacts: jax.Array
    spacing: jax.Array
    passes: jax.Array
    converged: jax.Array


# ---------------------------------------------------------------- the patch's static geometry

def _ring_radii2():
    """Squared distances from the centroid, in units of ``s^2``, of the lattice rings A..E."""
    return (1.0 / 3.0, 4.0 / 3.0, 7.0 / 3.0, 13.0 / 3.0, 16.0 / 3.0, 19.0 / 3.0, 25.0 / 3.0)


class _Patch(NamedTuple):
    """Static arrays of a patch, unit spacing, centroid at the origin."""

    pos: np.ndarray  # (P, 2) rest positions of every patch particle, mobile ones first
    ring: np.ndarray  # (P,) ring index (0: A, 1: B, 2: C, ...)
    n_mobile: int
    basis: np.ndarray  # (n_mobile, 2, m): displacement of each mobile particle per mode amplitude
    springs: np.ndarray  # (S, 2) particle index pairs
    pairs: np.ndarray  # (K, 2) particle pairs that may touch (at least one mobile)
    pull: np.ndarray  # (n_mobile, 2) constant pull per unit tension ("triangle" patch), else 0
    radial: np.ndarray  # (n_mobile, 2) outward unit radial vector of each mobile particle


@functools.lru_cache(maxsize=None)
def _patch(name: str) -> _Patch:
    e1, e2 = np.array([1.0, 0.0]), np.array([0.5, math.sqrt(3.0) / 2.0])
    centroid = (e1 + e2) / 3.0
    radii2 = np.array(_ring_radii2())
    lattice = {}
    for i in range(-6, 8):
        for j in range(-6, 8):
            p = i * e1 + j * e2 - centroid
            d2 = float(p @ p)
            k = np.flatnonzero(np.abs(radii2 - d2) < 1e-9)
            if k.size:
                lattice[(i, j)] = (p, int(k[0]))
    n_mobile_rings = {"triangle": 1, "mesh": 2, "wide": 3}[name]
    mobile = sorted((key for key, (_, ring) in lattice.items() if ring < n_mobile_rings),
                    key=lambda key: (lattice[key][1], math.atan2(lattice[key][0][1],
                                                                 lattice[key][0][0])))

    def neighbours(i, j):
        return [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1), (i + 1, j - 1), (i - 1, j + 1)]

    if name == "triangle":
        fixed = []
    else:
        fixed = sorted({q for p in mobile for q in neighbours(*p) if q not in mobile},
                       key=lambda key: (lattice[key][1], math.atan2(lattice[key][0][1],
                                                                    lattice[key][0][0])))
    keys = mobile + fixed
    index = {key: n for n, key in enumerate(keys)}
    pos = np.array([lattice[key][0] for key in keys])
    ring = np.array([lattice[key][1] for key in keys])
    nm = len(mobile)
    springs = sorted({tuple(sorted((index[p], index[q]))) for p in mobile for q in neighbours(*p)
                      if q in index})
    pairs = [(a, b) for a in range(len(keys)) for b in range(a + 1, len(keys)) if a < nm]
    # the invariant displacement modes of D3 (rotations by 120 degrees, mirrors through the
    # centroid and each vertex of the triangle): the eigenvectors of the group average
    ops = []
    for turn in range(3):
        c, s_ = math.cos(2 * math.pi * turn / 3), math.sin(2 * math.pi * turn / 3)
        rot = np.array([[c, -s_], [s_, c]])
        ops.append(rot)
        a = math.atan2(pos[0, 1], pos[0, 0])  # the mirror through the first triangle vertex
        mirror = np.array([[math.cos(2 * a), math.sin(2 * a)], [math.sin(2 * a), -math.cos(2 * a)]])
        ops.append(rot @ mirror)
    avg = np.zeros((2 * nm, 2 * nm))
    for g in ops:
        moved = pos[:nm] @ g.T
        perm = [int(np.argmin(np.sum((pos[:nm] - p) ** 2, axis=1))) for p in moved]
        assert np.allclose(pos[perm], moved, atol=1e-12)
        t = np.zeros((2 * nm, 2 * nm))
        for k, pk in enumerate(perm):
            t[2 * pk:2 * pk + 2, 2 * k:2 * k + 2] = g
        avg += t / len(ops)
    radial = pos[:nm] / np.linalg.norm(pos[:nm], axis=1, keepdims=True)
    tangent = np.stack([-radial[:, 1], radial[:, 0]], axis=1)
    basis = []
    for r_ in range(n_mobile_rings):
        members = ring[:nm] == r_
        first = int(np.flatnonzero(members)[0])
        found = []
        for field in (np.where(members[:, None], radial, 0.0),  # the ring's radial mode first
                      np.eye(nm)[first][:, None] * tangent,
                      np.eye(nm)[first][:, None] * radial):
            col = (avg @ field.reshape(-1)).reshape(nm, 2)
            for prev in found:
                col = col - prev * np.sum(col * prev) / np.sum(prev * prev)
            size = np.max(np.linalg.norm(col, axis=1))
            if size > 1e-9:
                found.append(col / size)  # amplitude = the displacement of each vertex
        assert len(found) == (1 if r_ < 2 else 2), (name, r_, len(found))
        if r_ < 2:  # vertices on the mirror lines: the mode is the radial displacement itself
            assert np.allclose(found[0], np.where(members[:, None], radial, 0.0), atol=1e-9)
        basis += found
    basis = np.stack(basis, axis=2)
    # every basis column must be an invariant mode
    flat = basis.reshape(2 * nm, -1)
    assert np.allclose(avg @ flat, flat, atol=1e-9), name
    pull = np.zeros((nm, 2))
    if name == "triangle":
        pull = math.sqrt(3.0) * radial  # the rest of the mesh balancing the two springs at rest
    for arr in (pos, ring, basis, pull, radial):
        arr.setflags(write=False)
    return _Patch(pos, ring, nm, basis, np.array(springs, int), np.array(pairs, int), pull,
                  radial)


# ---------------------------------------------------------------- the energy, reduced units

def _positions(patch: _Patch, q, sigma):
    pos = sigma * jnp.asarray(patch.pos)
    disp = jnp.einsum("ijk,k->ij", jnp.asarray(patch.basis), q)
    return pos.at[:patch.n_mobile].add(disp)


def _distance(a, b):
    d = a - b
    return jnp.sqrt(jnp.sum(d * d, axis=-1))


def _energy(law: PowerLaw, patch: _Patch, q, y, theta):
    """Elastic energy (35) of springs, membrane contacts and probe contacts, minus the work
    of the constant pull of the ``"triangle"`` patch; reduced units."""
    k, r, sigma, l0 = theta
    pos = _positions(patch, q, sigma)
    s_ = patch.springs
    stretch = _distance(pos[s_[:, 0]], pos[s_[:, 1]]) - l0
    stretch = jnp.where(stretch > 0, stretch, 0.0)  # the springs carry tension only (5)
    springs = 0.25 * jnp.sum(stretch * stretch)  # force (d - L0)/2 = kmm rm a_mm
    p_ = patch.pairs
    mm = jnp.sum(law.energy(1.0, 0.5, 2.0 - _distance(pos[p_[:, 0]], pos[p_[:, 1]])))
    dist = jnp.sqrt(jnp.sum(pos * pos, axis=1) + y * y)
    probe = jnp.sum(law.energy(k, r / (1.0 + r), 1.0 + r - dist))
    tension = 0.5 * (sigma - l0)
    disp = jnp.einsum("ijk,k->ij", jnp.asarray(patch.basis), q)
    pull = tension * jnp.sum(jnp.asarray(patch.pull) * disp)
    return springs + mm + probe - pull


def _push(law, patch, q, y, theta):
    """(37): ``F = -dU/dY``, the push the patch holds at height ``y``."""
    return -jax.grad(lambda yy: _energy(law, patch, q, yy, theta))(y)


def _equilibrium_residual(law, patch, q, y, theta):
    """(36): ``dU/dq``."""
    return jax.grad(lambda qq: _energy(law, patch, qq, y, theta))(q)


def _stationarity(law, patch, q, y, theta):
    """(38): ``S = dF/dY`` along the branch, ``-(U_YY - U_Yq U_qq^-1 U_qY)``."""
    z = jnp.concatenate([q, y[None]])
    h = jax.hessian(lambda zz: _energy(law, patch, zz[:-1], zz[-1], theta))(z)
    hqq, hqy, hyy = h[:-1, :-1], h[:-1, -1], h[-1, -1]
    return -(hyy - hqy @ jnp.linalg.solve(hqq, hqy))


def _newton_q(law, patch, q, y, theta, steps):
    def body(_, q_):
        g = _equilibrium_residual(law, patch, q_, y, theta)
        h = jax.hessian(lambda qq: _energy(law, patch, qq, y, theta))(q_)
        return q_ - jnp.linalg.solve(h, g)

    return jax.lax.fori_loop(0, steps, body, q)


# ---------------------------------------------------------------- the solve, one entry

def _first_contact(r, sigma):
    """Height of first contact with the triangle's vertices, reduced (``Yc`` of §4)."""
    rho2 = sigma * sigma / 3.0
    return jnp.sqrt(jnp.maximum((1.0 + r) ** 2 - rho2, 0.0))


def _solve(law: PowerLaw, patch: _Patch, theta):
    """``(q, y, ok)`` at the maximum push, for one entry (scalars ``theta = (k, r, s, L0)``)."""
    k, r, sigma, l0 = theta
    dtype = jnp.result_type(k)
    eps = jnp.finfo(dtype).eps
    m = patch.basis.shape[2]
    yc = _first_contact(r, sigma)
    grid = yc * (1.0 - jnp.arange(1, _GRID, dtype=dtype) / _GRID)

    def follow(q, y):
        q = _newton_q(law, patch, q, y, theta, _NEWTON)
        return q, (q, _push(law, patch, q, y, theta))

    _, (qs, pushes) = jax.lax.scan(follow, jnp.zeros(m, dtype), grid)
    best = jnp.argmax(pushes)
    interior = (best > 0) & (best < _GRID - 2)
    hi_index = jnp.clip(best - 1, 0, _GRID - 2)
    lo_index = jnp.clip(best + 1, 0, _GRID - 2)
    y_hi, y_lo = grid[hi_index], grid[lo_index]
    q_hi, q_lo = qs[hi_index], qs[lo_index]

    def s_of(q, y):
        return _stationarity(law, patch, q, y, theta)

    s_lo0, s_hi0 = s_of(q_lo, y_lo), s_of(q_hi, y_hi)
    bracket_ok = interior & (s_lo0 > 0) & (s_hi0 < 0)
    newton_tol = eps ** (2.0 / 3.0)

    def body(state):
        y, q, lo, hi, done, it = state
        q = _newton_q(law, patch, q, y, theta, 4)
        dq = -jnp.linalg.solve(
            jax.hessian(lambda qq: _energy(law, patch, qq, y, theta))(q),
            jax.jacfwd(lambda yy: _equilibrium_residual(law, patch, q, yy, theta))(y))
        g, dg = jax.jvp(s_of, (q, y), (dq, jnp.ones_like(y)))
        y_new, lo_new, hi_new, small, narrow = bracketed_newton_step(y, g, dg, lo, hi,
                                                                     newton_tol, eps)
        q_new = q + dq * (y_new - y)
        return y_new, q_new, lo_new, hi_new, done | small | narrow | (g == 0), it + 1

    def cond(state):
        return (~state[4]) & (state[5] < _POLISH)

    y0 = grid[best]
    state = (y0, qs[best], y_lo, y_hi, ~bracket_ok, jnp.zeros((), jnp.int32))
    y, q, lo, hi, done, it = jax.lax.while_loop(cond, body, state)
    q = _newton_q(law, patch, q, y, theta, 4)
    residual = _equilibrium_residual(law, patch, q, y, theta)
    s_final = s_of(q, y)
    hqq = jax.hessian(lambda qq: _energy(law, patch, qq, y, theta))(q)
    stable = jnp.all(jnp.linalg.eigvalsh(hqq) > 0)  # the membrane's equilibrium is stable
    scale = jnp.maximum(jnp.abs(s_lo0), jnp.abs(s_hi0))
    smooth = jnp.abs(s_final) <= jnp.sqrt(eps) * scale  # a kink is no smooth maximum
    force = _push(law, patch, q, y, theta)
    ok = (bracket_ok & done & stable & smooth & jnp.all(jnp.isfinite(q)) & jnp.isfinite(y)
          & (jnp.max(jnp.abs(residual)) <= jnp.sqrt(eps) * jnp.maximum(
              jnp.maximum(force, 0.5 * (sigma - l0)), eps))  # forces of order F or T0
          & (force >= jnp.max(pushes) * (1.0 - jnp.sqrt(eps))))
    return q, y, ok


@functools.lru_cache(maxsize=None)
def _implicit_solve(law: PowerLaw, name: str):
    """The solve of one entry with the implicit-function derivative of (36), (38)."""
    patch = _patch(name)

    def system(z, theta):
        q, y = z[:-1], z[-1]
        return jnp.concatenate([_equilibrium_residual(law, patch, q, y, theta),
                                _stationarity(law, patch, q, y, theta)[None]])

    @jax.custom_jvp
    def solve(theta):
        q, y, ok = _solve(law, patch, jax.lax.stop_gradient(theta))
        return jnp.concatenate([q, y[None]]), ok

    @solve.defjvp
    def solve_jvp(primals, tangents):
        (theta,), (dtheta,) = primals, tangents
        z, ok = solve(theta)
        jz = jax.jacfwd(system, argnums=0)(z, theta)
        rhs = jax.jvp(lambda th: system(z, th), (theta,), (dtheta,))[1]
        dz = -jnp.linalg.solve(jz, rhs)
        return (z, ok), (dz, np.zeros(np.shape(ok), dtype=jax.dtypes.float0))

    return patch, solve


# ---------------------------------------------------------------- the public function

def _reduced(params: PretensionParams):
    """``(k, r, sigma, l0, valid, passes)``: reduced stiffness ratio, probe radius, spacing and
    rest length, broadcast; harmless values (the cell's) where invalid or passing."""
    k, r, valid = nondimensional(_base(params))
    dtype = k.dtype
    h0 = _reduced_opening(params, dtype)
    rm = jnp.asarray(params.rm, dtype)
    l0 = jnp.asarray(params.rest_length, dtype) / rm
    t0 = jnp.asarray(params.tension, dtype)
    k, r, h0, l0, t0, valid = jnp.broadcast_arrays(k, r, h0, l0, t0, valid)
    sigma = 2.0 * (1.0 + h0)
    valid = valid & jnp.isfinite(sigma) & (h0 >= 0) & jnp.isfinite(l0) & (l0 >= 0) & (t0 >= 0)
    passes = valid & (1.0 + r <= sigma / math.sqrt(3.0))
    use = valid & ~passes
    one = jnp.ones_like(k)
    return (jnp.where(use, k, 0.0445 * one), jnp.where(use, r, 7.0 / 3.0 * one),
            jnp.where(use, sigma, 2.08 * one), jnp.where(use, l0, 1.93 * one), valid, passes)


@functools.partial(jax.jit, static_argnames=("law", "patch"))
def _max_seepage_mesh_pore(params: PretensionParams, law: PowerLaw, patch: str):
    k, r, sigma, l0, valid, passes = _reduced(params)
    shape = k.shape
    geometry, solve = _implicit_solve(law, patch)
    theta = jnp.stack([x.reshape(-1) for x in (k, r, sigma, l0)], axis=1)
    z, ok = jax.vmap(solve)(theta)
    q, y = z[:, :-1], z[:, -1]
    flat = [x.reshape(-1) for x in (k, r, sigma, l0)]
    th = jnp.stack(flat, axis=0)

    def outputs(q_, y_, th_):
        k_, r_, s_, l_ = th_
        pos = _positions(geometry, q_, s_)
        dist = jnp.sqrt(jnp.sum(pos * pos, axis=1) + y_ * y_)
        fc = law.force(k_, r_ / (1.0 + r_), 1.0 + r_ - dist)
        ring = jnp.asarray(geometry.ring)
        disp = pos[:geometry.n_mobile] - s_ * jnp.asarray(geometry.pos[:geometry.n_mobile])
        rad = jnp.sum(disp * jnp.asarray(geometry.radial), axis=1)
        mob_ring = ring[:geometry.n_mobile]

        def first(values, mask):
            return jnp.sum(jnp.where(mask, values, 0.0)) / jnp.maximum(jnp.sum(mask), 1)

        return (_push(law, geometry, q_, y_, th_), y_, first(rad, mob_ring == 0),
                first(rad, mob_ring == 1), first(fc, ring == 0), first(fc, ring == 1),
                first(fc, ring == 2), jnp.sum(dist < 1.0 + r_))

    f, yy, a_in, a_out, f_in, f_out, f_ring, contacts = jax.vmap(outputs)(q, y, th.T)
    length, force_unit, _ = scales(_base(params))
    length, force_unit = length.reshape(-1), force_unit.reshape(-1)
    passes_f, valid_f = passes.reshape(-1), valid.reshape(-1)
    ok = (ok & valid_f & ~passes_f) | passes_f
    ok = ok & jnp.isfinite(f * force_unit) & jnp.isfinite(length)
    zero = functools.partial(jnp.where, passes_f, 0.0)
    values = (zero(f * force_unit), zero(yy * length), zero(a_in * length), zero(a_out * length),
              zero(f_in * force_unit), zero(f_out * force_unit), zero(f_ring * force_unit))
    ok = ok.reshape(shape)
    values = tuple(_nan_gradient_unless(jnp.where(ok, v.reshape(shape), jnp.nan), ok, params)
                   for v in values)
    contacts = jnp.where(passes_f, 0, contacts).reshape(shape)
    spacing = jnp.where(valid, sigma * length.reshape(shape), jnp.nan)
    return MeshPoreSeepage(*values, contacts=contacts, spacing=spacing,
                           passes=passes_f.reshape(shape), converged=ok)


def check_mesh_pore_params(params: PretensionParams) -> None:
    """``ValueError`` naming the field for bad concrete input: :func:`check_pretension_params`'s
    rules (an open mesh, ``s >= 2 rm``), and ``tension >= 0`` (the springs carry tension only)."""
    check_pretension_params(params)
    t0 = params.tension
    if not isinstance(t0, jax.core.Tracer) and np.any(np.asarray(t0, float) < 0):
        first = float(np.asarray(t0, float)[np.asarray(t0, float) < 0].flat[0]
                      if np.ndim(t0) else t0)
        raise ValueError(f"tension: the mesh's springs carry tension only; the pre-tension must "
                         f"be >= 0, got {first!r}")


def max_seepage_mesh_pore(params: PretensionParams, law="linear", *,
                          patch: str = "mesh") -> MeshPoreSeepage:
    """Maximum push a triangle of a pre-tensioned membrane mesh holds against a probe pushed
    along its normal, docs/theory.md §8 (eq. (33)–(40)).

    The probe (radius ``rp``) meets the triangle's three vertices and, once deep enough, the
    three across its edges and the ring beyond; the mesh is a flat triangular lattice of
    membrane particles (radius ``rm``) whose edges are springs of law (5) with rest length
    ``rest_length`` and pre-tension ``tension``, at the spacing ``s = rest_length + 2
    tension/(kmm rm)`` (33). ``patch`` (static): ``"mesh"`` (rings A and B move, the vertices
    bonded to them are held: the default), ``"wide"`` (ring C moves too) or ``"triangle"`` (the
    triangle alone, held open by a constant pull: the 3D ring of §4 of radius ``s/sqrt(3)``;
    ``max_seepage(pore=3)`` at ``rest_length = 2 rm``, ``tension = 0``). The maximum of the push
    ``F(Y)`` (37) along the equilibrium branch (36) is the root of (38) (the system (39)),
    located by following the branch on a grid and a safeguarded Newton iteration.

    Args:
        params: :class:`PretensionParams` (kmp, kmm [nN/µm^2], rm, rp, rest_length [µm],
            tension [nN], or any consistent units); leaves broadcast together.
        law: ``"linear"`` (15), ``"hertz"`` (17) or a :class:`jaxseep.contact.PowerLaw`; the
            probe–membrane contacts (stiffness ``kmp``) and the membrane–membrane contacts
            (stiffness ``kmm``) follow it.
        patch: ``"mesh"``, ``"wide"`` or ``"triangle"``.

    Returns:
        :class:`MeshPoreSeepage`, each field of the broadcast shape of ``params`` [nN, µm].

    Works under ``jit``, ``vmap`` and ``grad`` with respect to all six fields; derivatives come
    from the implicit function theorem applied to (39). Invalid concrete inputs raise
    ``ValueError`` naming the field before any work (a mesh with ``s < 2 rm`` or a negative
    tension included); inside ``jit`` they, and solves that do not reach a smooth, stable
    maximum, give ``converged=False``, NaN values and NaN derivatives.
    """
    law = check_law(law)
    if patch not in MESH_PATCHES:
        raise ValueError(f"patch: must be one of {MESH_PATCHES}, got {patch!r}")
    check_mesh_pore_params(params)
    out = _max_seepage_mesh_pore(params, law, patch)
    _warn_unconverged(out.converged, "max_seepage_mesh_pore")
    return out
