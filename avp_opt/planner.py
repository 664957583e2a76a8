"""One-shot perching planner: QP on flat-output splines, exact thrust checks, time extension.

The loop of paper section "Perching Actuator Constraints":

1. allocate time (:func:`initial_duration`, equal segments);
2. build the QP (:func:`avp_opt.formulations.qp.build_perching_qp`) and solve it;
3. check ``tau_min < tau(t) < tau_max`` exactly on every segment (Algorithm "GBC",
   :mod:`avp_opt.thrust_bounds`);
4. if a bound fails, add ``planner.extension_s`` to every segment and go to 2, at most
   ``planner.max_extensions`` times; then raise :class:`InfeasibleError` naming the bound.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleError, SolverError
from .formulations.qp import PerchingQP, build_perching_qp
from .metrics import TrajectoryMetrics, compute_metrics
from .scenario import G, Scenario
from .solvers import Solution, SolverOptions, SolveStatus, solve_qp
from .thrust_bounds import ThrustCheck, check_thrust
from .trajectory import Trajectory

__all__ = ["A_REF", "PlanResult", "initial_duration", "plan", "summary"]

log = logging.getLogger(__name__)

A_REF = 4.3
"""Reference acceleration of the duration guess, m/s^2 (gives 1.8 s for the 3.5 m case)."""

ROW_TOL = 1e-6
"""Largest violation of any QP row accepted from a backend, relative to ``1 + |bound|`` in the
row's units (m, m/s, m/s^2, ...). Every answer is re-checked against every row."""


@dataclass(frozen=True)
class PlanResult:
    """A planned, checked trajectory and how it was obtained."""

    trajectory: Trajectory
    solution: Solution
    qp: PerchingQP
    thrust_checks: tuple[ThrustCheck, ...]
    extensions: int
    build_time_s: float
    metrics: TrajectoryMetrics
    fov_imposed: bool


def initial_duration(scenario: Scenario) -> float:
    """Initial time allocation, s.

    ``planner.duration`` when given; otherwise the rest-to-rest time of a bang-bang motion over
    the straight distance ``L = |s - x0|`` at ``A_REF``, ``T = 2 sqrt(L / A_REF)`` (1.18 s at
    1.5 m, 1.80 s at 3.5 m, 2.64 s at 7.5 m), and never less than ``4 t_k``. Time extension
    (Algorithm "GBC") corrects a guess that is too short for the thrust limits.
    """
    if scenario.planner.duration is not None:
        return float(scenario.planner.duration)
    dist = float(np.linalg.norm(np.subtract(scenario.target.position, scenario.start.position)))
    return max(2.0 * math.sqrt(dist / A_REF), 4.0 * scenario.perch.t_k)


def _precheck(scenario: Scenario) -> None:
    v = scenario.vehicle
    weight = v.mass * G
    if v.thrust_max <= weight:
        raise InfeasibleError(
            f"motors too weak to hover: thrust_max = {v.thrust_max:g} N does not exceed the "
            f"weight m g = {weight:.3f} N",
            {"bound": "thrust_max", "weight_N": weight},
        )
    touchdown = v.mass * scenario.perch.alpha
    if not v.thrust_min < touchdown < v.thrust_max:
        raise InfeasibleError(
            f"the touchdown thrust m alpha = {touchdown:.3f} N lies outside the thrust limits "
            f"({v.thrust_min:g}, {v.thrust_max:g}) N: change perch.alpha or the vehicle limits",
            {"bound": "touchdown_thrust", "thrust_N": touchdown},
        )


def _checked_solution(pqp: PerchingQP, solver: str, options: SolverOptions | None) -> Solution:
    sol = solve_qp(pqp.data, solver, options)
    if sol.status is SolveStatus.PRIMAL_INFEASIBLE:
        raise InfeasibleError(
            f"the perching QP is infeasible ({solver}: {sol.native_status}): the touchdown, "
            "impact-velocity and attitude-window constraints cannot hold together",
            {"solver": solver, "status": sol.status.value},
        )
    if not sol.status.ok:
        raise SolverError(
            f"{solver} did not solve the perching QP: {sol.native_status} after "
            f"{sol.iterations} iterations (try --solver proxsuite or cvxpy)"
        )
    data = pqp.data
    Az = data.A @ sol.x
    excess = np.maximum(data.l - Az, 0.0) + np.maximum(Az - data.u, 0.0)
    scale = 1.0 + np.minimum(np.abs(data.l), np.abs(data.u))
    rel = excess / scale
    if rel.size and float(rel.max()) > ROW_TOL:
        k = int(np.argmax(rel))
        raise SolverError(
            f"{solver} returned a solution violating '{data.labels[k]}' by {excess[k]:.3g}; "
            "refusing to return it"
        )
    return sol


