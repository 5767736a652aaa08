"""jit, vmap and differentiation over the traced parameters, through the scan."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import dem

RM, RP, KMM = 0.15, 0.35, 100.0
N_STEPS = 300


def _probe_height(kmp, kmm=KMM, rm=RM, rp=RP, load=0.5, n_steps=N_STEPS):
    """Probe height after a fixed number of overdamped steps under a constant load."""
    # structure and dt from the stiffest case used here, so that every run is stable
    scene, params, state = dem.three_particle(2000.0, KMM, RM, RP)
    _, p2, s2 = dem.three_particle(kmp, kmm, rm, rp)
    params = p2.replace(dt=params.dt, load0=load)
    out, _, _, flags = dem.simulate(scene, params, s2, n_steps)
    return out.pos[1][2], flags


def test_vmap_over_kmp_matches_one_run_per_value():
    kmps = jnp.asarray([5.0, 100.0, 2000.0])
    batched, flags = jax.jit(jax.vmap(_probe_height))(kmps)
    assert not np.any(np.asarray(flags))
    single = []
    for k in kmps:
        height, flag = _probe_height(k)
        assert int(flag) == 0
        single.append(float(height))
    np.testing.assert_allclose(np.asarray(batched), single, rtol=1e-12)
    assert np.all(np.diff(np.asarray(batched)) > 0)  # stiffer contact holds the probe higher


def test_batched_driver_run_over_kmp_matches_single_runs():
    scene, params, state = dem.three_particle(5.0, KMM, RM, RP)
    params = params.replace(load0=0.1)
    kmps = [5.0, 20.0]
    batch = dem.broadcast_tree(params, 2).replace(kmp=jnp.asarray(kmps))
    res = dem.run(scene, batch, dem.broadcast_tree(state, 2), 400, chunk_steps=200,
                  batched=True)
    for b, k in enumerate(kmps):
        one = dem.run(scene, params.replace(kmp=k), state, 400, chunk_steps=200)
        np.testing.assert_allclose(np.asarray(res.state.pos[1][b]),
                                   np.asarray(one.state.pos[1]), rtol=1e-12)


@pytest.mark.parametrize("name", ["kmp", "kmm", "rm", "rp"])
def test_jvp_through_the_scan_is_finite_and_matches_finite_differences(name):
    base = dict(kmp=20.0, kmm=KMM, rm=RM, rp=RP)

    def f(x):
        return _probe_height(**{**base, name: x})[0]

    x0 = base[name]
    _, tangent = jax.jvp(f, (x0,), (1.0,))
    h = 1e-5 * x0
    fd = (float(f(x0 + h)) - float(f(x0 - h))) / (2 * h)
    assert np.isfinite(float(tangent))
    np.testing.assert_allclose(float(tangent), fd, rtol=1e-4, atol=1e-9)


def test_reverse_mode_with_checkpointing_agrees_with_forward_mode():
    scene, params, state = dem.three_particle(20.0, KMM, RM, RP)
    params = params.replace(load0=0.5)

    def height(p):
        out, _, _, _ = dem.simulate(scene, p, state, N_STEPS, checkpoint=True)
        return out.pos[1][2]

    grads = jax.jit(jax.grad(height))(params)
    tangents = jax.jit(jax.jacfwd(height))(params)  # forward mode, every leaf at once
    for name in ("kmp", "kmm", "load0", "drag"):
        np.testing.assert_allclose(float(getattr(grads, name)),
                                   float(getattr(tangents, name)), rtol=1e-9, atol=1e-15)
    assert float(grads.kmp) > 0  # a stiffer contact holds the probe higher


@pytest.mark.slow  # a long module: scheduled among the first (tests/conftest.py)
def test_jvp_through_a_neighbour_list_run_is_finite():
    from _dem_scenes import cell_params, mini_cell

    state = mini_cell()
    spec = dem.NeighborSpec.for_state(state)
    scene = dem.make_scene(state, neighbors=spec, law="hertz", integrator="verlet", bonds=True,
                           dashpot=True)
    params = cell_params(dashpot=0.1)
    params = params.replace(dt=0.3 * float(dem.critical_dt(scene, params, state)))

    def energy(kmp):
        out, nb, _, _ = dem.simulate(scene, params.replace(kmp=kmp), state, 200)
        return dem.potential_energy(scene, params.replace(kmp=kmp), out, nb)

    value, tangent = jax.jvp(energy, (jnp.asarray(20.0),), (jnp.asarray(1.0),))
    assert np.isfinite(float(value)) and np.isfinite(float(tangent)) and float(tangent) != 0.0


def test_batched_neighbour_list_run_matches_single_runs_and_rebuilds_together():
    from _dem_scenes import cell_params, mini_cell

    states = [mini_cell(seed=s) for s in (0, 1)]
    spec = dem.NeighborSpec.for_state(states[0])
    scene = dem.make_scene(states[0], neighbors=spec, law="linear", integrator="verlet",
                           bonds=True, dashpot=True)
    params = cell_params(dashpot=0.1)
    params = params.replace(dt=0.3 * float(dem.critical_dt(scene, params, states[0])))
    kmps = (10.0, 20.0)
    batch = dem.stack_trees([params.replace(kmp=k) for k in kmps])
    res = dem.run(scene, batch, dem.stack_trees(states), 150, chunk_steps=150, batched=True)
    assert res.state.pos[0].shape == (2, states[0].n)
    for b in range(2):
        one = dem.run(scene, params.replace(kmp=kmps[b]), states[b], 150, chunk_steps=150)
        for x, y in zip(res.state.pos, one.state.pos):
            np.testing.assert_allclose(np.asarray(x[b]), np.asarray(y), rtol=0, atol=1e-11)
    builds = np.asarray(res.nbrs.builds)
    assert builds[0] == builds[1] and builds[0] > 1  # rebuilt together, inside the scan
