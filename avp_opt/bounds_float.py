r"""Float prefilter of the global bound check (GBC, Algorithm 1 of Mao et al., "Active Visual
Perching", eq. "global constraint") with a rigorous a-priori rounding-error bound.

The exact check of :mod:`avp_opt.bounds` proves :math:`H(t) < b` on :math:`[t_0, t_1]` in
rational arithmetic; for the planner's thrust polynomial (degree 14) that is the dominant cost
of the check, mostly to *form* the exact coefficients. In the common case the bound holds with a
visible margin and the convex-hull property of the Bernstein coefficients proves it. This module
computes those coefficients in IEEE-754 binary64 (numpy, vectorised over segments) together with
a rigorous upper bound of their rounding error, so that

.. math:: \max_i \left( \hat\beta_i + e_i \right) < 0 \;\Rightarrow\; \max_i \beta_i < 0
          \;\Rightarrow\; F < 0 \text{ on the interval}

where :math:`\beta_i` are the *exact* Bernstein coefficients of :math:`F = H - b` (or
:math:`b - H` for a lower bound) of the *exact* polynomial that the exact path would check (the
one whose data are exactly the given floats), :math:`\hat\beta_i` their computed values and
:math:`e_i \ge |\hat\beta_i - \beta_i|`. The prefilter only ever says "proved" (method
``"bernstein-float"``); it never refutes. Everything it cannot prove -- and every input it does
not accept -- goes to the unchanged exact path, so a violated bound is never reported satisfied
and every other decision is the exact one.

Error analysis (the proof)
--------------------------
*Model.* Binary64 round-to-nearest: :math:`\mathrm{fl}(x \circ y) = (x \circ y)(1 + \delta) +
\eta`, :math:`|\delta| \le u = 2^{-53}`, :math:`\circ \in \{+, -, \times\}`, where
:math:`\eta = 0` unless a product underflows (then :math:`|\eta| \le 2^{-1075}`); an addition
or subtraction never has an underflow error (a tiny exact sum is representable), multiplying by
0, 1 or (upwards) by a power of two is exact, and a result that overflows becomes
:math:`\pm\infty` and stays non-finite (``inf - inf`` and ``0 * inf`` are NaN), which the final
finiteness test catches.

*Terms.* Every quantity computed here is a sum of signed products of *data* (the given floats,
small exact integers, and rounded constants such as :math:`\binom{i}{k}/\binom{n}{k}`,
:math:`T^k`, :math:`m g`, :math:`\tau^2`). Distributing each rounding factor over the terms it
acts on, the computed value is :math:`\hat x = \sum_j x_j \prod_{l \le K_j} (1+\delta_{jl})^{\pm
1}` (plus the :math:`\eta` terms, below) where :math:`x_j` are the exact terms and :math:`K_j`
counts the operations on the path of term :math:`j`: a rounded constant :math:`\hat c =
c(1+\delta)` contributes one factor, a product of two computed quantities adds their counts
plus one, every addition a term passes through adds one -- at most "number of summands minus
one" for a sum, whatever the summation order, FMA, pairwise or blocked (BLAS) summation. By
Higham's Lemma 3.1, :math:`\prod^{K} (1+\delta)^{\pm 1} = 1 + \theta_K`, :math:`|\theta_K| \le
\gamma_K = K u / (1 - K u)`, so with :math:`K \ge \max_j K_j`

.. math:: |\hat x - x| \le \gamma_K \textstyle\sum_j |x_j| =: \gamma_K S .

*Absolute values.* :math:`S` is the same expression evaluated on the absolute values of the
data with every subtraction turned into an addition; its computed value :math:`\hat S` has
terms :math:`|x_j|(1 + \theta_{K})` so :math:`\hat S \ge (1-\gamma_K) S`. Hence :math:`|\hat x -
x| \le \gamma_K \hat S / (1 - \gamma_K) \le 2 K u \hat S` for :math:`K u \le 1/4`. We use
:math:`\mathrm{fl}(C \hat S)` with :math:`C = 4 K_\mathrm{eff} u` and :math:`K_\mathrm{eff} =
2K` (twice the counted depth): :math:`\mathrm{fl}(C \hat S) \ge (1-u) C \hat S \ge 2 K u \hat S`
with a factor of about 4 to spare on top of the factor 2 in the count.

*Underflow.* The guards below keep every product *before* the Bernstein transform normal. The
products of the transform itself, :math:`M_{ik} \hat P_k` (and :math:`w^j` times a sum in the
generic path) may underflow if a coefficient cancelled to a tiny value; each such
:math:`|\eta| \le 2^{-1075}` is then multiplied by factors at most 1 and summed: at most
:math:`4(n+1) 2^{-1075} (1 + \gamma) < 2^{-1066}` per coefficient, signed and absolute
computation together (:math:`n \le 40`), times :math:`2^{nD}` after :math:`D` subdivisions. The
error bound therefore adds :math:`\eta_0 2^{nD}` with :math:`\eta_0 = 2^{-900}` (a factor
:math:`2^{166}` to spare; it also absorbs the rounding of ``C * S`` and of the sum below when
they are tiny). So :math:`e_i = \mathrm{fl}(\mathrm{fl}(C \hat S_i) + \eta_0 2^{nD}) \ge |\hat
\beta_i - \beta_i|`, and ``fl(beta_hat + e) < 0`` implies ``beta_hat + e < 0`` (rounding is
monotone and 0 is a float), hence :math:`\beta_i < 0`.

*Counts.* :func:`bernstein_negative` on s-coefficients :math:`P` with count :math:`K_P`: the
transform :math:`\beta_i = \sum_{k \le i} M_{ik} P_k`, :math:`M_{ik} =
\binom{i}{k}/\binom{n}{k}` rounded (1), product (1), :math:`n` additions; subtracting the bound
(1) whose own square is rounded (1): :math:`K_F = K_P + n + 4`. For the thrust
(:func:`thrust_float_proof`), with the acceleration coefficients :math:`A_k = c_{k+2} \cdot
((k+2)(k+1)\, m\, T^k)` (``T^k`` by repeated products: :math:`k-1`; times :math:`(k+2)(k+1) m`:
2; times :math:`c`: 1) and :math:`A_0 \mathrel{+}= m g` (2): :math:`K_A = N + 4` for trajectory
degree :math:`N`; the products :math:`A_k A_l` (:math:`2 K_A + 1`) are summed over the three
axes and the anti-diagonals :math:`k + l = j` in one product with a 0/1 matrix of inner
dimension :math:`3 (N-1)^2`: :math:`K_P = 2 K_A + 1 + 3 (N-1)^2` (219 for :math:`N = 9`, so
:math:`C \approx 2 \cdot 10^{-13}`). For a monomial polynomial on :math:`[lo, hi]`
(:func:`poly_float_proof`), :math:`P_j = w^j \sum_{k \ge j} \binom{k}{j} lo^{k-j} h_k` with
:math:`w = \mathrm{fl}(hi - lo)` counted as rounded in each power: :math:`K_P = 4n + 4`.

*Subdivision.* If the hull on the whole interval is not tight enough, up to
:data:`MAX_DEPTH` de Casteljau halvings are done *without* the halving: :math:`b_i \leftarrow
b_i + b_{i+1}` (additions only) and a rescaling of every coefficient by an exact power of two
:math:`\ge 1` so that each level multiplies all coefficients by :math:`2^n` (signs unchanged).
Every coefficient at depth :math:`D` is :math:`2^{nD}` times a convex combination of the
:math:`\beta_i`; each term passed :math:`D n` more additions, and its absolute sum is at most
:math:`2^{nD} \max_i S_i`. So the depth-:math:`D` error bound is :math:`\mathrm{fl}(C_D
2^{nD} \max_i \hat S_i) + \eta_0 2^{nD}` with :math:`C_D` for :math:`K = K_F + D n`. A row is
proved iff every piece is, at some depth.

*Guards* (any failure: no float proof, exact path). The degree at most :data:`MAX_DEGREE`
(binomials exact, :math:`2^{nD} \le 2^{120}`); the scalars :math:`m`, :math:`g`, :math:`\tau`,
:math:`lo`, :math:`hi`, :math:`w` and the sums :math:`\sum_k \binom{k}{j} lo^{k-j} h_k` in
:math:`[10^{-150}, 10^{150}]` when nonzero, :math:`m g` in :math:`[10^{-140}, 10^{140}]`;
every nonzero factor of a product of two data-dependent quantities before the transform (the
:math:`A_k` -- also after adding :math:`m g` --, :math:`(k+2)(k+1) m T^k`, :math:`h_k`,
:math:`\binom{k}{j} lo^{k-j}`, :math:`w^j`) in :math:`[10^{-140}, 10^{140}]`, so those
products lie in :math:`[10^{-280}, 10^{280}]`, far from subnormals (a repeated power lies
between 1 and its last value, so the intermediate powers are normal too); every Bernstein
coefficient, subdivided coefficient and error bound finite (no overflow anywhere).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "ETA",
    "MAX_DEGREE",
    "MAX_DEPTH",
    "ThrustFloatProof",
    "U",
    "as_exact_float",
    "as_exact_floats",
    "bernstein_enclosure",
    "bernstein_negative",
    "poly_float_proof",
    "poly_s_coefficients",
    "thrust_float_proof",
    "thrust_s_coefficients",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

U = 2.0**-53
"""Unit roundoff of binary64 round-to-nearest."""

ETA = 2.0**-900
"""Absolute slack :math:`\\eta_0` for underflow in the Bernstein transform (module notes)."""

MAX_DEGREE = 40
"""Largest polynomial degree handled in float (larger: exact path)."""

MAX_DEPTH = 3
"""Largest number of float de Casteljau halvings (up to 2**3 = 8 pieces)."""

_TINY_FACTOR, _HUGE_FACTOR = 1e-140, 1e140
_TINY_SCALAR, _HUGE_SCALAR = 1e-150, 1e150


def _in_range(x: npt.NDArray[Any], tiny: float = _TINY_FACTOR, huge: float = _HUGE_FACTOR) -> bool:
    """All entries finite, and every nonzero magnitude in ``[tiny, huge]``."""
    a = np.abs(x)
    if a.size == 0:
        return True
    if not a.max() <= huge:  # also False for NaN
        return False
    return bool(np.where(a > 0.0, a, huge).min() >= tiny)


def _scalar_ok(x: float, tiny: float = _TINY_SCALAR, huge: float = _HUGE_SCALAR) -> bool:
    """``x`` is 0 or its magnitude lies in ``[tiny, huge]`` (False for NaN / inf)."""
    a = abs(x)
    return a == 0.0 or tiny <= a <= huge


def _error_factor(k: int) -> float:
    """``C = 4 K_eff u`` with ``K_eff = 2k``, exact in binary64; ``fl(C S) >= 2 k u S``."""
    return 8.0 * k * U


@functools.cache
def _bernstein_matrix_t(n: int) -> FloatArray:
    """Transpose of ``M[i, k] = C(i, k) / C(n, k)`` (``k <= i``, else 0), correctly rounded."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            m[i, k] = float(Fraction(math.comb(i, k), math.comb(n, k)))
    mt = np.ascontiguousarray(m.T)
    mt.setflags(write=False)
    return mt


