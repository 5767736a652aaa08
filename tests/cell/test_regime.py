"""The regime observers of the compressed cell (jaxseep.cell.measurements.CellRegime,
docs/cell.md "The load-bearing cell"): the virial stress, the ring's tension and perimeter, the
Laplace pressure and the drop law on hand-built states with known values, the push exponent
on a known power law, and the records out of a compression of the reduced cell."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import cell as jc, dem
from jaxseep.cell import measurements as jm

N, RM, KMM, L0, RP, KC, KMP = 40, 0.15, 10.0, 0.05, 0.35, 0.3, 0.7
_stress = jax.jit(jm.cytoplasm_stress, static_argnums=(0, 3))  # one program, not op by op


def _scene(cyto_xy, spacing=0.32, cyto_r=RP, time=0.0, plate_speed=0.0):
    """A regular counter-clockwise ring of ``N`` membrane particles ``spacing`` apart, centred
    at the origin, and cytoplasm particles at ``cyto_xy``; the wall at ``y = -10``, the plate
    starting at ``y = 10``."""
    rad = 0.5 * spacing / math.sin(math.pi / N)
    ang = 2 * math.pi * np.arange(N) / N
    cx, cy = np.asarray(cyto_xy, float).T
    x = np.concatenate([rad * np.cos(ang), cx])
    y = np.concatenate([rad * np.sin(ang), cy])
    nc = len(cx)
    state = dem.make_state((x, y), np.concatenate([np.full(N, RM), np.full(nc, cyto_r)]),
                           [dem.MEMBRANE] * N + [dem.CYTOPLASM] * nc,
                           bond_partner=[[(i - 1) % N, (i + 1) % N] for i in range(N)],
                           bond_rest=np.full((N, 2), L0))
    state = state.replace(time=jnp.asarray(time, state.radius.dtype))
    scene = dem.make_scene(state, law="linear", neighbors=None, bonds=True, wall=True,
                           plate=True)
    params = dem.Params(kmp=KMP, kmm=KMM, k_membrane=KMM, k_cytoplasm=KC, drag=1.0,
                        density=1.0, dt=1e-3, wall_y=-10.0, plate_y0=10.0,
                        plate_speed=plate_speed)
    return scene, params, state, rad


def _area(rad):
    return 0.5 * N * rad * rad * math.sin(2 * math.pi / N)


def test_virial_stress_of_a_row_of_three_cytoplasm_particles_is_uniaxial():
    d = 0.6  # centre distance, overlap 0.1
    scene, params, state, rad = _scene([(-d, 0.0), (0.0, 0.0), (d, 0.0)])
    s = _stress(scene, params, state, N)
    f = KC * (RP / 2) * (2 * RP - d)  # law (15), Reff = RP/2
    A = _area(rad)
    np.testing.assert_allclose(s["area"], A, rtol=1e-13)
    np.testing.assert_allclose(s["sigma_xx"], 2 * f * d / A, rtol=1e-12)
    np.testing.assert_allclose(s["sigma_cc_xx"], 2 * f * d / A, rtol=1e-12)
    assert abs(float(s["sigma_yy"])) < 1e-15 and abs(float(s["sigma_xy"])) < 1e-15
    np.testing.assert_allclose(s["pressure"], f * d / A, rtol=1e-12)
    assert not bool(s["stress_overflow"])


def test_virial_stress_of_a_diagonal_pair_has_equal_components():
    d = 0.62
    u = d / math.sqrt(2)
    scene, params, state, rad = _scene([(0.0, 0.0), (u, u)])
    s = _stress(scene, params, state, N)
    f = KC * (RP / 2) * (2 * RP - d)
    want = f * d / 2 / _area(rad)
    for k in ("sigma_xx", "sigma_yy", "sigma_xy"):
        np.testing.assert_allclose(s[k], want, rtol=1e-12)
    # the mirrored pair shears the other way
    s2 = _stress(*_scene([(0.0, 0.0), (u, -u)])[:3], N)
    np.testing.assert_allclose(s2["sigma_xy"], -want, rtol=1e-12)


def test_a_stretched_cohesive_bond_counts_as_tension():
    d, rest, k = 0.8, 0.7, 0.2  # apart: no contact, the bond stretched by 0.1 µm
    scene, params, state, rad = _scene([(0.0, 0.0), (d, 0.0)])
    state = dem.form_cohesive_bonds(state, 0.2)
    state = state.replace(cohesion_rest=jnp.where(state.cohesion_partner < state.n, rest, 0.0))
    scene = scene.replace(cohesion=True)
    params = params.replace(cohesion_k=k, cohesion_break_strain=1.0)
    s = _stress(scene, params, state, N)
    np.testing.assert_allclose(s["sigma_xx"], -k * (d - rest) * d / _area(rad), rtol=1e-12)
    np.testing.assert_allclose(s["sigma_bond_xx"], s["sigma_xx"], rtol=1e-14)
    assert float(s["sigma_yy"]) == 0.0 and float(s["sigma_cc_xx"]) == 0.0


def test_a_tangential_spring_adds_shear_to_the_virial():
    d, shear, ratio = 0.6, 0.01, 0.5  # overlapping along x, i sheared by +0.01 µm along y
    scene, params, state, rad = _scene([(0.0, 0.0), (d, 0.0)])
    scene = scene.replace(friction=("cc",))
    params = params.replace(tangential_ratio=ratio, friction_coefficient=10.0)  # no slip
    table = dem.all_pairs(state)
    a, b = N, N + 1
    slot_a = int(np.flatnonzero(np.asarray(table.idx[:, a]) == b)[0])
    slot_b = int(np.flatnonzero(np.asarray(table.idx[:, b]) == a)[0])
    sy = jnp.zeros(table.idx.shape).at[slot_a, a].set(shear).at[slot_b, b].set(-shear)
    state = state.replace(contact_partner=table.idx,
                          contact_shear=(jnp.zeros(table.idx.shape), sy))
    s = _stress(scene, params, state, N)
    k_t = ratio * KC * RP / 2  # tangential_ratio * k * Reff
    f = KC * (RP / 2) * (2 * RP - d)
    np.testing.assert_allclose(s["sigma_xy"], k_t * shear * d / 2 / _area(rad), rtol=1e-12)
    np.testing.assert_allclose(s["sigma_xx"], f * d / _area(rad), rtol=1e-12)
    assert abs(float(s["sigma_friction_xx"])) < 1e-18


def test_membrane_contacts_count_and_membrane_pairs_do_not():
    scene, params, state, rad = _scene([(0.0, 0.0)])
    # a cytoplasm particle pressed on membrane particle 0 (at (rad, 0)) by 0.05 µm
    d = RM + RP - 0.05
    state = state.replace(pos=(state.pos[0].at[N].set(rad - d), state.pos[1]))
    s = _stress(scene, params, state, N)
    f = KMP * RM * RP / (RM + RP) * 0.05
    np.testing.assert_allclose(s["sigma_xx"], f * d / _area(rad), rtol=1e-12)
    assert float(s["sigma_cc_xx"]) == 0.0
    # membrane particles pressed together (spacing below 2 RM) add nothing
    scene3, params3, state3, _ = _scene([(0.0, 0.0)], spacing=0.28)
    assert float(_stress(scene3, params3, state3, N)["sigma_xx"]) == 0.0


def test_ring_tension_perimeter_laplace_pressure_and_drop_law():
    spacing, t, v = 0.33, 40.0, 0.1
    scene, params, state, _ = _scene([(0.0, 0.0)], spacing=spacing, time=t, plate_speed=v)
    tension, perimeter = jm.ring_state(params, state, N)
    want_t = KMM * RM * (spacing - L0) / 2  # law (5): half the extension
    np.testing.assert_allclose(tension, want_t, rtol=1e-12)
    np.testing.assert_allclose(perimeter, N * spacing, rtol=1e-12)
    rec = jax.jit(lambda p, st: jm.CellRegime(N)(scene, p, st))(params, state)
    h = 20.0 - v * t  # plate at 10 - v t, wall at -10
    eps = 1.0 - h / 20.0
    np.testing.assert_allclose(rec["height"], h, rtol=1e-13)
    np.testing.assert_allclose(rec["laplace"], 2 * want_t / h, rtol=1e-12)
    np.testing.assert_allclose(rec["drop_force"], want_t * math.pi * eps / (1 - eps),
                               rtol=1e-12)
    assert rec["gap_push"].shape == (N,) and float(jnp.max(rec["gap_push"])) == 0.0
    # a slack ring pulls with nothing (law (5) is tensile only)
    _, p2, s2, _ = _scene([(0.0, 0.0)], spacing=0.04)
    assert float(jm.ring_state(p2, s2, N)[0]) == 0.0


def test_gap_push_is_the_inward_push_of_the_two_gap_particles():
    spacing, depth = 0.32, 0.3
    rad = 0.5 * spacing / math.sin(math.pi / N)
    a0, a1 = 0.0, 2 * math.pi / N
    mid = 0.5 * np.array([rad * (math.cos(a0) + math.cos(a1)), rad * (math.sin(a0) + math.sin(a1))])
    probe = mid * (1 - depth / np.linalg.norm(mid))
    scene, params, state, _ = _scene([tuple(probe)], spacing=spacing)
    push = jax.jit(jm.gap_pushes, static_argnums=(0, 3))(scene, params, state, N)
    dd = math.hypot(spacing / 2, depth)
    f = KMP * RM * RP / (RM + RP) * (RM + RP - dd)
    np.testing.assert_allclose(push[0], 2 * f * depth / dd, rtol=1e-10)
    assert float(jnp.max(push[1:])) == 0.0


def test_regime_observer_vmaps_over_states():
    d = jnp.array([0.6, 0.65])
    states = [_scene([(-float(x), 0.0), (0.0, 0.0)])[2] for x in d]
    scene, params, _, rad = _scene([(-0.6, 0.0), (0.0, 0.0)])
    batch = dem.stack_trees(states)
    rec = jax.jit(jax.vmap(lambda st: jm.CellRegime(N)(scene, params, st)))(batch)
    f = KC * (RP / 2) * (2 * RP - d)
    np.testing.assert_allclose(rec["sigma_xx"], f * d / _area(rad), rtol=1e-12)


def test_push_exponent_recovers_a_power_law():
    eps = np.linspace(0.0, 0.6, 61)
    push = 0.013 * (1 - eps) ** -0.7
    fit = jm.push_exponent(eps, push, eps_range=(0.0, 0.5))
    assert fit["n_points"] == 51
    np.testing.assert_allclose(fit["n"], 0.7, rtol=1e-10)
    np.testing.assert_allclose(math.exp(fit["log_push0"]), 0.013, rtol=1e-10)
    # records with no push do not enter the fit
    push[::3] = 0.0
    np.testing.assert_allclose(jm.push_exponent(eps, push)["n"], 0.7, rtol=1e-10)
    assert jm.push_exponent(eps[:2], push[:2])["n"] is None


def test_bad_input_is_refused_naming_the_parameter():
    with pytest.raises(ValueError, match="every"):
        jm.CellRegime(N, every=0)
    with pytest.raises(ValueError, match="eps_range"):
        jm.push_exponent([0.1, 0.2, 0.3], [1, 2, 3], eps_range=(0.5, 0.2))
    with pytest.raises(ValueError, match="push"):
        jm.push_exponent([0.1, 0.2, 0.3], [1, 2])
    s3 = dem.make_state(np.zeros((2, 3)) + np.array([[0, 0, 0], [1, 0, 0]]), 0.3, [1, 1])
    sc3 = dem.make_scene(s3, neighbors=None)
    with pytest.raises(ValueError, match="state"):
        jm.cytoplasm_stress(sc3, dem.Params(), s3, 1)


@pytest.mark.slow
def test_regime_records_come_out_of_a_compression_of_the_reduced_cell():
    cell = jc.load_cell(0, jc.CellConfig.small())
    protocol = jc.Protocol(eps_max=0.12, relax_time=5.0)
    obs = jm.CellRegime(cell.n_membrane, every=2)
    res = jc.run_compression(cell, 0.0762, protocol, observers=(obs,))
    rec = res.records
    n = len(rec["eps"])
    assert res.status == "held" and n > 20
    for k in ("sigma_xx", "sigma_yy", "sigma_xy", "pressure", "tension", "perimeter",
              "height", "laplace", "drop_force", "area"):
        assert rec[k].shape == (n,), k
    assert rec["gap_push"].shape == (n, cell.n_membrane)
    assert not rec["stress_overflow"].any()
    # a compressed cytoplasm in a tensed ring, whose height falls with the plate
    assert (rec["pressure"] > 0).all() and (rec["tension"] > 0).all()
    np.testing.assert_allclose(rec["height"][-1], rec["height"][0] - 0.12 * cell.diameter,
                               atol=0.02 * cell.diameter)
    # the regime observer does not change the run: the same trajectory as without it
    plain = jc.run_compression(cell, 0.0762, protocol)
    np.testing.assert_array_equal(plain.records["plate_force"], rec["plate_force"])
    summary = jm.regime_summary(rec, at=(0.05, 0.1))
    assert [round(r["eps"], 2) for r in summary["at"]] == [0.05, 0.1]
    assert summary["n_largest_push"]["n"] is not None


def test_compression_terms_off_leave_the_recipe_and_its_digest_as_they_were():
    assert jc.CellConfig().digest().startswith("c5fcf9fabff1a15c")  # the shipped default cells
    assert jc.CellConfig.small().digest().startswith("02c8cc33309893ff")
    on = jc.CellConfig(cytoskeleton_k=0.1, friction=0.5)
    assert on.digest() != jc.CellConfig().digest() and on.packing() == jc.CellConfig()
    state = jc.load_cell(0, jc.CellConfig.small()).state
    scene = jc.recipes.cell_scene(jc.CellConfig.small(), state, growth=False)
    assert not (scene.cohesion or scene.friction or scene.particle_stiffness)
    for bad, match in (({"stiffness_reading": "x"}, "stiffness_reading"),
                       ({"tangential_ratio": 1.0}, "tangential_ratio"),
                       ({"cytoskeleton_break_strain": 0.2}, "cytoskeleton_break_strain"),
                       ({"cytoskeleton_k": -1.0}, "cytoskeleton_k")):
        with pytest.raises(ValueError, match=match):
            jc.CellConfig(**bad)


def test_a_load_bearing_recipe_compresses_its_packing_with_the_terms_formed_stress_free():
    config = jc.CellConfig.small(cytoskeleton_k=0.1, friction=0.4, stiffness_reading="membrane")
    cell = jc.load_cell(0, config)
    packing = jc.load_cell(0, jc.CellConfig.small())
    assert cell.config == config
    np.testing.assert_array_equal(cell.state.pos[0], packing.state.pos[0])
    _, scene, params, state = jc.loop.prepare(cell, 0.0593)
    assert scene.cohesion and scene.friction == ("cc",) and scene.particle_stiffness
    assert float(params.cohesion_k) == 0.1 and float(params.friction_coefficient) == 0.4
    # every bond joins two cytoplasm particles in contact, at its current length
    nm = config.n_membrane
    p, x, y = np.asarray(state.cohesion_partner), *(np.asarray(a) for a in state.pos)
    cols = np.nonzero(p < state.n)
    i, j = cols[1], p[cols]
    assert len(i) > 0 and (i >= nm).all() and (j >= nm).all()
    d = np.hypot(x[j] - x[i], y[j] - y[i])
    r = np.asarray(state.radius)
    assert (d < r[i] + r[j]).all()
    np.testing.assert_allclose(np.asarray(state.cohesion_rest)[cols], d, rtol=1e-14)
    forces, _ = dem.cohesion_forces(scene, params, state)
    assert float(jnp.max(jnp.abs(forces[0]))) < 1e-14
    # the series reading: the membrane particle stepped, kmp/kmm = 0.0889 j / (1 + j) with j = 2
    k = np.asarray(state.stiffness)
    K = jc.recipes.SERIES_SCALE * config.kmm
    np.testing.assert_allclose(k[nm:], K, rtol=1e-14)
    np.testing.assert_allclose(k[:nm] * K / (k[:nm] + K), 0.0593 * config.kmm, rtol=1e-12)


def test_the_paper_recipe_is_the_default_packing_with_the_measured_values():
    import json
    from pathlib import Path

    rc = jc.recipe("paper")
    assert rc.config.packing() == jc.CellConfig() and rc.config.cytoskeleton_k is not None
    data = json.loads((Path(__file__).parents[2] / "benchmarks" / "results"
                       / "paper_recipe.json").read_text())
    assert data["recipe"] == "paper" and len(data["seeds"]) == 8
    assert data["theta_in_force"] == rc.theta_dict
    assert data["compression_terms"] == {k: v for k, v in rc.config.as_dict().items()
                                         if k in jc.recipes.COMPRESSION_TERMS and v is not None}
    assert data["diameter_range"][0] > 15.8 and data["diameter_range"][1] < 16.8  # 16.3 +- 0.5


@pytest.mark.slow
def test_the_cli_echoes_the_paper_recipes_values_in_force():
    import contextlib
    import io
    import json

    from jaxseep.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["cell", "--recipe", "paper", "--kmp-ratio", "0.0762", "--eps-max", "0.02",
                   "--json", "--quiet"])
    assert rc == 0
    out = json.loads(buf.getvalue())
    recipe = jc.recipe("paper")
    assert out["recipe_name"] == "paper"
    assert out["theta"] == recipe.theta_dict
    assert out["compression_terms"] == {"cytoskeleton_k": recipe.config.cytoskeleton_k}
    assert out["units"]["compression_terms"] == {"cytoskeleton_k": "nN/um"}
