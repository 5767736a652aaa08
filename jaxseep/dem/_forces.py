"""Force terms, one function each; :func:`total_force` sums those the scene has.

Every term returns per-axis force arrays [nN] (or, for the terms acting along the wall normal
only, one array for ``Scene.wall_axis``). The choice of terms is made at trace time from the
static :class:`~jaxseep.dem.Scene`, so an absent term costs nothing. Contacts and the tensile law
call :mod:`jaxseep.contact`, the one implementation of the laws shared with the analytic solver.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxseep.contact import effective_radius, tensile_force
from jaxseep.dem._fusion import materialize
from jaxseep.dem._state import MEMBRANE

__all__ = [
    "masses",
    "contact_forces",
    "bond_forces",
    "wall_force",
    "plate_force",
    "adhesion_force",
    "applied_load",
    "load_magnitude",
    "plate_position",
    "total_force",
    "potential_energy",
    "kinetic_energy",
    "pair_stiffness",
]


def masses(scene, params, state):
    """Particle masses [nN s^2/µm]: ``density`` times area (2D), volume (3D) or length (1D)."""
    r = state.radius
    if scene.dim == 1:
        measure = 2.0 * r
    elif scene.dim == 2:
        measure = math.pi * r * r
    else:
        measure = (4.0 * math.pi / 3.0) * r * r * r
    return params.density * measure


def pair_stiffness(params, ti, tj):
    """Contact stiffness [nN/µm^2] by pair kind: kmp (membrane-cytoplasm), k_membrane
    (membrane-membrane), k_cytoplasm (cytoplasm-cytoplasm)."""
    return _kind_stiffness(params, ti + tj)  # kind 0: mm, 1: mixed, 2: cc


def _gather(values, index):
    """``values[index]`` for indices known to be in ``[0, len(values))``: unsigned, so that no
    wrap-around of negative indices is computed in every gather of every step."""
    return values[index.astype(jnp.uint32)]


def _slot_dot(a, b, max_unrolled: int = 64):
    """``sum_k a[k] * b[k]`` over the slot axis of two slot-major ``(K, N)`` arrays, as a chain
    of ``K`` row products: XLA:CPU fuses a ``reduce`` with its producer into a scalar loop,
    while the chain stays one vectorised elementwise loop over particles."""
    k = a.shape[0]
    if k == 0 or k > max_unrolled:
        return jnp.sum(a * b, axis=0)
    total = a[0] * b[0]
    for row in range(1, k):
        total = total + a[row] * b[row]
    return total


def _slot_sum(a, max_unrolled: int = 64):
    """``sum_k a[k]`` over the slot axis of a slot-major ``(K, N)`` array (a chain of rows, as
    :func:`_slot_dot`)."""
    k = a.shape[0]
    if k == 0:
        return jnp.zeros(a.shape[1:], a.dtype)
    if k > max_unrolled:
        return jnp.sum(a, axis=0)
    total = a[0]
    for row in range(1, k):
        total = total + a[row]
    return total


@jax.custom_jvp
def _inv_sqrt(x):
    """``1/sqrt(x)`` elementwise for ``1e-300 <= x <= 1e300`` (relative error <= 4.5e-16, 2 ulp;
    the engine calls it with ``x >= 1e-36``).

    In float64 the classic bit-level seed (the exponent halved by an integer shift) is refined
    by four Newton steps ``y <- y (3/2 - x y^2 / 2)``: on XLA:CPU the float64 square root and
    divisions are most of what a contact costs, and this replaces all of them with multiplies.
    Integer and float64 arithmetic only, so the result does not depend on how a backend
    approximates ``rsqrt`` in its vector and scalar code paths (which made trajectories depend
    on the neighbour-table capacity). The derivative is the exact ``-y^3/2`` (custom JVP), not
    the derivative of the iteration.
    """
    if x.dtype != jnp.float64:
        return jax.lax.rsqrt(x)
    bits = jax.lax.bitcast_convert_type(x, jnp.int64)
    y = jax.lax.bitcast_convert_type(jnp.int64(0x5FE6EB50C7B537A9) - (bits >> 1), x.dtype)
    half = 0.5 * x
    for _ in range(4):  # relative error 3.4e-2 -> 1.7e-3 -> 4.5e-6 -> 3e-11 -> round-off
        y = y * (1.5 - half * y * y)
    return y


@_inv_sqrt.defjvp
def _inv_sqrt_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    y = _inv_sqrt(x)
    return y, -0.5 * y * y * y * dx


def _pairs(scene, state, nbrs, half: bool = False):
    """Pair geometry over the slot-major neighbour table (K, N) (``half``: the half table
    (H, N), each pair once): neighbour index ``j``, separation per axis ``x_j - x_i``, distance
    and its inverse, overlap ``r_i + r_j - d`` (negative in empty slots and for inactive
    particles), effective radius and pair kind ``t_i + t_j``.

    Scenes with a neighbour list and without growth take ``r_i + r_j``, ``Reff`` and the kind
    from the table (stored at its build: two gathers fewer per pair and step); tiny all-pairs
    scenes and growing scenes gather radii, types and the alive mask every step.
    """
    if half:
        j, rsum, reff, kind = nbrs.half_idx, nbrs.half_rsum, nbrs.half_reff, nbrs.half_kind
    else:
        j, rsum, reff, kind = nbrs.idx, nbrs.rsum, nbrs.reff, nbrs.kind
    dx = tuple(_gather(p, j) - p[None, :] for p in state.pos)
    d2 = sum(d * d for d in dx)
    # centres closer than 1e-18 µm count as coincident: no direction (dx ~ 0), no force, full
    # overlap. (A where, not a clip: min/max stop XLA:CPU from vectorising the loop.)
    inv_dist = _inv_sqrt(jnp.where(d2 > 1e-36, d2, 1.0))
    dist = d2 * inv_dist
    if scene.neighbors is None or scene.growth:
        n = state.radius.shape[0]
        ri, rj = state.radius[None, :], _gather(state.radius, j)
        live = (j != jnp.arange(n)[None, :]) & state.alive[None, :] & _gather(state.alive, j)
        rsum = jnp.where(live, ri + rj, -1.0)
        reff = effective_radius(ri, rj)
        kind = state.ptype[None, :] + _gather(state.ptype, j)
    overlap = rsum - dist
    return j, dx, dist, inv_dist, overlap, reff, kind


def _uses_half(scene) -> bool:
    return scene.neighbors is not None and scene.neighbors.half_capacity > 0


def _kind_stiffness(params, kind):
    kind_k = jnp.where(kind == 1, params.kmp,
                       jnp.where(kind == 0, params.k_membrane, params.k_cytoplasm))
    return kind_k


def contact_forces(scene, params, state, nbrs, vel=None):
    """Normal contact forces between particles, (15)/(17), plus the normal dashpot.

    Pair ``(i, j)`` with overlap ``a = r_i + r_j - |x_j - x_i| > 0`` pushes ``i`` away from
    ``j`` with ``law.force(k_ij, Reff, a)``, ``k_ij`` from :func:`pair_stiffness`; with
    ``Scene.dashpot``, a force ``dashpot * v_n`` along the normal ``n = (x_j - x_i)/d`` is added
    while in contact, where ``v_n = (v_j - v_i) . n`` (it resists approach and separation).
    ``vel`` defaults to ``state.vel``. Inactive particles feel and exert nothing.
    """
    half = _uses_half(scene)
    j, dx, dist, inv_dist, overlap, reff, kind = _pairs(scene, state, nbrs, half)
    k = _kind_stiffness(params, kind)
    magnitude = scene.law.force(k, reff, overlap)  # > 0: repulsion; 0 for overlap <= 0
    coef = -magnitude * inv_dist  # force on i = -F n = -F dx / d
    if scene.dashpot:
        vel = state.vel if vel is None else vel
        vn = sum((_gather(v, j) - v[None, :]) * d for v, d in zip(vel, dx)) * inv_dist
        coef = coef + jnp.where(overlap > 0, params.dashpot * vn * inv_dist, 0.0)
    if scene.neighbors is not None:  # once, not once per axis (forces 33.8 -> 30.1 µs)
        coef = materialize(coef, nbrs.max_count >= 0)  # a bounded count: always true
    if not half:
        return tuple(_slot_dot(coef, d) for d in dx)
    # each pair once: the owner's force summed along its row, the partner's reaction gathered
    # from the owner's slot (rev_flat; empty slots point past the end and read 0)
    out = []
    for d in dx:
        pair = coef * d
        reaction = jnp.take(pair.reshape(-1), nbrs.rev_flat, mode="fill", fill_value=0.0)
        out.append(_slot_sum(pair) - _slot_sum(reaction))
    return tuple(out)


def _bond_forces_bonded(scene, params, state):
    """:func:`bond_forces` on the ``n_bonded`` particles that have bonds (the first rows).

    Computed slot-major, ``(B, n_bonded)``, as the contacts are (the same inverse square root
    and row sums), so that the whole term is one vectorised loop on XLA:CPU."""
    n = state.radius.shape[0]
    nb = state.bond_partner.shape[0]
    partner = state.bond_partner.T
    j = jnp.where(partner < n, partner, 0)
    dx = tuple(_gather(p, j) - p[None, :nb] for p in state.pos)
    d2 = sum(d * d for d in dx)
    valid = (partner < n) & (d2 > 1e-36) & state.alive[None, :nb] & _gather(state.alive, j)
    inv_dist = _inv_sqrt(jnp.where(valid, d2, 1.0))
    a_mm = 0.5 * (d2 * inv_dist - state.bond_rest.T)
    if not scene.bond_compression:
        a_mm = jnp.where(a_mm > 0, a_mm, 0.0)
    rm = 0.5 * (state.radius[None, :nb] + _gather(state.radius, j))
    coef = jnp.where(valid, tensile_force(params.kmm, rm, a_mm) * inv_dist, 0.0)  # on i: +F n
    return tuple(_slot_dot(coef, d) for d in dx)


def bond_forces(scene, params, state):
    """Ring tensile law (5) between bonded neighbours: ``F = kmm * Rm * a_mm``.

    ``a_mm`` is half the extension of the centre distance beyond ``State.bond_rest`` (the
    paper's convention); ``Rm`` is the mean radius of the two particles (the membrane radius).
    The force pulls the pair together; without ``Scene.bond_compression`` it is zero when the
    bond is shorter than its rest length. Returns per-axis forces on all N particles.
    """
    n = state.radius.shape[0]
    return tuple(jnp.zeros((n,), f.dtype).at[:f.shape[0]].set(f)
                 for f in _bond_forces_bonded(scene, params, state))


def plate_position(params, time):
    """Top plate position along the wall axis [µm]: ``plate_y0 - plate_speed * t``."""
    return params.plate_y0 - params.plate_speed * time


def wall_force(scene, params, state):
    """Bottom wall at ``wall_y``: contact law with ``Reff = r`` and stiffness ``k_wall``,
    pushing along +wall axis. Returns the force along ``Scene.wall_axis``."""
    y = state.pos[scene.wall_axis]
    overlap = state.radius - (y - params.wall_y)
    f = scene.law.force(params.k_wall, state.radius, overlap)
    return jnp.where(state.alive, f, 0.0)


def plate_force(scene, params, state):
    """Top plate (moving, :func:`plate_position`): contact law with ``Reff = r``, ``k_wall``,
    pushing along -wall axis. Returns the force along ``Scene.wall_axis`` (<= 0); the plate's
    reaction (the measured plate force) is minus its sum."""
    y = state.pos[scene.wall_axis]
    overlap = state.radius - (plate_position(params, state.time) - y)
    f = scene.law.force(params.k_wall, state.radius, overlap)
    return -jnp.where(state.alive, f, 0.0)


def adhesion_force(scene, params, state):
    """Adhesion of membrane particles to the bottom wall (docs/theory.md §2): a linear attraction
    ``-adhesion_k * gap`` for a surface gap ``0 < gap < adhesion_cutoff`` above the wall,
    zero otherwise (in contact the wall's contact law acts). Along ``Scene.wall_axis``."""
    y = state.pos[scene.wall_axis]
    gap = y - params.wall_y - state.radius
    on = (gap > 0) & (gap < params.adhesion_cutoff) & (state.ptype == MEMBRANE) & state.alive
    return jnp.where(on, -params.adhesion_k * gap, 0.0)


def load_magnitude(params, time):
    """Applied load [nN]: ``load0 + load_rate * t``."""
    return params.load0 + params.load_rate * time


def applied_load(scene, params, state):
    """External load ``load(t) * load_dir`` per axis [nN]."""
    f = load_magnitude(params, state.time)
    return tuple(f * d for d in state.load_dir)


def total_force(scene, params, state, nbrs, vel=None):
    """Sum of the force terms present in ``scene`` at ``state`` (per axis, nN).

    ``vel`` is the velocity used by velocity-dependent terms (dashpot, drag); the Verlet step
    passes the half-step velocity. Global drag is included for the Verlet integrator only (the
    overdamped scheme divides by it instead).
    """
    vel = state.vel if vel is None else vel
    forces = list(contact_forces(scene, params, state, nbrs, vel))
    if scene.bonds:  # an in-place add on the bonded rows (a zero-padded concatenation fused
        # with the contact sum stops XLA:CPU from vectorising it)
        forces = [f.at[:b.shape[0]].add(b)
                  for f, b in zip(forces, _bond_forces_bonded(scene, params, state))]
    else:  # the same kind of in-place update (one element, by an exact zero): without it
        # XLA:CPU fuses the whole pair computation into each axis's sum, once per axis, and a
        # scene without bonds ran 4x slower (benchmarks/dem_kernels.py, force_no_bonds)
        forces = [f.at[:1].add(0.0 * params.dt) for f in forces]
    axial = None
    if scene.wall:
        axial = wall_force(scene, params, state)
    if scene.plate:
        p = plate_force(scene, params, state)
        axial = p if axial is None else axial + p
    if scene.adhesion:
        ad = adhesion_force(scene, params, state)
        axial = ad if axial is None else axial + ad
    if axial is not None:
        forces[scene.wall_axis] = forces[scene.wall_axis] + axial
    if scene.load:
        forces = [f + l for f, l in zip(forces, applied_load(scene, params, state))]
    if scene.drag and scene.integrator == "verlet":
        forces = [f - params.drag * v for f, v in zip(forces, vel)]
    return tuple(forces)


def potential_energy(scene, params, state, nbrs):
    """Elastic energy [nN µm] of contacts, bonds, wall and plate (the laws' energies).

    The applied load's work and adhesion are not included (they are not used for energy
    checks: the load is time dependent and adhesion has a cut-off)."""
    j, dx, dist, inv_dist, overlap, reff, kind = _pairs(scene, state, nbrs)
    k = _kind_stiffness(params, kind)
    energy = 0.5 * jnp.sum(scene.law.energy(k, reff, overlap))  # full list: each pair twice
    if scene.bonds:
        n = state.radius.shape[0]
        nb = state.bond_partner.shape[0]
        partner = state.bond_partner
        jb = jnp.minimum(partner, n - 1)
        d = jnp.sqrt(sum((p[jb] - p[:nb, None]) ** 2 for p in state.pos))
        ext = d - state.bond_rest
        if not scene.bond_compression:
            ext = jnp.maximum(ext, 0.0)
        rm = 0.5 * (state.radius[:nb, None] + state.radius[jb])
        # F = kmm rm ext / 2 as a function of the full extension: energy kmm rm ext^2 / 4
        e_b = jnp.where((partner < n) & state.alive[:nb, None] & state.alive[jb],
                        0.25 * params.kmm * rm * ext * ext, 0.0)
        energy = energy + 0.5 * jnp.sum(e_b)
    y = state.pos[scene.wall_axis]
    if scene.wall:
        a = state.radius - (y - params.wall_y)
        energy = energy + jnp.sum(jnp.where(state.alive,
                                            scene.law.energy(params.k_wall, state.radius, a), 0.0))
    if scene.plate:
        a = state.radius - (plate_position(params, state.time) - y)
        energy = energy + jnp.sum(jnp.where(state.alive,
                                            scene.law.energy(params.k_wall, state.radius, a), 0.0))
    return energy


def kinetic_energy(scene, params, state):
    """``sum m v^2 / 2`` [nN µm] over active particles."""
    m = masses(scene, params, state)
    v2 = sum(v * v for v in state.vel)
    return 0.5 * jnp.sum(jnp.where(state.alive, m * v2, 0.0))
