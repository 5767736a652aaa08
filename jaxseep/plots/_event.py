"""Fig. 7: drawings of the three particles through a seepage event, with their force vectors.

Three rows as in the paper: a) rigid contact (``kmp -> inf``, (13)–(14)), b) rigid membrane
(``kmm -> inf``, (11)–(12)), c) equal stiffnesses (the branch (8)–(10)); equal radii, linear law.
Each row shows the particles at several heights ``Y`` of the probe, from first contact ``Yc``
through the maximum of ``Fseep`` to ``Y = 0`` (seepage), and, in its last panel, ``Fseep(Y)``
with those stages marked. Arrows: ``Fmp`` on the probe from each membrane particle (red, along the
line of centres), ``Fresist`` on each membrane particle (green, horizontal, towards the gap) and
the push ``Fseep`` on the probe (blue, down). One force scale for the whole figure.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from matplotlib.patches import Circle

from jaxseep import analytic
from jaxseep.analytic import Params
from jaxseep.contact import get_law
from jaxseep.plots._branch import BRANCH_BATCH
from jaxseep.plots._style import colours, figure, solve_together, to_numpy

CASES = ("rigid contact", "rigid membrane", "equal stiffnesses")
COLOURS = {"f_mp": "tab:red", "f_resist": "tab:green", "f_seep": "tab:blue"}


def _stage_heights(y_c: float, y_max: float):
    return np.array([y_c, 0.5 * (y_c + y_max), y_max, 0.5 * y_max, 0.0])


def _rigid_contact(rm, rp, kmm, y):
    """kmp -> inf: a_mp = 0, a_mm from (13), Fmp from (7), Fresist from (5), Fseep from (14)."""
    p = Params(1.0, kmm, rm, rp)
    f_seep = to_numpy(analytic.rigid_contact_curve(p, jnp.asarray(y)))
    a_mm = np.sqrt(np.maximum((rm + rp) ** 2 - y**2, 0.0)) - rm  # (13)
    f_resist = kmm * rm * a_mm  # (5)
    f_mp = f_resist * (rm + rp) / (rm + a_mm)  # (7) with sqrt(Y^2 + (Rm + a_mm)^2) = Rm + Rp
    return dict(y=y, a_mp=np.zeros_like(y), a_mm=a_mm, f_mp=f_mp, f_resist=f_resist, f_seep=f_seep)


def _rigid_membrane(rm, rp, kmp, y, law):
    """kmm -> inf: a_mm = 0, a_mp from (11), Fmp from the law, Fseep from (12), Fresist (4)."""
    p = Params(kmp, 1.0, rm, rp)
    f_seep = to_numpy(analytic.rigid_membrane_curve(p, jnp.asarray(y), law))
    dist = np.sqrt(y**2 + rm**2)
    a_mp = rm + rp - dist  # (11)
    f_mp = to_numpy(get_law(law).force(kmp, rm * rp / (rm + rp), jnp.asarray(a_mp)))
    return dict(y=y, a_mp=a_mp, a_mm=np.zeros_like(y), f_mp=f_mp, f_resist=f_mp * rm / dist,
                f_seep=f_seep)


def _on_branch(curve, y):
    """Interpolate a sampled branch (Y decreasing along it) at heights ``y``."""
    yy = to_numpy(curve.y)[::-1]
    return {name: np.interp(y, yy, to_numpy(getattr(curve, name))[::-1])
            for name in ("a_mp", "a_mm", "f_mp", "f_resist", "f_seep")} | {"y": y}


def _draw(ax, rm, rp, state, scale, colour_m, colour_p):
    a_mm, y = state["a_mm"], state["y"]
    xm = rm + a_mm
    for sign in (-1.0, 1.0):
        ax.add_patch(Circle((sign * xm, 0.0), rm, fc=colour_m, ec="k", lw=0.8, alpha=0.35))
    ax.add_patch(Circle((0.0, y), rp, fc=colour_p, ec="k", lw=0.8, alpha=0.35))
    arrow = dict(length_includes_head=True, width=0.06, head_width=0.2, head_length=0.18, zorder=3)
    dist = np.hypot(xm, y)
    for sign in (-1.0, 1.0):
        # Fmp on the probe from the membrane particle at (sign*xm, 0): along the centre line
        ux, uy = -sign * xm / dist, y / dist
        length = state["f_mp"] * scale
        if length > 0.05:
            ax.arrow(0.0, y, ux * length, uy * length, color=COLOURS["f_mp"], **arrow)
        # Fresist on the membrane particle: horizontal, towards the gap
        length = state["f_resist"] * scale
        if length > 0.05:
            ax.arrow(sign * xm, 0.0, -sign * length, 0.0, color=COLOURS["f_resist"], **arrow)
    length = state["f_seep"] * scale
    if length > 0.05:
        top = y + rp
        ax.arrow(0.0, top + length, 0.0, -length, color=COLOURS["f_seep"], **arrow)


def fig7(law="linear", *, radius_ratio: float = 1.0, stiffness: float = 1.0, num: int = 256):
    """Paper Fig. 7: the three particles at five stages of a seepage event, with force vectors.

    Rows: a) rigid contact, b) rigid membrane, c) equal stiffnesses (``kmp = kmm = stiffness``);
    normalised by ``Rm`` and the finite stiffness. Stages: ``Y = Yc`` (first contact, no force),
    half-way to the maximum, the maximum of ``Fseep``, half of that height, and ``Y = 0`` (seepage).
    """
    rm, rp = 1.0, float(radius_ratio)
    p = Params(stiffness, stiffness, rm, rp)
    y_c = float(analytic.first_contact_height(p))
    tops = [
        analytic.max_seepage_rigid_contact(p),
        analytic.max_seepage_rigid_membrane(p, law),
        solve_together(analytic.max_seepage, [p], law)[0],
    ]
    (branch,) = solve_together(analytic.sample_branch, [p], law, num, min_batch=BRANCH_BATCH)
    y_dense = np.linspace(0.0, y_c, num)
    stages, curves = [], []
    for case, top in zip(CASES, tops):
        y_s = _stage_heights(y_c, float(top.y))
        if case == "rigid contact":
            stages.append(_rigid_contact(rm, rp, stiffness, y_s))
            curves.append(_rigid_contact(rm, rp, stiffness, y_dense))
        elif case == "rigid membrane":
            stages.append(_rigid_membrane(rm, rp, stiffness, y_s, law))
            curves.append(_rigid_membrane(rm, rp, stiffness, y_dense, law))
        else:
            stages.append(_on_branch(branch, y_s))
            curves.append({"y": to_numpy(branch.y), "f_seep": to_numpy(branch.f_seep)})

    n_stage = len(stages[0]["y"])
    biggest = max(max(s["f_mp"].max(), s["f_seep"].max(), s["f_resist"].max()) for s in stages)
    scale = 1.6 * rm / biggest  # the largest force is drawn 1.6 Rm long
    fig, axes = figure(3, n_stage + 1, width=2.5, height=2.4)
    c_m, c_p = colours(3)[0], colours(3)[2]
    x_half = 2.0 * rm + rp + 0.3 * rm + float(max(s["a_mm"].max() for s in stages))
    for row, (case, state, curve, top) in enumerate(zip(CASES, stages, curves, tops)):
        for j in range(n_stage):
            ax = axes[row, j]
            one = {name: float(v[j]) for name, v in state.items()}
            _draw(ax, rm, rp, one, scale, c_m, c_p)
            ax.set_xlim(-x_half, x_half)
            ax.set_ylim(-1.2 * rm, y_c + rp + 1.7 * rm)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"Y/Rm = {one['y']:.2f}\nFseep = {one['f_seep']:.3f}", fontsize="small")
        ax = axes[row, n_stage]
        ax.plot(curve["y"], curve["f_seep"], color="k", lw=1.2)
        ax.plot(state["y"], state["f_seep"], "o", color=COLOURS["f_seep"], ms=4)
        ax.set_xlabel(r"$Y/R_m$", fontsize="small")
        ax.set_ylabel(r"$F_{seep}$", fontsize="small")
        ax.tick_params(labelsize="small")
        axes[row, 0].set_ylabel(f"{'abc'[row]}) {case}", fontsize="medium", fontweight="bold")
    handles = [
        axes[0, 0].plot([], [], color=COLOURS[k], lw=3, label=lab)[0]
        for k, lab in (("f_mp", r"$F_{mp}$ on the probe"), ("f_resist", r"$F_{resist}$"),
                       ("f_seep", r"$F_{seep}$ (push)"))
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small")
    fig.suptitle(rf"Fig. 7: a seepage event, $R_p/R_m$ = {rp:g}; forces in $k R_m^2$, "
                 r"lengths in $R_m$; stiffness $k$ of the finite spring(s)")
    return fig
