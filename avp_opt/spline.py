"""Polynomial-spline algebra in the planner's internal basis (paper eq. "poly spline").

Internally every segment ``i`` of duration ``T_i`` is a polynomial of degree ``N`` in
*normalised* local time ``tau = (t - t_{i-1}) / T_i`` in [0, 1], written in the Bernstein basis:

.. math::  p_i(t) = \\sum_{k=0}^{N} b_k \\, B_{k,N}(\\tau), \\qquad
           B_{k,N}(\\tau) = \\binom{N}{k} \\tau^k (1-\\tau)^{N-k},

.. math::  \\frac{d^r p_i}{dt^r} = \\frac{T_i^{-r} N!}{(N-r)!} \\sum_{k=0}^{N-r}
           (\\Delta^r b)_k \\, B_{k,N-r}(\\tau), \\qquad
           (\\Delta^r b)_k = \\sum_{j=0}^{r} (-1)^{r-j} \\binom{r}{j} b_{k+j}.

The paper writes the spline in monomials; the program's variables are Bernstein coefficients
because the monomial basis does not carry high degrees: its cost Gram matrix is Hilbert-like,
the whitening of :mod:`avp_opt.formulations.reduce` then amplifies round-off by
``|N L^{-T}|`` (4e5 at degree 13, 1.3e7 at degree 15 with 2 segments, against 9e2 and 1.4e3 in
Bernstein coefficients), and every backend's answer violated a continuity row by 5e-6 (degree
13) to 9e-3 (degree 15, 3 segments) after the reduction. Bernstein values are non-negative and
sum to one on [0, 1], so evaluation rows have no cancellation, and the cost (eq. "cost
integral") is computed exactly in rationals (:func:`cost_matrix`).

The exchange format (conventions.md) is the paper's monomial basis in seconds of local time:
:func:`to_monomial` gives the normalised monomial coefficients ``c_tilde = M b`` (``M`` integer,
:func:`bernstein_to_monomial`), and :func:`to_seconds` ``c_k = c_tilde_k / T_i^k``. Normalising
time keeps the constraint rows O(1)-O(N!/(N-r)!) instead of spanning ``T^k`` over many decades.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = [
    "basis_derivative",
    "bernstein_to_monomial",
    "derivative_row",
    "derivative_rows",
    "cost_matrix",
    "from_monomial",
    "monomial_to_bernstein",
    "to_monomial",
    "to_seconds",
    "from_seconds",
    "locate",
    "locate_many",
]


@functools.lru_cache(maxsize=64)
def _difference(degree: int, order: int) -> np.ndarray:
    """``N!/(N-r)!`` times the ``r``-th forward difference, ``(N-r+1, N+1)``: the Bernstein
    coefficients of degree ``N - r`` of the ``r``-th derivative (in ``tau``) of a polynomial of
    degree ``N`` (read-only, shared; exact integers)."""
    m = degree - order
    out = np.zeros((max(m + 1, 0), degree + 1))
    scale = math.perm(degree, order)
    for k in range(m + 1):
        for j in range(order + 1):
            out[k, k + j] = scale * (-1) ** (order - j) * math.comb(order, j)
    out.setflags(write=False)
    return out


def basis_derivative(degree: int, order: int, tau: Any) -> list[Any]:
    """``d^r B_{k,N} / d tau^r`` at ``tau`` for ``k = 0..N``, by plain arithmetic, so that
    ``tau`` may be a float or a CasADi expression (the symbolic rows of the C export and of the
    coefficient NLP use this; :func:`derivative_rows` is its vectorised numpy form)."""
    m = degree - order
    out: list[Any] = [0.0] * (degree + 1)
    if m < 0:
        return out
    diff = _difference(degree, order)
    for k in range(m + 1):
        b = math.comb(m, k) * tau**k * (1 - tau) ** (m - k)
        for j in range(order + 1):
            out[k + j] = out[k + j] + float(diff[k, k + j]) * b
    return out


def derivative_row(degree: int, order: int, tau: float, duration: float) -> np.ndarray:
    """Row ``w`` such that ``w @ b`` is the ``order``-th time derivative at ``tau`` of the
    segment with Bernstein coefficients ``b``.

    Parameters
    ----------
    degree : polynomial degree ``N``.
    order : derivative order ``r`` (0 = position), in 1/s^r units after scaling.
    tau : normalised local time in [0, 1].
    duration : segment duration ``T`` in s.
    """
    return derivative_rows(degree, order, np.array([float(tau)]), np.array([duration]))[0]


def derivative_rows(
    degree: int, order: int, tau: np.ndarray, duration: np.ndarray | float
) -> np.ndarray:
    """:func:`derivative_row` at many points at once: shape ``(K, N+1)`` for ``K`` normalised
    times ``tau`` and one duration (s) per point (or one for all)."""
    t = np.asarray(tau, float).reshape(-1, 1)
    d = np.asarray(duration, float).reshape(-1, 1)
    m = degree - order
    if m < 0:
        return np.zeros((t.shape[0], degree + 1))
    k, binom = _bernstein_powers(m)
    values = binom * t**k * (1.0 - t) ** (m - k)  # 0**0 = 1 at the ends
    return (values @ _difference(degree, order)) / d**order


@functools.lru_cache(maxsize=64)
def _bernstein_powers(m: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(m + 1)
    binom = np.array([math.comb(m, int(i)) for i in k], dtype=float)
    for arr in (k, binom):
        arr.setflags(write=False)
    return k, binom


def cost_matrix(degree: int, order: int, duration: float) -> np.ndarray:
    """Exact Hessian of ``int_0^T (d^j p / dt^j)^2 dt`` in the Bernstein coefficients
    (eq. "cost integral"), so that the integral equals ``b @ H @ b``:

    .. math:: H = T^{1-2j} D_j^T G_{N-j} D_j, \\qquad
              (G_m)_{kl} = \\int_0^1 B_{k,m} B_{l,m} = \\frac{\\binom{m}{k}\\binom{m}{l}}
              {(2m+1)\\binom{2m}{k+l}},

    ``D_j`` the scaled difference of :func:`basis_derivative` (computed in rationals).
    """
    return _unit_cost(degree, order) * duration ** (1 - 2 * order)


@functools.lru_cache(maxsize=64)
def _unit_cost(degree: int, order: int) -> np.ndarray:
    """:func:`cost_matrix` for ``T = 1`` (read-only, shared)."""
    n = degree + 1
    m = degree - order
    if m < 0:
        h = np.zeros((n, n))
    else:
        gram = [
            [
                Fraction(math.comb(m, k) * math.comb(m, j), (2 * m + 1) * math.comb(2 * m, k + j))
                for j in range(m + 1)
            ]
            for k in range(m + 1)
        ]
        diff = [[int(v) for v in row] for row in _difference(degree, order)]
        gd = [
            [sum(gram[k][i] * diff[i][c] for i in range(m + 1)) for c in range(n)]
            for k in range(m + 1)
        ]
        h = np.array(
            [
                [float(sum(diff[i][r] * gd[i][c] for i in range(m + 1))) for c in range(n)]
                for r in range(n)
            ]
        )
    h.setflags(write=False)
    return h


@functools.lru_cache(maxsize=64)
def bernstein_to_monomial(degree: int) -> np.ndarray:
    """``M`` with ``c_tilde = M b``: ``M[k, i] = (-1)^(k-i) C(N, i) C(N-i, k-i)`` for ``k >= i``
    (exact integers; read-only, shared)."""
    n = degree
    out = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for i in range(k + 1):
            out[k, i] = (-1) ** (k - i) * math.comb(n, i) * math.comb(n - i, k - i)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def monomial_to_bernstein(degree: int) -> np.ndarray:
    """``M^{-1}``: ``b_i = sum_{k <= i} C(i, k) / C(N, k) c_tilde_k`` (read-only, shared)."""
    n = degree
    out = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            out[i, k] = math.comb(i, k) / math.comb(n, k)
    out.setflags(write=False)
    return out


def to_monomial(coeffs: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (last axis, ``N + 1`` of them) to normalised-time monomials."""
    c = np.asarray(coeffs, float)
    return c @ bernstein_to_monomial(c.shape[-1] - 1).T