@functools.cache
def _split_scales(n: int) -> tuple[FloatArray, FloatArray]:
    """Exact powers of two that bring both de Casteljau halves to the common scale ``2**n``."""
    left = np.array([2.0 ** (n - r) for r in range(n + 1)])
    right = left[::-1].copy()
    left.setflags(write=False)
    right.setflags(write=False)
    return left, right


def _split(b: FloatArray) -> FloatArray:
    r"""Both halves of every row of Bernstein coefficients, each times ``2**n``.

    Unnormalised de Casteljau at ``s = 1/2`` (``row <- row[:-1] + row[1:]``, additions only):
    left coefficient ``r`` is ``2**r`` times the true one, right coefficient ``n - r`` too; the
    exact power-of-two rescaling makes every coefficient ``2**n`` times the true one. Returns
    shape ``(2 R, n + 1)``: rows ``0..R-1`` the left halves, ``R..2R-1`` the right halves.
    """
    n = b.shape[1] - 1
    left = np.empty_like(b)
    right = np.empty_like(b)
    left[:, 0] = b[:, 0]
    right[:, n] = b[:, n]
    row = b
    for r in range(1, n + 1):
        row = row[:, :-1] + row[:, 1:]
        left[:, r] = row[:, 0]
        right[:, n - r] = row[:, -1]
    sl, sr = _split_scales(n)
    return np.concatenate((left * sl, right * sr))


