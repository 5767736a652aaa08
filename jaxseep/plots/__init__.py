"""The paper's figures 3–9, reproduced from the analytic solver (docs/theory.md §1).

Each ``figN`` returns a :class:`matplotlib.figure.Figure` (not registered with pyplot: show it in
a notebook by leaving it as a cell's value, restyle its axes, or save it); every family of curves
in it comes from one vectorised call of :mod:`jaxseep.analytic` over broadcast ``Params``.

==========  ===============================================================================
``fig3``    linear law: the branch, ``Fseep(Y)``; max Fseep vs Rp/Rm and vs kmp/kmm
``fig4``    max Fseep vs Rm/Rp (optimum Rm* marked) and vs kmm/kmp (limit (12))
``fig5``    SI units, 1 µm particles: max Fseep and Fresist over (kmp, kmm)
``fig6``    SI units: max Fseep and Fresist vs Rm (optimum marked)
``fig7``    drawings of a seepage event with force vectors (rigid contact / membrane / equal)
``fig8``    as Fig. 3 for the Hertzian law (17)
``fig9``    Hertzian vs linear: Fseep(Y) and the relative differences (18), (19)
==========  ===============================================================================

Beyond the paper, :func:`pore_figure` is Fig. 3e/f for 3D pores of ``n`` membrane particles.

:func:`save_figures` writes them to files (the ``jaxseep figures`` command).
"""

from __future__ import annotations

import os
import time

from jaxseep.plots._branch import branch_figure, fig3, fig8
from jaxseep.plots._design import fig4, fig5, fig6
from jaxseep.plots._event import fig7
from jaxseep.plots._laws import fig9
from jaxseep.plots._pores import pore_figure

#: Figure number -> function, in the paper's order.
FIGURES = {3: fig3, 4: fig4, 5: fig5, 6: fig6, 7: fig7, 8: fig8, 9: fig9}
FORMATS = ("png", "pdf", "svg")

__all__ = ["FIGURES", "FORMATS", "branch_figure", "pore_figure", "save_figures"] + [f"fig{n}" for n in FIGURES]


def save_figures(out_dir, only=None, fmt: str = "png", dpi: int = 300, palette: bool = False,
                 title: bool = True):
    """Write ``figN.<fmt>`` for each figure number in ``only`` (default: all) into ``out_dir``,
    PNGs at ``dpi`` (default 300); ``title=False`` leaves out the figure titles ("Fig. N: ...",
    for a caption of one's own; the panel letters stay).

    Files are rendered with the Agg canvas (or its PDF/SVG counterparts), whatever the
    interactive backend. ``palette=True`` re-encodes PNGs with a 128-colour palette (about 4x
    smaller, visually the same: for the documentation gallery). Returns
    ``[(number, path, seconds), ...]``; raises ``ValueError`` for an
    unknown figure number or format.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if fmt not in FORMATS:
        raise ValueError(f"format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    numbers = sorted(FIGURES) if only is None else list(only)
    unknown = [n for n in numbers if n not in FIGURES]
    if unknown:
        raise ValueError(f"figure {unknown[0]!r} does not exist; choose from "
                         f"{', '.join(map(str, FIGURES))}")
    os.makedirs(out_dir, exist_ok=True)
    written = []
    for n in numbers:
        start = time.perf_counter()
        fig = FIGURES[n]()
        if not title and fig.get_suptitle():
            text = fig.suptitle("")
            text.set_visible(False)
            text.set_in_layout(False)
        FigureCanvasAgg(fig)
        path = os.path.join(out_dir, f"fig{n}.{fmt}")
        fig.savefig(path, dpi=dpi, format=fmt)
        if palette and fmt == "png":
            _to_palette(path)
        written.append((n, path, time.perf_counter() - start))
    return written


def _to_palette(path) -> None:
    from PIL import Image

    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)
