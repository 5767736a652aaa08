"""High-precision reference for the three-particle problem, straight from docs/theory.md eq. (8)–(10), in mpmath.

Independent of the JAX solver: it evaluates the paper's equations literally, locates the end of
the branch by bracketed root finding on ``Y^2`` and the maximum by bracketed root finding on the
numerical derivative ``mp.diff(Fseep, a_mp)``, at ``dps`` decimal digits. Slow (milliseconds per
point) and meant for tests and benchmarks; needs ``mpmath`` (the ``test`` extra).
"""

from __future__ import annotations


def _mp():
    try:
        import mpmath
    except ImportError as err:  # pragma: no cover
        raise ImportError("jaxseep.analytic.reference needs mpmath: pip install 'jaxseep[test]'") from err
    return mpmath


def _contact(mp, n, kmp, rm, rp, a):
    reff = rm * rp / (rm + rp)
    return kmp * reff ** (2 - n) * a**n  # (15) n=1, (17) n=3/2


def curve(kmp, kmm, rm, rp, a_mp, n=1, dps=40):
    """``(Y, a_mm, Fseep)`` at overlap ``a_mp`` from (10), (9), (8), as mpmath numbers."""
    mp = _mp()
    with mp.workdps(dps):
        kmp, kmm, rm, rp, a = (mp.mpf(x) for x in (kmp, kmm, rm, rp, a_mp))
        n = mp.mpf(n)
        fmp = _contact(mp, n, kmp, rm, rp, a)
        a_mm = fmp * rm / (kmm * rm * (rm + rp - a) - fmp)  # (10)
        y2 = (rm + rp - a) ** 2 - (rm + a_mm) ** 2  # (9)
        y = mp.sqrt(y2) if y2 > 0 else mp.mpf(0)
        f_seep = 2 * kmm * rm * a_mm * y / (rm + a_mm)  # (8)
        return y, a_mm, f_seep


def max_seepage(kmp, kmm, rm, rp, n=1, dps=40):
    """``(max Fseep, a_mp at the maximum, Y there)`` to about ``dps`` digits."""
    mp = _mp()
    with mp.workdps(dps + 10):
        kmp, kmm, rm, rp = (mp.mpf(x) for x in (kmp, kmm, rm, rp))

        def y2(a):
            fmp = _contact(mp, mp.mpf(n), kmp, rm, rp, a)
            a_mm = fmp * rm / (kmm * rm * (rm + rp - a) - fmp)
            return (rm + rp - a) ** 2 - (rm + a_mm) ** 2

        def f_seep(a):
            fmp = _contact(mp, mp.mpf(n), kmp, rm, rp, a)
            a_mm = fmp * rm / (kmm * rm * (rm + rp - a) - fmp)
            y = mp.sqrt(y2(a))
            return 2 * kmm * rm * a_mm * y / (rm + a_mm)

        # end of the branch: the last a_mp where (10) gives a_mm > -1 finite and Y^2 > 0; bisect
        def on_branch(a):
            den = kmm * rm * (rm + rp - a) - _contact(mp, mp.mpf(n), kmp, rm, rp, a)
            return den > 0 and y2(a) > 0

        lo, hi = mp.mpf(0), rp
        for _ in range(int(3.4 * (dps + 10)) + 20):
            mid = (lo + hi) / 2
            if on_branch(mid):
                lo = mid
            else:
                hi = mid
        a_end = lo
        # maximum: root of dFseep/da inside (0, a_end)
        eps = a_end * mp.mpf(10) ** (-(dps // 2))

        def df(a):
            return mp.diff(f_seep, a)

        lo, hi = eps, a_end - eps
        for _ in range(40):  # coarse bisection, then a polished secant root
            mid = (lo + hi) / 2
            if df(mid) > 0:
                lo = mid
            else:
                hi = mid
        a_star = mp.findroot(df, (lo, hi), solver="anderson")
        fmax = f_seep(a_star)
        y_star = mp.sqrt(y2(a_star))
    return fmax, a_star, y_star


def seepage_energy(kmp, kmm, rm, rp, n=1, dps=30):
    """``∫_0^Yc Fseep dY`` by mpmath quadrature over the branch parametrised by ``a_mp``."""
    mp = _mp()
    with mp.workdps(dps + 10):
        kmp, kmm, rm, rp = (mp.mpf(x) for x in (kmp, kmm, rm, rp))
        nn = mp.mpf(n)

        def y_of(a):
            fmp = _contact(mp, nn, kmp, rm, rp, a)
            a_mm = fmp * rm / (kmm * rm * (rm + rp - a) - fmp)
            v = (rm + rp - a) ** 2 - (rm + a_mm) ** 2
            return mp.sqrt(v) if v > 0 else mp.mpf(0), a_mm

        lo, hi = mp.mpf(0), rp
        for _ in range(int(3.4 * (dps + 10)) + 20):
            mid = (lo + hi) / 2
            den = kmm * rm * (rm + rp - mid) - _contact(mp, nn, kmp, rm, rp, mid)
            if den > 0 and y_of(mid)[0] > 0:
                lo = mid
            else:
                hi = mid
        a_end = lo

        def integrand(a):  # Fseep dY = Fseep * (-dY/da) da
            y, a_mm = y_of(a)
            fs = 2 * kmm * rm * a_mm * y / (rm + a_mm)
            side = 1 if a < a_end / 2 else -1  # one-sided near the ends of the branch
            return fs * (-mp.diff(lambda b: y_of(b)[0], a, direction=side))

        return mp.quad(integrand, [0, a_end / 2, a_end * (1 - mp.mpf(10) ** -8), a_end])
