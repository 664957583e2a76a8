r"""Exact global bound checking of polynomials (GBC, Algorithm 1 of Mao et al., "Active Visual
Perching", appendix "Sturm's theorem").

After the QP has produced a polynomial trajectory we must *prove* that a polynomial
:math:`H(t)` (e.g. the squared thrust :math:`H = \lVert m\,a(t) + m g e_3 \rVert^2`, degree
14-16) stays strictly below a bound :math:`b` on a closed interval :math:`[t_0, t_1]`:

.. math::

    H(t) < b \quad \forall t \in [t_0, t_1].

The one guarantee that matters is that a violated bound is **never** reported as satisfied.
Every decision is therefore taken in exact rational arithmetic (:class:`avp_opt.exact_poly.QPoly`;
python-flint or :class:`fractions.Fraction` and Python integers, the same results) on the exact
rational values of the given coefficients: a binary float is a
dyadic rational and ``Fraction(x)`` is exact, so no round-off enters the decision. (Round-off
that happened *before* the call, while the coefficients were computed, is of course not undone:
the statement proved is about the polynomial whose coefficients are exactly the floats passed.)

Conventions
-----------
* Coefficients are **ascending**: ``coeffs[k]`` multiplies :math:`t^k`.
* Inequalities are **strict**. A bound that is touched tangentially (:math:`\max H = b`, i.e. an
  even-multiplicity root of :math:`H - b` inside the interval) counts as **not satisfied** -- the
  conservative side. Equality at an end point is likewise a violation.
* :func:`count_distinct_roots` counts distinct real roots in the half-open interval
  :math:`(t_0, t_1]`: a root at :math:`t_0` is *not* counted, a root at :math:`t_1` is counted
  (once, whatever its multiplicity).

Algorithm of :func:`check_upper_bound` with :math:`F = H - b`
-------------------------------------------------------------
1. *endpoint*: if :math:`F(t_0) \ge 0` or :math:`F(t_1) \ge 0` the bound is violated.
2. *bernstein*: writing :math:`F(t_0 + (t_1 - t_0)s) = \sum_i \beta_i B_{i,n}(s)` in the
   Bernstein basis of :math:`[0, 1]`, the convex-hull property gives
   :math:`F \le \max_i \beta_i` on the interval, so :math:`\max_i \beta_i < 0` proves the bound
   (sufficient only).
3. *sample*: if a float sample reaches the bound, :math:`F` is evaluated exactly at that sample
   point (clamped into the interval); :math:`F \ge 0` there proves a violation.
4. *sturm*: otherwise the distinct real roots of :math:`F` in :math:`(t_0, t_1]` are counted
   exactly with Sturm's theorem. As :math:`F(t_0) < 0`, the bound holds iff there is none
   (intermediate value theorem); any root, including a tangential touch, is a violation.

Float prefilter (``float_prefilter=True``, and always in :func:`avp_opt.thrust_bounds.check_thrust`)
-------------------------------------------------------------------------------------------------------
Before step 1, :mod:`avp_opt.bounds_float` may compute the Bernstein coefficients of :math:`F`
in binary64 together with a rigorous a-priori bound :math:`e_i` of their rounding error (its
module docstring holds the error analysis) and, if :math:`\max_i (\hat\beta_i + e_i) < 0`
(possibly after up to three float de Casteljau halvings with their own error bound), report
the bound proved with method ``"bernstein-float"``. Since then the exact :math:`\beta_i` are
all negative, this is step 2's conclusion reached without exact arithmetic; the prefilter never
refutes, and everything it does not prove goes through steps 1-4 unchanged.

Implementation note
-------------------
The polynomial work is done by :class:`avp_opt.exact_poly.QPoly` (python-flint when installed,
pure Python otherwise, identical results); its Sturm chain is the primitive integer one (module
notes of :mod:`avp_opt.exact_poly.python_kernel`), whose signs are those of the rational chain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from .bounds_float import as_exact_float, as_exact_floats, poly_float_proof
from .exact_poly import QPoly, as_fraction, interval, to_float

__all__ = [
    "FLOAT_METHOD",
    "BoundCheck",
    "bernstein_coefficients",
    "check_lower_bound",
    "check_upper_bound",
    "count_distinct_roots",
    "poly_eval_exact",
    "sturm_sequence",
    "to_fractions",
    "to_qpoly",
]

Real: TypeAlias = "int | float | Fraction | np.integer[Any] | np.floating[Any]"
"""A real scalar accepted by this module (converted exactly to a :class:`Fraction`)."""

CoeffsLike: TypeAlias = "Sequence[Real] | npt.NDArray[Any] | QPoly"
"""A polynomial: its ascending coefficients as a 1-D sequence or numpy array of real scalars,
or a :class:`~avp_opt.exact_poly.QPoly`."""

FLOAT_METHOD = "bernstein-float"
"""``BoundCheck.method`` of a bound proved by the float prefilter (:mod:`avp_opt.bounds_float`)."""


# --------------------------------------------------------------------------------------------
# exact conversion and validation
# --------------------------------------------------------------------------------------------


def to_fractions(coeffs: CoeffsLike) -> list[Fraction]:
    r"""Convert polynomial coefficients exactly to :class:`~fractions.Fraction`.

    A binary float :math:`x = m \cdot 2^e` is converted to the rational :math:`m \cdot 2^e`
    exactly (e.g. ``0.1`` becomes ``3602879701896397/36028797018963968``, not ``1/10``).
    Trailing exact zeros (highest-degree coefficients equal to 0) are stripped, but at least one
    coefficient is kept, so the zero polynomial is returned as ``[Fraction(0)]``.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients: ``coeffs[k]`` multiplies :math:`t^k`.

    Returns
    -------
    list of Fraction
        Exact coefficients :math:`a_0, \dots, a_n` with :math:`a_n \ne 0` unless :math:`n = 0`.

    Raises
    ------
    ValueError
        If ``coeffs`` is empty, not one-dimensional, or contains NaN or an infinity.
    TypeError
        If an entry is not a real number.
    """
    if isinstance(coeffs, QPoly):
        return list(coeffs.coeffs)
    if isinstance(coeffs, (str, bytes)):
        raise TypeError("coefficients must be a 1-D sequence of real numbers, not a string")
    if isinstance(coeffs, np.ndarray):
        if coeffs.ndim != 1:
            raise ValueError(f"coefficients must be one-dimensional, got shape {coeffs.shape}")
        items: list[Any] = list(coeffs)
    else:
        try:
            items = list(coeffs)
        except TypeError:
            raise ValueError(
                f"coefficients must be a 1-D sequence of real numbers, got {type(coeffs)!r}"
            ) from None
    if not items:
        raise ValueError("coefficients must not be empty")
    out = [as_fraction(c, f"coefficient {k}") for k, c in enumerate(items)]
    while len(out) > 1 and out[-1] == 0:
        out.pop()
    return out


def poly_eval_exact(coeffs: CoeffsLike, t: Real) -> Fraction:
    r"""Exact value :math:`p(t) = \sum_k a_k t^k` by Horner's rule in rational arithmetic.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients.
    t : int, float or Fraction
        Evaluation point (finite).

    Returns
    -------
    Fraction
        :math:`p(t)`, exactly: :math:`(\cdots((a_n t + a_{n-1}) t + a_{n-2}) \cdots) t + a_0`.
    """
    return to_qpoly(coeffs)(as_fraction(t, "t"))


def to_qpoly(coeffs: CoeffsLike) -> QPoly:
    """The polynomial ``coeffs`` as a :class:`~avp_opt.exact_poly.QPoly` (a QPoly is returned
    as it is; anything else is validated and converted exactly by :func:`to_fractions`)."""
    if isinstance(coeffs, QPoly):
        return coeffs
    return QPoly(to_fractions(coeffs))


# --------------------------------------------------------------------------------------------
# public exact primitives
# --------------------------------------------------------------------------------------------


def sturm_sequence(coeffs: CoeffsLike, *, primitive: bool = False) -> list[list[Fraction]]:
    r"""Exact Sturm sequence of :math:`p` (paper eq. "sturm_seq").

    .. math::

        S_0 = p, \qquad S_1 = p', \qquad S_{i+1} = -\operatorname{rem}(S_{i-1}, S_i),

    continued until the remainder is the zero polynomial; the last element :math:`S_m` is
    (a constant multiple of) :math:`\gcd(p, p')`, a nonzero constant iff :math:`p` has no
    multiple root. For a nonzero constant :math:`p` the sequence is ``[p]``.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients of :math:`p`.
    primitive : bool, default False
        If True, every element is replaced by a *positive* multiple of itself with coprime
        integer coefficients (computed with pseudo-remainders, see the module notes). Signs at
        every point, and therefore all sign-variation counts, are the same as for the default
        rational sequence; coefficients stay much smaller.

    Returns
    -------
    list of list of Fraction
        Ascending coefficient lists :math:`S_0, \dots, S_m`.

    Raises
    ------
    ValueError
        If :math:`p` is the zero polynomial (its Sturm sequence is undefined) or the
        coefficients are invalid (see :func:`to_fractions`).
    """
    p = to_qpoly(coeffs)
    if primitive:
        return [list(s.coeffs) for s in p.sturm_chain()]
    if p.is_zero():
        raise ValueError("the Sturm sequence of the zero polynomial is undefined")
    seq = [p]
    dp = p.derivative()
    if dp.is_zero():
        return [list(p.coeffs)]
    seq.append(dp)
    while True:
        r = seq[-2] % seq[-1]
        if r.is_zero():
            return [list(s.coeffs) for s in seq]
        seq.append(-r)


def count_distinct_roots(coeffs: CoeffsLike, lo: Real, hi: Real) -> int:
    r"""Exact number of **distinct** real roots of :math:`p` in the half-open interval
    :math:`(lo, hi]`.

    Sturm's theorem: with :math:`V(x)` the number of sign changes (zeros skipped) of the Sturm
    sequence evaluated at :math:`x`,

    .. math::

        \#\{\, r \in (lo, hi] : p(r) = 0 \,\} = V(lo) - V(hi).

    The count is correct for polynomials with multiple roots and for roots exactly at ``lo``
    or ``hi``: when :math:`g = \gcd(p, p')` is not constant the sequence is divided by
    :math:`g`, giving the Sturm sequence of the square-free part :math:`p/g` (same distinct
    roots, all simple). For a square-free sequence, :math:`S_0(r) = 0` implies
    :math:`V(r) = V(r^+) = V(r^-) - 1` (the pair :math:`S_0, S_1` loses its sign change when
    crossing :math:`r` and vanishing inner elements never change the count), so

    * a root **at lo is not counted** (:math:`V(lo) = V(lo^+)`),
    * a root **at hi is counted once** (:math:`V(hi) = V(hi^+)`), whatever its multiplicity.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients of :math:`p`.
    lo, hi : int, float or Fraction
        Interval end points, finite, ``lo < hi``; used exactly.

    Returns
    -------
    int
        Number of distinct real roots in :math:`(lo, hi]`; ``0`` for a nonzero constant.

    Raises
    ------
    ValueError
        If :math:`p \equiv 0` (infinitely many roots), ``lo >= hi``, or the input contains
        NaN / infinities / no coefficients.
    """
    p = to_qpoly(coeffs)
    return p.count_roots(*interval(lo, hi))


def bernstein_coefficients(coeffs: CoeffsLike, lo: Real, hi: Real) -> list[Fraction]:
    r"""Exact Bernstein coefficients of :math:`p` (degree :math:`n`) on :math:`[lo, hi]`.

    Substituting :math:`t = lo + (hi - lo)s` gives :math:`p(t) = \sum_k a_k s^k`, and on
    :math:`[0, 1]`

    .. math::

        \sum_k a_k s^k = \sum_{i=0}^{n} \beta_i \binom{n}{i} s^i (1-s)^{n-i},
        \qquad \beta_i = \sum_{k=0}^{i} \frac{\binom{i}{k}}{\binom{n}{k}} a_k .

    Convex-hull property: :math:`\min_i \beta_i \le p(t) \le \max_i \beta_i` on
    :math:`[lo, hi]`, with :math:`\beta_0 = p(lo)` and :math:`\beta_n = p(hi)`.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients (trailing zeros are stripped first, so :math:`n` is the true
        degree; the zero polynomial gives ``[0]``).
    lo, hi : int, float or Fraction
        Interval, finite, ``lo < hi``.

    Returns
    -------
    list of Fraction
        :math:`\beta_0, \dots, \beta_n`.
    """
    a = to_qpoly(coeffs)
    return a.bernstein(*interval(lo, hi))


# --------------------------------------------------------------------------------------------
# bound checks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BoundCheck:
    """Result of :func:`check_upper_bound` / :func:`check_lower_bound`.

    Attributes
    ----------
    satisfied : bool
        True iff the strict bound holds at every point of the closed interval, proved exactly.
        A tangential touch or equality at an end point gives False.
    method : str
        Which step decided: ``"endpoint"`` (exact value at ``lo`` or ``hi`` violates),
        ``"bernstein"`` (exact Bernstein coefficients prove the bound), ``"sample"`` (exact
        value at the worst float sample point violates), ``"sturm"`` (exact root count) or
        ``"bernstein-float"`` (float Bernstein coefficients with a rigorous rounding-error
        bound prove the bound, :mod:`avp_opt.bounds_float`; only with ``float_prefilter``).
    max_value : float
        Largest value of :math:`H` found on the float sample grid (end points included); for
        :func:`check_lower_bound` the *smallest* value. For messages only, never decides.
    t_at_max : float
        Where ``max_value`` was sampled.
    roots_in_interval : int
        Distinct roots of :math:`H - b` in :math:`(lo, hi]` if the Sturm step ran, else -1.
    """

    satisfied: bool
    method: str
    max_value: float
    t_at_max: float
    roots_in_interval: int = -1


def _sample_report(hf: npt.NDArray[Any], lo: float, hi: float, samples: int) -> tuple[float, float]:
    """Largest float sample of ``H`` on ``linspace(lo, hi, samples)`` and where (never decides)."""
    ts = np.linspace(lo, hi, samples)
    with np.errstate(all="ignore"):
        vals = np.polynomial.polynomial.polyval(ts, hf)
    if np.all(np.isnan(vals)):
        return math.nan, math.nan
    idx = int(np.nanargmax(vals))
    return float(vals[idx]), float(ts[idx])


def _float_proof(
    coeffs: CoeffsLike, bound: Real, lo: Real, hi: Real, samples: int, sign: float
) -> BoundCheck | None:
    """``"bernstein-float"`` result if the float prefilter proves the bound, else None.

    Only float input is accepted (every coefficient, the bound and the interval exactly binary64
    values, ``samples`` a valid integer); anything else, and anything not proved, returns None
    so that the exact path decides (and raises on bad input)."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        return None
    hf = as_exact_floats(coeffs)
    bf, lof, hif = as_exact_float(bound), as_exact_float(lo), as_exact_float(hi)
    if hf is None or bf is None or lof is None or hif is None:
        return None
    if not poly_float_proof(hf, bf, lof, hif, sign):
        return None
    if sign > 0:
        max_value, t_at_max = _sample_report(hf, lof, hif, int(samples))
    else:
        max_value, t_at_max = _sample_report(-hf, lof, hif, int(samples))
        max_value = -max_value
    return BoundCheck(True, FLOAT_METHOD, max_value, t_at_max, -1)


