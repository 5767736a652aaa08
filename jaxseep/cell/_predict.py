"""ε* predicted from the rest state, without a compression: the load path of the drop
(docs/theory.md §7) against each gap's pre-tensioned maximum (docs/theory.md §6).

One relaxation of the cell at ε = 0 (:func:`rest_state`, through :func:`compression_start`)
gives, for every cytoplasm particle (probe) and its nearest gap, the push of the two gap
particles on it and the gap's own pre-tension, and for the ring its perimeter and height. The
load path (§7, eq. (28)–(31)) says how every push grows with ε in a drop under constant ring
tension, and which gaps the plates cover; a probe fails where its push reaches
:func:`jaxseep.analytic.max_seepage_pretensioned` of its gap; ε* is the first such ε over the
probes still on the free sides (eq. (32)). Everything after the relaxation is closed form and
traced: :func:`predict_eps_star` is jittable, vmappable (e.g. over ratios) and differentiable
in ``kmp``, ``kmm``, ``rm``, ``rp`` and the ring's rest length (through (26) or the implicit
derivative of the maximum; the minimum over the probes is piecewise smooth: its derivative is
the critical probe's). :func:`kmp_for_eps_star` inverts it for one lever by a bracketed
bisection (milliseconds).

Units: µm, nN (stiffnesses in nN/µm^2).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxseep import analytic
from jaxseep.cell._gap_margin import gap_margin
from jaxseep.contact import LINEAR, PowerLaw

__all__ = ["RestState", "PredictedSeepage", "rest_state", "rest_from_start", "rest_key",
           "save_rest", "load_rest", "push_growth", "free_until", "predict", "predict_eps_star",
           "kmp_for_eps_star", "DESIGN_PARAMS"]

#: The design parameters the predictor is differentiable in (keywords of :func:`predict`).
DESIGN_PARAMS = ("kmp", "kmm", "rm", "rp", "rest_length")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RestState:
    """What one relaxation at ε = 0 says about a cell (:func:`rest_state`); a pytree.

    Per cytoplasm slot (probe), with its nearest gap (:func:`jaxseep.cell.gap_signed_distances`):
    ``push`` [nN] (the inward push of the two gap particles on it, docs/theory.md eq. (3));
    ``touching`` (the probe is alive and pressed on its gap, ``push > 0``); ``rp`` [µm];
    ``rm`` [µm] (mean radius of the two gap particles); ``rest_length`` [µm] (the gap spring's
    ``L0``); ``tension`` [nN] (the gap's pre-tension ``T0``, eq. (20), as
    :func:`jaxseep.cell.gap_pretension` reads it); ``pole_distance`` [µm] (arc length along the
    ring from the probe's gap to the nearer pole, top or bottom).

    Of the ring: ``ring_tension`` ``N`` [nN] (mean spring force), ``perimeter`` ``L`` [µm] and
    ``height`` ``h0`` [µm] of the polygon of the membrane centres, ``diameter`` ``D`` [µm] (the
    ``D`` of ``ε = l/D``); of the relaxation: ``kmp``, ``kmm`` [nN/µm^2], and the contact
    ``law`` (a :class:`jaxseep.contact.PowerLaw`, static).
    """

    push: jax.Array
    touching: jax.Array
    rp: jax.Array
    rm: jax.Array
    rest_length: jax.Array
    tension: jax.Array
    pole_distance: jax.Array
    ring_tension: jax.Array
    perimeter: jax.Array
    height: jax.Array
    diameter: jax.Array
    kmp: jax.Array
    kmm: jax.Array
    law: PowerLaw = dataclasses.field(default=LINEAR, metadata=dict(static=True))

    def design(self) -> dict:
        """The rest's design point: ``kmp``, ``kmm``, and the touching probes' mean ``rm``,
        ``rp`` and ``rest_length`` (the keywords of :func:`predict`)."""
        w = np.asarray(self.touching, float)
        mean = lambda a: float(np.sum(w * np.asarray(a)) / max(np.sum(w), 1.0))  # noqa: E731
        return dict(kmp=float(self.kmp), kmm=float(self.kmm), rm=mean(self.rm),
                    rp=mean(self.rp), rest_length=mean(self.rest_length))


class PredictedSeepage(NamedTuple):
    """The prediction (:func:`predict`): ``eps_star`` (the first ε at which a probe on a free
    side reaches its gap's maximum, eq. (32); ``inf`` where none does), ``probe`` (its
    cytoplasm slot; -1 if none), per probe ``eps_fail`` (where its push would reach the maximum,
    eq. (31); ``inf`` for probes that do not touch) and ``free_until`` (where a plate covers it,
    eq. (30)), ``fmax`` [nN] per probe, and the flags ``at_rest`` (a probe is at or past its
    maximum already at ε = 0: ``eps_star = 0``, the cell leaks before or as the plate moves)
    and ``sealed`` (no probe fails while on a free side)."""

    eps_star: jax.Array
    probe: jax.Array
    eps_fail: jax.Array
    free_until: jax.Array
    fmax: jax.Array
    converged: jax.Array
    at_rest: jax.Array
    sealed: jax.Array


# ---------------------------------------------------------------------------------------------
# the rest state


def _arc_to_poles(x, y, gap, spacing):
    """Arc length [µm] along the ring of membrane centres ``(x, y)`` from the middle of each
    ``gap`` to the nearer of the two poles (where the ring crosses the vertical line through
    its centroid, at the top and at the bottom)."""
    n = x.shape[0]
    seg = np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y)
    u = np.concatenate([[0.0], np.cumsum(seg)])  # u[i]: arc coordinate of particle i
    perimeter = u[-1]
    xc = float(np.mean(x))
    poles = []
    for top in (True, False):
        best = None
        for i in range(n):
            j = (i + 1) % n
            a, b = x[i] - xc, x[j] - xc
            if a == b or a * b > 0:
                continue
            t = a / (a - b)
            yy = y[i] + t * (y[j] - y[i])
            if best is None or (yy > best[0] if top else yy < best[0]):
                best = (yy, u[i] + t * seg[i])
        poles.append(best[1])
    mid = u[gap] + 0.5 * spacing
    d = [np.abs(mid - p) for p in poles]
    d = [np.minimum(v, perimeter - v) for v in d]
    return np.minimum(*d), perimeter


def rest_from_start(start) -> RestState:
    """The :class:`RestState` of a relaxed cell: ``start`` a
    :class:`jaxseep.cell.CompressionStart` (from :func:`jaxseep.cell.compression_start`, the
    plate not yet moved). ``ValueError`` naming ``start`` if the cell leaked before the plate
    moved (there is no rest state to read)."""
    if not all(hasattr(start, a) for a in ("scene", "params", "state", "n_membrane")):
        raise ValueError(f"start: expected a jaxseep.cell.CompressionStart, got "
                         f"{type(start).__name__}")
    if getattr(start, "seeped_before", False):
        raise ValueError("start: the cell leaked during the relaxation at this kmp (before the "
                         "plate moved): no rest state; relax it at a larger kmp_ratio")
    scene, params, state, nm = start.scene, start.params, start.state, int(start.n_membrane)
    if state.pos[0].ndim != 1 or len(state.pos) != 2:
        raise ValueError("start: the predictor is for one 2D cell (dim=2, not batched)")
    m = gap_margin(scene, params, state, nm)
    x, y = (np.asarray(p, float)[:nm] for p in state.pos)
    gap = np.asarray(m["gap"])
    spacing = np.asarray(m["spacing"], float)
    pole, perimeter = _arc_to_poles(x, y, gap, spacing)
    push = np.asarray(m["push"], float)
    touching = np.asarray(m["active"]) & (push > 0)
    from jaxseep.cell._gap_margin import ring_tensions

    tension = np.asarray(ring_tensions(params, state, nm)[0], float)
    f = lambda v: jnp.asarray(np.asarray(v, float))  # noqa: E731
    return RestState(push=f(push), touching=jnp.asarray(touching), rp=f(state.radius[nm:]),
                     rm=f(m["rm"]), rest_length=f(m["rest"]), tension=f(m["t0"]),
                     pole_distance=f(pole), ring_tension=f(np.mean(tension)),
                     perimeter=f(perimeter), height=f(np.max(y) - np.min(y)),
                     diameter=f(start.diameter), kmp=f(params.kmp), kmm=f(params.kmm),
                     law=scene.law)


def rest_state(cell, kmp_ratio: Optional[float] = None, *, cache: bool = True,
               **options) -> RestState:
    """One relaxation of ``cell`` at ``kmp/kmm = kmp_ratio`` (the recipe's if None), plate at
    rest on its top (:func:`jaxseep.cell.compression_start` with ``options``, e.g.
    ``relax_time``), read as a :class:`RestState` (:func:`rest_from_start`). No compression.

    The relaxation is deterministic in the cell's state, the ratio and the protocol, so its
    rest state is stored under a key of all three (:func:`rest_key`): looked up in the package
    data (the shipped seeds' rests at the default protocol and kmp/kmm 0.0762), then in the
    on-disk cache (``$JAXSEEP_CACHE/rests``), else computed and written there (``cache=False``:
    always computed, nothing written). A cache entry that cannot be read is moved aside
    (``*.corrupt``) with a :class:`UserWarning` and recomputed.
    ``ValueError`` naming the argument for a cell that is not a 2D cell or that leaks at
    rest."""
    from jaxseep.cell._build import Cell
    from jaxseep.cell._compress import compression_start

    if not isinstance(cell, Cell):
        raise ValueError(f"cell: expected a jaxseep.cell.Cell, got {type(cell).__name__}")
    if cell.config.dim != 2:
        raise ValueError(f"cell: the predictor is for the 2D cell (dim=2), got dim="
                         f"{cell.config.dim}")
    if kmp_ratio is not None:
        _check_positive("kmp_ratio", kmp_ratio)
    key = rest_key(cell, kmp_ratio, **options) if cache else None
    if key is not None:
        found = _stored_rest(key)
        if found is not None:
            return found
    try:
        rest = rest_from_start(compression_start(cell, kmp_ratio, **options))
    except ValueError as err:
        if str(err).startswith("start:"):
            raise ValueError("cell:" + str(err)[len("start:"):]) from None
        raise
    if key is not None:
        try:
            save_rest(_rest_folder() / _rest_name(key), rest, key)
        except OSError:
            pass  # a read-only home: the rest state is still returned
    return rest


def rest_key(cell, kmp_ratio: Optional[float] = None, **options) -> str:
    """The SHA-256 (hex) that names the rest state of ``cell`` at ``kmp_ratio`` under the
    protocol of ``options``: the cell's recipe digest and seed, every array of its state (its
    bytes and dtype), the ratio, the resolved :class:`jaxseep.cell.Protocol` and any ``theta``."""
    import hashlib

    from jaxseep.cell._compress import resolve_protocol
    from jaxseep.dem.io import flatten_tree

    h = hashlib.sha256()
    options = dict(options)
    theta = options.pop("theta", None)
    protocol = resolve_protocol(options.pop("protocol", None), **options)
    theta = sorted((k, float(v)) for k, v in (theta or {}).items())
    ratio = "recipe" if kmp_ratio is None else repr(float(kmp_ratio))
    h.update(f"rest/1|{cell.config.digest()}|{int(cell.seed)}|{ratio}|{protocol!r}|{theta!r}"
             .encode())
    for name, arr in sorted(flatten_tree("state", cell.state).items()):
        a = np.ascontiguousarray(arr)
        h.update(f"|{name}:{a.dtype}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


_REST_FIELDS = ("push", "touching", "rp", "rm", "rest_length", "tension", "pole_distance",
                "ring_tension", "perimeter", "height", "diameter", "kmp", "kmm")


def _rest_name(key: str) -> str:
    return f"rest-{key[:24]}.npz"


def _rest_folder():
    from jaxseep.cell._store import cache_dir

    return cache_dir() / "rests"


def save_rest(path, rest: RestState, key: str):
    """Write ``rest`` to ``path`` (atomically, in the verified container of
    :func:`jaxseep.dem.io.save_npz`) under its :func:`rest_key`."""
    from pathlib import Path

    from jaxseep.dem.io import save_npz

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f: np.asarray(getattr(rest, f)) for f in _REST_FIELDS}
    return save_npz(path, "rest", {"key": key, "law": float(rest.law.n)}, arrays)


def load_rest(path, key: Optional[str] = None) -> RestState:
    """Read a rest state written by :func:`save_rest`; ``key``, if given, must be the file's
    (else :class:`jaxseep.dem.io.CheckpointError`)."""
    from jaxseep.dem.io import load_npz

    meta, arrays = load_npz(path, "rest", None if key is None else {"key": key})
    return RestState(**{f: jnp.asarray(arrays[f]) for f in _REST_FIELDS},
                     law=PowerLaw(float(meta["law"])))


def _stored_rest(key: str) -> Optional[RestState]:
    from jaxseep.cell._store import data_dir, read_cache_entry

    name = _rest_name(key)
    shipped = data_dir() / name
    if shipped.exists():
        return load_rest(shipped, key)
    return read_cache_entry(_rest_folder() / name, "relaxing the cell again",
                            lambda path: load_rest(path, key), stacklevel=4)


# ---------------------------------------------------------------------------------------------
# the load path, docs/theory.md §7


def _stadium(rest):
    """``(h0, L, D, q)`` with ``q = L/(2 h0) - pi/4`` (the rest's stadium area over ``h0^2``,
    eq. (29))."""
    h0, L, D = rest.height, rest.perimeter, rest.diameter
    return h0, L, D, L / (2.0 * h0) - math.pi / 4.0


def push_growth(rest: RestState, eps):
    """The growth ``g(ε) = push(ε)/push(0)`` of every probe's push on a free side, eq. (31):
    ``g^2 = (h0/h)^2 A(h)/A(h0)`` with ``h = h0 - ε D`` and ``A`` the stadium's area (29);
    ``g(0) = 1``. Traced; ``eps`` any shape."""
    h0, L, D, q = _stadium(rest)
    h = h0 - jnp.asarray(eps) * D
    return jnp.sqrt((L / (2.0 * h) - math.pi / 4.0) / q)


def free_until(rest: RestState):
    """Per probe, the ε at which a plate reaches its gap, eq. (30): the flat contact of the
    stadium, ``c = (L - pi h)/2`` centred on each pole, covers an arc ``c/2`` each side; a
    gap at arc distance ``s`` from the nearer pole is covered from ``h = (L - 4 s)/pi``."""
    h0, L, D, _ = _stadium(rest)
    return (h0 - (L - 4.0 * rest.pole_distance) / math.pi) / D


def _eps_of_growth(rest, growth):
    """The ε at which the push has grown by ``growth`` (closed-form inverse of (31))."""
    h0, L, D, q = _stadium(rest)
    h = L / (2.0 * (growth * growth * q + math.pi / 4.0))
    return (h0 - h) / D


# ---------------------------------------------------------------------------------------------
# the prediction


def _check_positive(name, value):
    if isinstance(value, jax.core.Tracer):
        return
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a positive real number, got {value!r}") from None
    if arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0)):
        raise ValueError(f"{name}: must be positive and finite, got {value!r}")


def _check_non_negative(name, value):
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr) & (arr >= 0)):
        raise ValueError(f"{name}: must be non-negative and finite, got {value!r}")


def _check_rest(rest):
    if not isinstance(rest, RestState):
        raise ValueError(f"rest: expected a jaxseep.cell.RestState (from rest_state), got "
                         f"{type(rest).__name__}")


def predict(rest: RestState, kmp_ratio=None, *, kmp=None, kmm=None, rm=None, rp=None,
            rest_length=None) -> PredictedSeepage:
    """ε* predicted from the rest state (docs/theory.md §7, eq. (32)).

    Args:
        rest: :class:`RestState` from :func:`rest_state`.
        kmp_ratio: ``kmp/kmm``; or give ``kmp`` [nN/µm^2] instead (exactly one of the two,
            neither: the rest's ``kmp``).
        kmm: the ring spring's stiffness [nN/µm^2] (default the rest's), at the rest's ring
            tension: a stiffer spring narrows every gap, eq. (20).
        rm, rp: membrane and probe radius [µm] for every gap and probe (default each one's
            own, from the rest).
        rest_length: the ring springs' rest length ``L0`` [µm] (default each gap's own).

    The rest's pushes, ring tension and geometry are held (the load path is the cytoplasm's,
    §7's assumptions); the parameters enter through each gap's maximum,
    :func:`jaxseep.analytic.max_seepage_pretensioned` (26), with ``X0 = L0/2 + T0/(kmm rm)``
    floored at ``rm`` (a gap the change would close is read as touching, as
    :func:`jaxseep.cell.gap_pretension` does).

    Jittable, vmappable, differentiable with respect to every numeric argument (the derivative
    is the critical probe's: the minimum over the probes is piecewise smooth). Bad concrete
    input raises ``ValueError`` naming the argument; inside ``jit`` a failed maximum gives NaN
    with ``converged`` false in the analytic solver (never a silent 0).
    """
    _check_rest(rest)
    if kmp_ratio is not None and kmp is not None:
        raise ValueError("kmp_ratio: give kmp_ratio or kmp, not both")
    for name, value in (("kmp_ratio", kmp_ratio), ("kmp", kmp), ("kmm", kmm), ("rm", rm),
                        ("rp", rp)):
        if value is not None:
            _check_positive(name, value)
    if rest_length is not None:
        _check_non_negative("rest_length", rest_length)
    return _predict(rest, *_design_arrays(rest, kmp_ratio, kmp, kmm, rm, rp, rest_length))


def _design_arrays(rest, kmp_ratio, kmp, kmm, rm, rp, rest_length):
    """``(kmp, kmm, rm, rp, l0)`` of :func:`_predict`: the two stiffnesses as scalars, the
    three lengths per probe, the rest's values where not given (one signature, so one compiled
    program for every way of calling :func:`predict`)."""
    dtype = rest.push.dtype
    kmm = rest.kmm if kmm is None else jnp.asarray(kmm, dtype)
    if kmp is None:
        kmp = rest.kmp if kmp_ratio is None else jnp.asarray(kmp_ratio, dtype) * kmm
    ones = jnp.ones_like(rest.push)

    def per_probe(value, own):
        return own if value is None else jnp.asarray(value, dtype) * ones

    return (jnp.asarray(kmp, dtype), jnp.asarray(kmm, dtype), per_probe(rm, rest.rm),
            per_probe(rp, rest.rp), per_probe(rest_length, rest.rest_length))


def predict_eps_star(rest: RestState, kmp_ratio=None, **design):
    """The predicted ε* (scalar, :func:`predict`'s ``eps_star``): ``jax.grad`` of it with
    respect to ``kmp_ratio`` or any keyword of :data:`DESIGN_PARAMS` is the design
    derivative."""
    return predict(rest, kmp_ratio, **design).eps_star


@jax.jit
def _predict(rest, kmp, kmm, rm, rp, l0):
    ones = jnp.ones_like(rest.push)
    touching = rest.touching
    # the free half-spacing (20), floored at touching; masked probes get a harmless gap
    x0 = jnp.maximum(0.5 * l0 + rest.tension / (kmm * rm), rm)
    safe = lambda a, b: jnp.where(touching, a, b)  # noqa: E731
    pt = analytic.PretensionParams(kmp=kmp * ones, kmm=kmm * ones, rm=safe(rm, 1.0),
                                   rp=safe(rp, 1.0), rest_length=safe(2.0 * x0, 2.0),
                                   tension=jnp.zeros_like(x0))
    sol = analytic.max_seepage_pretensioned(pt, rest.law)
    fmax = jnp.where(touching, sol.force, jnp.inf)
    push = jnp.where(touching, rest.push, 1.0)
    growth = jnp.where(touching, fmax / push, 1.0)
    eps_fail = jnp.where(touching, _eps_of_growth(rest, jnp.maximum(growth, 1.0)), jnp.inf)
    eps_fail = jnp.where(touching & sol.passes, 0.0, eps_fail)  # passes untouched (27)
    free = free_until(rest)
    candidate = jnp.where(touching & (eps_fail < free), eps_fail, jnp.inf)
    k = jnp.argmin(candidate)
    converged = jnp.all(sol.converged | ~touching)
    eps_star = jnp.where(converged, jnp.min(candidate), jnp.nan)
    sealed = ~jnp.isfinite(eps_star)
    at_rest = jnp.any(touching & (growth <= 1.0) & (free > 0))
    return PredictedSeepage(eps_star=eps_star, probe=jnp.where(sealed, -1, k),
                            eps_fail=eps_fail, free_until=free, fmax=fmax,
                            converged=converged, at_rest=at_rest,
                            sealed=sealed)


# ---------------------------------------------------------------------------------------------
# the inverse

_LEVERS = ("kmp", "kmm", "rm")


def kmp_for_eps_star(rest: RestState, target_eps: float, *, lever: str = "kmp",
                     bracket=None, **design):
    """The value of ``lever`` (``"kmp"``, ``"kmm"`` or ``"rm"``; the other design parameters at
    ``design`` or the rest's) at which the predicted ε* first reaches ``target_eps``: the
    smallest value in ``bracket`` (default the rest's value /8 ... x8) with
    ``predict_eps_star >= target_eps``, by bisection in the logarithm (60 halvings: relative
    precision 1e-16 of the bracket's ratio; ε* rises with each of the three levers, eq. (26)).

    Returns ``(value, eps_star_there, bracketed)``; ``bracketed`` is false when the target is
    not reached within the bracket (``value`` is then its upper end) or is already met at its
    lower end. Jittable in ``target_eps``; ``ValueError`` naming the argument for bad input.
    """
    _check_rest(rest)
    if lever not in _LEVERS:
        raise ValueError(f"lever: one of {', '.join(_LEVERS)}, got {lever!r}")
    if not isinstance(target_eps, jax.core.Tracer):
        t = float(target_eps)
        if not (math.isfinite(t) and 0.0 < t < 1.0):
            raise ValueError(f"target_eps: must lie strictly between 0 and 1, got "
                             f"{target_eps!r}")
    for name in design:
        if name not in DESIGN_PARAMS or name == lever:
            raise ValueError(f"{name}: not a design parameter other than the lever "
                             f"({', '.join(n for n in DESIGN_PARAMS if n != lever)})")
    base = design.get(lever) if lever in design else rest.design()[lever]
    if lever == "kmp" and "kmp_ratio" in design:
        raise ValueError("kmp_ratio: the lever kmp replaces it")
    if bracket is None:
        bracket = (base / 8.0, base * 8.0)
    lo, hi = (float(b) for b in bracket)
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f"bracket: must be (lo, hi) with 0 < lo < hi, got {bracket!r}")
    fixed = {k: v for k, v in design.items() if k != lever}
    for name, value in fixed.items():  # refusals of the design, before any work
        (_check_non_negative if name == "rest_length" else _check_positive)(name, value)
    args = _design_arrays(rest, None, *(fixed.get(n) for n in DESIGN_PARAMS))
    return _invert(rest, jnp.asarray(target_eps, rest.push.dtype), _LEVERS.index(lever),
                   jnp.log(jnp.asarray(lo, rest.push.dtype)),
                   jnp.log(jnp.asarray(hi, rest.push.dtype)), args)


@jax.jit
def _invert(rest, target, lever, log_lo, log_hi, args):
    """Bisection in the logarithm of the lever (index ``lever`` into :data:`_LEVERS`, traced:
    one program for every lever) between ``log_lo`` and ``log_hi``; ``args`` the other design
    values, :func:`_design_arrays`."""
    kmp0, kmm0, rm0, rp, l0 = args

    def eps_at(log_v):
        v = jnp.exp(log_v)
        kmp = jnp.where(lever == 0, v, kmp0)
        kmm = jnp.where(lever == 1, v, kmm0)
        rm = jnp.where(lever == 2, v * jnp.ones_like(rm0), rm0)
        return _predict(rest, kmp, kmm, rm, rp, l0)

    def body(_, bounds):
        a, b = bounds
        mid = 0.5 * (a + b)
        ok = eps_at(mid).eps_star >= target
        return jnp.where(ok, a, mid), jnp.where(ok, mid, b)

    reached_hi = eps_at(log_hi).eps_star >= target
    reached_lo = eps_at(log_lo).eps_star >= target
    _, b = jax.lax.fori_loop(0, 60, body, (log_lo, log_hi))
    return jnp.exp(b), eps_at(b).eps_star, reached_hi & ~reached_lo
