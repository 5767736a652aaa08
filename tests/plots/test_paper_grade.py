"""Figures fit for a paper: units on every axis, tick labels that do not overlap, colour bars
as tall as their axes, 300 dpi PNGs by default, titles optional."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from jaxseep.cli import main
from jaxseep.sweep import sweep_max_seepage


def _boxes(fig, axis):
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    return [t.get_window_extent(r) for t in axis.get_ticklabels(which="both")
            if t.get_visible() and t.get_text()]


def _overlap(boxes) -> bool:
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


@pytest.fixture(scope="module")
def sweep():
    # under two decades in rp: matplotlib's default labels the minor ticks there, overlapping
    return sweep_max_seepage(kmp=np.geomspace(1e3, 1e7, 6), kmm=1e5, rm=1e-6,
                             rp=np.geomspace(2e-7, 3e-6, 5), outputs=("force", "y"))


def test_sweep_map_has_units_on_every_axis_and_the_colour_bar(sweep):
    fig = sweep.plot("force", law="hertz")
    ax, cbar = fig.axes
    assert ax.get_xlabel() == "$R_p$ [m]" and ax.get_ylabel() == "$k_{mp}$ [N/m$^2$]"
    assert cbar.get_ylabel() == "max $F_{seep}$ [N]"
    assert "hertz law" in ax.get_title() and "N/m$^2$" in ax.get_title()
    other = sweep.plot("y", units="um_nN", title=False).axes
    assert other[0].get_xlabel() == "$R_p$ [µm]" and other[1].get_ylabel().endswith("[µm]")
    assert other[0].get_title() == ""


def test_sweep_map_tick_labels_do_not_overlap(sweep):
    fig = sweep.plot("force")
    ax, cbar = fig.axes
    for axis in (ax.xaxis, ax.yaxis, cbar.yaxis):
        boxes = _boxes(fig, axis)
        assert len(boxes) >= 2 and not _overlap(boxes)


def test_sweep_map_colour_bar_is_as_tall_as_its_axes(sweep):
    fig = sweep.plot("force")
    FigureCanvasAgg(fig).draw()
    ax, cbar = (a.get_position() for a in fig.axes)
    assert cbar.height == pytest.approx(ax.height, rel=0.02)


def test_cell_snapshot_colour_bar_is_as_tall_as_the_equal_aspect_axes():
    from jaxseep.cell import load_cell
    from jaxseep.plots import cell as plots

    fig = plots.snapshot(load_cell(0), title=False)
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    ax, cbar = fig.axes
    a, c = ax.get_window_extent(r), cbar.get_window_extent(r)
    assert c.height == pytest.approx(a.height, rel=0.02)
    assert ax.get_title() == "" and ax.get_xlabel() == "x [µm]"
    assert "[nN]" in cbar.get_ylabel()


def test_sweep_png_is_300_dpi_by_default(tmp_path, capsys):
    from PIL import Image

    png = tmp_path / "map.png"
    assert main(["sweep", "--kmp", "1e3:1e7:4", "--kmm", "1e5", "--rm", "1e-6", "--rp",
                 "2e-7:3e-6:3", "--out", str(png), "--no-title"]) == 0
    with Image.open(png) as image:
        assert image.size == (round(5.2 * 300), 4 * 300)
