"""Design sensitivities of the maximum seepage force: the paper's rules C1–C6 made quantitative.

The elasticity of ``F = max Fseep`` (docs/theory.md §1) with respect to a parameter ``x`` is
``e_x = d ln F / d ln x``: raising ``x`` by 1 % raises ``F`` by about ``e_x`` %. They come from
forward-mode autodiff of :func:`max_seepage` (whose derivatives are exact: envelope theorem at the
maximum), one ``jvp`` per parameter with tangent ``dx = x``.

Dimensional analysis fixes two sums. ``F = kmm Rm^2 Φ(kmp/kmm, Rp/Rm)`` for every power law
(15)/(17), so ``F`` is homogeneous of degree 1 in ``(kmp, kmm)`` and of degree 2 in ``(Rm, Rp)``,
and Euler's theorem gives

    e_kmp + e_kmm = 1,        e_rm + e_rp = 2.

For the linear law the closed form ``F = 2 kmm Rm^2 c/(1+c) (R - R^(1/3)) sqrt(1 - R^(-2/3))``
(``c = (kmp/kmm) Rp/(Rm+Rp)``, ``R = 1 + Rp/Rm``, see ``_closed``) gives ``e_kmp = 1/(1+c)``: the
contact and the membrane act as springs in series, and stiffening the softer one pays most (C3,
C4). ``e_kmp = 1/2`` where ``c = 1``, i.e. ``kmp/kmm = 1 + Rm/Rp``.

How far each lever can go (``max_gain``):

* ``kmp -> inf`` is the rigid-contact limit (13)–(14), ``kmm -> inf`` the rigid-membrane limit
  (11)–(12); ``F`` increases monotonically towards both (C3, C4), so the gain of a stiffness is
  its limit force over today's force.
* ``Rp``: ``F`` grows without bound (C1). For large ``Rp/Rm`` the rigid-contact bound grows like
  ``2 kmm Rm Rp`` and ``c/(1+c) -> kmp/(kmp+kmm)``, so ``F ∝ Rp`` and ``e_rp -> 1``; for small
  ``Rp/Rm``, ``e_rp -> 5/2``. The gain is ``inf`` (``null`` in the CLI's JSON).
* ``Rm``: bounded, with an interior optimum. At fixed ``Rp`` and finite ``kmp/kmm``, ``F -> 0``
  both as ``Rm -> 0`` (``F ∝ Rm``: C6) and as ``Rm -> inf`` (the contact, of effective radius
  ``~Rp``, becomes the soft spring: ``F ∝ Rm^(-1/2)``). So C2 ("max Fseep increases with Rm")
  turns: beyond ``Rm*`` a larger membrane particle *lowers* the force. For the linear law
  ``Rm*/Rp ≈ 1.57`` for ``kmp << kmm`` (the rigid-membrane optimum) and ``Rm*/Rp ≈ kmp/kmm`` for
  ``kmp >> kmm``; only as ``kmp -> inf`` does the optimum escape to infinity. With the Hertzian
  law and ``kmp << kmm``, ``Rm* ≈ 0.57 Rp``: equal radii are already past the optimum there.
  :func:`best_radius` locates the optimum as the root of ``e_rm`` by bisection in ``ln Rm``.
"""

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxseep.analytic._equilibrium import get_pore
from jaxseep.analytic._params import Params, check_law, check_params, float_dtype
from jaxseep.analytic._solve import (
    max_seepage,
    max_seepage_rigid_contact,
    max_seepage_rigid_membrane,
    refuse_unrepresentable,
)

__all__ = [
    "Sensitivity", "RadiusOptimum", "Advice", "sensitivity", "best_radius", "max_gain", "advise",
]

#: Bisection steps in ``ln(radius)``: the bracket is at most ~40 wide, 2^-56 of it is ~1e-15.
BISECTION_STEPS = 56
#: The radius scans span ``[1/SPAN, SPAN * max(1, kmp/kmm)]`` times the other radius.
SPAN = 1.0e4


class Sensitivity(NamedTuple):
    """One value per design parameter (fields as :class:`Params`); each of the broadcast shape.

    From :func:`sensitivity` these are elasticities ``d ln(max Fseep) / d ln(x)``; from
    :func:`max_gain` the largest factor by which each lever alone can raise max Fseep.
    """

    kmp: jax.Array
    kmm: jax.Array
    rm: jax.Array
    rp: jax.Array


class RadiusOptimum(NamedTuple):
    """The best value of one radius, the others fixed (:func:`best_radius`).

    Attributes:
        radius: the maximising radius [length]; NaN where the force has no bound in it.
        force: max Fseep there [force]; ``inf`` where unbounded.
        bounded: ``True`` where max Fseep has a finite supremum in this radius.
    """

    radius: jax.Array
    force: jax.Array
    bounded: jax.Array


