"""The "look-at" yaw baseline (``planner.fov_method = "look-at"``, issue 17 point 3).

Yaw is the one flat output that points the camera without changing the path: the thrust
direction, and so the attitude window, the thrust and the touchdown, depend on the acceleration
alone (eq. "flatness"). The baseline keeps the FoV-free path and turns the camera towards the
pad: the yaw spline tracks the horizontal bearing from the planned position to the pad,

    psi_ref(t) = atan2(s_y - y(t), s_x - x(t))      (unwrapped from the start yaw),

in least squares at the dense points of :func:`~avp_opt.formulations.scp.penalty_points`,
``LOOK_AT_WEIGHT * sum_k dt_k r_k (psi(t_k) - psi_ref(t_k))^2`` (``r_k`` the range factor of
:data:`RANGE_SCALE`) added to the snap cost scaled by the
FoV-free optimum, under every perching row (the start yaw rows and the touchdown yaw row hold, so
the yaw returns to the touchdown yaw at the end, smoothed by the yaw snap cost). The x, y and z
coefficients come out as the FoV-free plan's (the cost and the rows do not couple them to yaw).
It is what a perception-aware yaw heuristic does, without any knowledge of the cone: a reference
point for the tables, not a formulation that keeps the tag in view.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from .formulations.problem import QPData
from .formulations.qp import PerchingQP, build_perching_qp
from .formulations.scp import flat_state_map, penalty_points
from .fov_planning import FovReport, exact_cone_margin
from .scenario import Scenario
from .solvers import Solution, SolveStatus
from .trajectory import Trajectory

__all__ = ["LOOK_AT_WEIGHT", "RANGE_SCALE", "look_at_yaw", "plan_with_look_at"]

LOOK_AT_WEIGHT = 10.0
"""Weight of the yaw tracking, (rad^2 s)^-1 on the snap cost scaled by the FoV-free optimum: one
second with the yaw 0.3 rad off the bearing costs about the whole FoV-free plan."""

RANGE_SCALE = 0.5
"""Horizontal distance to the pad below which the bearing is tracked less, m: each point's weight
is ``rho^2 / (rho^2 + RANGE_SCALE^2)`` (the bearing of a pad right below or above the vehicle is
undefined; on an inclined pad the approach passes near its vertical)."""

SolveFn = Callable[[PerchingQP], Solution]


def look_at_yaw(scenario: Scenario, positions: np.ndarray) -> np.ndarray:
    """The bearing (rad) from each position ((K, 3), m) to the pad, unwrapped along the samples
    starting from the branch nearest the start yaw."""
    s = np.asarray(scenario.target.position, float)
    raw = np.arctan2(s[1] - positions[:, 1], s[0] - positions[:, 0])
    psi0 = math.radians(scenario.start.yaw_deg)
    first = psi0 + math.remainder(float(raw[0]) - psi0, 2.0 * math.pi)
    return np.unwrap(raw) - raw[0] + first


def plan_with_look_at(
    scenario: Scenario,
    durations: np.ndarray,
    solve: SolveFn,
    previous: Trajectory | None = None,
    t_start: float | None = None,
    diagnostics: bool = True,
    solve_sub: SolveFn | None = None,
) -> tuple[PerchingQP, Solution, FovReport]:
    """The look-at step for one time allocation (module docstring); the arguments as
    :func:`avp_opt.fov_elastic.plan_with_scp` (``previous`` and ``t_start`` are not needed: the
    reference comes from this request's own FoV-free path)."""
    base = build_perching_qp(scenario, durations)
    free = solve(base)
    if free.status is not SolveStatus.SOLVED:
        return base, free, FovReport(requested=True, method="look-at")
    data = base.data
    z_free = np.asarray(free.x, float)
    S = max(1.0, float(data.objective(z_free)))
    times, dt = penalty_points(float(np.sum(base.durations)), scenario.planner.fov_spacing)
    M = flat_state_map(base, times)
    pos = np.einsum("kin,n->ki", M[:, :3], z_free)
    ref = look_at_yaw(scenario, pos)
    My = M[:, 3, :]  # (K, n): yaw at the points
    # the bearing is defined by the horizontal distance to the pad: tracked where it is
    # large against RANGE_SCALE, let go where the vehicle passes over or under the pad
    rho2 = np.sum((np.asarray(scenario.target.position, float)[:2] - pos[:, :2]) ** 2, axis=1)
    w = S * LOOK_AT_WEIGHT * dt * rho2 / (rho2 + RANGE_SCALE**2)
    P = sp.csc_matrix(data.P + sp.csc_matrix(2.0 * (My.T * w) @ My))
    q = data.q - 2.0 * My.T @ (w * ref)
    tracked = PerchingQP(
        QPData(P=P, q=q, A=data.A, l=data.l, u=data.u, rows=data.rows),
        scenario,
        base.durations,
        base.degree,
    )
    sol = (solve if solve_sub is None else solve_sub)(tracked)
    if sol.status is not SolveStatus.SOLVED:  # keep the FoV-free plan
        return base, free, FovReport(requested=True, method="look-at")
    traj = tracked.trajectory(sol.x)
    margin = exact_cone_margin(scenario, traj, traj.t0 + times)
    share, lowest = math.nan, math.nan
    if diagnostics:
        dense_t = np.linspace(traj.t0 + times[0], traj.t0 + times[-1], 400)
        dense = exact_cone_margin(scenario, traj, dense_t)
        share, lowest = float(np.mean(dense >= 0.0)), float(dense.min())
    z = np.asarray(sol.x, float)
    return (
        tracked,
        sol,
        FovReport(
            requested=True,
            times=times,
            exact_margin=margin,
            dense_share_in_view=share,
            dense_min_margin=lowest,
            method="look-at",
            scp={
                "status": "solved",
                "weight": LOOK_AT_WEIGHT,
                "snap_cost": float(data.objective(z)),
                "snap_cost_ratio": float(data.objective(z)) / S,
                "yaw_rms_error_rad": float(np.sqrt(np.sum(w * (My @ z - ref) ** 2) / np.sum(w))),
            },
        ),
    )
