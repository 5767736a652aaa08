import numpy as np
import pytest

from jaxseep import analytic

LAWS = ("linear", "hertz")


@pytest.fixture(params=LAWS)
def law(request):
    return request.param


@pytest.fixture(scope="module")
def random_params():
    """Log-uniform parameter sets over the issue's ranges: kmp/kmm in [1e-6, 1e6], Rp/Rm in
    [1e-2, 1e2], Rm over eight decades (and kmm over six)."""
    rng = np.random.default_rng(7)
    n = 24
    rm = 10.0 ** rng.uniform(-9, -1, n)
    kmm = 10.0 ** rng.uniform(-2, 8, n)
    kmp = kmm * 10.0 ** rng.uniform(-6, 6, n)
    rp = rm * 10.0 ** rng.uniform(-2, 2, n)
    return analytic.Params(kmp, kmm, rm, rp)
