import matplotlib
import numpy as np

from jaxseep.plots._pores import pore_figure


def test_pore_figure_has_two_panels_with_one_curve_per_pore():
    fig = pore_figure("hertz", num=31)
    a, b = fig.axes
    assert a.get_title(loc="left") == "a)" and b.get_title(loc="left") == "b)"
    assert len(a.get_lines()) >= 4 and len(b.get_lines()) == 8  # 4 curves + 4 limit lines
    curves = [l for l in b.get_lines() if len(l.get_xdata()) > 2]
    limits = [l for l in b.get_lines() if len(l.get_xdata()) == 2]
    for c, lim in zip(curves, limits):
        assert np.all(np.asarray(c.get_ydata()) < np.asarray(lim.get_ydata())[0])
    assert isinstance(fig, matplotlib.figure.Figure)
