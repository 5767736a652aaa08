"""ε* predicted from the rest state (jaxseep.cell.predict, docs/theory.md §7): the load path's
closed forms, the prediction's minimum over the free probes, jit/vmap/grad, the inverse and the
refusals, on rest states built by hand (and one read from a hand-built ring)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseep import analytic, cell, dem
from jaxseep.cell import predict as P
from jaxseep.contact import HERTZ, LINEAR

KMM, RM, RP, L0 = 10.0, 0.15, 0.35, 0.05


def _rest(push, pole, *, law=LINEAR, tension=0.2, kmp=0.762):
    push = np.asarray(push, float)
    n = push.size
    f = lambda v: jnp.asarray(np.broadcast_to(np.asarray(v, float), (n,)))  # noqa: E731
    return P.RestState(push=f(push), touching=jnp.asarray(push > 0), rp=f(RP), rm=f(RM),
                       rest_length=f(L0), tension=f(tension), pole_distance=f(pole),
                       ring_tension=jnp.asarray(tension), perimeter=jnp.asarray(50.3),
                       height=jnp.asarray(15.97), diameter=jnp.asarray(16.34),
                       kmp=jnp.asarray(kmp), kmm=jnp.asarray(KMM), law=law)


# pushes of the order of the cell's at rest; the largest sits near a pole
REST = _rest([0.0150, 0.0137, 0.0120, 0.0, 0.0080], [0.5, 9.0, 6.0, 8.0, 12.0])


def _fmax(kmp, law=LINEAR, x0=None):
    x0 = L0 / 2 + 0.2 / (KMM * RM) if x0 is None else x0
    p = analytic.PretensionParams(kmp, KMM, RM, RP, rest_length=2 * x0, tension=0.0)
    return float(analytic.max_seepage_pretensioned(p, law).force)


def test_push_growth_is_one_at_rest_rises_and_its_inverse_is_the_failure_strain():
    eps = jnp.linspace(0.0, 0.8, 81)
    g = np.asarray(P.push_growth(REST, eps))
    assert g[0] == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.diff(g) > 0)
    out = P.predict(REST, 0.0667)
    touching = np.asarray(REST.touching)
    fmax = np.asarray(out.fmax)[touching]
    need = fmax / np.asarray(REST.push)[touching]
    got = np.asarray(P.push_growth(REST, out.eps_fail[touching]))
    np.testing.assert_allclose(got, need, rtol=1e-12)  # eq. (31) inverted in closed form
    np.testing.assert_allclose(fmax, _fmax(0.667), rtol=1e-12)  # each gap's (26)


def test_push_growth_follows_laplace_and_the_stadium_area():
    # g^2 = (h0/h)^2 A(h)/A(h0), A = h L/2 - pi h^2/4, h = h0 - eps D
    h0, L, D, eps = 15.97, 50.3, 16.34, 0.42
    h = h0 - eps * D
    area = lambda hh: hh * L / 2 - math.pi * hh * hh / 4  # noqa: E731
    want = (h0 / h) * math.sqrt(area(h) / area(h0))
    assert float(P.push_growth(REST, eps)) == pytest.approx(want, rel=1e-13)


def test_a_plate_covers_a_gap_when_the_flat_contact_reaches_it():
    free = np.asarray(P.free_until(REST))
    for s, e in zip(np.asarray(REST.pole_distance), free):
        h = 15.97 - e * 16.34
        assert (50.3 - math.pi * h) / 4 == pytest.approx(s, rel=1e-12)  # c/2 = s
    assert np.all(np.diff(free[[0, 2, 1]]) > 0)  # farther from the pole, covered later


def test_eps_star_is_the_first_failure_among_the_probes_still_free():
    out = P.predict(REST, 0.0667)
    fail, free = np.asarray(out.eps_fail), np.asarray(out.free_until)
    assert fail[0] < fail[1] < fail[2]  # the largest push would fail first ...
    assert fail[0] > free[0]  # ... but a plate covers it before
    assert float(out.eps_star) == fail[1] and int(out.probe) == 1
    assert not bool(out.at_rest) and not bool(out.sealed) and bool(out.converged)
    # without the plate's cover the largest push decides
    open_rest = _rest(np.asarray(REST.push), [9.0, 9.0, 9.0, 9.0, 9.0])
    assert float(P.predict_eps_star(open_rest, 0.0667)) == pytest.approx(fail[0], rel=1e-14)
    assert np.isinf(fail[3])  # a probe that does not touch never fails


def test_a_probe_at_its_maximum_at_rest_gives_eps_star_zero_and_the_flag():
    fmax = _fmax(0.445)
    rest = _rest([1.02 * fmax, 0.01], [9.0, 9.0])
    out = P.predict(rest, 0.0445)
    assert float(out.eps_star) == 0.0 and bool(out.at_rest)


def test_every_probe_covered_before_it_fails_is_sealed_not_a_number():
    rest = _rest([0.002, 0.003], [0.01, 0.02])
    out = P.predict(rest, 0.0762)
    assert np.isinf(float(out.eps_star)) and bool(out.sealed) and int(out.probe) == -1


def test_predictor_under_jit_equals_eager_and_vmaps_over_ratios():
    ratios = jnp.asarray([0.0445, 0.0593, 0.0667, 0.0711, 0.0741, 0.0762])
    eager = np.array([float(P.predict_eps_star(REST, float(r))) for r in ratios])
    jitted = jax.jit(P.predict_eps_star)
    np.testing.assert_allclose([float(jitted(REST, r)) for r in ratios], eager, rtol=1e-14)
    batched = jax.jit(jax.vmap(lambda r: P.predict_eps_star(REST, r)))(ratios)
    np.testing.assert_allclose(np.asarray(batched), eager, rtol=1e-14)
    assert np.all(np.diff(eager) > 0)  # a stiffer contact holds longer, (26)


@pytest.mark.slow
@pytest.mark.parametrize("law", [LINEAR, HERTZ], ids=["linear", "hertz"])
def test_grad_of_the_predictor_matches_its_central_differences(law):
    rest = _rest(np.asarray(REST.push), np.asarray(REST.pole_distance), law=law)
    theta = dict(kmp=0.667, kmm=KMM, rm=RM, rp=RP, rest_length=L0)
    f = lambda t: P.predict_eps_star(rest, **t)  # noqa: E731
    grad = jax.grad(f)({k: jnp.asarray(v) for k, v in theta.items()})
    for name, v in theta.items():
        h = 1e-6 * v
        fd = (float(f({**theta, name: v + h})) - float(f({**theta, name: v - h}))) / (2 * h)
        assert float(grad[name]) != 0.0
        assert float(grad[name]) == pytest.approx(fd, rel=1e-6), name
    # through the ratio: kmp = kmp_ratio kmm
    d_ratio = jax.grad(lambda r: P.predict_eps_star(rest, r))(0.0667)
    assert float(d_ratio) == pytest.approx(KMM * float(grad["kmp"]), rel=1e-12)


@pytest.mark.slow
def test_the_inverse_gives_the_kmp_whose_prediction_is_the_target():
    target = float(P.predict_eps_star(REST, 0.0667))
    kmp, eps, ok = P.kmp_for_eps_star(REST, target)
    assert bool(ok) and float(kmp) == pytest.approx(0.667, rel=1e-9)
    assert float(eps) >= target
    assert float(P.predict_eps_star(REST, kmp=float(kmp) * (1 - 1e-6))) < target
    # another lever: the value found reproduces the target
    v, e, ok = P.kmp_for_eps_star(REST, 0.5, lever="rm", kmp=0.6)
    assert bool(ok) and float(e) >= 0.5
    assert float(P.predict_eps_star(REST, kmp=0.6, rm=float(v) * (1 - 1e-6))) < 0.5


def test_the_inverse_flags_a_target_outside_its_bracket():
    _, _, ok = P.kmp_for_eps_star(REST, 0.95, bracket=(0.5, 1.0))
    assert not bool(ok)


def test_a_failed_maximum_inside_jit_is_a_flag_and_nan_not_a_value():
    out = jax.jit(lambda k: P.predict(REST, 0.0667, kmm=k))(-1.0)
    assert not bool(out.converged) and np.isnan(float(out.eps_star))


@pytest.mark.parametrize("call, name", [
    (lambda: P.predict("rest", 0.06), "rest"),
    (lambda: P.predict(REST, 0.0), "kmp_ratio"),
    (lambda: P.predict(REST, float("nan")), "kmp_ratio"),
    (lambda: P.predict(REST, 0.06, kmp=0.6), "kmp_ratio"),
    (lambda: P.predict(REST, 0.06, kmm=-1.0), "kmm"),
    (lambda: P.predict(REST, 0.06, rm=0.0), "rm"),
    (lambda: P.predict(REST, 0.06, rp="big"), "rp"),
    (lambda: P.predict(REST, 0.06, rest_length=-0.1), "rest_length"),
    (lambda: P.kmp_for_eps_star(REST, 1.2), "target_eps"),
    (lambda: P.kmp_for_eps_star(REST, 0.5, lever="rp"), "lever"),
    (lambda: P.kmp_for_eps_star(REST, 0.5, bracket=(1.0, 0.5)), "bracket"),
    (lambda: P.kmp_for_eps_star(REST, 0.5, kmp=0.6), "kmp"),
    (lambda: P.rest_state("cell"), "cell"),
    (lambda: P.rest_from_start(None), "start"),
])
def test_bad_input_is_refused_naming_the_parameter(call, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        call()


# ---------------------------------------------------------------------------------------------
# the rest state read from a ring built by hand

N = 24


class _Start:
    """The fields of a CompressionStart that the rest state reads."""

    def __init__(self, scene, params, state, diameter):
        self.scene, self.params, self.state = scene, params, state
        self.n_membrane, self.diameter, self.seeped_before = N, diameter, False


def _ring(spacing=0.324, depth=0.3):
    rad = 0.5 * spacing / math.sin(math.pi / N)
    ang = 2 * math.pi * np.arange(N) / N - math.pi / 2 - math.pi / N  # gap 0 at the bottom
    x, y = rad * np.cos(ang), rad * np.sin(ang) + rad + RM
    k = N // 4  # gap (k, k+1): on the right, at the equator
    mid = 0.5 * np.array([x[k] + x[k + 1], y[k] + y[k + 1]])
    centre = np.array([0.0, rad + RM])
    probe = mid + (centre - mid) * depth / np.linalg.norm(centre - mid)
    partners = [[(i - 1) % N, (i + 1) % N] for i in range(N)]
    state = dem.make_state((np.append(x, probe[0]), np.append(y, probe[1])),
                           np.append(np.full(N, RM), RP), [dem.MEMBRANE] * N + [dem.CYTOPLASM],
                           bond_partner=partners, bond_rest=np.full((N, 2), L0))
    scene = dem.make_scene(state, law="linear", neighbors=None, bonds=True)
    params = dem.Params(kmp=0.6, kmm=KMM, k_membrane=KMM, k_cytoplasm=1.0, drag=1.0,
                        density=1.0, dt=1e-3)
    return _Start(scene, params, state, 2 * (rad + RM)), rad, k


def test_rest_state_reads_the_push_pretension_and_ring_geometry_of_the_cell():
    start, rad, k = _ring()
    rest = P.rest_from_start(start)
    m = cell.gap_margin(start.scene, start.params, start.state, N)
    assert bool(rest.touching[0]) and float(rest.push[0]) == float(m["push"][0]) > 0
    assert float(rest.tension[0]) == float(m["t0"][0])
    assert float(rest.rest_length[0]) == L0 and float(rest.rm[0]) == RM
    spacing = 2 * rad * math.sin(math.pi / N)
    assert float(rest.perimeter) == pytest.approx(N * spacing, rel=1e-12)
    assert float(rest.height) == pytest.approx(2 * rad * math.cos(math.pi / N), rel=1e-12)
    # the probe's gap is a quarter of the ring from either pole
    assert float(rest.pole_distance[0]) == pytest.approx(N * spacing / 4, rel=1e-12)
    assert float(rest.kmp) == 0.6 and float(rest.kmm) == KMM and rest.law == LINEAR
    assert rest.design() == pytest.approx(dict(kmp=0.6, kmm=KMM, rm=RM, rp=RP, rest_length=L0))
    out = P.predict(rest, kmp=0.6)
    assert 0 < float(out.eps_star) < 1 and int(out.probe) == 0


def test_rest_from_a_cell_that_leaked_is_refused():
    start, _, _ = _ring()
    start.seeped_before = True
    with pytest.raises(ValueError, match="^start: the cell leaked"):
        P.rest_from_start(start)


@pytest.mark.slow
def test_rest_state_of_a_relaxed_cell_is_its_compression_start_read_once():
    config = cell.CellConfig.small()
    c = cell.load_cell(0, config)
    start = cell.loop.compression_start(c, 0.0762)
    rest = P.rest_from_start(start)
    m = cell.gap_margin(start.scene, start.params, start.state, config.n_membrane)
    np.testing.assert_array_equal(np.asarray(rest.push), np.asarray(m["push"]))
    assert int(np.sum(np.asarray(rest.touching))) > 0
    assert float(rest.diameter) == float(c.diameter)
    assert float(rest.kmp) == pytest.approx(0.0762 * config.kmm, rel=1e-12)
    # rest_state is that relaxation, read
    again = P.rest_state(c, 0.0762, cache=False)
    np.testing.assert_array_equal(np.asarray(again.push), np.asarray(rest.push))
    out = P.predict(rest, 0.0762)
    assert bool(out.converged) and (bool(out.at_rest) or 0 < float(out.eps_star) < 1
                                    or bool(out.sealed))


def _same_rest(a, b, rtol=0.0):
    for f in ("push", "rp", "rm", "rest_length", "tension", "pole_distance", "ring_tension",
              "perimeter", "height", "diameter", "kmp", "kmm"):
        np.testing.assert_allclose(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)),
                                   rtol=rtol, atol=0.0, err_msg=f)
    np.testing.assert_array_equal(np.asarray(a.touching), np.asarray(b.touching))
    assert a.law == b.law


@pytest.mark.parametrize("law", [LINEAR, HERTZ], ids=["linear", "hertz"])
def test_a_stored_rest_state_reads_back_whole_and_refuses_another_key_or_damage(tmp_path, law):
    from jaxseep.dem.io import CheckpointError

    rest = _rest([0.0150, 0.0137, 0.0, 0.0080], [0.5, 9.0, 8.0, 12.0], law=law)
    path = P.save_rest(tmp_path / "rest.npz", rest, "k1")
    back = P.load_rest(path, "k1")
    _same_rest(back, rest)
    assert float(P.predict_eps_star(back, 0.0667)) == float(P.predict_eps_star(rest, 0.0667))
    with pytest.raises(CheckpointError, match="key"):
        P.load_rest(path, "k2")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # a write cut short
    with pytest.raises(CheckpointError):
        P.load_rest(path, "k1")


def test_the_rest_key_names_the_cell_state_the_ratio_and_the_protocol():
    import dataclasses

    c = cell.load_cell(0, cell.CellConfig.small())
    key = P.rest_key(c, 0.0762)
    assert key == P.rest_key(c, 0.0762) == P.rest_key(c, 0.0762, protocol=cell.Protocol())
    assert key != P.rest_key(c, 0.0593)
    assert key != P.rest_key(c, 0.0762, relax_time=5.0)
    assert key != P.rest_key(c, 0.0762, theta={"k_cytoplasm": 0.3})
    assert key != P.rest_key(cell.load_cell(1, cell.CellConfig.small()), 0.0762)
    pos = list(c.state.pos)
    pos[0] = pos[0].at[0].add(1e-15)
    moved = dataclasses.replace(c, state=c.state.replace(pos=tuple(pos)))
    assert key != P.rest_key(moved, 0.0762)


@pytest.mark.slow
def test_rest_state_is_stored_once_and_read_back_without_a_relaxation(tmp_path, monkeypatch):
    from jaxseep.cell import _compress

    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path))
    c = cell.load_cell(0, cell.CellConfig.small())
    first = P.rest_state(c, 0.0762)
    stored = list((tmp_path / "rests").glob("rest-*.npz"))
    assert len(stored) == 1
    P.rest_state(c, 0.0593, cache=False)
    assert len(list((tmp_path / "rests").glob("rest-*.npz"))) == 1  # cache=False writes nothing

    def no_relaxation(*a, **k):
        raise AssertionError("relaxed again")

    monkeypatch.setattr(_compress, "compression_start", no_relaxation)
    _same_rest(P.rest_state(c, 0.0762), first)
    stored[0].write_bytes(b"not a rest state")  # a damaged entry is moved aside, recomputed
    monkeypatch.undo()
    monkeypatch.setenv("JAXSEEP_CACHE", str(tmp_path))
    with pytest.warns(UserWarning, match="corrupt"):
        again = P.rest_state(c, 0.0762)
    _same_rest(again, first)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 7])
def test_the_shipped_rest_states_are_the_relaxation_of_the_shipped_cells(seed):
    # the package ships the default cells' rests at kmp/kmm 0.0762 (the advisor's default);
    # a fresh relaxation reproduces them (to rounding: another CPU may round differently)
    from jaxseep.cell import _predict

    c = cell.load_cell(seed)
    key = P.rest_key(c, 0.0762)
    shipped = cell.store.data_dir() / _predict._rest_name(key)
    assert shipped.exists(), shipped
    fresh = P.rest_state(c, 0.0762, cache=False)
    _same_rest(P.load_rest(shipped, key), fresh, rtol=1e-9)
    for r in (0.0445, 0.0593, 0.0762):
        assert float(P.predict_eps_star(P.load_rest(shipped, key), r)) == pytest.approx(
            float(P.predict_eps_star(fresh, r)), abs=1e-9)


def test_every_way_of_calling_the_predictor_and_every_lever_share_one_program():
    from jaxseep.cell import _predict

    rest = _rest([0.0150, 0.0137, 0.0, 0.0080], [0.5, 9.0, 8.0, 12.0])
    jax.clear_caches()
    P.predict(rest, 0.0667)
    P.predict(rest, kmp=0.7)
    P.predict(rest, kmm=9.0, rm=0.16)
    P.predict(rest, rest_length=0.04, rp=0.3)
    assert _predict._predict._cache_size() == 1
    values = {lever: P.kmp_for_eps_star(rest, 0.4, lever=lever, **({} if lever == "kmp" else
                                                                     {"kmp": 0.762}))
              for lever in ("kmp", "kmm", "rm")}
    assert _predict._invert._cache_size() == 1
    for lever, (v, eps, ok) in values.items():  # each lever's answer is its own
        assert bool(ok)
        at = P.predict_eps_star(rest, **{lever: float(v)}, **({} if lever == "kmp" else
                                                               {"kmp": 0.762}))
        assert float(at) >= 0.4
