"""Shared helpers of the figure modules: figure creation, panel labels, colours, conversions.

Figures are plain :class:`matplotlib.figure.Figure` objects, not pyplot figures: nothing is
registered with a GUI backend, so they can be made in a loop, saved (Agg) or shown in a notebook.
"""

from __future__ import annotations

import string

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

#: Colour map of the families of curves (one colour per parameter value).
CMAP = "viridis"
LIMIT_STYLE = dict(ls="--", lw=1.0)


def figure(nrows: int, ncols: int, *, width: float = 4.0, height: float = 3.2, **kwargs):
    """A constrained-layout figure with a ``nrows x ncols`` grid of axes (a 2-D array)."""
    fig = Figure(figsize=(width * ncols, height * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def label_panels(axes, start: int = 0) -> None:
    """Label the panels ``a)``, ``b)``, … row by row, as the paper does."""
    for letter, ax in zip(string.ascii_lowercase[start:], np.ravel(axes)):
        ax.set_title(f"{letter})", loc="left", fontweight="bold")


def colours(n: int):
    """``n`` colours spread over :data:`CMAP` (its bright yellow end left out)."""
    cmap = colormaps[CMAP]
    return [cmap(x) for x in np.linspace(0.0, 0.85, n)]


def to_numpy(*arrays):
    """JAX arrays to float64 NumPy arrays (one array, or a tuple for several)."""
    out = tuple(np.asarray(a, dtype=float) for a in arrays)
    return out[0] if len(out) == 1 else out


def ratio_label(value: float) -> str:
    """Compact label of a parameter value: ``0.1``, ``1``, ``10``, ``1e+03``."""
    return f"{value:g}"


#: Batches of :func:`solve_together` are padded to at least this many points, and to a power
#: of two: all the figures of a session then share a handful of compiled programs.
MIN_BATCH = 2048


def _bucket(n: int, minimum: int) -> int:
    return max(minimum, 1 << max(0, int(n - 1).bit_length()))


def solve_together(fn, param_sets, *args, min_batch: int = MIN_BATCH, **kwargs):
    """Call ``fn(params, *args, **kwargs)`` ONCE on the concatenation of several ``Params`` sets.

    Each set is broadcast and flattened, the sets are concatenated into one flat batch (one
    compiled program, one solver call; padded with harmless ones to a power of two of at least
    ``min_batch`` points so that the compiled program is reused across figures), and every
    field of the result is split back and reshaped to its set's shape (plus any trailing axes
    ``fn`` adds, e.g. ``sample_branch``'s ``num``). Returns one result per set.
    """
    import jax.numpy as jnp

    from jaxseep.analytic import Params

    shapes, flat = [], []
    for p in param_sets:
        leaves = jnp.broadcast_arrays(*[jnp.asarray(x, float) for x in p])
        shapes.append(leaves[0].shape)
        flat.append([leaf.ravel() for leaf in leaves])
    total = sum(int(np.prod(s)) for s in shapes)
    pad = jnp.ones(_bucket(total, min_batch) - total)
    joined = Params(*[jnp.concatenate([f[i] for f in flat] + [pad]) for i in range(4)])
    result = fn(joined, *args, **kwargs)
    single = not isinstance(result, tuple)  # a bare array, e.g. force_difference
    if single:
        result = (result,)
    sizes = np.cumsum([int(np.prod(s)) for s in shapes])
    fields = [jnp.split(field, sizes) for field in result]  # the last part is the padding
    out = []
    for j, shape in enumerate(shapes):
        parts = [part[j].reshape(shape + part[j].shape[1:]) for part in fields]
        out.append(parts[0] if single else type(result)(*parts))
    return out
