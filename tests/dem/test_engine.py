"""The DEM engine's physics and numerics: energy, equilibrium, neighbour lists, time step."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import dem
from jaxseep.contact import get_law

from _dem_scenes import cell_params, mini_cell, with_safe_dt


def _total_energy(scene, params, state, nbrs):
    return float(dem.kinetic_energy(scene, params, state) +
                 dem.potential_energy(scene, params, state, nbrs))


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_undamped_verlet_conserves_energy_of_a_small_elastic_scene(law):
    state = mini_cell()
    rng = np.random.default_rng(1)
    vel = tuple(jnp.asarray(rng.normal(scale=0.05, size=state.n)) for _ in range(2))
    state = state.replace(vel=vel)
    scene = dem.make_scene(state, law=law, integrator="verlet", bonds=True,
                           bond_compression=True, wall=True)
    params = cell_params(wall_y=float(jnp.min(state.pos[1] - state.radius)) + 0.05)
    params = with_safe_dt(scene, params, state, 0.1)
    s0, nb0 = dem.initialize(scene, params, state)
    e0 = _total_energy(scene, params, s0, nb0)
    res = dem.run(scene, params, state, 4000, chunk_steps=1000)
    e1 = _total_energy(scene, params, res.state, res.nbrs)
    assert e0 > 0
    assert abs(e1 - e0) / e0 < 2e-3
    # the motion was not trivial: particles moved by a fair fraction of their radius
    moved = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(res.state.pos, state.pos))
    assert moved > 0.05


def test_energy_error_of_verlet_is_second_order_in_dt():
    state = mini_cell()
    rng = np.random.default_rng(2)
    state = state.replace(vel=tuple(jnp.asarray(rng.normal(scale=0.05, size=state.n))
                                    for _ in range(2)))
    scene = dem.make_scene(state, law="hertz", integrator="verlet", bonds=True,
                           bond_compression=True)
    base = with_safe_dt(scene, cell_params(), state, 0.2)
    s0, nb0 = dem.initialize(scene, base, state)
    e0 = _total_energy(scene, base, s0, nb0)
    errors = []
    for k in (1, 2):
        p = base.replace(dt=base.dt / k)
        res = dem.run(scene, p, state, 1000 * k, chunk_steps=1000)
        errors.append(abs(_total_energy(scene, p, res.state, res.nbrs) - e0))
    assert errors[1] < errors[0] / 2.5  # ~4 for a second-order scheme


@pytest.mark.parametrize("integrator", ["verlet", "overdamped"])
def test_relaxed_assembly_under_no_load_stays_put(integrator):
    state = mini_cell()
    scene = dem.make_scene(state, law="linear", integrator="overdamped", bonds=True)
    params = with_safe_dt(scene, cell_params(drag=5.0), state, 0.5)
    relaxed = dem.run(scene, params, state, 20000, chunk_steps=5000).state
    residual = max(float(jnp.max(jnp.abs(f))) for f in relaxed.force)
    assert residual < 1e-9  # relaxed: forces balance (contacts in compression, ring in tension)
    pressure = float(jnp.max(jnp.abs(dem.bond_forces(scene, params, relaxed)[0])))
    assert pressure > 1e-2  # and the balance is not trivial
    scene2 = scene.replace(integrator=integrator, dashpot=integrator == "verlet",
                           drag=integrator == "verlet")
    params2 = with_safe_dt(scene2, cell_params(drag=0.5, dashpot=0.5), relaxed, 0.5)
    rest = relaxed.replace(vel=tuple(jnp.zeros_like(v) for v in relaxed.vel),
                           time=jnp.zeros(()))
    out = dem.run(scene2, params2, rest, 5000, chunk_steps=5000).state
    drift = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(out.pos, relaxed.pos))
    assert drift < 1e-9


def _nlist_scene(state, capacity=None, **terms):
    spec = dem.NeighborSpec.for_state(state, capacity=capacity)
    return dem.make_scene(state, neighbors=spec, **terms)


def test_neighbor_list_forces_equal_all_pairs_forces(cell_state):
    terms = dict(law="hertz", integrator="verlet", bonds=True, dashpot=True, wall=True)
    rng = np.random.default_rng(3)
    state = cell_state.replace(vel=tuple(jnp.asarray(rng.normal(size=cell_state.n))
                                         for _ in range(2)))
    params = cell_params(dashpot=0.3, wall_y=-3.0)
    ap = dem.make_scene(state, neighbors=None, **terms)
    nl = _nlist_scene(state, **terms)
    assert nl.neighbors is not None and nl.neighbors.capacity < state.n - 1
    f_ap = dem.total_force(ap, params, state, dem.allocate_neighbors(None, state))
    f_nl = dem.total_force(nl, params, state, dem.allocate_neighbors(nl.neighbors, state))
    for a, b in zip(f_ap, f_nl):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-12, atol=1e-12)


def test_neighbor_list_run_agrees_with_all_pairs_run(cell_state):
    terms = dict(law="linear", integrator="verlet", bonds=True, dashpot=True, drag=True)
    params = cell_params(dashpot=0.05, drag=0.05)
    ap = dem.make_scene(cell_state, neighbors=None, **terms)
    nl = _nlist_scene(cell_state, **terms)
    params = with_safe_dt(ap, params, cell_state, 0.5)
    # short run: the same trajectory up to rounding (summation order differs)
    a = dem.run(ap, params, cell_state, 100, chunk_steps=100)
    b = dem.run(nl, params, cell_state, 100, chunk_steps=100)
    for x, y in zip(a.state.pos, b.state.pos):
        np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=0, atol=1e-11)
    # long run (chaotic: trajectories part by rounding): the carried, rebuilt-in-the-scan list
    # still sees every contact of the state it reached
    long = dem.run(nl, params, cell_state, 2000, chunk_steps=1000)
    assert int(long.nbrs.builds) > 1
    f_carried = dem.total_force(nl, params, long.state, long.nbrs)
    f_exact = dem.total_force(ap, params, long.state, dem.allocate_neighbors(None, long.state))
    for x, y in zip(f_carried, f_exact):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=0, atol=1e-12)


def test_neighbor_list_overflow_is_recovered_and_gives_the_large_capacity_result(cell_state):
    terms = dict(law="linear", integrator="verlet", bonds=True, dashpot=True)
    params = cell_params(dashpot=0.05)
    small = _nlist_scene(cell_state, capacity=2, **terms)
    large = _nlist_scene(cell_state, capacity=30, **terms)
    params = with_safe_dt(large, params, cell_state, 0.5)
    nb = dem.allocate_neighbors(small.neighbors, cell_state)
    assert bool(nb.overflow) and int(nb.max_count) > 2
    a = dem.run(small, params, cell_state, 2000, chunk_steps=500)
    b = dem.run(large, params, cell_state, 2000, chunk_steps=500)
    assert a.reallocations >= 1
    assert a.scene.neighbors.capacity > 2
    assert not bool(a.nbrs.overflow)
    for x, y in zip(a.state.pos, b.state.pos):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=0, atol=1e-12)


def test_overflow_during_a_chunk_reruns_the_chunk():
    # a gas of particles compressed by the plate: rows fill up as the run goes on
    rng = np.random.default_rng(4)
    n = 40
    x = rng.uniform(0, 20, n)
    y = rng.uniform(0, 20, n)
    state = dem.make_state((x, y), 0.5, dem.CYTOPLASM)
    spec = dem.NeighborSpec.for_state(state, skin=0.3, capacity=2, cell_capacity=3)
    scene = dem.make_scene(state, neighbors=spec, law="linear", integrator="overdamped",
                           wall=True, plate=True)
    params = dem.Params(k_cytoplasm=10.0, k_wall=10.0, drag=1.0, wall_y=-0.6, plate_y0=20.6,
                        plate_speed=2.0, dt=0.01)
    nb = dem.allocate_neighbors(spec, state)
    assert not bool(nb.overflow)
    res = dem.run(scene, params, state, 600, chunk_steps=300)
    assert res.reallocations >= 1
    ref_scene = scene.replace(neighbors=None)
    ref = dem.run(ref_scene, params, state, 600, chunk_steps=300)
    for a, b in zip(res.state.pos, ref.state.pos):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-10)


def test_dt_above_the_critical_time_step_is_refused_with_the_limit_in_the_message(cell_state):
    scene = dem.make_scene(cell_state, law="linear", integrator="verlet", bonds=True)
    params = cell_params()
    limit = float(dem.critical_dt(scene, params, cell_state))
    with pytest.raises(ValueError, match="critical time step") as info:
        dem.run(scene, params.replace(dt=1.5 * limit), cell_state, 10)
    assert f"{limit:.6g}" in str(info.value)
    dem.run(scene, params.replace(dt=0.99 * limit), cell_state, 10)  # below it: accepted


def test_critical_dt_estimate_is_a_safe_bound(cell_state):
    # below the estimate the run is stable; far above it, it blows up and is reported
    scene = dem.make_scene(cell_state, law="linear", integrator="verlet", bonds=True,
                           bond_compression=True)
    params = cell_params()
    limit = float(dem.critical_dt(scene, params, cell_state))
    ok = dem.run(scene, params.replace(dt=0.5 * limit), cell_state, 2000, chunk_steps=2000)
    assert all(bool(jnp.all(jnp.isfinite(p))) for p in ok.state.pos)
    with pytest.raises(dem.SimulationError, match="unstable"):
        dem.run(scene, params.replace(dt=20 * limit), cell_state, 2000, chunk_steps=2000,
                check_dt=False)


def test_overdamped_critical_dt_matches_the_explicit_euler_limit_of_one_spring():
    # two particles joined by one bond: relative mode d' = -2 k d / drag, Euler limit drag / k
    state = dem.make_state(((0.0, 2.5), (0.0, 0.0)), 1.0, dem.MEMBRANE,
                           bond_partner=[[1], [0]], bond_rest=[[2.0], [2.0]])
    scene = dem.make_scene(state, integrator="overdamped", bonds=True)
    params = dem.Params(kmm=4.0, drag=3.0, k_membrane=0.0)
    k_spring = 0.5 * 4.0 * 1.0  # (5): F = kmm Rm ext / 2
    assert float(dem.critical_dt(scene, params, state)) == pytest.approx(3.0 / k_spring)


def test_scene_without_plate_or_adhesion_compiles_none_of_their_code(cell_state):
    bare = dem.make_scene(cell_state, law="linear", bonds=True)
    full = bare.replace(wall=True, plate=True, adhesion=True)
    params = cell_params()
    nb = dem.allocate_neighbors(None, cell_state)

    def n_eqns(scene):
        jaxpr = jax.make_jaxpr(lambda p, s: dem.total_force(scene, p, s, nb))(params, cell_state)
        return len(jaxpr.jaxpr.eqns)

    assert n_eqns(bare) < n_eqns(full)
    # and the absent terms' parameters do not influence the forces
    g = jax.grad(lambda p: dem.total_force(bare, p, cell_state, nb)[1].sum())(params)
    assert float(g.plate_speed) == 0.0 and float(g.adhesion_k) == 0.0


def test_wall_plate_and_adhesion_forces_follow_their_laws():
    law = get_law("linear")
    state = dem.make_state(((0.0, 5.0, 10.0), (0.4, 9.7, 1.2)), (0.5, 0.5, 0.5),
                           (dem.CYTOPLASM, dem.CYTOPLASM, dem.MEMBRANE))
    scene = dem.make_scene(state, law=law, wall=True, plate=True, adhesion=True)
    params = dem.Params(k_wall=7.0, wall_y=0.0, plate_y0=10.5, plate_speed=0.5,
                        adhesion_k=0.01, adhesion_cutoff=0.3)
    state = state.replace(time=jnp.asarray(1.0))  # plate at 10.0
    wall = np.asarray(dem.wall_force(scene, params, state))
    np.testing.assert_allclose(wall, [7.0 * 0.5 * 0.1, 0.0, 0.0])
    plate = np.asarray(dem.plate_force(scene, params, state))
    np.testing.assert_allclose(plate, [0.0, -7.0 * 0.5 * 0.2, 0.0])
    adh = np.asarray(dem.adhesion_force(scene, params, state))
    np.testing.assert_allclose(adh, [0.0, 0.0, -0.01 * 0.2 * 0 - 0.0], atol=1e-15)  # gap 0.7
    near = state.replace(pos=(state.pos[0], state.pos[1].at[2].set(0.7)))  # gap 0.2
    np.testing.assert_allclose(np.asarray(dem.adhesion_force(scene, params, near))[2], -0.002)


def test_bond_is_the_tensile_law_5_and_only_pulls_by_default():
    from jaxseep.contact import tensile_force

    state = dem.make_state(((0.0, 2.6), (0.0, 0.0)), 1.0, dem.MEMBRANE,
                           bond_partner=[[1], [0]], bond_rest=[[2.0], [2.0]])
    scene = dem.make_scene(state, bonds=True)
    params = dem.Params(kmm=3.0)
    fx = np.asarray(dem.bond_forces(scene, params, state)[0])
    expected = float(tensile_force(3.0, 1.0, 0.3))  # a_mm = half of the 0.6 extension
    np.testing.assert_allclose(fx, [expected, -expected])
    squeezed = state.replace(pos=(jnp.asarray([0.0, 1.8]), state.pos[1]))
    np.testing.assert_allclose(np.asarray(dem.bond_forces(scene, params, squeezed)[0]), 0.0)
    both = scene.replace(bond_compression=True)
    np.testing.assert_allclose(np.asarray(dem.bond_forces(both, params, squeezed)[0]),
                               [-0.3, 0.3])


def test_growth_raises_radii_at_the_rate_up_to_the_target():
    state = dem.make_state(((0.0, 10.0), (0.0, 0.0)), 0.2, dem.CYTOPLASM,
                           radius_target=(0.35, 0.25))
    scene = dem.make_scene(state, integrator="overdamped", growth=True)
    params = dem.Params(growth_rate=0.01, drag=1.0, dt=0.1)
    res = dem.run(scene, params, state, 100)  # 10 s: +0.1 µm unless capped
    np.testing.assert_allclose(np.asarray(res.state.radius), [0.3, 0.25], rtol=1e-12)


@pytest.mark.slow  # a long module: scheduled among the first (tests/conftest.py)
def test_three_dimensional_scene_runs_and_conserves_energy():
    rng = np.random.default_rng(5)
    g = np.stack(np.meshgrid(*[np.arange(4)] * 3, indexing="ij"), -1).reshape(-1, 3) * 1.9
    g = g + rng.normal(scale=0.05, size=g.shape)
    state = dem.make_state(g, 1.0, dem.CYTOPLASM)
    state = state.replace(vel=tuple(jnp.asarray(rng.normal(scale=0.1, size=state.n))
                                    for _ in range(3)))
    spec = dem.NeighborSpec.for_state(state)
    scene = dem.make_scene(state, law="hertz", integrator="verlet", neighbors=spec)
    params = dem.Params(k_cytoplasm=10.0, density=1.0, dt=1.0)
    params = with_safe_dt(scene, params, state, 0.1)
    s0, nb0 = dem.initialize(scene, params, state)
    e0 = _total_energy(scene, params, s0, nb0)
    res = dem.run(scene, params, state, 2000, chunk_steps=1000)
    assert abs(_total_energy(scene, params, res.state, res.nbrs) - e0) / e0 < 1e-3


def test_float32_run_tracks_the_float64_run(cell_state):
    scene = dem.make_scene(cell_state, law="linear", integrator="verlet", bonds=True,
                           dashpot=True)
    params = with_safe_dt(scene, cell_params(dashpot=0.1), cell_state, 0.5)
    # the mini cell starts far from equilibrium and is chaotic: compare a short horizon
    a = dem.run(scene, params, cell_state, 50)
    b = dem.run(scene, dem.cast_floats(params, jnp.float32),
                dem.cast_floats(cell_state, jnp.float32), 50)
    assert b.state.pos[0].dtype == jnp.float32
    for x, y in zip(a.state.pos, b.state.pos):
        np.testing.assert_allclose(np.asarray(y), np.asarray(x), atol=1e-5)


def test_bad_inputs_raise_value_errors_naming_the_parameter(cell_state):
    with pytest.raises(ValueError, match="radius"):
        dem.make_state(((0.0,), (0.0,)), -1.0, dem.MEMBRANE)
    with pytest.raises(ValueError, match="ptype"):
        dem.make_state(((0.0,), (0.0,)), 1.0, 7)
    with pytest.raises(ValueError, match="integrator"):
        dem.make_scene(cell_state, integrator="euler")
    with pytest.raises(ValueError, match="terms"):
        dem.make_scene(cell_state, gravity=True)
    scene = dem.make_scene(cell_state)
    with pytest.raises(ValueError, match="dt"):
        dem.run(scene, cell_params(dt=-1.0), cell_state, 10)
    with pytest.raises(ValueError, match="kmp"):
        dem.run(scene, cell_params(kmp=float("nan")), cell_state, 10)
    with pytest.raises(ValueError, match="n_steps"):
        dem.run(scene, cell_params(), cell_state, -3)


def test_activating_a_particle_makes_the_neighbour_list_rebuild(cell_state):
    from jaxseep.dem import _neighbors

    alive = np.ones(cell_state.n, bool)
    alive[-1] = False  # preallocated, inactive (as before a division)
    state = cell_state.replace(alive=jnp.asarray(alive))
    spec = dem.NeighborSpec.for_state(cell_state)
    nb = dem.allocate_neighbors(spec, state)
    assert not bool(jnp.any(nb.idx[:, :-1] == cell_state.n - 1))  # nobody lists it
    assert int(_neighbors.update(spec, nb, state).builds) == int(nb.builds)  # nothing moved
    active = state.replace(alive=jnp.ones(cell_state.n, bool))
    nb2 = _neighbors.update(spec, nb, active)
    assert int(nb2.builds) == int(nb.builds) + 1
    scene = dem.make_scene(cell_state, neighbors=spec, bonds=True)
    params = cell_params()
    f_nl = dem.total_force(scene, params, active, nb2)
    f_ap = dem.total_force(scene.replace(neighbors=None), params, active,
                           dem.allocate_neighbors(None, active))
    for a, b in zip(f_nl, f_ap):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)