def plan(
    scenario: Scenario, solver: str | None = None, options: SolverOptions | None = None
) -> PlanResult:
    """Plan a perching trajectory for ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : the request.
    solver : backend name; default ``scenario.planner.solver``.
    options : solver options; default the backend's accurate options.

    Raises
    ------
    InfeasibleError
        Motors too weak, touchdown thrust outside the limits, infeasible QP, or a thrust bound
        still violated after the last time extension (``details`` says which and by how much).
    SolverError, SolverNotFound
        The backend failed or is not available.
    """
    _precheck(scenario)
    name = solver or scenario.planner.solver
    pl = scenario.planner
    total = initial_duration(scenario)
    durations = np.full(pl.segments, total / pl.segments)
    if pl.fov:
        log.info("FoV constraint requested; it is not part of this planner yet: planning without")
    for attempt in range(pl.max_extensions + 1):
        t0 = time.perf_counter()
        pqp = build_perching_qp(scenario, durations)
        build = time.perf_counter() - t0
        sol = _checked_solution(pqp, name, options)
        traj = pqp.trajectory(sol.x)
        checks = tuple(check_thrust(traj, scenario.vehicle))
        if all(c.satisfied for c in checks):
            metrics = compute_metrics(traj, scenario)
            traj = pqp.trajectory(sol.x, meta=_meta(scenario, sol, build, metrics, attempt))
            return PlanResult(traj, sol, pqp, checks, attempt, build, metrics, fov_imposed=False)
        log.info(
            "attempt %d: thrust bound violated on %s; adding %.3f s per segment",
            attempt,
            [c.segment for c in checks if not c.satisfied],
            pl.extension_s,
        )
        durations = durations + pl.extension_s
    raise _bound_failure(scenario, checks, pl.max_extensions, float(pqp.durations.sum()))


def _bound_failure(
    scenario: Scenario, checks: tuple[ThrustCheck, ...], extensions: int, duration: float
) -> InfeasibleError:
    v = scenario.vehicle
    hi = max(c.thrust_max for c in checks)
    lo = min(c.thrust_min for c in checks)
    parts = []
    if any(not c.upper.satisfied for c in checks):
        parts.append(f"thrust reaches {hi:.3f} N > thrust_max {v.thrust_max:g} N")
    if any(not c.lower.satisfied for c in checks):
        parts.append(f"thrust falls to {lo:.3f} N < thrust_min {v.thrust_min:g} N")
    return InfeasibleError(
        f"thrust bounds still violated after {extensions} time extensions "
        f"(duration {duration:.2f} s): "
        + "; ".join(parts)
        + " (raise planner.max_extensions or planner.extension_s, or relax the vehicle limits)",
        {"thrust_max_N": hi, "thrust_min_N": lo, "duration_s": duration},
    )


def _meta(
    scenario: Scenario, sol: Solution, build: float, metrics: TrajectoryMetrics, ext: int
) -> dict:
    pad = scenario.pad
    v = scenario.vehicle
    return {
        "vehicle": {"mass": v.mass, "thrust_min": v.thrust_min, "thrust_max": v.thrust_max},
        "target": {
            "position": [float(x) for x in scenario.target.position],
            "normal": pad.normal.tolist(),
            "upslope": pad.upslope.tolist(),
            "lateral": pad.lateral.tolist(),
            "inclination_deg": scenario.target.inclination_deg,
        },
        "solver": {
            "name": sol.solver,
            "status": sol.status.value,
            "solve_time_s": sol.solve_time_s,
            "build_time_s": build + sol.setup_time_s,
            "iterations": sol.iterations,
        },
        "metrics": metrics.as_dict(),
        "planner": {
            "time_extensions": ext,
            "fov_constraint": False,
            "cost": sol.objective,
            "cost_derivative": scenario.planner.cost_derivative,
            "degree": scenario.planner.degree,
        },
    }


def summary(result: PlanResult) -> str:
    """The one-screen text summary printed by ``avp-opt plan``."""
    m = result.metrics
    s = result.qp.scenario
    v = s.vehicle
    sol = result.solution
    lines = [
        f"avp-opt plan: {s.target.inclination_deg:g} deg pad at {list(s.target.position)} m",
        f"  duration        {m.duration_s:.3f} s in {len(result.qp.durations)} segments "
        f"({result.extensions} time extensions)",
        f"  thrust          {m.thrust_min_N:.3f} .. {m.thrust_max_N:.3f} N "
        f"(limits {v.thrust_min:g} .. {v.thrust_max:g} N, exact Sturm check passed)",
        f"  touchdown       b3 error {m.touchdown_b3_error_deg:.4f} deg, position error "
        f"{m.touchdown_position_error_m:.2e} m, v_in {m.v_in:.3f} m/s, v_slope {m.v_slope:.3f} m/s",
        f"  attitude window max angle b3 to normal {m.window_b3_max_deg:.2f} deg over the last "
        f"{s.perch.t_k:g} s",
        f"  visibility      {100 * m.visibility_time:.1f} % of time, "
        f"{100 * m.visibility_space:.1f} % of path (FoV constraint not imposed)",
        f"  solver          {sol.solver}: {sol.status.value} in {sol.iterations} iterations, "
        f"build {1e3 * (result.build_time_s + sol.setup_time_s):.2f} ms, "
        f"solve {1e3 * sol.solve_time_s:.2f} ms",
    ]
    return "\n".join(lines)
