"""The 3D pore scene reproduces the analytic 3D maximum: the ring model is the DEM's."""

import pytest

from jaxseep import analytic
from jaxseep.dem._pore import pore_scene, pore_seepage


@pytest.mark.parametrize(("n", "law", "ratio"), [(3, "linear", 1.0), (3, "hertz", 1.0), (4, "linear", 1.0),
                                                 (4, "hertz", 1.0), (3, "hertz", 20.0)])
def test_3d_pore_seepage_force_matches_the_analytic_maximum_within_1_percent(n, law, ratio):
    m = pore_seepage(ratio * 1e2, 1e2, 0.15, 0.3, n, law)  # µm, nN/µm^2
    a = analytic.max_seepage(analytic.Params(ratio * 1e2, 1e2, 0.15, 0.3), law, pore=n)
    assert abs(m.force / float(a.force) - 1) < 0.01
    # the held configuration is the analytic branch just below the maximum
    assert abs(m.a_mm / float(a.a_mm) - 1) < 0.05


def test_a_probe_smaller_than_the_pore_is_refused_with_the_critical_size():
    with pytest.raises(ValueError, match="^rp: .* passes a pore of 3 particles"):
        pore_scene(1.0, 1.0, 1.0, 0.15, 3)
    with pytest.raises(ValueError, match="^n: "):
        pore_scene(1.0, 1.0, 1.0, 1.0, 2)
