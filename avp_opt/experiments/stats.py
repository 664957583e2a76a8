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
    where the normal approximation collapses to a point): :func:`scipy.stats.binomtest`'s
    ``proportion_ci(method="wilson")``, without continuity correction."""
    if trials <= 0:
        return float("nan"), float("nan"), float("nan")
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(level, method="wilson")
    return successes / trials, float(ci.low), float(ci.high)
