"""The exact polynomial type :class:`avp_opt.exact_poly.QPoly`: every kernel against an
independent computation in sympy (exact rationals), and the kernels against each other (the
results are exact, so they must be equal, Fraction for Fraction)."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from avp_opt.bounds import BoundCheck, check_lower_bound, check_upper_bound
from avp_opt.exact_poly import BACKENDS, QPoly, default_backend, dot, exact_backend

X = sp.Symbol("x")


def _sym(coeffs: list[Fraction] | tuple[Fraction, ...]) -> sp.Poly:
    """The polynomial in sympy, over QQ, from exact ascending coefficients."""
    terms = [sp.Rational(c.numerator, c.denominator) * X**k for k, c in enumerate(coeffs)]
    return sp.Poly(sum(terms, sp.Integer(0)), X, domain="QQ")


def _from_sym(p: sp.Poly) -> tuple[Fraction, ...]:
    """Ascending exact coefficients of a sympy polynomial (``(0,)`` for zero)."""
    out = [Fraction(int(c.p), int(c.q)) for c in reversed(p.all_coeffs())]
    while len(out) > 1 and out[-1] == 0:
        out.pop()
    return tuple(out)


def _random_coeffs(rng: random.Random, degree: int) -> list[int | float | Fraction]:
    """Integers, floats (used exactly) and small fractions, nonzero leading coefficient."""
    out: list[int | float | Fraction] = []
    for _ in range(degree + 1):
        kind = rng.random()
        if kind < 0.4:
            out.append(rng.randint(-9, 9))
        elif kind < 0.8:
            out.append(rng.uniform(-4.0, 4.0))
        else:
            out.append(Fraction(rng.randint(-20, 20), rng.randint(1, 12)))
    if out[-1] == 0:
        out[-1] = 1
    return out


def _exact(coeffs: list[int | float | Fraction]) -> list[Fraction]:
    return [Fraction(c) for c in coeffs]


def _cases(seed: int, count: int) -> list[list[int | float | Fraction]]:
    """Random polynomials of degree 0-10, a third with a repeated factor (multiple roots)."""
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        c = _random_coeffs(rng, rng.randint(0, 10))
        if rng.random() < 0.35:
            r = Fraction(rng.randint(-4, 4), rng.randint(1, 3))
            square = _sym([-r, Fraction(1)]) ** 2  # (x - r)^2
            c = list(_from_sym(_sym(_exact(c)) * square))
        out.append(c)
    return out


CASES = _cases(11, 40)


@pytest.mark.parametrize("backend", BACKENDS)
def test_arithmetic_matches_sympy(backend: str) -> None:
    rng = random.Random(3)
    for a_c, b_c in zip(CASES, CASES[1:] + CASES[:1], strict=True):
        a, b = QPoly(a_c, backend=backend), QPoly(b_c, backend=backend)
        sa, sb = _sym(_exact(a_c)), _sym(_exact(b_c))
        c = Fraction(rng.randint(-50, 50), rng.randint(1, 7))
        assert a.backend == backend
        assert a.coeffs == _from_sym(sa)
        assert (a + b).coeffs == _from_sym(sa + sb)
        assert (a - b).coeffs == _from_sym(sa - sb)
        assert (-a).coeffs == _from_sym(-sa)
        assert (a * b).coeffs == _from_sym(sa * sb)
        assert (
            (a * c).coeffs
            == (c * a).coeffs
            == _from_sym(sa * sp.Rational(c.numerator, c.denominator))
        )
        assert (a + 3).coeffs == (3 + a).coeffs == _from_sym(sa + 3)
        assert (2 - a).coeffs == _from_sym(2 - sa)
        assert (a**3).coeffs == _from_sym(sa**3)
        assert (a**0).coeffs == (Fraction(1),)
        assert a.derivative(2).coeffs == _from_sym(sa.diff((X, 2)))
        assert a.derivative(0) == a
        assert a.degree == (sa.degree() if not sa.is_zero else -1)
        t = Fraction(rng.randint(-30, 30), rng.randint(1, 9))
        assert a(t) == Fraction(sp.Rational(sa.eval(sp.Rational(t.numerator, t.denominator))))
        assert a.sign_at(t) == (a(t) > 0) - (a(t) < 0)
        if not sb.is_zero:
            assert (a % b).coeffs == _from_sym(sa.rem(sb))
        assert dot([a, b], [b, a]).coeffs == _from_sym(2 * sa * sb)


@pytest.mark.parametrize("backend", BACKENDS)
def test_floats_are_used_exactly_and_converted_back_correctly_rounded(backend: str) -> None:
    p = QPoly([0.1, 0.0, 1e300, 0.0], backend=backend)
    assert p.coeffs == (Fraction(0.1), Fraction(0), Fraction(1e300))
    q = p * p * p  # 1e900 does not fit a float
    assert q.to_floats()[-1] == math.inf and (-q).to_floats()[-1] == -math.inf
    third = QPoly([Fraction(1, 3), Fraction(-2, 7)], backend=backend)
    np.testing.assert_array_equal(third.to_floats(), [1 / 3, -2 / 7])
    assert QPoly(backend=backend).is_zero() and QPoly(backend=backend).coeffs == (Fraction(0),)
    np.testing.assert_array_equal(QPoly(backend=backend).to_floats(), [0.0])
    assert QPoly(np.array([1.5, -2.0]), backend=backend).coeffs == (Fraction(3, 2), Fraction(-2))


def _sympy_chain(p: sp.Poly) -> list[sp.Poly]:
    """The rational Sturm chain S0 = p, S1 = p', S_{i+1} = -rem(S_{i-1}, S_i), in sympy."""
    chain = [p]
    if p.degree() < 1:
        return chain
    chain.append(p.diff(X))
    while True:
        r = chain[-2].rem(chain[-1])
        if r.is_zero:
            return chain
        chain.append(-r)


