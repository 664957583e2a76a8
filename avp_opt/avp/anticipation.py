"""Anticipation of the flat state at the switch to a new plan (paper eq. "anti").

Planning takes time while the vehicle keeps flying the current plan ``P``. Replanning starts at
``t_rp`` from the estimate ``x_n`` and plans from the *anticipated* state at the execution time
``t_ex = t_rp + latency``::

    d^j x_0 / dt^j = d^j x_n / dt^j + P^(j)(t_ex) - P^(j)(t_rp),    j = 0 .. 4     (eq. "anti")

The estimate gives position and velocity (``j = 0, 1``). Acceleration, jerk and snap are not
measured by an odometry system; for ``j >= 2`` we take ``x_n^(j) = P^(j)(t_rp)`` (the reference
the controller is tracking), so the anticipated value is ``P^(j)(t_ex)`` and the commanded
thrust, its rate and the body rates stay continuous across the switch. The yaw (which the paper
leaves out "for simplicity") and its rates come from the plan: the yaw error is the controller's
business, and the Z-Y-X yaw is undefined with ``b3`` horizontal, as at touchdown on a wall. These
choices are ours: the paper writes the equation for every order but does not say where the
measured derivatives come from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario import Start
from ..trajectory import Trajectory

__all__ = ["AnticipatedState", "anticipate"]


@dataclass(frozen=True)
class AnticipatedState:
    """The flat state ``x_0`` at ``t_ex`` (eq. "anti"): ``flat[j]`` is the ``j``-th derivative of
    the position (m, m/s, ..., m/s^4), ``yaw`` the yaw and its two rates (rad, rad/s, rad/s^2)."""

    t_rp: float
    t_ex: float
    flat: np.ndarray
    yaw: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.flat[0]

    def start(self) -> Start:
        """The planner's :class:`~avp_opt.scenario.Start` for this state."""
        f = self.flat
        deg = np.degrees(self.yaw)
        return Start(
            position=tuple(float(v) for v in f[0]),  # type: ignore[arg-type]
            velocity=tuple(float(v) for v in f[1]),  # type: ignore[arg-type]
            acceleration=tuple(float(v) for v in f[2]),  # type: ignore[arg-type]
            jerk=tuple(float(v) for v in f[3]),  # type: ignore[arg-type]
            snap=tuple(float(v) for v in f[4]),  # type: ignore[arg-type]
            yaw_deg=float(deg[0]),
            yaw_rate_deg=float(deg[1]),
            yaw_accel_deg=float(deg[2]),
        )


def anticipate(
    plan: Trajectory,
    t_rp: float,
    t_ex: float,
    x_est: np.ndarray,
    v_est: np.ndarray,
) -> AnticipatedState:
    """Eq. "anti": the flat state at ``t_ex`` from the estimate at ``t_rp`` and the plan.

    Parameters
    ----------
    plan : the trajectory being flown (absolute time).
    t_rp, t_ex : replanning start and anticipated execution time, s (``t_ex >= t_rp``).
    x_est, v_est : estimated position (m) and velocity (m/s) at ``t_rp``.
    """
    if not t_ex >= t_rp:
        raise ValueError(f"t_ex = {t_ex} must not precede t_rp = {t_rp}")
    at_ex = np.array([plan.evaluate(t_ex, order=j) for j in range(5)])
    at_rp = np.array([plan.evaluate(t_rp, order=j) for j in range(2)])
    flat = at_ex[:, :3].copy()
    flat[0] += np.asarray(x_est, float) - at_rp[0, :3]
    flat[1] += np.asarray(v_est, float) - at_rp[1, :3]
    yaw = at_ex[:3, 3].copy()
    return AnticipatedState(float(t_rp), float(t_ex), flat, yaw)
