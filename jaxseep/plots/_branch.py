"""Figs. 3 and 8: the equilibrium branch and its maximum, linear (15) and Hertzian (17) law.

All quantities are normalised by ``Rm`` (lengths) and ``kmm`` (forces in ``kmm Rm^2``), as in the
paper: with ``Rm = kmm = 1`` the solver's outputs *are* the normalised values.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxseep import analytic
from jaxseep.analytic import Params
from jaxseep.plots._style import (
    LIMIT_STYLE,
    colours,
    figure,
    label_panels,
    ratio_label,
    solve_together,
    to_numpy,
)

STIFFNESS_RATIOS = (0.1, 0.3, 1.0, 3.0, 10.0)
RADIUS_RATIOS = (0.5, 1.0, 1.5, 2.0)
SIZE_CURVE_STIFFNESS = (0.1, 1.0, 10.0)
LIMIT_RADIUS_RATIOS = (0.5, 1.0, 2.0)
BRANCH_BATCH = 16  # curves per sample_branch call (padded): shared with Figs. 7 and 9


def branch_figure(
    law="linear",
    *,
    stiffness_ratios=STIFFNESS_RATIOS,
    radius_ratios=RADIUS_RATIOS,
    size_curve_stiffness=SIZE_CURVE_STIFFNESS,
    limit_radius_ratios=LIMIT_RADIUS_RATIOS,
    num: int = 256,
    title: str | None = None,
):
    """The six panels of the paper's Fig. 3 (``law="linear"``) or Fig. 8 (``law="hertz"``).

    a) ``a_mm`` vs ``a_mp`` and b) ``Y`` vs ``a_mm`` for equal radii and several ``kmp/kmm``
    (branch (9)–(10)); c) ``Fseep`` vs ``Y`` for the same, with the maxima marked; d) ``Fseep`` vs
    ``Y`` for several ``Rp/Rm`` at ``kmp = kmm``; e) max Fseep vs ``Rp/Rm`` (C1); f) max Fseep vs
    ``kmp/kmm`` with the rigid-contact limit (14) as dashed horizontal lines (C3).
    """
    k = jnp.asarray(stiffness_ratios, float)
    r = jnp.asarray(radius_ratios, float)

    # one solver call for all the curves, one for all the maxima (solve_together)
    r_axis = jnp.logspace(-1, 1, 121)
    ks = jnp.asarray(size_curve_stiffness, float)[:, None]
    k_axis = jnp.logspace(-2, 3, 151)
    rl = jnp.asarray(limit_radius_ratios, float)[:, None]
    by_k, by_r = solve_together(
        analytic.sample_branch, [Params(k, 1.0, 1.0, 1.0), Params(1.0, 1.0, 1.0, r)], law, num,
        min_batch=BRANCH_BATCH)
    max_k, max_r, max_vs_r, max_vs_k = solve_together(
        analytic.max_seepage,
        [Params(k, 1.0, 1.0, 1.0), Params(1.0, 1.0, 1.0, r), Params(ks, 1.0, 1.0, r_axis),
         Params(k_axis, 1.0, 1.0, rl)],
        law,
    )
    max_vs_r, max_vs_k = max_vs_r.force, max_vs_k.force
    limit = analytic.max_seepage_rigid_contact(Params(1.0, 1.0, 1.0, rl[:, 0])).force

    fig, axes = figure(2, 3)
    (ax_a, ax_b, ax_c), (ax_d, ax_e, ax_f) = axes
    name = "Hertzian" if str(getattr(law, "name", law)) == "hertz" else "linear"

    a_mp, a_mm, y, f = to_numpy(by_k.a_mp, by_k.a_mm, by_k.y, by_k.f_seep)
    my, mf = to_numpy(max_k.y, max_k.force)
    for i, c in enumerate(colours(len(k))):
        lab = rf"$k_{{mp}}/k_{{mm}}$ = {ratio_label(float(k[i]))}"
        ax_a.plot(a_mp[i], a_mm[i], color=c, label=lab)
        ax_b.plot(a_mm[i], y[i], color=c, label=lab)
        ax_c.plot(y[i], f[i], color=c, label=lab)
        ax_c.plot(my[i], mf[i], "o", color=c, ms=4)
    ax_a.set(xlabel=r"$\alpha_{mp}/R_m$", ylabel=r"$\alpha_{mm}/R_m$")
    ax_b.set(xlabel=r"$\alpha_{mm}/R_m$", ylabel=r"$Y/R_m$")
    ax_c.set(xlabel=r"$Y/R_m$", ylabel=r"$F_{seep}/(k_{mm}R_m^2)$")
    ax_a.legend(fontsize="small")
    ax_c.text(0.98, 0.97, r"$R_p = R_m$; $\bullet$ max", transform=ax_c.transAxes,
              ha="right", va="top", fontsize="small")

    y, f = to_numpy(by_r.y, by_r.f_seep)
    my, mf = to_numpy(max_r.y, max_r.force)
    for i, c in enumerate(colours(len(r))):
        ax_d.plot(y[i], f[i], color=c, label=rf"$R_p/R_m$ = {ratio_label(float(r[i]))}")
        ax_d.plot(my[i], mf[i], "o", color=c, ms=4)
    ax_d.set(xlabel=r"$Y/R_m$", ylabel=r"$F_{seep}/(k_{mm}R_m^2)$")
    ax_d.legend(fontsize="small", title=r"$k_{mp} = k_{mm}$", title_fontsize="small")

    fr = to_numpy(max_vs_r)
    for i, c in enumerate(colours(ks.shape[0])):
        ax_e.plot(np.asarray(r_axis), fr[i], color=c,
                  label=rf"$k_{{mp}}/k_{{mm}}$ = {ratio_label(float(ks[i, 0]))}")
    ax_e.set(xscale="log", yscale="log", xlabel=r"$R_p/R_m$",
             ylabel=r"max $F_{seep}/(k_{mm}R_m^2)$")
    ax_e.legend(fontsize="small")

    fk, lim = to_numpy(max_vs_k, limit)
    for i, c in enumerate(colours(rl.shape[0])):
        ax_f.plot(np.asarray(k_axis), fk[i], color=c,
                  label=rf"$R_p/R_m$ = {ratio_label(float(rl[i, 0]))}")
        ax_f.axhline(lim[i], color=c, **LIMIT_STYLE)
    ax_f.set(xscale="log", xlabel=r"$k_{mp}/k_{mm}$", ylabel=r"max $F_{seep}/(k_{mm}R_m^2)$")
    ax_f.legend(fontsize="small", title=r"dashed: $k_{mp}\to\infty$, (14)", title_fontsize="small")

    label_panels(axes)
    fig.suptitle(title or f"Fig. {8 if name == 'Hertzian' else 3}: {name} contact law "
                 r"(normalised by $R_m$, $k_{mm}$)")
    return fig


def fig3(**kwargs):
    """Paper Fig. 3 (linear contact law (15)); see :func:`branch_figure`."""
    return branch_figure("linear", **kwargs)


def fig8(**kwargs):
    """Paper Fig. 8 (Hertzian contact law (17)); see :func:`branch_figure`."""
    return branch_figure("hertz", **kwargs)
