"""Ready-made scenes: ``(scene, params, state)`` triples.

``three_particle`` is the validation scene of docs/theory.md §1: it is the analytic model, simulated.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxseep.contact import get_law
from jaxseep.dem._integrate import critical_dt
from jaxseep.dem._neighbors import all_pairs
from jaxseep.dem._scene import Params, make_scene
from jaxseep.dem._state import CYTOPLASM, MEMBRANE, make_state

__all__ = ["three_particle"]


def _check_positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        return  # traced: checked by the caller's concrete call
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}: must be positive and finite, got {value!r}")


def _check_open_gap(rest_length, rm, rp):
    try:
        l0, r_m, r_p = float(rest_length), float(rm), float(rp)
    except (TypeError, ValueError):
        return  # traced: checked by the caller's concrete call
    if not (math.isfinite(l0) and l0 >= 2.0 * r_m):
        raise ValueError(f"rest_length: must be finite and at least 2 rm = {2.0 * r_m:g} (an "
                         f"open or touching gap), got {rest_length!r}")
    if r_p <= 0.5 * l0 - r_m:
        raise ValueError(f"rest_length: the gap's opening {l0 - 2.0 * r_m:g} is wider than the "
                         f"probe ({2.0 * r_p:g}): it passes untouched")


def three_particle(kmp, kmm, rm, rp, law="linear", *, integrator="overdamped", drag=None,
                   density=None, dt_safety=0.5, rest_length=None):
    """The three-particle seepage scene of docs/theory.md §1 (2D).

    Membrane particles 0 and 1 (radius ``rm``) at ``(-rm, 0)`` and ``(rm, 0)``, touching, joined
    by the tensile law (5) (rest length ``2 rm``: ``a_mm`` is half the extension) and held on the
    x axis (``mobile`` y = 0), free along it; the probe 2 (radius ``rp``, a cytoplasm particle)
    at ``(0, Yc)``, ``Yc = sqrt(rp (2 rm + rp))`` (2), touching both, loaded along -y by
    ``load0 + load_rate t``. Contacts use ``law`` with ``kmp`` ((15)/(17)); the membrane pair's
    own contact (``k_membrane = kmm``) never closes as the pair only separates.

    ``rest_length`` (default ``2 rm``) ``L0 >= 2 rm``: the open gap of docs/theory.md §6, the
    membrane particles at ``(-L0/2, 0)`` and ``(L0/2, 0)`` with the spring at rest and the probe
    at first contact, ``Yc = sqrt((rm + rp)^2 - (L0/2)^2)`` (this is the free half-spacing
    ``X0 = L0/2`` of eq. (20); a constant outward pull would only shift ``X0``). ``ValueError``
    if ``L0 < 2 rm`` or if the probe passes untouched (``rp <= L0/2 - rm``).

    ``integrator="overdamped"`` (default, quasi-static: ``drag dx/dt = F``) or ``"verlet"``
    (then critically damped by a global ``drag``). ``drag`` defaults to ``kmm * rm`` times 1 s
    (relaxation times of order seconds), ``density`` to 1. ``dt`` is ``dt_safety`` times
    :func:`critical_dt` evaluated with Hertzian contacts allowed up to half their Reff.

    Units: any consistent set; the package's is µm, s, nN (stiffnesses in nN/µm^2).
    Returns ``(scene, params, state)``; the state's positions depend on ``rm`` and ``rp``, so
    derivatives with respect to the radii flow through it.
    """
    for name, value in (("kmp", kmp), ("kmm", kmm), ("rm", rm), ("rp", rp)):
        _check_positive(name, value)
    law = get_law(law)
    if rest_length is not None:
        _check_open_gap(rest_length, rm, rp)
    rm = jnp.asarray(rm, float)
    rp = jnp.asarray(rp, float)
    if rest_length is None:
        yc = jnp.sqrt(rp * (2.0 * rm + rp))
        half, rest = rm, 2.0 * rm
    else:
        rest = jnp.asarray(rest_length, float)
        half = 0.5 * rest
        yc = jnp.sqrt((rm + rp - half) * (rm + rp + half))
    zero = jnp.zeros((), float)
    x = jnp.stack([-half, half, zero])
    y = jnp.stack([zero, zero, yc])
    state = make_state(
        (x, y), jnp.stack([rm, rm, rp]), [MEMBRANE, MEMBRANE, CYTOPLASM],
        mobile=((1.0, 1.0, 1.0), (0.0, 0.0, 1.0)),
        load_dir=((0.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
        bond_partner=[[1], [0]],
        bond_rest=jnp.stack([rest, rest])[:, None],
    )
    scene = make_scene(state, law=law, integrator=integrator, neighbors=None, bonds=True,
                       load=True, drag=(integrator == "verlet"))
    density = 1.0 if density is None else density
    if drag is None:
        if integrator == "verlet":  # about critical damping of the stiffest mode, 2 sqrt(m k)
            m = density * math.pi * jnp.minimum(rm, rp) ** 2
            drag = 2.0 * jnp.sqrt(m * jnp.maximum(kmp, kmm) * jnp.maximum(rm, rp))
        else:
            drag = kmm * rm * 1.0
    params = Params(kmp=kmp, kmm=kmm, k_membrane=kmm, k_cytoplasm=kmm, drag=drag,
                    density=density, dt=1.0)
    dt = dt_safety * critical_dt(scene, params, state, all_pairs(state), overlap_ref=0.5)
    return scene, params.replace(dt=dt), state
