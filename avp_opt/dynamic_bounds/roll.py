"""The exact proof of the roll precondition :math:`\\rho^2 > \\sigma^2` on a segment and the
choice of :math:`\\sigma^2` (package notes, "Roll precondition")."""

from __future__ import annotations

import math
from fractions import Fraction

from ..exact_poly import QPoly
from .negativity import _prove_negative
from .rationals import _cos_sin, _dyadic
from .segment import _Segment

_SIGMA_FACTORS = (0.99, 0.9, 0.5)
_ROLL_DEPTH = 8  # bisection depth of the roll-precondition proof


def _roll_condition(sg: _Segment, sigma2: Fraction, lo: Fraction, hi: Fraction) -> QPoly:
    """A polynomial whose positivity on ``[lo, hi]`` implies :math:`\\rho^2 > \\sigma^2` there
    (module notes, "Roll precondition")."""
    beta = sg.psi.bernstein(lo, hi)
    pmin, pmax = min(beta), max(beta)
    x0 = Fraction(round((pmin + pmax) / 2 * (1 << 30)), 1 << 30)
    cw, sw, err = _cos_sin(x0)
    e = max(pmax - x0, x0 - pmin) + 2 * err
    wf = sg.f[0] * cw + sg.f[1] * sw
    fz2 = sg.f[2] * sg.f[2]
    if e == 0:
        return fz2 + wf * wf - sg.F * sigma2
    lam = min(Fraction(1, 2), e)
    return fz2 + (wf * wf) * (1 - lam) - sg.Fh * ((1 / lam - 1) * e * e) - sg.F * sigma2


def _prove_roll(sg: _Segment, sigma2: Fraction, lo: Fraction, hi: Fraction, depth: int) -> bool:
    cond = _roll_condition(sg, sigma2, lo, hi)
    if _prove_negative(-cond, lo, hi, pieces=24, exact_fallback=False):
        return True
    if depth <= 0:
        return False
    mid = (lo + hi) / 2
    return _prove_roll(sg, sigma2, lo, mid, depth - 1) and _prove_roll(
        sg, sigma2, mid, hi, depth - 1
    )


def _choose_sigma2(sg: _Segment, rho2_min: float) -> tuple[Fraction | None, bool]:
    """The largest candidate :math:`\\sigma^2` for which :math:`\\rho^2 > \\sigma^2` is proved,
    or the smallest candidate and False."""
    if not (math.isfinite(rho2_min) and rho2_min > 0):
        return None, False
    cands = [_dyadic(fac * min(rho2_min, 1.0)) for fac in _SIGMA_FACTORS]
    for s2 in cands:
        if _prove_roll(sg, s2, Fraction(0), sg.T, _ROLL_DEPTH):
            return s2, True
    return cands[-1], False
