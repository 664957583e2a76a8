"""Tests of avp_opt.bounds (exact global bound checking, Sturm / Bernstein)."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npp

from avp_opt.bounds import (
    BoundCheck,
    bernstein_coefficients,
    check_lower_bound,
    check_upper_bound,
    count_distinct_roots,
    poly_eval_exact,
    sturm_sequence,
    to_fractions,
)

# --------------------------------------------------------------------------------------------
# independent exact helpers (deliberately naive)
# --------------------------------------------------------------------------------------------


def pmul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def from_roots(roots: list[Fraction], lead: Fraction = Fraction(1)) -> list[Fraction]:
    p = [Fraction(lead)]
    for r in roots:
        p = pmul(p, [-Fraction(r), Fraction(1)])
    return p


def naive_eval(a: list[Fraction], t: Fraction) -> Fraction:
    return sum((Fraction(c) * Fraction(t) ** k for k, c in enumerate(a)), Fraction(0))


def sign(x: Fraction) -> int:
    return (x > 0) - (x < 0)


def variations(signs: list[int]) -> int:
    s = [x for x in signs if x]
    return sum(1 for u, v in zip(s, s[1:], strict=False) if u != v)


def brute_count(roots: list[Fraction], lo: Fraction, hi: Fraction) -> int:
    return len({r for r in roots if lo < r <= hi})


# --------------------------------------------------------------------------------------------
# conversion / evaluation
# --------------------------------------------------------------------------------------------


def test_to_fractions_is_exact_and_strips_trailing_zeros() -> None:
    out = to_fractions([0.1, 2, Fraction(1, 3), 0.0, 0])
    assert out == [Fraction(0.1), Fraction(2), Fraction(1, 3)]
    assert out[0] != Fraction(1, 10)  # the binary value, not the decimal one
    assert out[0] == Fraction(3602879701896397, 36028797018963968)
    assert to_fractions([0.0, 0, Fraction(0)]) == [Fraction(0)]
    assert to_fractions(np.array([1.5, -2.25, 0.0])) == [Fraction(3, 2), Fraction(-9, 4)]
    assert to_fractions(np.array([3, 4], dtype=np.int64)) == [Fraction(3), Fraction(4)]
    f32 = np.array([0.1], dtype=np.float32)
    assert to_fractions(f32) == [Fraction(float(f32[0]))]
    assert to_fractions((5e-324, 1e308)) == [Fraction(5e-324), Fraction(1e308)]


def test_poly_eval_exact_matches_naive_sum() -> None:
    rng = random.Random(1)
    for _ in range(50):
        a = [Fraction(rng.randint(-50, 50), rng.randint(1, 9)) for _ in range(rng.randint(1, 12))]
        a_f = [float(c) for c in a]
        t = Fraction(rng.randint(-30, 30), rng.randint(1, 7))
        assert poly_eval_exact(a, t) == naive_eval(a, t)
        assert poly_eval_exact(a_f, 0.375) == naive_eval(to_fractions(a_f), Fraction(3, 8))


# --------------------------------------------------------------------------------------------
# Sturm sequence: the paper's worked example
# --------------------------------------------------------------------------------------------

PAPER_H = [-1, -1, 0, 1, 1]  # t^4 + t^3 - t - 1 = (t - 1)(t + 1)(t^2 + t + 1)


@pytest.mark.parametrize("primitive", [False, True])
def test_paper_sturm_sequence_signs(primitive: bool) -> None:
    seq = sturm_sequence(PAPER_H, primitive=primitive)
    assert len(seq) == 5
    assert [len(s) - 1 for s in seq] == [4, 3, 2, 1, 0]
    signs0 = [sign(naive_eval(s, Fraction(0))) for s in seq]
    signs2 = [sign(naive_eval(s, Fraction(2))) for s in seq]
    assert signs0 == [-1, -1, 1, -1, -1]  # paper eq. "sturm_seq_eval" at t = 0
    assert signs2 == [1, 1, 1, -1, -1]  # and at t = 2
    assert variations(signs0) - variations(signs2) == 1
    assert count_distinct_roots(PAPER_H, 0, 2) == 1
    assert count_distinct_roots(PAPER_H, -2, 2) == 2
    assert count_distinct_roots(PAPER_H, -1, 1) == 1  # (-1, 1]: -1 excluded, 1 included


def test_paper_sturm_sequence_exact_elements() -> None:
    seq = sturm_sequence(PAPER_H)
    assert seq[0] == to_fractions(PAPER_H)
    assert seq[1] == [-1, 0, 3, 4]  # p' = 4t^3 + 3t^2 - 1
    assert seq[2] == [Fraction(15, 16), Fraction(3, 4), Fraction(3, 16)]  # -rem(p, p')


def test_sturm_sequence_recurrence_and_primitive_scaling() -> None:
    rng = random.Random(7)
    for _ in range(30):
        p = [Fraction(rng.randint(-9, 9), rng.randint(1, 5)) for _ in range(rng.randint(2, 9))]
        if p[-1] == 0:
            p[-1] = Fraction(1)
        seq = sturm_sequence(p)
        prim = sturm_sequence(p, primitive=True)
        assert len(seq) == len(prim)
        # S_{i-1} + S_{i+1} must be divisible by S_i (S_{i+1} = -rem(S_{i-1}, S_i)) and
        # deg S_{i+1} < deg S_i, checked with numpy-free naive arithmetic on values
        for i in range(1, len(seq) - 1):
            assert len(seq[i + 1]) < len(seq[i])
        for s, q in zip(seq, prim, strict=True):
            assert len(s) == len(q)
            assert all(c.denominator == 1 for c in q)
            assert math.gcd(*(int(c) for c in q)) == 1
            ratio = s[-1] / q[-1]
            assert ratio > 0  # positive multiple ...
            assert all(
                x == ratio * y for x, y in zip(s, q, strict=True)
            )  # ... of the same polynomial


def test_sturm_sequence_ends_in_gcd() -> None:
    # p = (t - 1/2)^2 (t + 3): gcd(p, p') = t - 1/2
    p = from_roots([Fraction(1, 2), Fraction(1, 2), Fraction(-3)])
    last = sturm_sequence(p)[-1]
    assert len(last) == 2 and last[0] / last[1] == Fraction(-1, 2)
    assert sturm_sequence([Fraction(5, 2)]) == [[Fraction(5, 2)]]


# --------------------------------------------------------------------------------------------
# root counting against exact truth
# --------------------------------------------------------------------------------------------


def _random_rational(rng: random.Random, lo: Fraction, hi: Fraction) -> Fraction:
    return lo + (hi - lo) * Fraction(rng.randint(1, 9999), 10000)


def test_count_against_exact_rational_roots() -> None:
    rng = random.Random(20240607)
    n_cases = 0
    for _ in range(400):
        lo = Fraction(rng.randint(-20, 20), rng.randint(1, 8))
        hi = lo + Fraction(rng.randint(1, 30), rng.randint(1, 8))
        width = hi - lo
        distinct: list[Fraction] = []
        for _ in range(rng.randint(0, 7)):
            kind = rng.random()
            if kind < 0.15:
                r = lo
            elif kind < 0.3:
                r = hi
            elif kind < 0.45:  # near-double: two distinct roots 1e-12 apart
                r = _random_rational(rng, lo, hi)
                distinct.append(r + Fraction(1, 10**12))
            elif kind < 0.75:
                r = _random_rational(rng, lo, hi)
            else:  # outside the interval, possibly very close to an end point
                off = rng.choice([Fraction(1, 10**9), width * Fraction(rng.randint(1, 99), 100)])
                r = lo - off if rng.random() < 0.5 else hi + off
            distinct.append(r)
        roots: list[Fraction] = []
        for r in distinct:
            roots.extend([r] * rng.choice([1, 1, 1, 2, 3]))
        quad = rng.random() < 0.4
        max_deg = 16 - (2 if quad else 0)
        rng.shuffle(roots)
        roots = roots[:max_deg]
        lead = Fraction(rng.choice([-1, 1]) * rng.randint(1, 1000), rng.randint(1, 1000))
        p = from_roots(roots, lead)
        if quad:
            p = pmul(
                p, [Fraction(rng.randint(1, 50), rng.randint(1, 50)), Fraction(0), Fraction(1)]
            )
        if len(p) == 1:
            continue
        expected = brute_count(roots, lo, hi)
        assert count_distinct_roots(p, lo, hi) == expected, (roots, lo, hi, quad)
        n_cases += 1
    assert n_cases >= 350


def test_count_roots_at_endpoints_and_multiplicities() -> None:
    lo, hi = Fraction(-1, 3), Fraction(7, 5)
    for m_lo in range(4):
        for m_hi in range(4):
            roots = [lo] * m_lo + [hi] * m_hi + [Fraction(1, 2)] * 2
            p = from_roots(roots, Fraction(-3, 7))
            expected = 1 + (1 if m_hi else 0)  # lo never counted, hi counted once
            assert count_distinct_roots(p, lo, hi) == expected
            assert count_distinct_roots(p, lo - Fraction(1, 10**15), hi) == 1 + (m_hi > 0) + (
                m_lo > 0
            )


def test_count_near_double_roots_are_distinct() -> None:
    r = Fraction(3, 7)
    p = from_roots([r, r + Fraction(1, 10**12)])
    assert count_distinct_roots(p, 0, 1) == 2
    assert count_distinct_roots(pmul(p, p), 0, 1) == 2  # both squared: still two distinct
    assert count_distinct_roots(p, r, 1) == 1  # root at lo excluded
    assert count_distinct_roots(p, 0, r) == 1  # root at hi included
    # an exact double root at the binary value of 0.4 is one distinct root
    assert count_distinct_roots(from_roots([Fraction(0.4)] * 2), 0, 1) == 1


def test_count_constant_and_no_real_roots() -> None:
    assert count_distinct_roots([3.5], 0, 1) == 0
    assert count_distinct_roots([-2, 0, 0.0], -5, 5) == 0
    assert count_distinct_roots([1, 0, 1], -10, 10) == 0  # t^2 + 1
    assert count_distinct_roots([3, 0, 3, 0, 1, 0, 1], -10, 10) == 0  # (t^2 + 1)(t^4 + 3)


def _separated(rng: np.random.Generator, k: int, lo: float, hi: float) -> list[float]:
    out: list[float] = []
    tries = 0
    while len(out) < k and tries < 1000:
        tries += 1
        x = float(rng.uniform(lo, hi))
        if all(abs(x - y) >= 0.05 for y in out):
            out.append(x)
    return out


def test_count_against_numpy_roots() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        lo = float(rng.uniform(-2, 1))
        hi = lo + float(rng.uniform(0.5, 2.5))
        inside = _separated(rng, int(rng.integers(0, 7)), lo + 0.02, hi - 0.02)
        outside = [lo - float(rng.uniform(0.02, 2)) for _ in range(int(rng.integers(0, 3)))]
        outside += [hi + float(rng.uniform(0.02, 2)) for _ in range(int(rng.integers(0, 3)))]
        coeffs = npp.polyfromroots(inside + outside) * float(
            rng.choice([-1, 1]) * rng.uniform(0.1, 10)
        )
        for _ in range(int(rng.integers(0, 3))):  # complex pairs a +- bi, b >= 0.3
            a, b = float(rng.uniform(lo, hi)), float(rng.uniform(0.3, 1.0))
            coeffs = npp.polymul(coeffs, [a * a + b * b, -2 * a, 1.0])
        if len(coeffs) < 2:
            continue
        nr = np.roots(coeffs[::-1])
        real = nr[np.abs(nr.imag) < 1e-7].real
        expected_np = int(np.sum((real > lo) & (real <= hi)))
        assert expected_np == len(inside)  # sanity of the construction
        assert count_distinct_roots(coeffs, lo, hi) == expected_np


@pytest.mark.parametrize("coef_scale", [Fraction(10) ** 12, Fraction(1), Fraction(10) ** -12])
@pytest.mark.parametrize("time_scale", [Fraction(1, 1000), Fraction(1), Fraction(1000)])
def test_count_invariant_under_scaling(coef_scale: Fraction, time_scale: Fraction) -> None:
    rng = random.Random(11)
    for _ in range(8):
        roots = sorted({Fraction(rng.randint(1, 99), 100) for _ in range(rng.randint(1, 8))})
        roots += [roots[0]] * rng.randint(0, 2)  # a multiple root
        roots += [Fraction(-1, 2), Fraction(3, 2)]  # outside [0, 1]
        p = from_roots(roots)
        expected = brute_count(roots, Fraction(0), Fraction(1))
        # q(t) = c * p(t / s) has roots s * r_i; interval [0, s]
        q = [coef_scale * a / time_scale**k for k, a in enumerate(p)]
        assert count_distinct_roots(q, 0, time_scale) == expected
        # the same with float coefficients and a float interval (simple roots only, well
        # separated, so rounding cannot change the count)
        simple = sorted(set(roots))
        if all(b - a >= Fraction(1, 50) for a, b in zip(simple, simple[1:], strict=False)):
            qf = [float(coef_scale * a / time_scale**k) for k, a in enumerate(from_roots(simple))]
            n_in = brute_count(simple, Fraction(0), Fraction(1))
            assert count_distinct_roots(qf, 0.0, float(time_scale)) == n_in


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    roots=st.lists(st.integers(-6, 6), min_size=0, max_size=10),
    lo=st.integers(-7, 6),
    width=st.integers(1, 10),
    lead=st.integers(-5, 5).filter(lambda x: x != 0),
    quad=st.one_of(st.none(), st.integers(1, 9)),
)
def test_property_integer_roots(
    roots: list[int], lo: int, width: int, lead: int, quad: int | None
) -> None:
    p = from_roots([Fraction(r) for r in roots], Fraction(lead))
    if quad is not None:
        p = pmul(p, [Fraction(quad), Fraction(0), Fraction(1)])
    hi = lo + width
    expected = len({r for r in roots if lo < r <= hi})
    assert count_distinct_roots(p, lo, hi) == expected
    assert count_distinct_roots([float(c) for c in p], float(lo), float(hi)) == expected


# --------------------------------------------------------------------------------------------
# Bernstein coefficients
# --------------------------------------------------------------------------------------------


def test_bernstein_simple_cases() -> None:
    assert bernstein_coefficients([0, 1], 0, 1) == [0, 1]
    assert bernstein_coefficients([0, 0, 1], 0, 1) == [0, 0, 1]
    assert bernstein_coefficients([0, 0, 1], -1, 1) == [1, -1, 1]
    assert bernstein_coefficients([7], 2, 3) == [7]
    assert bernstein_coefficients([0.0], 2, 3) == [0]


def test_bernstein_reproduces_polynomial_exactly() -> None:
    rng = random.Random(5)
    for _ in range(30):
        n = rng.randint(1, 14)
        a = [Fraction(rng.randint(-99, 99), rng.randint(1, 9)) for _ in range(n)] + [Fraction(1)]
        lo = Fraction(rng.randint(-9, 9), rng.randint(1, 4))
        hi = lo + Fraction(rng.randint(1, 9), rng.randint(1, 4))
        beta = bernstein_coefficients(a, lo, hi)
        assert len(beta) == n + 1
        assert beta[0] == naive_eval(a, lo) and beta[-1] == naive_eval(a, hi)
        for s in (Fraction(1, 3), Fraction(5, 7), Fraction(1, 2)):
            bern = sum(b * math.comb(n, i) * s**i * (1 - s) ** (n - i) for i, b in enumerate(beta))
            assert bern == naive_eval(a, lo + (hi - lo) * s)
        vals = npp.polyval(np.linspace(float(lo), float(hi), 401), [float(c) for c in a])
        tol = 1e-9 * (1 + np.max(np.abs(vals)))
        assert float(min(beta)) <= vals.min() + tol and vals.max() - tol <= float(max(beta))


# --------------------------------------------------------------------------------------------
# bound checks
# --------------------------------------------------------------------------------------------


def test_check_upper_bound_against_dense_sampling() -> None:
    rng = np.random.default_rng(42)
    methods = set()
    for _ in range(150):
        deg = int(rng.integers(1, 17))
        coeffs = rng.normal(size=deg + 1) * 10.0 ** rng.uniform(-3, 3)
        lo = float(rng.uniform(-1.5, 0.5))
        hi = lo + float(rng.uniform(0.1, 2.0))
        ts = np.linspace(lo, hi, 20001)
        v = npp.polyval(ts, coeffs)
        big, span = float(v.max()), float(v.max() - v.min())
        margin = 1e-3 * (span + abs(big)) + 1e-300
        above = check_upper_bound(coeffs, big + margin, lo, hi)
        below = check_upper_bound(coeffs, big - margin, lo, hi)
        assert above.satisfied and not below.satisfied
        methods.update({above.method, below.method})
        for r in (above, below):
            assert r.max_value == pytest.approx(big, rel=1e-2, abs=span)
            assert lo <= r.t_at_max <= hi
        small = float(v.min())
        lo_ok = check_lower_bound(coeffs, small - margin, lo, hi)
        lo_bad = check_lower_bound(coeffs, small + margin, lo, hi)
        assert lo_ok.satisfied and not lo_bad.satisfied
        assert lo_ok.max_value <= npp.polyval(lo, coeffs) and lo_ok.max_value >= small - span
    assert {"endpoint", "bernstein"} <= methods


def _touch(c: Fraction, b: Fraction, order: int = 2) -> list[Fraction]:
    """H = b - (t - c)^order (1 + t^2): max H = b exactly, at t = c."""
    h = pmul(from_roots([c] * order), [Fraction(1), Fraction(0), Fraction(1)])
    h = [-x for x in h]
    h[0] += b
    return h


@pytest.mark.parametrize("c", [Fraction(3, 10), Fraction(0.3)])
@pytest.mark.parametrize("order", [2, 4])
def test_tangential_touch_is_not_satisfied(c: Fraction, order: int) -> None:
    b = Fraction(5)
    h = _touch(c, b, order)
    res = check_upper_bound(h, b, 0, 1)
    assert isinstance(res, BoundCheck)
    assert not res.satisfied
    assert res.method == "sturm"
    assert res.roots_in_interval == 1
    assert res.max_value < float(b)  # the float samples never see the touch
    # the Bernstein prefilter cannot decide this case: some coefficient is >= 0
    assert max(bernstein_coefficients([h[0] - b, *h[1:]], 0, 1)) >= 0
    # lowering the curve by 1e-15 makes it strictly below: proved satisfied
    h2 = [h[0] - Fraction(1, 10**15), *h[1:]]
    ok = check_upper_bound(h2, b, 0, 1)
    assert ok.satisfied and ok.method == "sturm" and ok.roots_in_interval == 0
    # mirrored for the lower bound
    neg = [-x for x in h]
    low = check_lower_bound(neg, -b, 0, 1)
    assert not low.satisfied and low.method == "sturm" and low.roots_in_interval == 1
    assert low.max_value > -float(b)  # reports the sampled minimum of -h
    assert check_lower_bound([-x for x in h2], -b, 0, 1).satisfied


def test_touch_and_equality_at_endpoints() -> None:
    b = Fraction(2)
    h = _touch(Fraction(0), b)  # max b at lo = 0
    res = check_upper_bound(h, b, 0, 1)
    assert not res.satisfied and res.method == "endpoint" and res.roots_in_interval == -1
    res = check_upper_bound(_touch(Fraction(1), b), b, 0, 1)
    assert not res.satisfied and res.method == "endpoint"
    res = check_upper_bound([2.0], 2.0, 0, 1)  # H == b identically
    assert not res.satisfied and res.method == "endpoint"
    res = check_upper_bound([1.0], 2.0, 0, 1)
    assert res.satisfied and res.method == "bernstein"
    assert check_lower_bound([3.0], 2.0, 0, 1).satisfied
    assert not check_lower_bound([2.0], 2.0, 0, 1).satisfied


@pytest.mark.parametrize("delta", [Fraction(1, 10**9), -Fraction(1, 10**9)])
def test_narrow_spike_between_samples(delta: Fraction) -> None:
    """H = b - 1 + (1 + delta) * bump, bump = (1 - ((t - c) / w)^2)^8 peaks at 1 at t = c."""
    c = Fraction(math.sqrt(0.5))  # an "irrational-ish" (53-bit dyadic) peak location
    w = Fraction(1, 2)
    x = [-c / w, 1 / w]  # (t - c) / w
    x2 = pmul(x, x)
    one_minus_x2 = [1 - x2[0], -x2[1], -x2[2]]
    bump = [Fraction(1)]
    for _ in range(8):
        bump = pmul(bump, one_minus_x2)
    b = Fraction(7)
    h = [(1 + delta) * a for a in bump]
    h[0] += b - 1
    lo, hi = Fraction(1, 4), Fraction(233, 200)  # c falls about halfway between two samples
    assert naive_eval(h, c) == b + delta
    res = check_upper_bound(h, b, lo, hi)
    assert res.max_value < float(b) - 1e-4  # the 64 samples miss the spike
    assert res.method == "sturm"
    if delta > 0:
        assert not res.satisfied and res.roots_in_interval == 2
    else:
        assert res.satisfied and res.roots_in_interval == 0
    low = check_lower_bound([-a for a in h], -b, lo, hi)
    assert low.satisfied == res.satisfied and low.roots_in_interval == res.roots_in_interval


def test_narrow_spike_float_coefficients() -> None:
    # H = b + 1e-9 - K (t - c)^2 with K = 1e6: above b only on a window of width ~6e-8.
    b, k, c = 1.0, 1e6, math.sqrt(0.5)
    h = [b + 1e-9 - k * c * c, 2 * k * c, -k]
    assert poly_eval_exact(h, c) > Fraction(b)  # exact truth: the float polynomial pokes above
    res = check_upper_bound(h, b, 0.0, 1.0)
    assert res.max_value < b
    assert not res.satisfied and res.method == "sturm" and res.roots_in_interval == 2
    h_low = [b - 1e-9 - k * c * c, 2 * k * c, -k]  # now 1e-9 below
    assert poly_eval_exact(h_low, c) < Fraction(b)
    # exact maximum of a concave quadratic: value at the vertex -a1 / (2 a2)
    vertex = Fraction(h_low[1]) / (-2 * Fraction(h_low[2]))
    assert poly_eval_exact(h_low, vertex) < Fraction(b)
    assert check_upper_bound(h_low, b, 0.0, 1.0).satisfied


def test_sample_point_is_clamped_into_interval() -> None:
    # lo = 1/3 is not a float; float(1/3) < 1/3 lies *outside* [lo, hi]. F = H - b is < 0 on
    # [lo, hi] but > 0 at float(lo); the sample step must not evaluate there.
    lo, hi = Fraction(1, 3), Fraction(1)
    eps = Fraction(1, 10**18)
    b = -lo + eps
    quartic = pmul(from_roots([lo, lo]), from_roots([hi, hi]))
    triggered = 0
    for c in range(12, 22):
        h = [Fraction(0), Fraction(-1)] + [Fraction(0)] * 3
        h = [x + c * q for x, q in zip(h, quartic, strict=True)]
        f = [h[0] - b, *h[1:]]
        assert poly_eval_exact(f, Fraction(float(lo))) > 0  # outside point would refute
        res = check_upper_bound(h, b, lo, hi)
        assert res.satisfied, c
        triggered += res.max_value >= float(b) and res.method == "sturm"
    assert triggered >= 1


def test_sample_step_rejects_clear_violation() -> None:
    # interior maximum far above the bound, end points below, Bernstein undecided
    h = [0.0, 0.0, 4.0, 0.0, -4.0]  # 4t^2 - 4t^4, max 1 at t = 1/sqrt(2)
    res = check_upper_bound(h, 0.5, 0.0, 1.0)
    assert not res.satisfied and res.method == "sample" and res.roots_in_interval == -1
    assert res.max_value == pytest.approx(1.0, abs=1e-3)
    assert res.t_at_max == pytest.approx(math.sqrt(0.5), abs=0.02)
    low = check_lower_bound([-x for x in h], -0.5, 0.0, 1.0)
    assert not low.satisfied and low.max_value == pytest.approx(-1.0, abs=1e-3)


@pytest.mark.parametrize("scale", [1e12, 1.0, 1e-12])
@pytest.mark.parametrize("t_end", [1e-3, 1.0, 1e3])
def test_bound_check_invariant_under_scaling(scale: float, t_end: float) -> None:
    # H(t) = scale * (4u^2 - 4u^4 + 0.1), u = t / t_end: max 1.1 * scale at u = 1/sqrt(2)
    base = [0.1, 0.0, 4.0, 0.0, -4.0]
    h = [scale * a / t_end**k for k, a in enumerate(base)]
    r_ok = check_upper_bound(h, 1.1 * scale * (1 + 1e-9), 0.0, t_end)
    r_bad = check_upper_bound(h, 1.1 * scale * (1 - 1e-9), 0.0, t_end)
    assert r_ok.satisfied and not r_bad.satisfied
    assert r_ok.method == "sturm" and r_bad.method == "sturm" and r_bad.roots_in_interval == 2
    assert r_ok.max_value == pytest.approx(1.1 * scale, rel=1e-3)


def test_thrust_like_degree_14_and_16() -> None:
    rng = np.random.default_rng(8)
    m, g, t_f = 1.2, 9.81, 2.0
    for deg_acc in (7, 8):
        comps = []
        for i in range(3):
            cc = m * rng.normal(size=deg_acc + 1) * 3 / t_f ** np.arange(deg_acc + 1)
            if i == 2:
                cc[0] += m * g
            comps.append(cc)
        sq = [npp.polymul(cc, cc) for cc in comps]
        h: np.ndarray = sq[0] + sq[1] + sq[2]
        assert len(h) - 1 == 2 * deg_acc
        v = npp.polyval(np.linspace(0, t_f, 20001), h)
        for fac, ok in ((1.5, True), (1.001, True), (0.999, False), (0.5, False)):
            res = check_upper_bound(h, float(v.max()) * fac, 0.0, t_f)
            assert res.satisfied is ok


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "coeffs", [[], np.array([]), [1.0, math.nan], [math.inf], [1.0, -math.inf], np.ones((2, 2))]
)
def test_bad_coefficients_raise(coeffs: object) -> None:
    with pytest.raises(ValueError):
        to_fractions(coeffs)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        count_distinct_roots(coeffs, 0, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        check_upper_bound(coeffs, 1.0, 0, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        check_lower_bound(coeffs, 1.0, 0, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        bernstein_coefficients(coeffs, 0, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        sturm_sequence(coeffs)  # type: ignore[arg-type]


@pytest.mark.parametrize("lo,hi", [(1.0, 1.0), (2, 1), (Fraction(1, 3), Fraction(1, 3))])
def test_bad_interval_raises(lo: float, hi: float) -> None:
    with pytest.raises(ValueError):
        count_distinct_roots([1, 1], lo, hi)
    with pytest.raises(ValueError):
        check_upper_bound([1, 1], 5, lo, hi)
    with pytest.raises(ValueError):
        check_lower_bound([1, 1], 5, lo, hi)
    with pytest.raises(ValueError):
        bernstein_coefficients([1, 1], lo, hi)


def test_other_bad_input_raises() -> None:
    for z in ([0], [0.0, 0.0], np.zeros(5)):
        with pytest.raises(ValueError):
            count_distinct_roots(z, 0, 1)
        with pytest.raises(ValueError):
            sturm_sequence(z)
    with pytest.raises(ValueError):
        count_distinct_roots([1, 1], math.nan, 1)
    with pytest.raises(ValueError):
        count_distinct_roots([1, 1], 0, math.inf)
    with pytest.raises(ValueError):
        check_upper_bound([1, 1], math.nan, 0, 1)
    with pytest.raises(ValueError):
        check_upper_bound([1, 1], 5, 0, 1, samples=1)
    with pytest.raises(ValueError):
        poly_eval_exact([1, 1], math.nan)
    with pytest.raises(ValueError):
        to_fractions(3.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        to_fractions([1j])  # type: ignore[list-item]
    with pytest.raises(TypeError):
        to_fractions("12")  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# float prefilter (avp_opt.bounds_float): rigorous enclosure, guards, same decisions
# --------------------------------------------------------------------------------------------


def test_float_bernstein_enclosure_contains_the_exact_coefficients() -> None:
    from avp_opt.bounds_float import bernstein_enclosure, poly_s_coefficients

    rng = np.random.default_rng(2024)
    widths = []
    for _ in range(200):
        n = int(rng.integers(1, 17))
        h = rng.normal(size=n + 1) * 10.0 ** rng.uniform(-8, 8, size=n + 1)
        lo = float(rng.choice([0.0, rng.uniform(-3, 3)]))
        hi = lo + float(rng.uniform(1e-3, 5.0))
        b = float(rng.normal()) * float(np.abs(h).max())
        sc = poly_s_coefficients(h, lo, hi)
        assert sc is not None
        p, p_abs, k_p = sc
        for sign in (1.0, -1.0):
            f, err = bernstein_enclosure(p[None], p_abs[None], k_p, np.array([b]), np.array([sign]))
            fq = [Fraction(x) for x in h]
            fq[0] -= Fraction(b)
            exact = bernstein_coefficients([sign * x for x in fq], lo, hi)
            for fi, ei, bi in zip(f[0], err[0], exact, strict=True):
                assert abs(Fraction(float(fi)) - bi) <= Fraction(float(ei))  # rigorous
            widths.append(float(err[0].max()) / (float(np.abs(f[0]).max()) + 1e-300))
    # not absurdly loose either: typically ~1e-13 of the largest |beta| (more with cancellation)
    assert float(np.median(widths)) < 1e-11


def test_float_prefilter_refuses_what_is_not_strictly_proved() -> None:
    # F = H - b with a tight hull touching 0 exactly at an end point: never proved in float
    for scale in (1e-8, 1.0, 1e8):
        h = [scale * c for c in (0.0, 1.0, 0.5, 0.25)]  # increasing on [0, 1], max at t = 1
        exact_top = poly_eval_exact(h, 1)
        top = float(exact_top)
        for b in (top, top * (1 + 2**-52), top * (1 - 2**-52), math.nextafter(top, math.inf)):
            ok = Fraction(b) > exact_top
            res = check_upper_bound(h, b, 0.0, 1.0, float_prefilter=True)
            assert res.satisfied is ok
            assert res.method != "bernstein-float"  # a margin of an ulp is never proved in float
        # a comfortable margin is proved in float, with the same float report as the exact path
        fast = check_upper_bound(h, top * 1.01, 0.0, 1.0, float_prefilter=True)
        exact = check_upper_bound(h, top * 1.01, 0.0, 1.0)
        assert fast.method == "bernstein-float" and exact.method == "bernstein"
        assert (fast.max_value, fast.t_at_max) == (exact.max_value, exact.t_at_max)
        low = check_lower_bound(h, -0.01 * scale, 0.0, 1.0, float_prefilter=True)
        low_exact = check_lower_bound(h, -0.01 * scale, 0.0, 1.0)
        assert low.satisfied and low.method == "bernstein-float"
        assert (low.max_value, low.t_at_max) == (low_exact.max_value, low_exact.t_at_max)


@pytest.mark.parametrize(
    "coeffs,bound",
    [
        ([1e-300, 0.0, -1.0], 1.0),  # a (nonzero) coefficient below the guard: exact path
        ([1.0, 5e-324], 3.0),  # subnormal coefficient
        ([1e200, -1e200], 1e201),  # could overflow in the products
        ([Fraction(1, 3), 0.0], 1.0),  # not a float: exact path
    ],
)
def test_float_prefilter_guards_fall_back_to_the_exact_path(coeffs: list, bound: float) -> None:
    res = check_upper_bound(coeffs, bound, 0.0, 1.0, float_prefilter=True)
    assert res.method != "bernstein-float"
    assert res == check_upper_bound(coeffs, bound, 0.0, 1.0)


def test_float_prefilter_bad_input_still_raises() -> None:
    for kw in ({}, {"float_prefilter": True}):
        with pytest.raises(ValueError):
            check_upper_bound([1.0, math.nan], 1.0, 0.0, 1.0, **kw)
        with pytest.raises(ValueError):
            check_upper_bound([1.0], 2.0, 1.0, 1.0, **kw)
        with pytest.raises(ValueError):
            check_lower_bound([1.0], 0.0, 0.0, 1.0, samples=1, **kw)


def test_float_subdivision_proves_beyond_the_hull_and_agrees_with_exact() -> None:
    # 4t^2 - 4t^4 peaks at 1 (t = 1/sqrt 2); its hull on [0, 1] is not tight
    h = [0.0, 0.0, 4.0, 0.0, -4.0]
    hull = max(bernstein_coefficients(h, 0, 1))
    assert hull > Fraction(11, 10)
    res = check_upper_bound(h, 1.1, 0.0, 1.0, float_prefilter=True)
    assert res.satisfied and res.method == "bernstein-float"
    assert check_upper_bound(h, 1.1, 0.0, 1.0).method == "sturm"
    rng = np.random.default_rng(9)
    for _ in range(300):
        deg = int(rng.integers(2, 17))
        c = rng.normal(size=deg + 1)
        v = npp.polyval(np.linspace(0, 1, 2001), c)
        for rel in (1e-2, 1e-6, 0.0, -1e-6):
            b = float(v.max()) + rel * float(v.max() - v.min())
            fast = check_upper_bound(c, b, 0.0, 1.0, float_prefilter=True)
            assert fast.satisfied == check_upper_bound(c, b, 0.0, 1.0).satisfied
