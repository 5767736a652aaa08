"""The DEM's physics is the analytic model's physics: the three-particle scene of docs/theory.md §1."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic, dem

RM, RP, KMM = 0.15, 0.35, 100.0  # the paper's cell radii (µm), kmm = 1e5 N/m^2 in nN/µm^2


@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("ratio", [0.05, 1.0, 20.0])
def test_dem_seepage_force_matches_analytic_max_seepage_within_1_percent(law, ratio):
    kmp = ratio * KMM
    measured = dem.three_particle_seepage(kmp, KMM, RM, RP, law)
    exact = analytic.max_seepage(analytic.Params(kmp=kmp, kmm=KMM, rm=RM, rp=RP), law)
    assert abs(measured.force / float(exact.force) - 1.0) < 0.01
    # the bracket is a real measurement: held below, seeped above, both near the maximum
    assert measured.force_held < measured.force_seeped
    assert measured.force_held <= float(exact.force) * (1 + 1e-3)
    assert measured.force_seeped >= float(exact.force) * (1 - 1e-3)


def test_dem_held_configuration_approaches_the_analytic_configuration_at_the_maximum():
    kmp = KMM
    measured = dem.three_particle_seepage(kmp, KMM, 1.0, 1.0, "linear", rtol=1e-4)
    exact = analytic.max_seepage(analytic.Params(kmp=kmp, kmm=KMM, rm=1.0, rp=1.0), "linear")
    # Y, a_mp, a_mm vary like sqrt(F_max - F) near the fold: a 1e-4 bracket gives ~1e-2
    np.testing.assert_allclose(measured.y, float(exact.y), rtol=0.03)
    np.testing.assert_allclose(measured.a_mp, float(exact.a_mp), rtol=0.03)
    np.testing.assert_allclose(measured.a_mm, float(exact.a_mm), rtol=0.03)


def test_equal_radii_in_si_units_give_the_closed_form_maximum():
    # the linear law's exact maximum in closed form (docs/theory.md eq. (16) and the rigid limits)
    kmp, kmm, rm, rp = 2e5, 1e5, 1e-6, 1e-6
    c = (kmp / kmm) * rp / (rm + rp)
    R = 1 + rp / rm
    closed = kmm * rm**2 * 2 * c / (1 + c) * (R - R ** (1 / 3)) * np.sqrt(1 - R ** (-2 / 3))
    measured = dem.three_particle_seepage(kmp, kmm, rm, rp, "linear")
    assert abs(measured.force / closed - 1) < 0.01


def test_three_particle_scene_starts_in_touching_equilibrium():
    scene, params, state = dem.three_particle(5.0, 100.0, RM, RP)
    s, nb = dem.initialize(scene, params, state)
    assert max(float(jnp.max(jnp.abs(f))) for f in s.force) < 1e-12  # no load, touching
    y = float(dem.gap_signed_distance(s.pos, 0, 1, 2))
    assert y == pytest.approx(np.sqrt(RP * (2 * RM + RP)))  # docs/theory.md eq. (2)


def test_a_load_above_the_maximum_seeps_and_the_run_stops_early():
    kmp = KMM
    exact = float(analytic.max_seepage(analytic.Params(kmp=kmp, kmm=KMM, rm=RM, rp=RP)).force)
    scene, params, state = dem.three_particle(kmp, KMM, RM, RP)
    calls = []
    res = dem.run(scene, params.replace(load0=1.05 * exact), state, 10**6, chunk_steps=500,
                  until=dem.ProbeSeeped(), progress=lambda done, total: calls.append(done))
    assert res.done and res.steps < 10**6
    assert calls == list(range(500, res.steps + 1, 500))
    assert float(dem.gap_signed_distance(res.state.pos, 0, 1, 2)) <= 0.0
    held = dem.run(scene, params.replace(load0=0.95 * exact), state, 20000, chunk_steps=5000,
                   until=dem.ProbeSeeped())
    assert not held.done and held.steps == 20000


def test_bad_three_particle_inputs_raise_value_errors_naming_them():
    with pytest.raises(ValueError, match="kmp"):
        dem.three_particle_seepage(-1.0, KMM, RM, RP)
    with pytest.raises(ValueError, match="rp"):
        dem.three_particle_seepage(1.0, KMM, RM, 0.0)
    with pytest.raises(ValueError, match="law"):
        dem.three_particle_seepage(1.0, KMM, RM, RP, "cubic")
    with pytest.raises(ValueError, match="rtol"):
        dem.three_particle_seepage(1.0, KMM, RM, RP, rtol=2.0)
