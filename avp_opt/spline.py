"""Polynomial-spline algebra in the planner's internal basis (paper eq. "poly spline").

Internally every segment ``i`` of duration ``T_i`` is a polynomial in *normalised* local time
``tau = (t - t_{i-1}) / T_i`` in [0, 1]:

.. math::  p_i(t) = \\sum_{k=0}^{N} \\tilde c_{k} \\, \\tau^k,
           \\qquad \\frac{d^r p_i}{dt^r} = T_i^{-r} \\sum_{k\\ge r} \\frac{k!}{(k-r)!}
           \\tilde c_k \\tau^{k-r}.

The exchange format (conventions.md) is the paper's monomial basis in seconds of local time,
``c_k = \\tilde c_k / T_i^k`` (:func:`to_seconds`). Normalising time keeps the constraint rows
O(1)-O(k!) instead of spanning ``T^k`` over many decades, which is the first half of the
conditioning fix; the second half is the equality elimination of
:mod:`avp_opt.formulations.reduce`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "derivative_row",
    "derivative_rows",
    "cost_matrix",
    "to_seconds",
    "from_seconds",
    "locate",
    "locate_many",
]


@functools.lru_cache(maxsize=64)
def _falling(degree: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """``k!/(k-r)!`` and ``max(k - r, 0)`` for ``k = 0..N`` (read-only, shared)."""
    k = np.arange(degree + 1)
    falling = np.array([math.perm(int(kk), order) for kk in k], dtype=float)
    expo = np.maximum(k - order, 0)
    falling.setflags(write=False)
    expo.setflags(write=False)
    return falling, expo


def derivative_row(degree: int, order: int, tau: float, duration: float) -> np.ndarray:
    """Row ``w`` such that ``w @ c_tilde`` is the ``order``-th time derivative at ``tau``.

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
    falling, expo = _falling(degree, order)
    t = np.asarray(tau, float).reshape(-1, 1)
    powers = t**expo  # 0**0 = 1 keeps the constant term
    powers[:, :order] = 0.0  # the first ``order`` powers differentiate away (falling is 0 too)
    d = np.asarray(duration, float).reshape(-1, 1)
    return falling * powers / d**order


def cost_matrix(degree: int, order: int, duration: float) -> np.ndarray:
    """Exact Hessian of ``int_0^T (d^j p / dt^j)^2 dt`` in the normalised coefficients
    (eq. "cost integral"), so that the integral equals ``c_tilde @ H @ c_tilde``:

    .. math:: H_{kl} = T^{1-2j} \\frac{k!}{(k-j)!} \\frac{l!}{(l-j)!} \\frac{1}{k+l-2j+1},
              \\quad k, l \\ge j.
    """
    return _unit_cost(degree, order) * duration ** (1 - 2 * order)


@functools.lru_cache(maxsize=64)
def _unit_cost(degree: int, order: int) -> np.ndarray:
    """:func:`cost_matrix` for ``T = 1`` (read-only, shared)."""
    n = degree + 1
    h = np.zeros((n, n))
    for k in range(order, n):
        fk = math.perm(k, order)
        for m in range(order, n):
            h[k, m] = fk * math.perm(m, order) / (k + m - 2 * order + 1)
    h.setflags(write=False)
    return h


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
