"""What a rigid-body answer does, measured the same way as a flat plan: the flown states
between the nodes, the effort of the real inputs, their extremes, the body rate and the time with
the pad centre in the camera's cone (issue 20, point 4; the NLP is :mod:`.rigid_body`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...metrics import flatness_along, visibility
from ...models import evaluate_many, fov_rotation_function
from ...scenario import Scenario, Vehicle
from ...trajectory import Trajectory
from .problem import NLPProblem
from .rigid_body import (
    _FB,
    _P,
    _Q,
    _W,
    _rk4,
    quaternion_rotation_sx,
    rigid_body_grid,
    thrust_rate_weight,
)
from .solve import NLPResult

__all__ = [
    "RigidBodyComparison",
    "RigidBodyMeasures",
    "compare_with_plan",
    "flown_states",
    "plan_effort",
    "plan_measures",
    "rigid_body_measures",
]


def flown_states(
    problem: NLPProblem, xv: np.ndarray, samples: int = 2001, substeps: int = 8
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flown rigid body at ``samples`` equally spaced times over ``[0, T]``: each sample
    integrated from its step's node with the step's held input by ``substeps`` RK4 steps.
    Returns times (n,) s, states (n, 14) and held inputs (n, 4)."""
    grid = rigid_body_grid(problem)
    states, inputs = grid.split(xv)
    t_nodes = grid.times
    t = np.linspace(0.0, grid.duration, samples)
    k = np.minimum(np.searchsorted(t_nodes, t, side="right") - 1, grid.steps - 1)
    F = _rk4(problem.scenario.vehicle, substeps).map(samples)
    out = np.asarray(F(states[:, k], inputs[:, k], (t - t_nodes[k])[None, :]), float)
    return t, out.T, inputs[:, k].T


