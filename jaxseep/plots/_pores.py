"""3D pores: the paper's Fig. 3e/f for a probe squeezing through a ring of n particles.

``n = 2`` is the paper's 2D pair; ``n = 3`` the triangle of a triangulated membrane, ``n = 4`` a
square, ``n = 6`` a hexagon. Normalised by ``Rm`` and ``kmm``; the dotted verticals of panel a)
are the critical probe sizes ``Rp/Rm = 1/sin(pi/n) - 1`` below which the probe passes without
touching; the dashed lines of panel b) the rigid-contact limits.
"""

from __future__ import annotations

import math

import numpy as np

from jaxseep import analytic
from jaxseep.plots._style import LIMIT_STYLE, colours, figure, label_panels, to_numpy

PORES = (2, 3, 4, 6)


def pore_figure(law="linear", *, pores=PORES, radius_ratio: float = 2.0, num: int = 241):
    """Max Fseep vs ``Rp/Rm`` at ``kmp = kmm`` (a) and vs ``kmp/kmm`` at ``Rp/Rm = radius_ratio``
    (b, with the rigid-contact limits dashed), for pores of ``n`` membrane particles."""
    fig, axes = figure(1, 2, width=4.6, height=3.6)
    ax_r, ax_k = axes[0]
    rp = np.geomspace(0.02, 10.0, num)
    kmp = np.geomspace(1e-2, 1e3, num)
    cols = colours(len(pores))
    for n, col in zip(pores, cols):
        m = analytic.max_seepage(analytic.Params(1.0, 1.0, 1.0, rp), law, pore=n)
        ax_r.loglog(*to_numpy(rp, m.force), color=col, label=f"n = {n}")
        if n > 2:
            ax_r.axvline(1.0 / math.sin(math.pi / n) - 1.0, color=col, ls=":", lw=1.0)
        p = analytic.Params(kmp, 1.0, 1.0, radius_ratio)
        ax_k.semilogx(*to_numpy(kmp, analytic.max_seepage(p, law, pore=n).force), color=col, label=f"n = {n}")
        rc = analytic.max_seepage_rigid_contact(analytic.Params(1.0, 1.0, 1.0, radius_ratio), pore=n)
        ax_k.axhline(float(rc.force), color=col, **LIMIT_STYLE)
    ax_r.set_xlabel("$R_p/R_m$")
    ax_r.set_ylabel("max $F_{seep}/(k_{mm}R_m^2)$")
    ax_r.set_ylim(1e-4, None)
    ax_r.legend(title=f"$k_{{mp}} = k_{{mm}}$; dotted: probe passes below", fontsize=8, title_fontsize=8)
    ax_k.set_xlabel("$k_{mp}/k_{mm}$")
    ax_k.set_ylabel("max $F_{seep}/(k_{mm}R_m^2)$")
    ax_k.legend(title=f"$R_p/R_m = {radius_ratio:g}$; dashed: $k_{{mp}}\\to\\infty$", fontsize=8, title_fontsize=8)
    label_panels(axes)
    fig.suptitle(f"Seepage through a pore of n membrane particles ({law} law)")
    return fig
