"""The fast check of the dynamic limits: the true quantities on a dense grid
(:func:`sample_dynamics`), and :func:`check_limits`, which picks it or the exact check.

A sampled check proves nothing between its samples: it is what the 30 Hz replanning loop can
afford (about 1 ms for a 2.6 s plan, against 0.1-1 s for the exact proofs of
:func:`~avp_opt.dynamic_bounds.check_dynamics`), and what a flight stack's own checks do. With
the step :data:`SAMPLE_STEP_S` of 5 ms, the largest value between two samples exceeds the
sampled one by at most ``h^2 |q''| / 8``; at the peak of a perching pitch-up (body rate
second derivative of order 1e3 rad/s^3) that is 3e-3 rad/s, small against a 15 rad/s limit.
The yaw moment, which has no exact bound here, is always sampled.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..scenario import Vehicle
from ..trajectory import Trajectory
from .check import check_dynamics
from .limits import DynamicCheck, DynamicLimits
from .quantities import dynamic_quantities

SAMPLE_STEP_S = 0.005
"""Largest spacing of the sampled check's grid, s (both ends of every segment included)."""


def _sampled_value(q: dict[str, np.ndarray], quantity: str) -> np.ndarray:
    if quantity == "yaw_moment":
        return np.abs(q["moment_vector"][:, 2])
    if quantity == "thrust_rate":
        return np.abs(q["thrust_rate"])
    return np.asarray(q[quantity])


def sample_dynamics(
    traj: Trajectory,
    vehicle: Vehicle,
    limits: DynamicLimits,
    step_s: float = SAMPLE_STEP_S,
    exact_too: bool = True,
) -> list[DynamicCheck]:
    """Sampled check of the limits that are set, on every segment (detail ``"sampled"``).

    On segment ``i`` the true quantities (closed-form flatness,
    :func:`~avp_opt.dynamic_bounds.dynamic_quantities`) are evaluated at
    ``ceil(T_i / step_s) + 1`` equally spaced times, ends included; ``satisfied`` is True iff
    every sample is finite and strictly below the limit. ``sampled_max`` and ``bound_max`` are
    both the largest sample. ``exact_too=False`` checks the yaw moment only (the limits an
    exact check does not cover).

    Parameters
    ----------
    traj : Trajectory
        Flat-output spline.
    vehicle : Vehicle
        Mass (kg) and diagonal inertia (kg m^2).
    limits : DynamicLimits
        The limits, SI units (:class:`DynamicLimits`).
    step_s : float
        Largest grid spacing, s.
    """
    if not step_s > 0.0:
        raise ValueError(f"step_s must be positive, got {step_s!r}")
    items = limits.sampled_items()
    if not exact_too:
        items = [(name, lim) for name, lim in items if name == "yaw_moment"]
    if not items:
        return []
    out: list[DynamicCheck] = []
    edges = traj.breaks
    for seg in range(edges.size - 1):
        lo, hi = float(edges[seg]), float(edges[seg + 1])
        t = np.linspace(lo, hi, max(2, math.ceil((hi - lo) / step_s) + 1))
        q = dynamic_quantities(traj, vehicle, t)
        for name, lim in items:
            vals = _sampled_value(q, name)
            finite = bool(np.all(np.isfinite(vals)))
            peak = float(np.max(vals)) if finite else math.inf
            out.append(DynamicCheck(name, seg, finite and peak < lim, lim, peak, peak, "sampled"))
    return out


def check_limits(
    traj: Trajectory,
    vehicle: Vehicle,
    limits: DynamicLimits,
    mode: str = "exact",
    sample: Callable[..., list[DynamicCheck]] = sample_dynamics,
) -> list[DynamicCheck]:
    """The checks of every set limit: ``mode="exact"`` proves those of
    :data:`~avp_opt.dynamic_bounds.QUANTITIES` (:func:`check_dynamics`) and samples the yaw
    moment; ``"sampled"`` samples all (``sample``, default :func:`sample_dynamics`, with its
    signature: the planner passes one that remembers the trajectories it has sampled); see
    ``PlannerSettings.dynamic_check``."""
    if mode == "sampled":
        return sample(traj, vehicle, limits)
    if mode != "exact":
        raise ValueError(f"mode must be 'exact' or 'sampled', got {mode!r}")
    out = check_dynamics(traj, vehicle, limits) if limits.items() else []
    return out + sample(traj, vehicle, limits, exact_too=False)
