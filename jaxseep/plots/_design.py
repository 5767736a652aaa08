"""Figs. 4, 5 and 6: the design levers — membrane radius and stiffnesses, linear law (15).

Fig. 4 is normalised (a: by ``Rp`` and ``kmm``; b: by ``Rm`` and ``kmp``); Figs. 5 and 6 are in
SI units (N, m, N/m^2) for the paper's 1 µm particles and ``kmm = kmp = 1e5 N/m^2``.

Beyond the paper's plots, the membrane-radius panels (4a, 6) mark the optimum ``Rm*`` of
:func:`jaxseep.analytic.best_radius`: max Fseep rises with ``Rm`` (C2, C6) only up to ``Rm*``.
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

FIG4_STIFFNESS = (0.1, 1.0, 10.0, 100.0)
FIG4_RADIUS = (0.5, 1.0, 2.0)
SI_RADIUS = 1e-6  # m, the paper's equal radii of Fig. 5 and probe radius of Fig. 6
SI_STIFFNESS = 1e5  # N/m^2
FIG5_FACTORS = (1.0, 3.0, 10.0, 30.0, 100.0)


def fig4(law="linear", *, stiffness_ratios=FIG4_STIFFNESS, radius_ratios=FIG4_RADIUS):
    """Paper Fig. 4: a) max Fseep/(kmm Rp^2) vs ``Rm/Rp`` for several ``kmp/kmm`` (C2), with the
    optimal membrane radius marked and the rigid-contact limit ``kmp -> inf`` (14) dashed;
    b) max Fseep/(kmp Rm^2) vs ``kmm/kmp`` for several ``Rp/Rm`` (C4), with the rigid-membrane
    limit (12) as dashed horizontal lines.
    """
    k = jnp.asarray(stiffness_ratios, float)
    x = jnp.logspace(-1, 3, 161)  # Rm/Rp
    best = analytic.best_radius(Params(k, 1.0, 1.0, 1.0), law, "rm")
    rigid = analytic.max_seepage_rigid_contact(Params(1.0, 1.0, x, 1.0)).force

    r = jnp.asarray(radius_ratios, float)
    q = jnp.logspace(-2, 3, 151)  # kmm/kmp
    f_a, f_b = (m.force for m in solve_together(
        analytic.max_seepage,
        [Params(k[:, None], 1.0, x, 1.0), Params(1.0, q, 1.0, r[:, None])],
        law,
    ))
    limit = analytic.max_seepage_rigid_membrane(Params(1.0, 1.0, 1.0, r), law).force

    fig, axes = figure(1, 2, width=4.6, height=3.6)
    ax_a, ax_b = axes[0]
    fa, bx, bf, rg = to_numpy(f_a, best.radius, best.force, rigid)
    for i, c in enumerate(colours(len(k))):
        ax_a.plot(np.asarray(x), fa[i], color=c,
                  label=rf"$k_{{mp}}/k_{{mm}}$ = {ratio_label(float(k[i]))}")
        ax_a.plot(bx[i], bf[i], "o", color=c, ms=5)
    ax_a.plot(np.asarray(x), rg, color="0.3", label=r"$k_{mp}\to\infty$, (14)", **LIMIT_STYLE)
    ax_a.set(xscale="log", yscale="log", xlabel=r"$R_m/R_p$",
             ylabel=r"max $F_{seep}/(k_{mm}R_p^2)$")
    ax_a.set_ylim(bottom=fa.min() / 2, top=fa.max() * 4)
    ax_a.legend(fontsize="small", loc="upper left",
                title=r"$\bullet$ optimum $R_m^*$", title_fontsize="small")

    fb, lim = to_numpy(f_b, limit)
    for i, c in enumerate(colours(len(r))):
        ax_b.plot(np.asarray(q), fb[i], color=c, label=rf"$R_p/R_m$ = {ratio_label(float(r[i]))}")
        ax_b.axhline(lim[i], color=c, **LIMIT_STYLE)
    ax_b.set(xscale="log", xlabel=r"$k_{mm}/k_{mp}$", ylabel=r"max $F_{seep}/(k_{mp}R_m^2)$")
    ax_b.legend(fontsize="small", title=r"dashed: $k_{mm}\to\infty$, (12)",
                title_fontsize="small")
    label_panels(axes)
    fig.suptitle("Fig. 4: membrane radius and membrane stiffness (linear law)"
                 if law == "linear" else f"Fig. 4 ({law} law)")
    return fig


def fig5(law="linear", *, radius: float = SI_RADIUS, stiffness: float = SI_STIFFNESS,
         factors=FIG5_FACTORS):
    """Paper Fig. 5, SI units, ``Rm = Rp = radius``: a) max Fseep and b) ``Fresist`` at the
    maximum against ``kmp`` from ``stiffness`` to 100x, one curve per ``kmm`` (``stiffness``
    times ``factors``). Stiffening the softer spring pays; 100x either stiffness alone gains
    little once it is the stiffer one (C3, C4); both together scale the force (C5).
    """
    kmp = stiffness * jnp.logspace(0, 2, 81)
    kmm = stiffness * jnp.asarray(factors, float)
    (out,) = solve_together(analytic.max_seepage, [Params(kmp, kmm[:, None], radius, radius)], law)
    f, fr = to_numpy(out.force, out.f_resist)
    fig, axes = figure(1, 2, width=4.6, height=3.6)
    ax_a, ax_b = axes[0]
    for i, c in enumerate(colours(len(factors))):
        lab = rf"$k_{{mm}}$ = {float(kmm[i]):.0e} N/m$^2$"
        ax_a.plot(np.asarray(kmp), f[i], color=c, label=lab)
        ax_b.plot(np.asarray(kmp), fr[i], color=c, label=lab)
    for ax, what in ((ax_a, r"max $F_{seep}$ [N]"), (ax_b, r"$F_{resist}$ at max $F_{seep}$ [N]")):
        ax.set(xscale="log", yscale="log", xlabel=r"$k_{mp}$ [N/m$^2$]", ylabel=what)
    ax_a.legend(fontsize="small")
    label_panels(axes)
    fig.suptitle(rf"Fig. 5: stiffness combinations, $R_m = R_p$ = {radius * 1e6:g} µm (SI units)")
    return fig


def fig6(law="linear", *, probe_radius: float = SI_RADIUS, stiffness: float = SI_STIFFNESS):
    """Paper Fig. 6, SI units, ``kmm = kmp = stiffness``, ``Rp = probe_radius``: a) max Fseep and
    b) ``Fresist`` at the maximum against ``Rm`` (0.05 to 50 ``Rp``). Max Fseep falls as ``Rm``
    shrinks (C6) — and also, beyond the optimum ``Rm*`` (dotted, :func:`best_radius`), as it grows.
    """
    rm = probe_radius * jnp.logspace(np.log10(0.05), np.log10(50.0), 121)
    params = Params(stiffness, stiffness, rm, probe_radius)
    (out,) = solve_together(analytic.max_seepage, [params], law)
    best = analytic.best_radius(Params(stiffness, stiffness, probe_radius, probe_radius), law, "rm")
    f, fr, x = to_numpy(out.force, out.f_resist, rm)
    r_star = float(best.radius)
    fig, axes = figure(1, 2, width=4.6, height=3.6)
    ax_a, ax_b = axes[0]
    ax_a.plot(x, f, color=colours(1)[0])
    ax_b.plot(x, fr, color=colours(3)[1])
    for ax, what in ((ax_a, r"max $F_{seep}$ [N]"), (ax_b, r"$F_{resist}$ at max $F_{seep}$ [N]")):
        ax.axvline(r_star, color="0.4", ls=":", lw=1.0)
        ax.set(xscale="log", yscale="log", xlabel=r"$R_m$ [m]", ylabel=what)
    ax_a.annotate(rf"$R_m^*$ = {r_star * 1e6:.3g} µm", (r_star, float(best.force)),
                  xytext=(8, -20), textcoords="offset points", fontsize="small")
    label_panels(axes)
    fig.suptitle(rf"Fig. 6: membrane radius, $k_{{mm}} = k_{{mp}}$ = {stiffness:.0e} N/m$^2$, "
                 rf"$R_p$ = {probe_radius * 1e6:g} µm (SI units)")
    return fig
