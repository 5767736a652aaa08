"""Figures of sweeps (:class:`jaxseep.sweep.SweepResult`): a line or a log-log colour map of an
analytic sweep, ε* against kmp/kmm for a DEM sweep."""

from __future__ import annotations

import numpy as np

__all__ = ["sweep_figure"]


#: Axis labels of the analytic sweep's parameters and outputs, and their dimensions.
_NAMES = {"kmp": ("$k_{mp}$", "stiffness"), "kmm": ("$k_{mm}$", "stiffness"),
          "rm": ("$R_m$", "length"), "rp": ("$R_p$", "length"),
          "force": ("max $F_{seep}$", "force"), "y": ("$Y$ at the maximum", "length"),
          "a_mp": ("$a_{mp}$", "length"), "a_mm": ("$a_{mm}$", "length"),
          "f_mp": ("$F_{mp}$", "force"), "f_resist": ("$F_{resist}$", "force"),
          "cos_beta": (r"$\cos\beta$", None)}
#: Unit of each dimension, per unit system of the inputs (as ``SweepResult.to_table``).
_UNITS = {"SI": {"stiffness": "N/m$^2$", "length": "m", "force": "N"},
          "um_nN": {"stiffness": "nN/µm$^2$", "length": "µm", "force": "nN"}}


def _label(name: str, units: str) -> str:
    text, dim = _NAMES.get(name, (name, None))
    return f"{text} [{_UNITS[units][dim]}]" if dim else text


def _log_ticks(axis) -> None:
    """Decades as major ticks, and 2 and 5 too where the axis spans under two decades; minor
    ticks unlabelled (the default labels them on short spans, and they overlap)."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter

    lo, hi = sorted(axis.get_view_interval())
    short = hi / lo < 100.0
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0) if short else (1.0,)))
    axis.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False))
    axis.set_minor_formatter(NullFormatter())


def sweep_figure(result, output=None, ax=None, *, paper=None, units: str = "SI",
                 title: bool = True, law=None, pore=None, **kwargs):
    """The figure of :meth:`jaxseep.sweep.SweepResult.plot` (see there). Analytic sweeps:
    ``units`` names the unit system of the inputs on the axes and the colour bar (``"SI"``:
    N, m; ``"um_nN"``: nN, µm); ``title``: the law and the pore (``law``, ``pore``, when
    given) and the fixed parameters above the axes (False: none)."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    if result.is_cell_sweep:
        return _plot_cell_sweep(result, output or "eps_star", ax=ax, paper=paper,
                                title=title, **kwargs)
    if units not in _UNITS:
        raise ValueError(f"units: expected 'SI' or 'um_nN', got {units!r}")
    output = output or "force"
    names = list(result.axes)
    data = np.asarray(result.values[output], dtype=float)
    if ax is None:  # a plain Figure, not registered with pyplot (shown once in notebooks)
        fig = Figure(figsize=(5.2, 4), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    if len(names) == 1:
        ax.loglog(result.axes[names[0]], data, **kwargs)
        ax.set_xlabel(_label(names[0], units))
        ax.set_ylabel(_label(output, units))
        _log_ticks(ax.yaxis)
    elif len(names) == 2:
        x, y = result.axes[names[1]], result.axes[names[0]]
        positive = data[np.isfinite(data) & (data > 0)]
        norm = LogNorm(positive.min(), positive.max()) if positive.size else None
        mesh = ax.pcolormesh(x, y, np.where(data > 0, data, np.nan), shading="auto",
                             norm=norm, **kwargs)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(_label(names[1], units))
        ax.set_ylabel(_label(names[0], units))
        _log_ticks(ax.yaxis)
        fig.colorbar(mesh, ax=ax, label=_label(output, units), fraction=0.05, pad=0.03,
                     aspect=25)
    else:
        raise ValueError(f"output: can plot one or two swept axes, this sweep has {len(names)}")
    _log_ticks(ax.xaxis)
    if title:
        bits = [f"{law} law" if law else None,
                f"pore of {pore} membrane particles" if pore and pore != 2 else None]
        for k, v in result.fixed.items():
            if k in _NAMES:
                bits.append(f"{_NAMES[k][0]} = {v:.3g} {_UNITS[units][_NAMES[k][1]]}")
        ax.set_title(", ".join(b for b in bits if b), fontsize=9)
    return fig


def _default_cell_digest() -> str:
    from jaxseep.cell import CellConfig

    return CellConfig().digest()[:16]


def _plot_cell_sweep(result, output: str, ax=None, paper=None, title=True, **kwargs):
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
    if title:
        ax.set_title("DEM sweep: " + ", ".join(bits), fontsize=9)
    ax.legend(fontsize=7, ncol=2 if len(seeds) > 3 else 1)
    return fig
