"""The maximum seepage force, SPEC §1: located as the root of ``dFseep/da_mp``.

Public entry points validate concrete inputs (``ValueError`` naming the field), then call jitted,
elementwise-vectorised kernels: one call solves any batch of ``Params``. Derivatives with respect
to every field are exact: the location of the maximum carries the implicit-function derivative
(``_root.implicit_root``), and every output is an explicit function of the parameters and that
location, so ``d max Fseep`` is the envelope-theorem derivative ``∂Fseep/∂θ`` to round-off.
"""

from __future__ import annotations

import functools
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxseep.analytic import _closed, _equilibrium as eq
from jaxseep.analytic._params import Params, check_law, check_params, nondimensional, scales
from jaxseep.analytic._root import implicit_root
from jaxseep.contact import LINEAR, PowerLaw


class SeepageWarning(RuntimeWarning):
    """A solve did not converge for some entries (they are marked ``converged=False``)."""


class MaxSeepage(NamedTuple):
    """The configuration of maximum seepage force (SPEC §1), in the units of the inputs.

    Attributes:
        force: max Fseep [force]: a constant push larger than this makes the probe seep.
        y: probe height ``Y`` at the maximum [length].
        a_mp: probe–membrane overlap [length].
        a_mm: half the opening of the membrane gap [length].
        f_mp: probe–membrane contact force [force], (6).
        f_resist: horizontal force resisting the opening [force], (4)–(5).
        cos_beta: cosine of the angle between ``f_resist`` and ``f_mp``; (16) for the linear law.
        converged: ``True`` where the solve converged on valid parameters.
    """

    force: jax.Array
    y: jax.Array
    a_mp: jax.Array
    a_mm: jax.Array
    f_mp: jax.Array
    f_resist: jax.Array
    cos_beta: jax.Array
    converged: jax.Array


_METHODS = ("auto", "closed", "newton")


def _check_method(method, law):
    if method not in _METHODS:
        raise ValueError(f"method: must be one of {_METHODS}, got {method!r}")
    if method == "closed" and law != LINEAR:
        raise ValueError(f"method: 'closed' exists for the linear law only, not {law.name!r}")


def _warn_unconverged(converged, what):
    if isinstance(converged, jax.core.Tracer):
        return
    if not bool(jnp.all(converged)):
        n_bad = int(jnp.size(converged) - jnp.sum(converged))
        warnings.warn(
            f"{what}: {n_bad} of {jnp.size(converged)} entries did not converge "
            "(marked converged=False, values NaN)",
            SeepageWarning,
            stacklevel=3,
        )


@functools.lru_cache(maxsize=None)
def _kernels(law: PowerLaw):
    """Residuals and brackets of the two root problems, built once per (hashable) law."""

    def upper(k, r):
        return jnp.minimum(r, law.overlap(k, eq.reduced_radius(r), r))

    def stationarity(a, k, r):
        return eq.stationarity(law, a, k, r)

    def stationarity_bracket(k, r):
        a_membrane = r - _closed.rigid_membrane_v(law, r)
        a_contact = law.overlap(k, eq.reduced_radius(r), r - _closed.cbrt_r_minus_one(r))
        guess = a_membrane * a_contact / (a_membrane + a_contact)  # exact for the linear law
        return jnp.zeros_like(k), upper(k, r), guess

    def end(a, k, r):
        return eq.branch_end_residual(law, a, k, r)

    def end_bracket(k, r):
        hi = upper(k, r)
        a1 = law.overlap(k, eq.reduced_radius(r), r)
        return jnp.zeros_like(k), hi, r * a1 / (r + a1)  # exact for the linear law

    return stationarity, stationarity_bracket, end, end_bracket


def _nan_where_invalid(ok, *values):
    return tuple(jnp.where(ok, v, jnp.nan) for v in values)


@functools.partial(jax.jit, static_argnames=("law", "method"))
def _max_seepage(params: Params, law: PowerLaw, method: str) -> MaxSeepage:
    k, r, valid = nondimensional(params)
    if law == LINEAR and method in ("auto", "closed"):
        a = _closed.linear_argmax(k, r)
        converged = valid
    else:
        residual, bracket, _, _ = _kernels(law)
        a, converged, _ = implicit_root(residual, bracket, k, r)
        converged = converged & valid
    b = eq.branch(law, k, r, a)
    length, force, _ = scales(params)
    out = _nan_where_invalid(
        converged,
        b.f_seep * force,
        b.y * length,
        b.a * length,
        b.a_mm * length,
        b.f_mp * force,
        b.f_resist * force,
        b.cos_beta,
    )
    return MaxSeepage(*out, converged=converged)