def from_monomial(coeffs: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_monomial`."""
    c = np.asarray(coeffs, float)
    return c @ monomial_to_bernstein(c.shape[-1] - 1).T


def to_seconds(coeffs: np.ndarray, duration: float) -> np.ndarray:
    """Normalised-time coefficients (last axis = power k) to monomials in seconds,
    ``c_k = c_tilde_k / T^k``."""
    k = np.arange(coeffs.shape[-1])
    return coeffs / duration**k


def from_seconds(coeffs: np.ndarray, duration: float) -> np.ndarray:
    """Inverse of :func:`to_seconds`: ``c_tilde_k = c_k T^k``."""
    k = np.arange(coeffs.shape[-1])
    return coeffs * duration**k


def locate_many(durations: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and normalised local time ``tau`` in [0, 1] of each absolute time ``t``
    (s, from the start of a spline with segment ``durations``); times outside the spline are
    clamped to its first or last segment's end."""
    breaks = np.concatenate(([0.0], np.cumsum(durations)))
    seg = np.minimum(
        np.maximum(np.searchsorted(breaks, t, side="right") - 1, 0), len(durations) - 1
    )
    return seg, np.minimum(np.maximum((t - breaks[seg]) / durations[seg], 0.0), 1.0)


def locate(durations: np.ndarray, t: float) -> tuple[int, float]:
    """:func:`locate_many` of one time: its segment index and normalised local time."""
    seg, tau = locate_many(durations, np.array([t], float))
    return int(seg[0]), float(tau[0])
