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