def _distinct_roots_half_open(p: sp.Poly, lo: Fraction, hi: Fraction) -> int:
    """Distinct real roots in (lo, hi] by sympy's own root counting on the closed interval."""
    lo_s = sp.Rational(lo.numerator, lo.denominator)
    hi_s = sp.Rational(hi.numerator, hi.denominator)
    return int(p.count_roots(lo_s, hi_s)) - int(p.eval(lo_s) == 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_sturm_chain_roots_and_bernstein_match_sympy(backend: str) -> None:
    rng = random.Random(7)
    s = sp.Symbol("s")
    for c in CASES:
        p = QPoly(c, backend=backend)
        sp_p = _sym(_exact(c))
        # the chain: each element the positive primitive integer multiple of sympy's element
        chain = p.sturm_chain()
        ref = _sympy_chain(sp_p)
        assert len(chain) == len(ref)
        for mine, theirs in zip(chain, ref, strict=True):
            ints = mine.coeffs
            assert all(x.denominator == 1 for x in ints)
            assert math.gcd(*(int(x) for x in ints)) == 1
            ratio = sp.Poly(sum(sp.Integer(int(x)) * X**k for k, x in enumerate(ints)), X) / theirs
            ratio = sp.cancel(ratio.as_expr())
            assert ratio.is_Rational and ratio > 0
        # distinct roots in (lo, hi], also with a root at an end point
        roots = [Fraction(rt) for rt in sp.real_roots(sp_p) if rt.is_Rational]
        for _ in range(4):
            lo = Fraction(rng.randint(-40, 10), rng.randint(1, 6))
            hi = lo + Fraction(rng.randint(1, 60), rng.randint(1, 6))
            if roots and rng.random() < 0.5:  # a rational root at lo (not counted) or at hi
                r0 = roots[0]
                lo, hi = (r0, r0 + hi - lo) if rng.random() < 0.5 else (r0 - (hi - lo), r0)
            if p.degree > 0:
                assert p.count_roots(lo, hi) == _distinct_roots_half_open(sp_p, lo, hi)
            else:
                assert p.count_roots(lo, hi) == 0
            # Bernstein: sum_i beta_i C(n,i) s^i (1-s)^(n-i) == p(lo + (hi - lo) s)
            beta = p.bernstein(lo, hi)
            n = max(p.degree, 0)
            lhs = sum(
                (
                    sp.Rational(b.numerator, b.denominator)
                    * sp.binomial(n, i)
                    * s**i
                    * (1 - s) ** (n - i)
                    for i, b in enumerate(beta)
                ),
                sp.Integer(0),
            )
            lo_s = sp.Rational(lo.numerator, lo.denominator)
            w_s = sp.Rational((hi - lo).numerator, (hi - lo).denominator)
            assert sp.expand(lhs - sp_p.as_expr().subs(X, lo_s + w_s * s)) == 0
            assert p.bernstein_signs(lo, hi) == [(b > 0) - (b < 0) for b in beta]


@pytest.mark.skipif(len(BACKENDS) < 2, reason="python-flint is not installed")
def test_the_kernels_give_identical_exact_results() -> None:
    first, second = BACKENDS
    rng = random.Random(19)
    for c in _cases(23, 60):
        a, b = QPoly(c, backend=first), QPoly(c, backend=second)
        assert a.coeffs == b.coeffs
        assert (a**4 - a * 3).coeffs == (b**4 - b * 3).coeffs
        assert [s.coeffs for s in a.sturm_chain()] == [s.coeffs for s in b.sturm_chain()]
        lo = Fraction(rng.uniform(-3, 0))
        hi = lo + Fraction(rng.uniform(0.01, 4))
        assert a.bernstein(lo, hi) == b.bernstein(lo, hi)
        assert a.bernstein_signs(lo, hi) == b.bernstein_signs(lo, hi)
        if a.degree > 0:
            assert a.count_roots(lo, hi) == b.count_roots(lo, hi)
        assert a(lo) == b(lo) and a.sign_at(hi) == b.sign_at(hi)
        np.testing.assert_array_equal(a.to_floats(), b.to_floats())
        # the bound checks decide, and report, the same with either kernel
        bound = rng.uniform(-2, 6)
        checks: list[tuple[BoundCheck, BoundCheck]] = []
        for name in BACKENDS:
            with exact_backend(name):
                assert default_backend() == name
                checks.append(
                    (
                        check_upper_bound(c, bound, float(lo), float(hi)),
                        check_lower_bound(c, -bound, float(lo), float(hi)),
                    )
                )
        assert checks[0] == checks[1]
    # an operation across kernels converts the second operand exactly
    mixed = QPoly([1, 2], backend=first) * QPoly([Fraction(1, 3), 1], backend=second)
    assert mixed.backend == first and mixed.coeffs == (Fraction(1, 3), Fraction(5, 3), Fraction(2))


@pytest.mark.parametrize("backend", BACKENDS)
def test_invalid_input_is_refused(backend: str) -> None:
    zero = QPoly(backend=backend)
    one = QPoly([1], backend=backend)
    with pytest.raises(ValueError, match="finite"):
        QPoly([1.0, math.nan], backend=backend)
    with pytest.raises(ValueError, match="finite"):
        QPoly([math.inf], backend=backend)
    with pytest.raises(TypeError, match="real number"):
        QPoly([1j], backend=backend)  # type: ignore[list-item]
    with pytest.raises(ValueError, match="undefined"):
        zero.sturm_chain()
    with pytest.raises(ValueError, match="infinitely many"):
        zero.count_roots(0, 1)
    with pytest.raises(ValueError, match="lo < hi"):
        one.bernstein(1, 1)
    with pytest.raises(ValueError, match="exponent"):
        one**-1  # noqa: B018
    with pytest.raises(ValueError, match="order"):
        one.derivative(-1)
    with pytest.raises(ZeroDivisionError):
        one % zero  # noqa: B018
    with pytest.raises(ValueError, match="vectors"):
        dot([one], [one, one])
    with pytest.raises(ValueError, match="backend"):
        QPoly([1], backend="maple")
    with pytest.raises(ValueError, match="backend"), exact_backend("maple"):
        pass  # pragma: no cover
    assert zero.bernstein(0, 1) == [Fraction(0)] and zero.bernstein_signs(0, 1) == [0]
    assert one.count_roots(-1, 1) == 0
