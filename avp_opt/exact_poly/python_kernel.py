r"""Pure-Python kernel of :class:`~avp_opt.exact_poly.QPoly`: rational polynomials as tuples of
:class:`fractions.Fraction`, and the exact Sturm and Bernstein algorithms on their positive
integer multiples (lists of Python ``int``).

A polynomial is the tuple of its ascending coefficients with no trailing zeros; the zero
polynomial is ``()``. Integer polynomials (:data:`IntPoly`) follow the same rule.

Primitive Sturm chain
---------------------
Sturm chains over :math:`\mathbb{Q}` suffer from coefficient growth. The chain is therefore
built over :math:`\mathbb{Z}`: the polynomial is scaled by the (positive) common denominator,
each remainder is obtained as a pseudo-remainder :math:`\operatorname{rem}(|c|^k S_{i-1}, S_i)`
with :math:`c = \operatorname{lc}(S_i)`, negated and divided by the (positive) gcd of its
coefficients. Every element is then the unique *positive* multiple with coprime integer
coefficients of the element of the rational chain :math:`S_{i+1} = -\operatorname{rem}(S_{i-1},
S_i)` (the remainder is linear in the dividend and unchanged when the divisor is scaled), so all
signs -- and hence all sign-variation counts -- are those of the rational chain. This is the
standard "primitive PRS" trick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import TypeAlias

NAME = "python"
"""Name of this kernel (:data:`avp_opt.exact_poly.BACKENDS`)."""

Poly: TypeAlias = tuple[Fraction, ...]
"""Ascending rational coefficients, no trailing zeros; ``()`` is the zero polynomial."""

IntPoly: TypeAlias = list[int]
"""Ascending integer coefficients, no trailing zeros; ``[]`` is the zero polynomial."""


# --------------------------------------------------------------------------------------------
# rational arithmetic
# --------------------------------------------------------------------------------------------


def _trimmed(a: list[Fraction]) -> Poly:
    while a and a[-1] == 0:
        a.pop()
    return tuple(a)


def from_fractions(coeffs: Sequence[Fraction]) -> Poly:
    """The polynomial with ascending coefficients ``coeffs`` (trailing zeros dropped)."""
    return _trimmed(list(coeffs))


def coeffs(a: Poly) -> tuple[Fraction, ...]:
    """Ascending coefficients of ``a``; ``(Fraction(0),)`` for the zero polynomial."""
    return a if a else (Fraction(0),)


def degree(a: Poly) -> int:
    """Degree of ``a``; -1 for the zero polynomial."""
    return len(a) - 1


def add(a: Poly, b: Poly) -> Poly:
    """:math:`a + b`."""
    if len(a) < len(b):
        a, b = b, a
    out = list(a)
    for k, c in enumerate(b):
        out[k] += c
    return _trimmed(out)


def neg(a: Poly) -> Poly:
    """:math:`-a`."""
    return tuple(-c for c in a)


def scale(a: Poly, c: Fraction) -> Poly:
    """:math:`c\\,a` for a rational ``c``."""
    if c == 0:
        return ()
    return tuple(c * x for x in a)


def mul(a: Poly, b: Poly) -> Poly:
    r""":math:`a\,b` by the schoolbook convolution :math:`(ab)_k = \sum_{i+j=k} a_i b_j`."""
    if not a or not b:
        return ()
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return _trimmed(out)


def power(a: Poly, k: int) -> Poly:
    """:math:`a^k`, ``k >= 0``, by repeated squaring (:math:`a^0 = 1`)."""
    out: Poly = (Fraction(1),)
    base = a
    while k:
        if k & 1:
            out = mul(out, base)
        k >>= 1
        if k:
            base = mul(base, base)
    return out


def derivative(a: Poly, order: int) -> Poly:
    r"""The ``order``-th derivative, coefficients :math:`k (k-1) \cdots (k-order+1)\,a_k`."""
    return tuple(math.perm(k, order) * a[k] for k in range(order, len(a)))


def evaluate(a: Poly, x: Fraction) -> Fraction:
    r""":math:`a(x)` exactly, by Horner's rule
    :math:`(\cdots((a_n x + a_{n-1}) x + a_{n-2}) \cdots) x + a_0`."""
    acc = Fraction(0)
    for c in reversed(a):
        acc = acc * x + c
    return acc


def rem(a: Poly, b: Poly) -> Poly:
    """Remainder of ``a`` divided by the nonzero ``b`` over the rationals."""
    r = list(a)
    db = len(b) - 1
    lb = b[-1]
    while len(r) > db and r:
        q = r[-1] / lb
        shift = len(r) - 1 - db
        for j in range(db):
            r[shift + j] -= q * b[j]
        r.pop()  # leading coefficient cancels exactly
        while r and r[-1] == 0:
            r.pop()
    return tuple(r)


# --------------------------------------------------------------------------------------------
# integer multiples (the exact core of the Sturm and Bernstein algorithms)
# --------------------------------------------------------------------------------------------


def integer_multiple(a: Poly) -> IntPoly:
    """Positive multiple ``D * a`` with integer coefficients (``D`` = lcm of denominators)."""
    if not a:
        return []
    den = math.lcm(*(c.denominator for c in a))
    return [c.numerator * (den // c.denominator) for c in a]


def _primitive(a: IntPoly) -> IntPoly:
    """Divide a nonzero integer polynomial by the (positive) gcd of its coefficients."""
    g = math.gcd(*a)
    if g == 1:
        return a
    return [c // g for c in a]


def _neg_prem_primitive(a: IntPoly, b: IntPoly) -> IntPoly:
    r"""Primitive part of :math:`-\operatorname{rem}(|c|^k a, b)`, :math:`c = \mathrm{lc}(b)`.

    This is a positive multiple of :math:`-\operatorname{rem}(a, b)`; ``[]`` if it is zero.
    Each reduction step ``r <- |c| r - sgn(c) lc(r) t^s b`` kills the leading term of ``r`` and
    multiplies ``r`` by the positive number ``|c|`` modulo ``b``.
    """
    r = list(a)
    db = len(b) - 1
    c = b[-1]
    ac = abs(c)
    sc = 1 if c > 0 else -1
    while len(r) > db and r:
        f = sc * r[-1]
        shift = len(r) - 1 - db
        if ac != 1:
            r = [ac * x for x in r]
        for j in range(db):
            r[shift + j] -= f * b[j]
        r.pop()  # leading coefficient cancels exactly
        while r and r[-1] == 0:
            r.pop()
    if not r:
        return r
    g = math.gcd(*r)
    return [-x // g for x in r]


def _exact_div_z(a: IntPoly, g: IntPoly) -> IntPoly:
    """Quotient ``a / g`` for integer polynomials where ``g`` is primitive and divides ``a``.

    By Gauss's lemma the quotient has integer coefficients, so plain long division is exact.
    """
    r = list(a)
    dg = len(g) - 1
    lg = g[-1]
    q = [0] * (len(r) - dg)
    while len(r) > dg and r:
        lead, rest = divmod(r[-1], lg)
        if rest:
            raise ArithmeticError("internal error: inexact polynomial division")  # pragma: no cover
        shift = len(r) - 1 - dg
        q[shift] = lead
        for j in range(dg):
            r[shift + j] -= lead * g[j]
        r.pop()
        while r and r[-1] == 0:
            r.pop()
    if r:
        raise ArithmeticError(
            "internal error: nonzero remainder in exact division"
        )  # pragma: no cover
    return q


def _sturm_chain_z(p: IntPoly) -> list[IntPoly]:
    """Primitive integer Sturm chain of the nonzero integer polynomial ``p`` (module notes).

    Element ``i`` is a positive multiple of ``S_i`` of the rational chain
    ``S_0 = p, S_1 = p', S_{i+1} = -rem(S_{i-1}, S_i)``; the last element is (a multiple of)
    ``gcd(p, p')``.
    """
    chain = [_primitive(p)]
    if len(p) < 2:
        return chain
    chain.append(_primitive([k * p[k] for k in range(1, len(p))]))  # p'
    while True:
        nxt = _neg_prem_primitive(chain[-2], chain[-1])
        if not nxt:
            return chain
        chain.append(nxt)


def _sign_z(a: IntPoly, num: int, den: int) -> int:
    r"""Sign of :math:`a(num/den)` for ``den > 0``: sign of :math:`den^n a(num/den)`, evaluated
    by homogeneous Horner :math:`h \leftarrow h\,num + a_k\,den^{n-k}` in integers."""
    if not a:
        return 0
    h = a[-1]
    dpow = 1
    for k in range(len(a) - 2, -1, -1):
        dpow *= den
        h = h * num + a[k] * dpow
    return (h > 0) - (h < 0)


def _variations(chain: list[IntPoly], x: Fraction) -> int:
    """Number of sign changes of ``chain`` evaluated at ``x``, zeros skipped."""
    num, den = x.numerator, x.denominator
    count = 0
    last = 0
    for s in chain:
        sg = _sign_z(s, num, den)
        if sg:
            if last and sg != last:
                count += 1
            last = sg
    return count


def sturm_chain(a: Poly) -> list[Poly]:
    """Primitive integer Sturm chain of the nonzero ``a`` (module notes), as rational
    polynomials with coprime integer coefficients."""
    return [tuple(Fraction(c) for c in s) for s in _sturm_chain_z(integer_multiple(a))]


def count_roots(a: Poly, lo: Fraction, hi: Fraction) -> int:
    """Distinct real roots of the nonconstant ``a`` in ``(lo, hi]`` (Sturm's theorem)."""
    chain = _sturm_chain_z(integer_multiple(a))
    g = chain[-1]
    if len(g) > 1:
        # Multiple roots: divide the whole chain by g = gcd(p, p') (up to a constant). The
        # quotients form a Sturm chain of the square-free part p/g, whose elements never vanish
        # all at once, so the half-open counting formula also holds at multiple roots.
        chain = [_primitive(_exact_div_z(s, g)) for s in chain]
    return _variations(chain, lo) - _variations(chain, hi)


def sign_at(a: Poly, x: Fraction) -> int:
    """Sign (-1, 0 or 1) of :math:`a(x)`, exactly."""
    return _sign_z(integer_multiple(a), x.numerator, x.denominator)


def _bernstein_z(p: IntPoly, lo: Fraction, hi: Fraction) -> tuple[list[int], int]:
    r"""Integer Bernstein coefficients of the integer polynomial ``p`` on ``[lo, hi]``.

    Returns ``(B, scale)`` with ``scale > 0`` and ``B[i] / scale`` the exact Bernstein
    coefficient :math:`\beta_i`. With :math:`lo = A/E`, :math:`hi - lo = W/E`,

    .. math::

        E^n p(lo + (hi - lo)s) = \sum_k p_k E^{n-k} (A + W s)^k = \sum_j c_j s^j,
        \qquad n!\,E^n \beta_i = \sum_{k \le i} c_k \frac{i!}{(i-k)!} (n-k)!,

    which is :math:`\beta_i = \sum_{k \le i} \binom{i}{k} \binom{n}{k}^{-1} a_k` multiplied by
    :math:`n!\,E^n`.
    """
    n = len(p) - 1
    e = math.lcm(lo.denominator, hi.denominator)
    a0 = lo.numerator * (e // lo.denominator)
    w = hi.numerator * (e // hi.denominator) - a0
    # Horner in the variable s: q <- q * (A + W s) + p_k E^(n-k)
    q = [p[n]]
    epow = 1
    for k in range(n - 1, -1, -1):
        epow *= e
        nq = [a0 * x for x in q]
        nq.append(0)
        for j, x in enumerate(q):
            nq[j + 1] += w * x
        nq[0] += p[k] * epow
        q = nq
    fact = [math.factorial(i) for i in range(n + 1)]
    out = []
    for i in range(n + 1):
        fi = fact[i]
        out.append(sum(q[k] * (fi // fact[i - k]) * fact[n - k] for k in range(i + 1)))
    return out, fact[n] * epow


def bernstein(a: Poly, lo: Fraction, hi: Fraction) -> list[Fraction]:
    r"""Bernstein coefficients :math:`\beta_0, \dots, \beta_n` of the nonzero ``a`` (degree
    :math:`n`) on :math:`[lo, hi]`, ``lo < hi``: :math:`a(lo + (hi - lo)s) = \sum_i \beta_i
    \binom{n}{i} s^i (1-s)^{n-i}`."""
    den = math.lcm(*(c.denominator for c in a))
    p = [c.numerator * (den // c.denominator) for c in a]
    b, scale_ = _bernstein_z(p, lo, hi)
    return [Fraction(x, scale_ * den) for x in b]


def bernstein_signs(a: Poly, lo: Fraction, hi: Fraction) -> list[int]:
    """Signs (-1, 0 or 1) of :func:`bernstein` ``(a, lo, hi)``, from the integer coefficients
    (a positive multiple) without forming the fractions."""
    b, _ = _bernstein_z(integer_multiple(a), lo, hi)
    return [(x > 0) - (x < 0) for x in b]