def max_seepage(params: Params, law="linear", *, method: str = "auto") -> MaxSeepage:
    """Maximum seepage force of the three-particle problem and the configuration there, SPEC §1.

    The maximum of ``Fseep(a_mp)`` along the branch (8)–(10) is the root of ``dFseep/da_mp``
    (``_equilibrium.stationarity``, derivatives of the contact law by autodiff), found by a
    safeguarded Newton iteration in the bracket ``0 < a_mp < min(Rp, Fmp^-1(kmm Rm Rp))``, which
    provably contains exactly one root for power laws with ``n <= 4``. For the linear law the
    closed form of ``_closed`` is used (``method="newton"`` forces the iteration).

    Args:
        params: :class:`Params`; leaves broadcast together, any consistent units.
        law: ``"linear"`` (15), ``"hertz"`` (17) or a :class:`jaxseep.contact.PowerLaw`.
        method: ``"auto"``, ``"closed"`` (linear law only) or ``"newton"``.

    Returns:
        :class:`MaxSeepage`, each field of the broadcast shape of ``params``.

    Works under ``jit``, ``vmap``, ``grad`` and ``jacfwd``; derivatives are exact (implicit
    function theorem, envelope theorem), never unrolled iterations. Invalid concrete inputs raise
    ``ValueError``; inside ``jit`` they give ``converged=False`` and NaN values.
    """
    law = check_law(law)
    _check_method(method, law)
    check_params(params)
    out = _max_seepage(params, law, method)
    _warn_unconverged(out.converged, "max_seepage")
    return out


@functools.partial(jax.jit, static_argnames=("law",))
def _branch_end(params: Params, law: PowerLaw):
    k, r, valid = nondimensional(params)
    if law == LINEAR:
        a = r / (1.0 + k * r / (1.0 + r))
        converged = valid
    else:
        _, _, residual, bracket = _kernels(law)
        a, converged, _ = implicit_root(residual, bracket, k, r)
        converged = converged & valid
    return a, converged


def branch_end(params: Params, law="linear"):
    """Overlap ``a_mp`` [length] at the end of the branch, where ``Y = 0`` (``Rp - a_mp = Fmp/(kmm Rm)``).

    Returns ``(a_mp, converged)``.
    """
    law = check_law(law)
    check_params(params)
    a, converged = _branch_end(params, law)
    length, _, _ = scales(params)
    _warn_unconverged(converged, "branch_end")
    return jnp.where(converged, a * length, jnp.nan), converged


def _limit_result(values, converged):
    return MaxSeepage(*_nan_where_invalid(converged, *values), converged=converged)


@jax.jit
def _rigid_contact(params: Params) -> MaxSeepage:
    _, r, valid = nondimensional(params)
    force, y, a_mm, f_mp, cos_beta = _closed.rigid_contact_maximum(r)
    length, fscale, _ = scales(params)
    zero = jnp.zeros_like(force)
    return _limit_result(
        (force * fscale, y * length, zero, a_mm * length, f_mp * fscale, a_mm * fscale, cos_beta),
        valid,
    )


def max_seepage_rigid_contact(params: Params) -> MaxSeepage:
    """Limit ``kmp -> inf`` (rigid contact, ``a_mp = 0``), (13)–(14), at its maximum.

    ``force = 2 kmm Rm^2 (R - R^(1/3)) sqrt(1 - R^(-2/3))`` with ``R = 1 + Rp/Rm``; an upper bound of
    max Fseep for every contact law. ``params.kmp`` is not used (it must still be valid).
    """
    check_params(params)
    return _rigid_contact(params)


@functools.partial(jax.jit, static_argnames=("law",))
def _rigid_membrane(params: Params, law: PowerLaw) -> MaxSeepage:
    _, r, valid = nondimensional(params)
    force, y, a_mp, f_mp, f_resist, cos_beta = _closed.rigid_membrane_maximum(law, r)
    dtype = force.dtype
    kmp, _, rm, _ = jnp.broadcast_arrays(*[jnp.asarray(p, dtype) for p in params])
    fscale = kmp * rm * rm
    zero = jnp.zeros_like(force)
    return _limit_result(
        (force * fscale, y * rm, a_mp * rm, zero, f_mp * fscale, f_resist * fscale, cos_beta),
        valid,
    )


def max_seepage_rigid_membrane(params: Params, law="linear") -> MaxSeepage:
    """Limit ``kmm -> inf`` (immobile membrane particles, ``a_mm = 0``), (11)–(12), at its maximum.

    Scales with ``kmp Rm^2``; an upper bound of max Fseep for the same ``kmp``. ``params.kmm`` is
    not used (it must still be valid).
    """
    law = check_law(law)
    check_params(params)
    return _rigid_membrane(params, law)