def _subdivision_proof(f: FloatArray, s_max: FloatArray, k_f: int, depth: int) -> BoolArray:
    r"""Prove every row of float Bernstein coefficients ``f`` negative by up to ``depth`` float
    de Casteljau halvings (module notes, "Subdivision").

    ``s_max[r]`` is the largest computed absolute-value sum :math:`\hat S_i` of row ``r`` and
    ``k_f`` the operation count of the coefficients; a piece at depth ``D`` is proved if all its
    coefficients plus ``fl(C(k_f + D n) 2^(n D) s_max) + ETA 2^(n D)`` are negative. Call with
    floating-point errors ignored (overflow is caught by the finiteness test).
    """
    rows, n1 = f.shape
    n = n1 - 1
    alive = np.ones(rows, dtype=bool)  # no piece of the row failed for good
    pieces = f
    owner = np.arange(rows)
    for level in range(1, depth + 1):
        pieces = _split(pieces)
        owner = np.concatenate((owner, owner))
        scale = 2.0 ** (n * level)
        e = _error_factor(k_f + level * n) * (scale * s_max[owner]) + ETA * scale
        g = pieces + e[:, None]
        good = np.isfinite(g).all(axis=1)
        alive[owner[~good]] = False
        open_mask = good & ~(g.max(axis=1) < 0.0) & alive[owner]
        pieces = pieces[open_mask]
        owner = owner[open_mask]
        if owner.size == 0:
            return alive
    alive[owner] = False  # pieces still open after the last level
    return alive


