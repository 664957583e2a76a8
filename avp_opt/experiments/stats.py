"""Confidence intervals for repeated trials (the ``NAME.md`` tables quote them)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

__all__ = ["mean_ci", "wilson_ci"]


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided Student-t interval ``(mean, low, high)`` of finite ``values``;
    NaN bounds for fewer than two values."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if x.size < 2:
        return m, float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2.0, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - half, m + half


def wilson_ci(successes: int, trials: int, level: float = 0.95) -> tuple[float, float, float]:
    """Success rate and its Wilson score interval ``(rate, low, high)`` (sound at 0 % and 100 %,
    where the normal approximation collapses to a point)."""
    if trials <= 0:
        return float("nan"), float("nan"), float("nan")
    p = successes / trials
    z = float(stats.norm.ppf(0.5 + level / 2.0))
    den = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / den
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / den
    return p, max(0.0, centre - half), min(1.0, centre + half)
