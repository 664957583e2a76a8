"""Rational numbers for the bounds: short dyadic roundings and the rigorous rational cos/sin
enclosure of the roll precondition (package notes, "Roll precondition")."""

from __future__ import annotations

import math
from fractions import Fraction


def _dyadic(x: float, bits: int = 12, up: bool = False) -> Fraction:
    """A positive dyadic rational with ``bits`` mantissa bits, rounded down (or up)."""
    m, e = math.frexp(x)
    q = (math.ceil if up else math.floor)(m * (1 << bits))
    return Fraction(q) * Fraction(2) ** (e - bits)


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