def _negative_rows(f: FloatArray, s_abs: FloatArray, k_f: int, depth: int) -> BoolArray:
    """Rows of float Bernstein coefficients ``f`` (error count ``k_f``, absolute-value sums
    ``s_abs``) proved negative, on the whole interval or after subdivision."""
    n = f.shape[1] - 1
    g = f + (_error_factor(k_f) * s_abs + ETA)
    fin = np.isfinite(g).all(axis=1)
    proved = fin & (g.max(axis=1) < 0.0)
    if depth > 0 and n > 0 and not proved.all():
        todo = np.flatnonzero(fin & ~proved)
        if todo.size:
            proved[todo] = _subdivision_proof(f[todo], s_abs[todo].max(axis=1), k_f, depth)
    return proved


def _transform(
    p: FloatArray, p_abs: FloatArray, bound: FloatArray, sign: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Float Bernstein coefficients of ``sign (P - b)`` and their absolute-value sums."""
    m_t = _bernstein_matrix_t(p.shape[1] - 1)
    beta = p @ m_t
    s_abs = p_abs @ m_t + np.abs(bound)[:, None]
    f = sign[:, None] * (beta - bound[:, None])  # fl(s (x - b)) = s fl(x - b): exact sign
    return f, s_abs


def bernstein_enclosure(
    p: FloatArray, p_abs: FloatArray, k_p: int, bound: FloatArray, sign: FloatArray
) -> tuple[FloatArray, FloatArray]:
    r"""Float Bernstein coefficients of :math:`\sigma_r (P_r - b_r)` on :math:`[0, 1]` and a
    rigorous bound of their error (module notes), per row.

    Parameters are those of :func:`bernstein_negative`.

    Returns
    -------
    f, err : (R, n+1) float arrays
        :math:`\hat\beta_{ri}` and :math:`e_{ri} \ge |\hat\beta_{ri} - \beta_{ri}|`, where
        :math:`\beta_{ri}` are the exact Bernstein coefficients (units of :math:`P`); valid
        where both are finite and ``p`` was formed under the guards of the module notes.
    """
    n = p.shape[1] - 1
    with np.errstate(all="ignore"):
        f, s_abs = _transform(p, p_abs, bound, sign)
        return f, _error_factor(k_p + n + 4) * s_abs + ETA


def bernstein_negative(
    p: FloatArray,
    p_abs: FloatArray,
    k_p: int,
    bound: FloatArray,
    sign: FloatArray,
    *,
    depth: int = MAX_DEPTH,
) -> BoolArray:
    r"""Prove, per row ``r``, :math:`\sigma_r (P_r(s) - b_r) < 0` for all :math:`s \in [0, 1]`.

    Parameters
    ----------
    p : (R, n+1) float array
        Computed ascending s-coefficients of :math:`P_r` (units of :math:`H`, e.g. N^2); every
        product that formed them must be normal (module notes, "Guards").
    p_abs : (R, n+1) float array
        The same computation on absolute values (:math:`\hat S` of the module notes).
    k_p : int
        Bound on the operation count of every term of ``p`` (module notes, "Counts").
    bound : (R,) float array
        :math:`b_r`, same units as :math:`P`; a rounded value counts one rounding.
    sign : (R,) float array of +1.0 / -1.0
        +1: upper bound (:math:`P < b`), -1: lower bound (:math:`P > b`).
    depth : int
        Largest number of float de Casteljau halvings (0: the hull on the whole interval only;
        at most :data:`MAX_DEPTH`).

    Returns
    -------
    (R,) bool array
        True where the inequality is *proved* on the closed interval; False means "not
        proved" (undecided), never "violated".
    """
    rows, n1 = p.shape
    n = n1 - 1
    if n > MAX_DEGREE or rows == 0 or p_abs.shape != p.shape:
        return np.zeros(rows, dtype=bool)
    with np.errstate(all="ignore"):
        f, s_abs = _transform(p, p_abs, bound, sign)
        return _negative_rows(f, s_abs, k_p + n + 4, max(0, min(depth, MAX_DEPTH)))


# --------------------------------------------------------------------------------------------
# a monomial polynomial on [lo, hi]
# --------------------------------------------------------------------------------------------


@functools.cache
def _shift_tables(n: int) -> tuple[FloatArray, npt.NDArray[np.intp]]:
    """``C(k, j)`` for ``k >= j`` (else 0) as floats, and the exponent table ``max(k - j, 0)``."""
    binom = np.zeros((n + 1, n + 1))
    expo = np.zeros((n + 1, n + 1), dtype=np.intp)
    for j in range(n + 1):
        for k in range(j, n + 1):
            binom[j, k] = float(math.comb(k, j))
            expo[j, k] = k - j
    binom.setflags(write=False)
    expo.setflags(write=False)
    return binom, expo


def as_exact_float(x: object) -> float | None:
    """``float(x)`` if that is exactly the value of the real scalar ``x``, else None
    (Fraction, int beyond 2**53, longdouble, non-numbers)."""
    if isinstance(x, (bool, np.bool_)):
        return float(x)
    if isinstance(x, (float, np.floating)):
        if isinstance(x, np.floating) and x.dtype.itemsize > 8:
            return None  # longdouble: float() would round
        return float(x)
    if isinstance(x, (int, np.integer)):
        v = int(x)
        return float(v) if abs(v) <= 2**53 else None
    return None


def as_exact_floats(coeffs: Any) -> FloatArray | None:
    """The coefficients as a 1-D float64 array if every one is exactly a binary64 value, else
    None (Fractions, huge integers, longdouble, strings, not 1-D, empty: the exact path
    decides and validates)."""
    if isinstance(coeffs, np.ndarray):
        if coeffs.ndim != 1 or coeffs.size == 0:
            return None
        if coeffs.dtype.kind == "f" and coeffs.dtype.itemsize <= 8:
            return np.asarray(coeffs, dtype=np.float64)
        if coeffs.dtype.kind in "iub":
            arr = coeffs.astype(np.float64)
            return arr if bool(np.all(np.abs(arr) <= 2.0**53)) else None
        return None
    if isinstance(coeffs, (list, tuple)) and coeffs:
        vals = [as_exact_float(c) for c in coeffs]
        if any(v is None for v in vals):
            return None
        return np.array(vals, dtype=np.float64)
    return None


def poly_s_coefficients(
    coeffs: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, FloatArray, int] | None:
    r"""Float s-coefficients of :math:`P(s) = H(lo + w s)`, :math:`w = \mathrm{fl}(hi - lo)`.

    Parameters
    ----------
    coeffs : (n+1,) float array
        Ascending coefficients of :math:`H` in :math:`t`.
    lo, hi : float
        The interval (units of :math:`t`).

    Returns
    -------
    (p, p_abs, k_p) or None
        ``p`` (n+1,) computed :math:`P_j = w^j \sum_{k \ge j} \binom{k}{j} lo^{k-j} h_k`, ``p_abs``
        the same on absolute values, ``k_p`` the operation count (module notes); None if the
        input is outside the guards (then no float proof).
    """
    n = coeffs.size - 1
    if n < 0 or n > MAX_DEGREE or not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        return None
    w = hi - lo
    if not (_scalar_ok(lo) and _scalar_ok(hi) and _scalar_ok(w)) or not _in_range(coeffs):
        return None
    binom, expo = _shift_tables(n)
    with np.errstate(all="ignore"):
        lopow = np.cumprod(np.concatenate(([1.0], np.full(n, lo))))
        wpow = np.cumprod(np.concatenate(([1.0], np.full(n, w))))
        lmat = binom * lopow[expo]  # C(k, j) lo^(k-j), zero below the diagonal
        if not (_in_range(lmat) and _in_range(wpow)):
            return None
        f = lmat @ coeffs
        if not _in_range(f, _TINY_SCALAR, _HUGE_SCALAR):
            return None
        f_abs = np.abs(lmat) @ np.abs(coeffs)
        return f * wpow, f_abs * wpow, 4 * n + 4


def poly_float_proof(coeffs: FloatArray, bound: float, lo: float, hi: float, sign: float) -> bool:
    r"""Float proof of :math:`\sigma (H(t) - b) < 0` for all :math:`t \in [lo, hi]`
    (``sigma = +1``: upper bound, ``-1``: lower bound; GBC prefilter).

    Parameters
    ----------
    coeffs : (n+1,) float array
        Ascending coefficients of :math:`H` (``coeffs[k]`` multiplies :math:`t^k`), exact.
    bound : float
        :math:`b`, units of :math:`H`.
    lo, hi : float
        The closed interval (units of :math:`t`).
    sign : float
        +1.0 or -1.0.

    Returns
    -------
    bool
        True: proved for the polynomial with exactly these float data. False: not proved (the
        caller decides exactly); also for input the prefilter does not accept.
    """
    if not math.isfinite(bound):
        return False
    sc = poly_s_coefficients(coeffs, lo, hi)
    if sc is None:
        return False
    p, p_abs, k_p = sc
    res = bernstein_negative(
        p[None, :], p_abs[None, :], k_p, np.array([float(bound)]), np.array([float(sign)])
    )
    return bool(res[0])


# --------------------------------------------------------------------------------------------
# the thrust polynomial H(t) = |m a(t) + m g e3|^2 of a trajectory
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ThrustFloatProof:
    """Float proofs and float sample reports of both thrust bounds on every segment.

    Attributes
    ----------
    upper, lower : (S,) bool arrays
        True where ``H < tau_max^2`` (``H > tau_min^2``) is *proved* on the closed segment;
        False means not proved (decide exactly).
    h_max, t_max, h_min, t_min : (S,) float arrays
        Largest / smallest sampled ``H`` (N^2) and the local times (s) where they occur; for
        messages only, they never decide.
    """

    upper: BoolArray
    lower: BoolArray
    h_max: FloatArray
    t_max: FloatArray
    h_min: FloatArray
    t_min: FloatArray


@functools.cache
def _thrust_tables(n_acc: int) -> tuple[FloatArray, FloatArray]:
    """Weights ``(k+2)(k+1)`` and the 0/1 matrix ``E3`` ((3 n_acc^2, 2 n_acc - 1)) summing the
    products ``A_k A_l`` over the axes and the anti-diagonals ``k + l = j``."""
    w = np.array([float((k + 2) * (k + 1)) for k in range(n_acc)])
    e4 = np.zeros((3, n_acc, n_acc, 2 * n_acc - 1))
    for k in range(n_acc):
        for j in range(n_acc):
            e4[:, k, j, k + j] = 1.0
    e = e4.reshape(3 * n_acc * n_acc, 2 * n_acc - 1)
    w.setflags(write=False)
    e.setflags(write=False)
    return w, e


@functools.cache
def _sample_tables(n_acc: int, samples: int) -> tuple[FloatArray, FloatArray]:
    """Vandermonde matrix ``s_q^k`` ((n_acc, samples)) on ``s = linspace(0, 1, samples)``, and
    ``s`` (for the float reports only)."""
    s = np.linspace(0.0, 1.0, samples)
    vand = s[None, :] ** np.arange(n_acc)[:, None]
    s.setflags(write=False)
    vand.setflags(write=False)
    return vand, s


def thrust_s_coefficients(
    coeffs: FloatArray, durations: FloatArray, mass: float, gravity: float
) -> tuple[FloatArray, FloatArray, int, FloatArray] | None:
    r"""Float s-coefficients of :math:`H(T_i s) = \sum_{axes} (\sum_k A_k s^k)^2` per segment.

    Parameters
    ----------
    coeffs : (S, 4, N+1) float array
        Trajectory coefficients (m, local time in s, ascending), axes x, y, z, yaw.
    durations : (S,) float array
        Segment durations :math:`T_i`, s.
    mass, gravity : float
        :math:`m` (kg) and :math:`g` (m/s^2), exact binary64 values.

    Returns
    -------
    (p, p_abs, k_p, acc) or None
        ``p`` (S, 2N-3) computed s-coefficients of :math:`H` (N^2), ``p_abs`` the same on
        absolute values, ``k_p`` the operation count (module notes), ``acc`` (S, 3, N-1) the
        coefficients :math:`A_k` (N) of :math:`m(\ddot x, \ddot y, \ddot z + g)` in :math:`s`;
        None if the input is outside the guards (then no float proof).
    """
    if coeffs.ndim != 3 or durations.ndim != 1 or coeffs.dtype != np.float64:
        return None
    seg, axes, ncoef = coeffs.shape
    n_acc = ncoef - 2
    if axes < 3 or n_acc < 1 or 2 * (n_acc - 1) > MAX_DEGREE or durations.shape != (seg,):
        return None
    mg = mass * gravity
    if not (_scalar_ok(mass) and _scalar_ok(gravity) and _scalar_ok(mg, _TINY_FACTOR)):
        return None
    w, e3 = _thrust_tables(n_acc)
    with np.errstate(all="ignore"):
        tpow = np.empty((seg, n_acc))
        tpow[:, 0] = 1.0
        tpow[:, 1:] = durations[:, None]
        np.cumprod(tpow, axis=1, out=tpow)  # T^k by repeated products
        q = (w * mass) * tpow  # (k+2)(k+1) m T^k
        a_pre = coeffs[:, :3, 2:] * q[:, None, :]  # A_k before adding m g
        acc = a_pre.copy()
        acc[:, 2, 0] += mg
        acc_abs = np.abs(a_pre)
        # guard: q and every factor of the products A_k A_l nonzero in [1e-140, 1e140]; the
        # absolute A_0^z + |m g| below is at most 2e140 and at least its larger summand.
        chk = np.concatenate((q.ravel(), acc_abs.ravel(), np.abs(acc[:, 2, 0])))
        if not (
            chk.max() <= _HUGE_FACTOR
            and np.where(chk > 0.0, chk, _HUGE_FACTOR).min() >= _TINY_FACTOR
        ):
            return None
        acc_abs[:, 2, 0] += abs(mg)
        both = np.concatenate((acc, acc_abs))  # (2S, 3, n_acc): signed, then absolute values
        prods = both[:, :, :, None] * both[:, :, None, :]  # A_k A_l per axis
        p_all = prods.reshape(2 * seg, -1) @ e3  # s-coefficients of H (rows :S) and of |H|
    k_p = 2 * (ncoef - 1 + 4) + 1 + 3 * n_acc * n_acc
    return p_all[:seg], p_all[seg:], k_p, acc


def thrust_float_proof(
    coeffs: FloatArray,
    durations: FloatArray,
    mass: float,
    gravity: float,
    thrust_min: float,
    thrust_max: float,
    samples: int = 64,
    depth: int = MAX_DEPTH,
) -> ThrustFloatProof | None:
    r"""Float proof of :math:`\tau_{min}^2 < H(t) < \tau_{max}^2` on every segment (GBC).

    :math:`H(t) = m^2 (\ddot x^2 + \ddot y^2 + (\ddot z + g)^2)` in local time
    :math:`t \in [0, T_i]` (s); with :math:`t = T_i s` the acceleration coefficients are
    :math:`A_k = m (k+2)(k+1) c_{k+2} T_i^k` (N) and :math:`H(T_i s) = \sum_{axes}
    (\sum_k A_k s^k)^2` (N^2), whose Bernstein coefficients on :math:`[0, 1]` are those of
    :math:`H` on :math:`[0, T_i]` (:func:`thrust_s_coefficients`).

    Parameters
    ----------
    coeffs : (S, 4, N+1) float array
        Trajectory coefficients (m, local time in s, ascending), axes x, y, z, yaw.
    durations : (S,) float array
        Segment durations :math:`T_i`, s.
    mass, gravity, thrust_min, thrust_max : float
        :math:`m` (kg), :math:`g` (m/s^2), :math:`\tau_{min}`, :math:`\tau_{max}` (N); exact
        binary64 values (the exact path uses the same ones).
    samples : int
        Float samples per segment for the reports (end points included).
    depth : int
        Largest number of float de Casteljau halvings.

    Returns
    -------
    ThrustFloatProof or None
        None if the input is not accepted at all (shape, degree, ranges); then decide exactly.
    """
    if not (_scalar_ok(thrust_min) and _scalar_ok(thrust_max)):
        return None
    sc = thrust_s_coefficients(coeffs, durations, mass, gravity)
    if sc is None:
        return None
    p, p_abs, k_p, acc = sc
    seg, n1 = p.shape
    vand, s_grid = _sample_tables(acc.shape[2], samples)
    with np.errstate(all="ignore"):
        beta_all = np.concatenate((p, p_abs)) @ _bernstein_matrix_t(n1 - 1)
        beta, s_abs = beta_all[:seg], beta_all[seg:]
        bu = thrust_max * thrust_max
        bl = thrust_min * thrust_min
        f = np.concatenate((beta - bu, bl - beta))  # upper rows :S, lower rows S:
        s_f = np.concatenate((s_abs + bu, s_abs + bl))  # b >= 0
        proved = _negative_rows(f, s_f, k_p + (n1 - 1) + 4, max(0, min(depth, MAX_DEPTH)))
        vals = np.square(acc @ vand).sum(axis=1)  # (S, samples) sampled H, N^2
    i_max = np.argmax(vals, axis=1)
    i_min = np.argmin(vals, axis=1)
    rows = np.arange(seg)
    return ThrustFloatProof(
        upper=proved[:seg],
        lower=proved[seg:],
        h_max=vals[rows, i_max],
        t_max=s_grid[i_max] * durations,
        h_min=vals[rows, i_min],
        t_min=s_grid[i_min] * durations,
    )
