"""The one timing loop of the library, the benchmarks and the experiments: wall-clock times of
repeated calls, in ms."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

__all__ = ["median_p99", "timed"]

T = TypeVar("T")


def timed(
    call: Callable[[], T], runs: int, *, budget_s: float = math.inf, warmup: bool = False
) -> tuple[list[float], T]:
    """Wall times (ms) of ``runs`` calls of ``call`` (at least one) and the last call's value;
    with ``warmup`` one untimed call first; the loop stops once ``budget_s`` seconds have passed
    and at least 5 runs are in."""
    if runs < 1:
        raise ValueError(f"timed needs at least one run, got {runs}")
    if warmup:
        call()
    times: list[float] = []
    start = time.perf_counter()
    for _ in range(runs):
        tic = time.perf_counter()
        out = call()
        times.append(1e3 * (time.perf_counter() - tic))
        if len(times) >= 5 and time.perf_counter() - start > budget_s:
            break
    return times, out


def median_p99(times_ms: Sequence[float]) -> tuple[float, float]:
    """Median and 99th percentile of ``times_ms``."""
    arr = np.asarray(times_ms, float)
    return float(np.median(arr)), float(np.percentile(arr, 99))
