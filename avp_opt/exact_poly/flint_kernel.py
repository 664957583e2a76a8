r"""FLINT kernel of :class:`~avp_opt.exact_poly.QPoly` (python-flint): rational polynomials as
``flint.fmpq_poly``, their primitive integer multiples as ``flint.fmpz_poly``.

Every operation is exact, so each result equals the one of
:mod:`avp_opt.exact_poly.python_kernel` (the tests compare them): the rational arithmetic is
the same field arithmetic, the primitive Sturm chain's elements are the unique positive
multiples with coprime integer coefficients of the rational chain
:math:`S_{i+1} = -\operatorname{rem}(S_{i-1}, S_i)` (computed here from FLINT's exact rational
remainder), and the Bernstein coefficients come from two exact compositions:

.. math::

    q(s) = a(lo + (hi - lo)s), \qquad
    (1+u)^n q\!\left(\tfrac{u}{1+u}\right) = \sum_{k} q_k u^k (1+u)^{n-k}
    = \sum_{i} \binom{n}{i} \beta_i u^i ,

where the middle sum is the reversal of the Taylor shift by 1 of the reversal of :math:`q`
(length :math:`n + 1`). This module imports :mod:`flint`; :mod:`avp_opt.exact_poly` loads it
only when python-flint is installed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import TypeAlias

import flint

NAME = "flint"
"""Name of this kernel (:data:`avp_opt.exact_poly.BACKENDS`)."""

Poly: TypeAlias = flint.fmpq_poly
"""A rational polynomial (FLINT keeps it canonical: no trailing zeros, reduced)."""

_SHIFT_BY_ONE = flint.fmpq_poly([1, 1])  # u + 1


def _q(x: Fraction) -> flint.fmpq:
    return flint.fmpq(x.numerator, x.denominator)


def _fraction(x: flint.fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def from_fractions(coeffs: Sequence[Fraction]) -> Poly:
    """The polynomial with ascending coefficients ``coeffs`` (trailing zeros dropped)."""
    return flint.fmpq_poly([_q(c) for c in coeffs])


def coeffs(a: Poly) -> tuple[Fraction, ...]:
    """Ascending coefficients of ``a``; ``(Fraction(0),)`` for the zero polynomial."""
    return tuple(_fraction(c) for c in a.coeffs()) or (Fraction(0),)


def degree(a: Poly) -> int:
    """Degree of ``a``; -1 for the zero polynomial."""
    return int(a.degree())


def add(a: Poly, b: Poly) -> Poly:
    """:math:`a + b`."""
    return a + b


def neg(a: Poly) -> Poly:
    """:math:`-a`."""
    return -a


def scale(a: Poly, c: Fraction) -> Poly:
    """:math:`c\\,a` for a rational ``c``."""
    return a * _q(c)


def mul(a: Poly, b: Poly) -> Poly:
    """:math:`a\\,b`."""
    return a * b


def power(a: Poly, k: int) -> Poly:
    """:math:`a^k`, ``k >= 0`` (:math:`a^0 = 1`)."""
    return a**k


def derivative(a: Poly, order: int) -> Poly:
    """The ``order``-th derivative."""
    for _ in range(order):
        a = a.derivative()
    return a


def evaluate(a: Poly, x: Fraction) -> Fraction:
    """:math:`a(x)` exactly."""
    return _fraction(a(_q(x)))


def rem(a: Poly, b: Poly) -> Poly:
    """Remainder of ``a`` divided by the nonzero ``b`` over the rationals."""
    return a % b


def _primitive(a: Poly) -> flint.fmpz_poly:
    """The positive multiple of the nonzero ``a`` with coprime integer coefficients."""
    num = a.numer()  # a = num / den with den > 0
    return num / num.content()  # content >= 1: exact division


def _sturm_chain_z(a: Poly) -> list[flint.fmpz_poly]:
    """Primitive integer Sturm chain of the nonzero ``a`` (module notes)."""
    chain = [_primitive(a)]
    if a.degree() < 1:
        return chain
    chain.append(_primitive(a.derivative()))
    prev, cur = flint.fmpq_poly(chain[0]), flint.fmpq_poly(chain[1])
    while True:
        r = prev % cur
        if r.is_zero():
            return chain
        nxt = _primitive(-r)
        chain.append(nxt)
        prev, cur = cur, flint.fmpq_poly(nxt)


def _variations(chain: list[flint.fmpz_poly], x: flint.fmpq) -> int:
    """Number of sign changes of ``chain`` evaluated at ``x``, zeros skipped."""
    count = 0
    last = 0
    for s in chain:
        v = s(x)
        sg = (v > 0) - (v < 0)
        if sg:
            if last and sg != last:
                count += 1
            last = sg
    return count


def sturm_chain(a: Poly) -> list[Poly]:
    """Primitive integer Sturm chain of the nonzero ``a``, as rational polynomials with coprime
    integer coefficients."""
    return [flint.fmpq_poly(s) for s in _sturm_chain_z(a)]


def count_roots(a: Poly, lo: Fraction, hi: Fraction) -> int:
    """Distinct real roots of the nonconstant ``a`` in ``(lo, hi]`` (Sturm's theorem; the chain
    is divided by :math:`\\gcd(a, a')` when it is not constant, as in the Python kernel)."""
    chain = _sturm_chain_z(a)
    g = chain[-1]
    if g.degree() > 0:
        chain = [_primitive(flint.fmpq_poly(s / g)) for s in chain]
    return _variations(chain, _q(lo)) - _variations(chain, _q(hi))


def sign_at(a: Poly, x: Fraction) -> int:
    """Sign (-1, 0 or 1) of :math:`a(x)`, exactly."""
    v = a(_q(x))
    return int(v > 0) - int(v < 0)


def bernstein(a: Poly, lo: Fraction, hi: Fraction) -> list[Fraction]:
    r"""Bernstein coefficients :math:`\beta_0, \dots, \beta_n` of the nonzero ``a`` (degree
    :math:`n`) on :math:`[lo, hi]`, ``lo < hi`` (module notes)."""
    n = int(a.degree())
    q = a(flint.fmpq_poly([_q(lo), _q(hi - lo)]))
    qc = q.coeffs()
    rev = flint.fmpq_poly(qc[::-1])  # q has degree n: its reversal has length n + 1
    c = rev(_SHIFT_BY_ONE).coeffs()
    c = c + [flint.fmpq(0)] * (n + 1 - len(c))
    return [_fraction(c[n - i] / math.comb(n, i)) for i in range(n + 1)]


def bernstein_signs(a: Poly, lo: Fraction, hi: Fraction) -> list[int]:
    """Signs (-1, 0 or 1) of :func:`bernstein` ``(a, lo, hi)``: those of the reversed shifted
    coefficients (the binomial divisors are positive)."""
    n = int(a.degree())
    q = a(flint.fmpq_poly([_q(lo), _q(hi - lo)]))
    c = flint.fmpq_poly(q.coeffs()[::-1])(_SHIFT_BY_ONE).coeffs()
    c = c + [flint.fmpq(0)] * (n + 1 - len(c))
    return [int(c[n - i] > 0) - int(c[n - i] < 0) for i in range(n + 1)]