def _check_upper(h: QPoly, b: Fraction, lo: Fraction, hi: Fraction, samples: int) -> BoundCheck:
    # float report (never decides)
    max_value, t_at_max = _sample_report(h.to_floats(), to_float(lo), to_float(hi), samples)

    def result(ok: bool, method: str, roots: int = -1) -> BoundCheck:
        return BoundCheck(ok, method, max_value, t_at_max, roots)

    f = h - b
    if f.is_zero():  # H == b everywhere
        return result(False, "endpoint")

    # (1)+(2): beta_0 = F(lo), beta_n = F(hi), max beta < 0 proves F < 0
    beta = f.bernstein_signs(lo, hi)
    if beta[0] >= 0 or beta[-1] >= 0:
        return result(False, "endpoint")
    if max(beta) < 0:
        return result(True, "bernstein")
    if f.degree == 0:  # pragma: no cover - a negative constant is decided by the Bernstein step
        return result(True, "bernstein")

    # (3) quick exact rejection at the worst float sample (clamped into [lo, hi])
    if math.isfinite(t_at_max) and max_value >= to_float(b):
        t = min(max(Fraction(t_at_max), lo), hi)
        if f.sign_at(t) >= 0:
            return result(False, "sample")

    # (4) exact Sturm count; F(lo) < 0, so F < 0 on [lo, hi] iff F has no root in (lo, hi]
    roots = f.count_roots(lo, hi)
    return result(roots == 0, "sturm", roots)


