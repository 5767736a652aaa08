"""Never a silent number: inputs whose solution the solver cannot represent are refused naming
the parameter (concrete) or come back converged=False with NaN values and NaN derivatives
(traced); the CLI answers each with one line and exit 2."""

import jax
import numpy as np
import pytest

from jaxseep import analytic
from jaxseep.cli import main

CASES = [  # (kmp, kmm, rm, rp, the parameter named)
    (1e5, 1e5, 1e-6, 1e308, "rp"),
    (1e5, 1e-308, 1e-6, 1e-6, "kmp"),
    (1e5, 1e5, 1e200, 1e200, "kmm"),
    (1.0, 1.0, 1.0, 1e25, "rp"),
]


@pytest.mark.parametrize("kmp,kmm,rm,rp,name", CASES)
def test_unrepresentable_inputs_are_refused_naming_the_parameter(kmp, kmm, rm, rp, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        analytic.max_seepage(analytic.Params(kmp, kmm, rm, rp))


@pytest.mark.parametrize("kmp,kmm,rm,rp,name", CASES)
def test_under_jit_they_come_back_unconverged_with_nan(kmp, kmm, rm, rp, name):
    m = jax.jit(lambda p: analytic.max_seepage(p, "hertz"))(analytic.Params(kmp, kmm, rm, rp))
    assert not bool(m.converged) and np.isnan(float(m.force))


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_the_gradient_at_an_invalid_point_is_nan_not_zero(law):
    f = jax.jit(jax.grad(lambda p: analytic.max_seepage(p, law).force))
    bad = f(analytic.Params(1e5, 1e5, 1e-6, -1.0))
    assert all(np.isnan(float(v)) for v in bad)
    good = f(analytic.Params(1e5, 1e5, 1e-6, 1e-6))
    assert all(np.isfinite(float(v)) and float(v) != 0.0 for v in good)


def test_the_supported_range_is_accurate_at_its_ends():
    from jaxseep.analytic import reference

    for r in (1e-8, 1e12):
        exact = float(reference.max_seepage(1.0, 1.0, 1.0, r, n=1, dps=60)[0])
        got = float(analytic.max_seepage(analytic.Params(1.0, 1.0, 1.0, r), "linear").force)
        assert got == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
@pytest.mark.parametrize("kmp,kmm,rm,rp,name", CASES)
def test_the_cli_refuses_each_with_one_line_and_exit_2(capsys, kmp, kmm, rm, rp, name,
                                                       json_flag):
    code = main(["max-force", "--kmp", str(kmp), "--kmm", str(kmm), "--rm", str(rm), "--rp",
                 str(rp), *json_flag])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1 and f"{name}:" in captured.err
