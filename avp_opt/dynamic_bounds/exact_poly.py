"""Exact polynomial arithmetic in ascending :class:`~fractions.Fraction` coefficients, the
exact negativity decision on an interval and the rigorous rational cos/sin enclosure."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..bounds import bernstein_coefficients, check_upper_bound, poly_eval_exact

_PIECES = 160  # Bernstein evaluations before the exact Sturm fallback

Poly = list[Fraction]


def _trim(a: Poly) -> Poly:
    while len(a) > 1 and a[-1] == 0:
        a.pop()
    return a


def _add(*ps: Poly) -> Poly:
    out = [Fraction(0)] * max(len(p) for p in ps)
    for p in ps:
        for k, c in enumerate(p):
            out[k] += c
    return _trim(out)


def _scale(p: Poly, c: Fraction) -> Poly:
    return _trim([c * x for x in p])


def _mul(a: Poly, b: Poly) -> Poly:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return _trim(out)


def _pow(p: Poly, k: int) -> Poly:
    out: Poly = [Fraction(1)]
    for _ in range(k):
        out = _mul(out, p)
    return out


def _der(p: Poly, order: int = 1) -> Poly:
    for _ in range(order):
        p = [k * p[k] for k in range(1, len(p))] or [Fraction(0)]
    return _trim(list(p))


def _dot(u: list[Poly], v: list[Poly]) -> Poly:
    return _add(*(_mul(a, b) for a, b in zip(u, v, strict=True)))


def _is_zero(p: Poly | tuple[Fraction, ...]) -> bool:
    return all(c == 0 for c in p)


def _floats(p: Poly | tuple[Fraction, ...]) -> np.ndarray:
    return np.array([float(c) for c in p], dtype=float)


def _dyadic(x: float, bits: int = 12, up: bool = False) -> Fraction:
    """A positive dyadic rational with ``bits`` mantissa bits, rounded down (or up)."""
    m, e = math.frexp(x)
    q = (math.ceil if up else math.floor)(m * (1 << bits))
    return Fraction(q) * Fraction(2) ** (e - bits)


# --------------------------------------------------------------------------------------------
# exact decisions
# --------------------------------------------------------------------------------------------


def _prove_negative(
    h: Poly,
    lo: Fraction,
    hi: Fraction,
    pieces: int = _PIECES,
    exact_fallback: bool = True,
    hint: Fraction | None = None,
) -> bool:
    """Prove :math:`h(t) < 0` on the closed ``[lo, hi]`` exactly; False if not proved.

    An exact value :math:`h \\ge 0` at ``hint`` or at the worst float sample disproves at once;
    then Bernstein coefficients on a bisection tree (each piece proved by the convex-hull
    property, an exact end-point value >= 0 disproves), then, if ``pieces`` evaluations did not
    settle it, the exact Sturm decision of :func:`avp_opt.bounds.check_upper_bound` on the whole
    interval (or False if ``exact_fallback`` is off).
    """
    if _is_zero(h):
        return False
    if hint is not None and poly_eval_exact(h, min(max(hint, lo), hi)) >= 0:
        return False
    ts = np.linspace(float(lo), float(hi), 65)
    with np.errstate(all="ignore"):
        vals = npoly.polyval(ts, _floats(h))
    if np.any(np.isfinite(vals)) and np.nanmax(vals) >= 0:
        t = min(max(Fraction(float(ts[int(np.nanargmax(vals))])), lo), hi)
        if poly_eval_exact(h, t) >= 0:
            return False
    stack = [(lo, hi)]
    used = 0
    while stack:
        if used >= pieces:
            if not exact_fallback:
                return False
            return check_upper_bound(h, 0, lo, hi).satisfied
        a, b = stack.pop()
        beta = bernstein_coefficients(h, a, b)
        used += 1
        if beta[0] >= 0 or beta[-1] >= 0:
            return False
        if max(beta) < 0:
            continue
        mid = (a + b) / 2
        stack.extend([(mid, b), (a, mid)])
    return True


def _cos_sin(x: Fraction) -> tuple[Fraction, Fraction, Fraction]:
    """Rationals ``c, s`` and ``err`` with ``|cos x - c| <= err`` and ``|sin x - s| <= err``.

    Taylor polynomials of degree ``K`` with the Lagrange remainder ``|x|^(K+1)/(K+1)!`` (every
    derivative of cos and sin is bounded by 1), ``K`` the first degree where it is below
    2^-62; then rounding down to a 2^-62 grid (error below 2^-62 more).
    """
    c = s = Fraction(0)
    term = Fraction(1)  # x^k / k!
    tol = Fraction(1, 1 << 62)
    k = 0
    while True:
        sign = 1 if k % 4 in (0, 1) else -1
        if k % 2 == 0:
            c += sign * term
        else:
            s += sign * term
        term = term * x / (k + 1)
        k += 1
        rem = abs(term)  # |x|^(K+1) / (K+1)! with K = k - 1
        if rem <= tol:
            break
    grid = 1 << 62
    c_r = Fraction(math.floor(c * grid), grid)
    s_r = Fraction(math.floor(s * grid), grid)
    return c_r, s_r, rem + Fraction(1, grid)