def _check_args(
    coeffs: CoeffsLike, bound: Real, lo: Real, hi: Real, samples: int
) -> tuple[QPoly, Fraction, Fraction, Fraction]:
    h = to_qpoly(coeffs)
    b = as_fraction(bound, "bound")
    lo_q, hi_q = interval(lo, hi)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    return h, b, lo_q, hi_q


def check_upper_bound(
    coeffs: CoeffsLike,
    bound: Real,
    lo: Real,
    hi: Real,
    samples: int = 64,
    *,
    float_prefilter: bool = False,
) -> BoundCheck:
    r"""Prove (or refute) :math:`H(t) < b` for every :math:`t \in [lo, hi]`, exactly.

    Algorithm 1 (GBC) of the paper made exact, with :math:`F = H - b` in rational arithmetic:

    1. ``"endpoint"``: :math:`F(lo) \ge 0` or :math:`F(hi) \ge 0` :math:`\Rightarrow` violated.
    2. ``"bernstein"``: :math:`\max_i \beta_i < 0` for the Bernstein coefficients of :math:`F`
       on :math:`[lo, hi]` :math:`\Rightarrow` satisfied (convex hull; sufficient only).
    3. ``"sample"``: the worst float sample reaches :math:`b` and the exact :math:`F` at that
       point (clamped into the interval) is :math:`\ge 0` :math:`\Rightarrow` violated.
    4. ``"sturm"``: :math:`F(lo) < 0` is known, so by the intermediate value theorem
       :math:`F < 0` on :math:`[lo, hi]` iff :math:`F` has no root in :math:`(lo, hi]`; the
       distinct roots are counted exactly (:func:`count_distinct_roots`). Any root -- also an
       even-multiplicity root where :math:`H` only touches :math:`b` -- means *not satisfied*.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients of :math:`H`, used at their exact rational values.
    bound : int, float or Fraction
        The bound :math:`b` (strict: :math:`H = b` anywhere is a violation).
    lo, hi : int, float or Fraction
        Closed interval, ``lo < hi``.
    samples : int, default 64
        Number of equally spaced float sample points, end points included, used for
        ``max_value`` / ``t_at_max`` (messages) and to pick the point of step 3.
    float_prefilter : bool, default False
        First try the float proof of :mod:`avp_opt.bounds_float` (method
        ``"bernstein-float"``, much cheaper) when every coefficient, the bound and the interval
        are exactly binary64 values. It can only prove the bound; whatever it does not prove
        is decided by steps 1-4 as without it, so the decision is the same either way.

    Returns
    -------
    BoundCheck
        ``satisfied`` is exact; ``max_value`` / ``t_at_max`` are the largest sampled
        :math:`H` and its location (floats).

    Raises
    ------
    ValueError
        For NaN / infinite / missing coefficients, a non-finite bound, ``lo >= hi`` or
        ``samples < 2``.
    """
    if float_prefilter:
        fast = _float_proof(coeffs, bound, lo, hi, samples, 1.0)
        if fast is not None:
            return fast
    h, b, lo_q, hi_q = _check_args(coeffs, bound, lo, hi, samples)
    return _check_upper(h, b, lo_q, hi_q, int(samples))