def _broadcast(params: Params) -> Params:
    dtype = float_dtype(params)
    return Params(*jnp.broadcast_arrays(*[jnp.asarray(p, dtype) for p in params]))


def _force(params: Params, law, pore):
    return max_seepage(params, law, pore=pore).force


def _elasticity(params: Params, law, pore, index: int):
    """``d ln F / d ln params[index]`` by one forward-mode ``jvp`` (tangent ``dx = x``)."""
    tangent = Params(*[p if i == index else jnp.zeros_like(p) for i, p in enumerate(params)])
    force, dforce = jax.jvp(lambda p: _force(p, law, pore), (params,), (tangent,))
    return dforce / force


def _elasticities(params: Params, law, pore) -> Sensitivity:
    return Sensitivity(*[_elasticity(params, law, pore, i) for i in range(4)])


@functools.partial(jax.jit, static_argnames=("law", "pore"))
def _sensitivity(params: Params, law, pore) -> Sensitivity:
    return _elasticities(_broadcast(params), law, pore)


def sensitivity(params: Params, law="linear", *, pore=2) -> Sensitivity:
    """Elasticities ``d ln(max Fseep) / d ln(x)`` for ``x`` in ``kmp, kmm, rm, rp`` (claims C1–C6).

    Raising ``x`` by a small fraction ``δ`` raises max Fseep by about ``e_x δ``. They obey
    ``e_kmp + e_kmm = 1`` and ``e_rm + e_rp = 2`` (Euler's theorem for the homogeneity of
    ``max Fseep = kmm Rm^2 Φ(kmp/kmm, Rp/Rm)``); for the linear law ``e_kmp = 1/(1+c)`` with
    ``c = (kmp/kmm) Rp/(Rm+Rp)``. ``e_rm < 0`` past the optimal membrane radius
    (:func:`best_radius`), where the paper's claim C2 stops holding.

    Args:
        params: :class:`Params`, any broadcastable shapes and consistent units.
        law: ``"linear"`` (15), ``"hertz"`` (17) or a :class:`~jaxseep.contact.PowerLaw`.
        pore: membrane particles around the gap, as in :func:`max_seepage` (2: the paper).

    Returns:
        :class:`Sensitivity` of elasticities (dimensionless), of the broadcast shape; NaN where
        :func:`max_seepage` did not converge. Exact forward-mode derivatives of the solver, so it
        is batched, works under ``jit`` and ``vmap``, and can be differentiated again.
    """
    law = check_law(law)
    check_params(params)
    return _sensitivity(params, law, get_pore(pore))


def _with(params: Params, index: int, value) -> Params:
    return Params(*[value if i == index else p for i, p in enumerate(params)])


