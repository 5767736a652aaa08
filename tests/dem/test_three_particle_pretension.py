"""The open, pre-tensioned gap simulated: the three-particle scene with a rest length above
2 Rm holds the probe up to analytic.max_seepage_pretensioned (docs/theory.md §6)."""

import numpy as np
import pytest

from jaxseep import analytic, dem

RM, RP, KMM = 0.15, 0.35, 100.0


def test_open_gap_dem_seepage_force_matches_the_pretensioned_maximum_within_1_percent():
    kmp, l0 = 1.0 * KMM, 2.6 * RM  # free half-spacing X0 = 1.3 Rm
    measured = dem.three_particle_seepage(kmp, KMM, RM, RP, "hertz", rest_length=l0)
    exact = float(analytic.max_seepage_pretensioned(
        analytic.PretensionParams(kmp, KMM, RM, RP, rest_length=l0), "hertz").force)
    touching = float(analytic.max_seepage(analytic.Params(kmp, KMM, RM, RP), "hertz").force)
    assert abs(measured.force / exact - 1.0) < 0.01
    assert measured.force_held <= exact * (1 + 1e-3) <= measured.force_seeped * (1 + 2e-3)
    assert abs(measured.force / touching - 1.0) > 0.1  # the opening matters: 19% lower


def test_default_rest_length_is_the_touching_scene_and_bad_openings_are_refused():
    a = dem.three_particle(5.0, KMM, RM, RP)
    b = dem.three_particle(5.0, KMM, RM, RP, rest_length=2 * RM)
    for u, v in zip(a[2].pos + (a[2].bond_rest,), b[2].pos + (b[2].bond_rest,)):
        np.testing.assert_allclose(np.asarray(u), np.asarray(v), rtol=1e-15)
    with pytest.raises(ValueError, match="rest_length"):
        dem.three_particle(5.0, KMM, RM, RP, rest_length=RM)  # pre-compressed: not this scene
    with pytest.raises(ValueError, match="passes untouched"):
        dem.three_particle(5.0, KMM, RM, RP, rest_length=2 * (RM + RP))
