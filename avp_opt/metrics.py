"""Quality figures of a perching trajectory, computed on a dense time grid.

These are reports, not guarantees: the thrust guarantee is the exact check of
:mod:`avp_opt.thrust_bounds`. Angles in degrees, speeds in m/s, thrust in N.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from .models import (
    evaluate_many,
    flatness_function,
    fov_function,
    rotation_function,
    thrust_function,
)
from .scenario import Scenario, Vehicle

if TYPE_CHECKING:  # annotations only: the trajectory module imports this one for its metrics()
    from .trajectory import Trajectory

__all__ = [
    "TrajectoryMetrics",
    "compute_metrics",
    "b3_along",
    "flatness_along",
    "fov_margins",
    "visibility",
]


@dataclass(frozen=True)
class TrajectoryMetrics:
    """Dense-grid figures of one trajectory (the JSON's ``metrics`` block)."""

    duration_s: float
    thrust_max_N: float
    thrust_min_N: float
    visibility_time: float
    """Share of the duration with the pad centre inside the camera cone (eq. "fov nonlinear")."""
    visibility_space: float
    """Share of the path length with the pad centre inside the camera cone."""
    touchdown_b3_error_deg: float
    """Angle between b3 at touchdown and the pad normal."""
    window_b3_max_deg: float
    """Largest angle between b3 and the pad normal over the pre-impact window [t_f - t_k, t_f]."""
    touchdown_position_error_m: float
    v_in: float
    """Achieved speed into the pad, ``-v(t_f) . n``."""
    v_slope: float
    """Achieved up-slope velocity, ``v(t_f) . u``."""

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def b3_along(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """Thrust axis ``b3`` at times ``t`` (eq. "b3"), shape (K, 3)."""
    acc = traj.evaluate(t, 2)[:, :3]
    (R,) = evaluate_many(rotation_function(), acc, traj.evaluate(t, 0)[:, 3])
    return R[:, :, 2]


def _angle_deg(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(v @ n / np.linalg.norm(v, axis=-1), -1.0, 1.0)))


def flatness_along(traj: Trajectory, vehicle: Vehicle, t: np.ndarray) -> list[np.ndarray]:
    """The flatness map (:func:`~avp_opt.models.flatness_function`: eqs. "R_des", "thrust",
    "w12b12 def", "moment det") along ``traj`` at absolute times ``t`` (K,): ``R`` (K, 3, 3),
    ``tau`` (N), ``tau_dot`` (N/s), ``Omega`` (rad/s), ``Omega_dot`` (rad/s^2) and ``M`` (N m,
    body frame), each with K rows."""
    d = [traj.evaluate(t, k) for k in range(5)]
    return evaluate_many(
        flatness_function(), d[2][:, :3], d[3][:, :3], d[4][:, :3], d[0][:, 3], d[1][:, 3],
        d[2][:, 3], vehicle.mass, np.asarray(vehicle.inertia, float),
    )  # fmt: skip


def fov_margins(
    traj: Trajectory, scenario: Scenario, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The exact test of eq. "fov nonlinear" at absolute times ``t``: ``front = n_d . e_c`` and
    ``cone = (r/h)|n_proj| - |n_d - n_proj|`` (m), each of shape (K,). A moving pad's centre is
    where it is at each time, ``s + v (t - t0)`` (a rotation about its normal leaves it)."""
    flat = traj.evaluate(t, 0)
    acc = traj.evaluate(t, 2)[:, :3]
    cam = scenario.camera
    tag = np.asarray(scenario.target.position, float)
    if scenario.moving:
        dt = np.atleast_1d(np.asarray(t, float)) - traj.t0
        tag = tag + dt[:, None] * np.asarray(scenario.target.velocity, float)[None, :]
    front, cone = evaluate_many(
        fov_function(),
        flat[:, :3],
        flat[:, 3],
        acc,
        tag,
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )
    return np.atleast_1d(front), np.atleast_1d(cone)


def visibility(traj: Trajectory, scenario: Scenario, t: np.ndarray) -> np.ndarray:
    """Boolean mask: pad centre visible from the front camera at times ``t``."""
    front, cone = fov_margins(traj, scenario, t)
    return np.asarray((front > 0.0) & (cone >= 0.0))


def compute_metrics(traj: Trajectory, scenario: Scenario, samples: int = 2001) -> TrajectoryMetrics:
    """All figures of :class:`TrajectoryMetrics` on ``samples`` equally spaced times; for a
    translating pad, in its frame (:meth:`~avp_opt.scenario.Scenario.in_pad_frame`): the touchdown
    point and velocity relative to the pad, the view of the moving tag."""
    if scenario.moving:
        rel = scenario.in_pad_frame()
        traj = traj.drifted(-np.asarray(scenario.target.velocity, float), traj.t0, rel)
        scenario = rel
    t = traj.sample(samples)
    acc = traj.evaluate(t, 2)[:, :3]
    (thrust,) = evaluate_many(thrust_function(), acc, scenario.vehicle.mass)
    pos = traj.evaluate(t, 0)[:, :3]
    vis = visibility(traj, scenario, t)
    ds = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    path = float(ds.sum())
    pad = scenario.pad
    tf = traj.t_final
    tw = np.linspace(tf - min(scenario.perch.t_k, traj.duration), tf, 151)
    v_end = traj.evaluate(tf, 1)[:3]
    return TrajectoryMetrics(
        duration_s=traj.duration,
        thrust_max_N=float(thrust.max()),
        thrust_min_N=float(thrust.min()),
        visibility_time=float(vis.mean()),
        visibility_space=float((ds * vis[:-1]).sum() / path) if path > 0 else float(vis[0]),
        touchdown_b3_error_deg=float(_angle_deg(b3_along(traj, np.array([tf]))[0], pad.normal)),
        window_b3_max_deg=float(_angle_deg(b3_along(traj, tw), pad.normal).max()),
        touchdown_position_error_m=float(
            np.linalg.norm(traj.evaluate(tf, 0)[:3] - scenario.touchdown_position)
        ),
        v_in=float(-v_end @ pad.normal),
        v_slope=float(v_end @ pad.upslope),
    )
