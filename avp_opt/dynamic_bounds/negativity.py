"""The exact negativity decision of a bound polynomial on an interval: :func:`_prove_negative`."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..bounds import check_upper_bound
from ..exact_poly import QPoly

_PIECES = 160  # Bernstein evaluations before the exact Sturm fallback


def _prove_negative(
    h: QPoly,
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
    if h.is_zero():
        return False
    if hint is not None and h(min(max(hint, lo), hi)) >= 0:
        return False
    ts = np.linspace(float(lo), float(hi), 65)
    with np.errstate(all="ignore"):
        vals = npoly.polyval(ts, h.to_floats())
    if np.any(np.isfinite(vals)) and np.nanmax(vals) >= 0:
        t = min(max(Fraction(float(ts[int(np.nanargmax(vals))])), lo), hi)
        if h(t) >= 0:
            return False
    stack = [(lo, hi)]
    used = 0
    while stack:
        if used >= pieces:
            if not exact_fallback:
                return False
            return check_upper_bound(h, 0, lo, hi).satisfied
        a, b = stack.pop()
        beta = h.bernstein_signs(a, b)
        used += 1
        if beta[0] >= 0 or beta[-1] >= 0:
            return False
        if max(beta) < 0:
            continue
        mid = (a + b) / 2
        stack.extend([(mid, b), (a, mid)])
    return True