@functools.partial(jax.jit, static_argnames=("law", "which", "pore"))
def _best_radius(params: Params, law, which: str, pore) -> RadiusOptimum:
    params = _broadcast(params)
    index = Params._fields.index(which)
    other = params.rp if which == "rm" else params.rm
    stiff = params.kmp / params.kmm
    # The optimum membrane radius is ~kmp/kmm times Rp for stiff contacts: scan far enough.
    span_hi = SPAN * (jnp.maximum(1.0, stiff) if which == "rm" else jnp.maximum(1.0, 1.0 / stiff))
    lo = jnp.log(other / SPAN)
    hi = jnp.log(other * span_hi)

    def slope(s):
        return _elasticity(_with(params, index, jnp.exp(s)), law, pore, index)

    e_lo, e_hi = slope(lo), slope(hi)
    # Not rising at the top: falling, or NaN where the probe passes a 3D pore untouched (F = 0);
    # the bisection below treats NaN the same way (as "past the optimum").
    bounded = (e_lo > 0) & ~(e_hi >= 0)

    def step(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        up = slope(mid) > 0  # force still rising: the optimum lies above
        return jnp.where(up, mid, a), jnp.where(up, b, mid)

    a, b = jax.lax.fori_loop(0, BISECTION_STEPS, step, (lo, hi))
    radius = jnp.exp(0.5 * (a + b))
    force = _force(_with(params, index, radius), law, pore)
    # Only the linear-law theory fixes the signs at the scan's ends; report what the scan saw.
    return RadiusOptimum(
        radius=jnp.where(bounded, radius, jnp.nan),
        force=jnp.where(bounded, force, jnp.inf),
        bounded=bounded,
    )


def best_radius(params: Params, law="linear", which: str = "rm", *, pore=2) -> RadiusOptimum:
    """The radius ``which`` (``"rm"`` or ``"rp"``) that maximises max Fseep, the rest fixed.

    The elasticity ``e = d ln F/d ln x`` is followed over ``x`` from ``other/SPAN`` to
    ``other * SPAN * max(1, ratio)`` (``other`` the other radius; ``ratio`` ``kmp/kmm`` for ``rm``,
    ``kmm/kmp`` for ``rp``). Where it changes sign from + to - the force has an interior maximum,
    located by bisection of ``e`` in ``ln x``; where it stays positive the force keeps growing
    (no bound, ``bounded=False``). For a 3D pore (``pore >= 3``) a large ``Rm`` (or small ``Rp``)
    opens the pore until the probe passes untouched (``F = 0``): that side counts as falling.
    Result (module docstring): ``Rm`` always has an interior optimum for finite ``kmp/kmm``;
    ``Rp`` never does (C1 holds to ``Rp -> inf``).
    """
    law = check_law(law)
    check_params(params)
    if which not in ("rm", "rp"):
        raise ValueError(f"which: must be 'rm' or 'rp', got {which!r}")
    return _best_radius(params, law, which, get_pore(pore))


def _gains(params: Params, law, pore, force):
    contact = max_seepage_rigid_contact(params, pore=pore).force
    membrane = max_seepage_rigid_membrane(params, law, pore=pore).force
    rm = _best_radius(params, law, "rm", pore)
    rp = _best_radius(params, law, "rp", pore)
    gain = Sensitivity(
        kmp=contact / force,
        kmm=membrane / force,
        rm=jnp.maximum(rm.force / force, 1.0),
        rp=jnp.maximum(rp.force / force, 1.0),
    )
    return gain, rm


@functools.partial(jax.jit, static_argnames=("law", "pore"))
def _max_gain(params: Params, law, pore) -> Sensitivity:
    params = _broadcast(params)
    return _gains(params, law, pore, _force(params, law, pore))[0]


def max_gain(params: Params, law="linear", *, pore=2) -> Sensitivity:
    """The largest factor by which each lever alone can raise max Fseep (``>= 1``, or ``inf``).

    ``kmp``: rigid-contact limit (14) over today's force; ``kmm``: rigid-membrane limit (12) (same
    law) over today's force; ``rm``, ``rp``: the force at :func:`best_radius` over today's force,
    ``inf`` when the force has no bound in that radius (always for ``rp``, C1).
    """
    law = check_law(law)
    check_params(params)
    return _max_gain(params, law, get_pore(pore))


class Advice(NamedTuple):
    """What each design lever does to max Fseep (:func:`advise`); fields of the broadcast shape.

    Attributes:
        force: today's max Fseep [force].
        elasticity: :func:`sensitivity`.
        direction: ``+1`` where raising the parameter raises max Fseep, ``-1`` where lowering it
            does (``rm`` past its optimum).
        step_gain: ``F(x (1 + direction step)) / F(x)``, each lever alone, by the full solver.
        max_gain: :func:`max_gain`.
        best_rm: the optimal membrane radius (:func:`best_radius`) [length].
    """

    force: jax.Array
    elasticity: Sensitivity
    direction: Sensitivity
    step_gain: Sensitivity
    max_gain: Sensitivity
    best_rm: jax.Array


def advise(params: Params, law="linear", step: float = 0.1, *, pore=2) -> Advice:
    """The design advisor's numbers: elasticities, the effect of a ``step`` change of each lever
    in its better direction, how far each lever can go (:func:`max_gain`) and the best ``Rm``.

    ``step`` is a fraction (0.1 = 10 %), ``0 < step < 1``.
    """
    law = check_law(law)
    check_params(params)
    if not (isinstance(step, (int, float)) and 0.0 < step < 1.0):
        raise ValueError(f"step: must be a fraction between 0 and 1, got {step!r}")
    pore = get_pore(pore)
    advice = _advise(params, law, float(step), pore)
    refuse_unrepresentable(params, jnp.isfinite(advice.force), law, pore)
    return advice


@functools.partial(jax.jit, static_argnames=("law", "pore"))
def _advise(params: Params, law, step, pore) -> Advice:
    # one compiled program for everything the advisor reports
    params = _broadcast(params)
    force = _force(params, law, pore)
    elasticity = _elasticities(params, law, pore)
    direction = Sensitivity(*[jnp.where(e < 0, -1.0, 1.0) for e in elasticity])
    # the four one-lever changes, stacked on a leading axis: one solver call
    stacked = Params(*[
        jnp.stack([p * (1.0 + step * d) if i == j else p for j, d in enumerate(direction)])
        for i, p in enumerate(params)
    ])
    step_gain = Sensitivity(*(_force(stacked, law, pore) / force))
    gain, rm = _gains(params, law, pore, force)
    return Advice(
        force=force,
        elasticity=elasticity,
        direction=direction,
        step_gain=step_gain,
        max_gain=gain,
        best_rm=rm.radius,
    )