def _visible(scenario: Scenario, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The exact test of eq. "fov nonlinear" (:func:`~avp_opt.models.fov_rotation_function`)
    on positions (n, 3) and attitudes (n, 3, 3): the pad centre in front and inside the cone."""
    cam = scenario.camera
    r = np.asarray(R, float).transpose(0, 2, 1).reshape(-1, 9)  # vec(R), column-major
    front, cone = evaluate_many(
        fov_rotation_function(),
        p,
        r,
        np.asarray(scenario.target.position, float),
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )
    return np.asarray((front > 0.0) & (cone >= 0.0))


@dataclass(frozen=True)
class RigidBodyMeasures:
    """The same figures for a rigid-body answer and for a flat plan.

    ``effort`` is the NLP's cost ``int |M|^2 + lambda^2 (d tau/dt)^2 dt`` (N^2 m^2 s),
    ``moment_effort`` its moment part; thrust in N, moments in N m (``yaw_moment_max`` the
    largest ``|M . e3|``, body frame), body rate in rad/s; ``visibility_time`` the share of
    equally spaced times with the pad centre in the cone (eq. "fov nonlinear",
    :func:`avp_opt.metrics.visibility`)."""

    effort: float
    moment_effort: float
    thrust_max: float
    thrust_min: float
    moment_max: float
    yaw_moment_max: float
    body_rate_max: float
    visibility_time: float

    def violations(self, vehicle: Vehicle) -> list[str]:
        """The vehicle limits these figures exceed (thrust always; the others when set)."""
        out = []
        if self.thrust_max > vehicle.thrust_max * (1 + 1e-9):
            out.append(f"thrust {self.thrust_max:.3g} > {vehicle.thrust_max:g} N")
        if self.thrust_min < vehicle.thrust_min * (1 - 1e-9):
            out.append(f"thrust {self.thrust_min:.3g} < {vehicle.thrust_min:g} N")
        for name, value, unit in (
            ("moment_max", self.moment_max, "N m"),
            ("yaw_moment_max", self.yaw_moment_max, "N m"),
            ("body_rate_max", self.body_rate_max, "rad/s"),
        ):
            limit = getattr(vehicle, name)
            if limit is not None and value > limit * (1 + 1e-6):
                out.append(f"{name.removesuffix('_max')} {value:.3g} > {limit:g} {unit}")
        return out


def rigid_body_measures(
    problem: NLPProblem, xv: np.ndarray, samples: int = 2001
) -> RigidBodyMeasures:
    """:class:`RigidBodyMeasures` of a rigid-body decision vector: the effort exactly (the
    cost), the inputs' extremes over the steps, the body rate and the visibility on the flown
    states (:func:`flown_states`)."""
    grid = rigid_body_grid(problem)
    states, inputs = grid.split(xv)
    h = np.diff(grid.times)
    moment = float(np.sum(h * np.sum(inputs[1:] ** 2, axis=0)))
    rate = float(np.sum((inputs[0] - states[_FB, :-1]) ** 2 / h))
    _, flown, _ = flown_states(problem, xv, samples)
    R = np.asarray(evaluate_many(_rotation_function(), flown[:, _Q])[0], float)
    return RigidBodyMeasures(
        effort=moment + grid.weight**2 * rate,
        moment_effort=moment,
        thrust_max=float(inputs[0].max()),
        thrust_min=float(inputs[0].min()),
        moment_max=float(np.linalg.norm(inputs[1:], axis=0).max()),
        yaw_moment_max=float(np.abs(inputs[3]).max()),
        body_rate_max=float(np.linalg.norm(flown[:, _W], axis=1).max()),
        visibility_time=float(_visible(problem.scenario, flown[:, _P], R).mean()),
    )


@functools.lru_cache(maxsize=1)
def _rotation_function() -> ca.Function:
    q = ca.SX.sym("q", 4)
    return ca.Function("quaternion_rotation", [q], [quaternion_rotation_sx(q)])


def plan_measures(
    scenario: Scenario, traj: Trajectory, weight: float | None = None, samples: int = 2001
) -> RigidBodyMeasures:
    """:class:`RigidBodyMeasures` of a flat trajectory through the flatness map (eqs.
    "thrust", "w12b12 def", "moment det") on ``samples`` equally spaced times; the effort by the
    trapezoidal rule, ``lambda = weight`` (default :func:`thrust_rate_weight`)."""
    veh = scenario.vehicle
    lam = thrust_rate_weight(veh) if weight is None else float(weight)
    t = traj.sample(samples)
    _, tau, tau_dot, Om, _, M = flatness_along(traj, veh, t)
    m2 = np.sum(M**2, axis=1)
    moment = float(np.trapezoid(m2, t))
    return RigidBodyMeasures(
        effort=moment + lam**2 * float(np.trapezoid(tau_dot**2, t)),
        moment_effort=moment,
        thrust_max=float(tau.max()),
        thrust_min=float(tau.min()),
        moment_max=float(np.sqrt(m2.max())),
        yaw_moment_max=float(np.abs(M[:, 2]).max()),
        body_rate_max=float(np.linalg.norm(Om, axis=1).max()),
        visibility_time=float(visibility(traj, scenario, t).mean()),
    )


def plan_effort(scenario: Scenario, traj: Trajectory, weight: float | None = None) -> float:
    """The effort (N^2 m^2 s) of a flat trajectory (:func:`plan_measures`)."""
    return plan_measures(scenario, traj, weight).effort


@dataclass(frozen=True)
class RigidBodyComparison:
    """A rigid-body answer beside the QP plan it started from: the solver's status, iterations,
    time (s), KKT residuals (of the scaled cost) and largest violation; the same figures of
    both (:class:`RigidBodyMeasures`); ``guess_effort`` the NLP's cost at the QP's sampled
    plan (the same discrete sum the NLP minimises)."""

    status: str
    iterations: int
    solve_time_s: float
    kkt: dict[str, float]
    max_violation: float
    nlp: RigidBodyMeasures
    qp: RigidBodyMeasures
    guess_effort: float


def compare_with_plan(
    problem: NLPProblem, result: NLPResult, plan_traj: Trajectory
) -> RigidBodyComparison:
    """The comparison of a solved rigid-body NLP with the QP plan ``plan_traj``."""
    grid = rigid_body_grid(problem)
    x0 = problem.x_from_trajectory(plan_traj)
    guess = float(problem.function("f")(x0)) * problem.cost_scale
    k = result.kkt
    return RigidBodyComparison(
        status=result.status.value,
        iterations=result.iterations,
        solve_time_s=result.solve_time_s,
        kkt={
            "stationarity": float(k.stationarity),
            "primal": float(k.primal),
            "dual": float(k.dual),
            "complementarity": float(k.complementarity),
        },
        max_violation=result.max_violation,
        nlp=rigid_body_measures(problem, result.x),
        qp=plan_measures(problem.scenario, plan_traj, grid.weight),
        guess_effort=guess,
    )
