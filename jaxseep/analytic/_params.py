"""The parameters of the three-particle problem and their validation."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep.contact import PowerLaw, get_law


class Params(NamedTuple):
    """Parameters of the three-particle seepage problem (docs/theory.md §1), a pytree.

    Attributes:
        kmp: probe–membrane contact stiffness [force/length^2] of (15)/(17).
        kmm: membrane–membrane tensile stiffness [force/length^2] of (5).
        rm: membrane particle radius [length].
        rp: probe (cytoplasm) particle radius [length].

    Leaves are Python floats or arrays that broadcast together, in any consistent units (SI,
    or µm and N/µm^2 ...); results come back in the same units. Being a ``NamedTuple`` it is a
    pytree: ``jax.vmap``, ``jax.grad`` and ``jax.jit`` accept it as it is.
    """

    kmp: jax.typing.ArrayLike
    kmm: jax.typing.ArrayLike
    rm: jax.typing.ArrayLike
    rp: jax.typing.ArrayLike


_FIELDS = Params._fields

#: The ratios the solver resolves, by floating type: ``r = rp/rm`` (the geometry: outside it the
#: gap's clearance is lost to rounding, e.g. ``(1 + r)^2 - r^2`` at ``r ~ 1e16``) and ``k =
#: kmp/kmm`` (beyond it the laws' forces overflow or vanish). Inputs outside are refused
#: (concrete) or come back ``converged=False`` with NaN values and NaN derivatives (traced).
RANGES = {np.dtype(np.float64): {"r": (1e-8, 1e12), "k": (1e-150, 1e150)},
          np.dtype(np.float32): {"r": (1e-3, 1e5), "k": (1e-18, 1e18)}}


def ratio_range(dtype):
    """``{"r": (lo, hi), "k": (lo, hi)}``: the supported ``rp/rm`` and ``kmp/kmm``."""
    return RANGES.get(np.dtype(dtype), RANGES[np.dtype(np.float32)])


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def check_params(params: Params) -> None:
    """Raise ``ValueError`` naming the field if a concrete leaf is not positive and finite.

    Traced leaves are left alone: inside ``jit`` invalid values come back as ``converged=False``.
    """
    if not isinstance(params, Params):
        raise ValueError(
            f"params: expected jaxseep.analytic.Params(kmp, kmm, rm, rp), got {type(params).__name__}"
        )
    shapes = []
    for name, value in zip(_FIELDS, params):
        if value is None:
            raise ValueError(f"{name}: missing value")
        if not _is_concrete(value):
            shapes.append(jnp.shape(value))
            continue
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: must be a real number or array, got {value!r}") from None
        bad = ~(np.isfinite(arr) & (arr > 0))
        if bad.any():
            first = arr[bad].flat[0] if arr.ndim else arr
            raise ValueError(f"{name}: must be positive and finite, got {first!r}")
        shapes.append(arr.shape)
    try:
        np.broadcast_shapes(*shapes)
    except ValueError:
        described = ", ".join(f"{n}{tuple(s)}" for n, s in zip(_FIELDS, shapes))
        raise ValueError(f"params: the fields do not broadcast together: {described}") from None
    values = {n: v for n, v in zip(_FIELDS, params)}
    if all(_is_concrete(v) for v in values.values()):
        dtype = float_dtype(params)
        lim = ratio_range(dtype)
        arr = {n: np.asarray(v, dtype=np.float64) for n, v in values.items()}
        with np.errstate(all="ignore"):
            for name, num, den, key in (("rp", "rp", "rm", "r"), ("kmp", "kmp", "kmm", "k")):
                ratio = arr[num] / arr[den]
                lo, hi = lim[key]
                bad = ~(np.isfinite(ratio) & (ratio >= lo) & (ratio <= hi))
                if np.any(bad):
                    first = np.broadcast_to(ratio, bad.shape)[bad].flat[0]
                    raise ValueError(
                        f"{name}: {num}/{den} = {first:.3g} is outside the range the solver "
                        f"resolves in {np.dtype(dtype).name}, {lo:g} to {hi:g}; rescale the "
                        f"inputs or choose parameters within it")
            force = arr["kmm"] * arr["rm"] * arr["rm"] * np.maximum(1.0, arr["rp"] / arr["rm"])
            top = float(np.finfo(dtype).max) * 1e-3
            if np.any(~np.isfinite(force) | (force > top)) or np.any(force == 0):
                raise ValueError(
                    f"kmm: the force scale kmm rm^2 (rp/rm) is not representable in "
                    f"{np.dtype(dtype).name} (overflows or underflows); rescale the units")


def check_law(law) -> PowerLaw:
    """Resolve the law (ValueError naming ``law``) and check the analytic solver supports it."""
    law = get_law(law)
    if not law.n <= 4.0:
        raise ValueError(
            f"law: the analytic solver supports power-law exponents 0 < n <= 4, got n={law.n:g}"
        )
    return law


def float_dtype(params: Params):
    """The floating dtype that the results take (float64 under ``jax_enable_x64``)."""
    return jnp.result_type(*[jnp.asarray(p) for p in params], float)


def nondimensional(params: Params):
    """``(k, r, valid)``: ``k = kmp/kmm``, ``r = Rp/Rm`` broadcast together, and a validity mask.

    Invalid entries (non-positive or non-finite inputs, ratios outside :func:`ratio_range`) are
    replaced by 1 so that solvers run on harmless numbers; ``valid`` says which results to
    trust.
    """
    dtype = float_dtype(params)
    kmp, kmm, rm, rp = jnp.broadcast_arrays(*[jnp.asarray(p, dtype) for p in params])
    valid = jnp.ones(kmp.shape, bool)
    for p in (kmp, kmm, rm, rp):
        valid = valid & jnp.isfinite(p) & (p > 0)
    one = jnp.ones_like(kmp)
    k = jnp.where(valid, kmp / jnp.where(valid, kmm, one), one)
    r = jnp.where(valid, rp / jnp.where(valid, rm, one), one)
    lim = ratio_range(dtype)
    valid = valid & (r >= lim["r"][0]) & (r <= lim["r"][1]) & (k >= lim["k"][0]) & (
        k <= lim["k"][1])
    return jnp.where(valid, k, one), jnp.where(valid, r, one), valid


def scales(params: Params):
    """``(length, force, energy)`` scales ``Rm``, ``kmm Rm^2`` and ``kmm Rm^3``, broadcast."""
    dtype = float_dtype(params)
    kmp, kmm, rm, rp = jnp.broadcast_arrays(*[jnp.asarray(p, dtype) for p in params])
    return rm, kmm * rm * rm, kmm * rm * rm * rm