def check_lower_bound(
    coeffs: CoeffsLike,
    bound: Real,
    lo: Real,
    hi: Real,
    samples: int = 64,
    *,
    float_prefilter: bool = False,
) -> BoundCheck:
    r"""Prove (or refute) :math:`H(t) > b` for every :math:`t \in [lo, hi]`, exactly.

    Implemented as :func:`check_upper_bound` on :math:`-H < -b`; same strictness (a touch
    :math:`\min H = b` is a violation), same methods. Here ``max_value`` and ``t_at_max``
    report the **smallest** sampled value of :math:`H` and where it occurs, and
    ``roots_in_interval`` counts the distinct roots of :math:`H - b` in :math:`(lo, hi]`.

    Parameters
    ----------
    coeffs : sequence or 1-D numpy array of int, float or Fraction
        Ascending coefficients of :math:`H`.
    bound : int, float or Fraction
        The lower bound :math:`b`.
    lo, hi : int, float or Fraction
        Closed interval, ``lo < hi``.
    samples : int, default 64
        Number of float sample points (end points included).
    float_prefilter : bool, default False
        First try the float proof (see :func:`check_upper_bound`).

    Returns
    -------
    BoundCheck
    """
    if float_prefilter:
        fast = _float_proof(coeffs, bound, lo, hi, samples, -1.0)
        if fast is not None:
            return fast
    h, b, lo_q, hi_q = _check_args(coeffs, bound, lo, hi, samples)
    r = _check_upper(-h, -b, lo_q, hi_q, int(samples))
    return BoundCheck(r.satisfied, r.method, -r.max_value, r.t_at_max, r.roots_in_interval)
