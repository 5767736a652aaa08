"""Figures of sweeps (:class:`jaxseep.sweep.SweepResult`): a line or a log-log colour map of an
analytic sweep, ε* against kmp/kmm for a DEM sweep."""

from __future__ import annotations

import numpy as np

__all__ = ["sweep_figure"]


def sweep_figure(result, output=None, ax=None, *, paper=None, **kwargs):
    """The figure of :meth:`jaxseep.sweep.SweepResult.plot` (see there)."""
    from matplotlib.figure import Figure

    if result.is_cell_sweep:
        return _plot_cell_sweep(result, output or "eps_star", ax=ax, paper=paper, **kwargs)
    output = output or "force"
    names = list(result.axes)
    data = np.asarray(result.values[output], dtype=float)
    if ax is None:  # a plain Figure, not registered with pyplot (shown once in notebooks)
        fig = Figure(figsize=(5, 4), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    if len(names) == 1:
        ax.loglog(result.axes[names[0]], data, **kwargs)
        ax.set_xlabel(names[0])
        ax.set_ylabel(output)
    elif len(names) == 2:
        x, y = result.axes[names[1]], result.axes[names[0]]
        mesh = ax.pcolormesh(x, y, np.log10(data), shading="auto", **kwargs)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(names[1])
        ax.set_ylabel(names[0])
        fig.colorbar(mesh, ax=ax, label=f"log10 {output}")
    else:
        raise ValueError(f"output: can plot one or two swept axes, this sweep has {len(names)}")
    return fig


def _default_cell_digest() -> str:
    from jaxseep.cell import CellConfig

    return CellConfig().digest()[:16]


def _plot_cell_sweep(result, output: str, ax=None, paper=None, **kwargs):
    """ε* (or a proxy) against kmp/kmm for a :func:`sweep_cell` result; see :meth:`SweepResult.plot`."""
    from jaxseep.plots.cell import eps_star_table

    ratios = np.asarray(result.axes["kmp_ratio"], float)
    seeds = np.asarray(result.axes["seed"])
    data = np.asarray(result.values[output], float)
    stats = result.ensemble(output)
    if paper is None:
        paper = None if result.fixed.get("config") == _default_cell_digest() else False
    order = np.argsort(ratios, kind="stable")
    fig = eps_star_table(ratios[order], stats["mean"][order], stats["std"][order], paper=paper,
                         ax=ax, **kwargs)
    ax = fig.axes[0] if ax is None else ax
    many = len(seeds) > 8
    for i, s in enumerate(seeds):
        color = "0.45" if many else f"C{1 + i % 9}"
        ax.plot(ratios[order], data[i][order], "o", mfc="none", ms=5, mew=1.0, color=color,
                alpha=0.8, label=("each seed" if i == 0 else None) if many else f"seed {s}")
    before = np.asarray(result.values.get("seeped_before", np.zeros(data.shape, bool)), bool)
    held = ~np.isfinite(data) & ~before
    eps_max = result.fixed.get("eps_max")
    if held.any() and eps_max is not None:
        _, j = np.nonzero(held)
        ax.plot(ratios[j], np.full(j.size, float(eps_max)), "^", color="0.3", ms=7, mfc="none",
                label=f"held to ε = {eps_max:g} (ε* ≥ {eps_max:g})")
    if before.any():
        _, j = np.nonzero(before)
        ax.plot(ratios[j], np.zeros(j.size), "x", color="C3", ms=7,
                label="seeped before the compression")
    ax.set_ylabel({"eps_star": "ε* (first seepage)", "eps_proxy": "ε* event-time proxy",
                   "eps_margin": "ε* margin proxy"}.get(output, output))
    from jaxseep.cell import CellConfig

    digest = result.fixed.get("config")
    cell = ("default cell" if digest == _default_cell_digest() else
            "small cell" if digest == CellConfig.small().digest()[:16] else f"cell {digest}")
    bits = [cell, f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''}"]
    if "law" in result.fixed:
        bits.append(f"{result.fixed['law']} law")
    if "plate_speed" in result.fixed:
        bits.append(f"plate {result.fixed['plate_speed']:g} µm/s")
    ax.set_title("DEM sweep: " + ", ".join(bits), fontsize=9)
    ax.legend(fontsize=7, ncol=2 if len(seeds) > 3 else 1)
    return fig
