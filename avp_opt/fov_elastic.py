"""The planner's elastic FoV step (``planner.fov_method = "scp"``, the default).

For one time allocation: the FoV-free QP is solved by the planner's re-checked fallback chain
(it is the start point, the cost scale and, when the cone is met everywhere, the answer), then
:func:`avp_opt.formulations.scp.solve_scp` runs SCvx on the exact cone made elastic at dense
points, every subproblem solved by the same chain. A replan (``previous`` given) starts from the
previous plan projected onto the new request's rows, so that the 30 Hz loop continues one
iteration instead of starting it again (the loop caps the subproblems per replan).

The plan returned is the last accepted iterate; its :class:`~avp_opt.formulations.qp.PerchingQP`
holds the subproblem that produced it (coefficients first, then the slacks), so that the
planner's KKT re-check and :attr:`avp_opt.planner.PlanResult.kkt` speak of the QP actually
solved.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .formulations.problem import QPData
from .formulations.qp import PerchingQP, build_perching_qp
from .formulations.scp import ScpSettings, solve_scp
from .fov_planning import FovReport, exact_cone_margin
from .scenario import Scenario
from .solvers import Solution, SolveStatus
from .trajectory import Trajectory

__all__ = ["BACKOFF", "pad_side", "plan_with_scp", "scp_settings"]

SolveFn = Callable[[PerchingQP], Solution]


BACKOFF = (0.1,)
"""Shares of ``planner.fov_weight`` tried, in turn, when the SCP plan violates a bound of the
planner's checks (thrust between the points, body rate, angular acceleration, moments: the
subproblem holds only sampled thrust rows) that the FoV-free plan meets at the same durations;
after the last, the FoV-free plan is returned (report status ``"bounds"``). Less view for the
bounds, not more time: measured on the robustness campaign's random requests with dynamic
limits, extending the time instead ran the SCP at ten durations in a row and still failed."""


def pad_side(scenario: Scenario) -> float:
    """+1 when the pad is to the left of the start heading (or straight ahead), -1 to the right:
    the bearing of the pad centre from the start position, relative to the start yaw."""
    d = np.subtract(scenario.target.position, scenario.start.position)
    bearing = math.atan2(float(d[1]), float(d[0])) - math.radians(scenario.start.yaw_deg)
    return 1.0 if math.remainder(bearing, 2.0 * math.pi) >= 0.0 else -1.0


def scp_settings(scenario: Scenario) -> ScpSettings:
    """The :class:`ScpSettings` of ``scenario.planner`` (weight, spacing, subproblem cap)."""
    pl = scenario.planner
    return ScpSettings(
        weight=pl.fov_weight,
        spacing=pl.fov_spacing,
        max_iter=pl.fov_iterations,
        solver=pl.solver,
        view=pl.fov_view,
    )


def plan_with_scp(
    scenario: Scenario,
    durations: np.ndarray,
    solve: SolveFn,
    previous: Trajectory | None = None,
    t_start: float | None = None,
    diagnostics: bool = True,
    solve_sub: SolveFn | None = None,
    screen: Callable[[Trajectory], bool] | None = None,
    accept: Callable[[Trajectory], bool] | None = None,
) -> tuple[PerchingQP, Solution, FovReport]:
    """The elastic FoV step for one time allocation (module docstring).

    ``screen`` (the planner's bound checks) is asked about the FoV-free plan first: when even
    that plan violates a bound at these durations, the SCP is not run and the FoV-free plan is
    returned (report status ``"skipped"``), so that the planner extends the time at the price
    of one QP instead of a whole SCP (on the random requests of the robustness campaign,
    unplannable ones took up to 49 s through ten extensions of full SCP runs). A duration at
    which the FoV-free plan passes is given the SCP; when its plan violates a bound there, the
    SCP runs again at the lower weights of :data:`BACKOFF`, and the FoV-free plan is returned
    when none passes (status ``"bounds"``). ``accept`` (the sampled check of the vehicle's
    dynamic limits, when it sets any) is each SCP iterate's acceptance test
    (:func:`avp_opt.formulations.scp.solve_scp`): the iteration stays inside the limits instead
    of leaving them and backing off the weight.

    ``solve`` solves the FoV-free QP (an unsolved answer is returned as is: the planner's
    elastic LP decides whether it is infeasible); ``solve_sub`` (default ``solve``) each SCP
    subproblem, which is always feasible (the slacks absorb the cone, the trust box is centred
    on an iterate that meets every row). ``previous`` and ``t_start`` (s, absolute) as in
    :func:`avp_opt.formulations.scp.solve_scp`.
    """
    base = build_perching_qp(scenario, durations)
    free = solve(base)
    if free.status is not SolveStatus.SOLVED:
        return base, free, FovReport(requested=True, method="scp")
    if screen is not None and not screen(base.trajectory(free.x)):
        return base, free, FovReport(requested=True, method="scp", scp={"status": "skipped"})
    sub_solve = solve if solve_sub is None else solve_sub
    d = base.durations

    def run(qp: QPData) -> Solution:
        return sub_solve(PerchingQP(qp, scenario, d, base.degree))

    settings = scp_settings(scenario)
    if not diagnostics:
        settings = ScpSettings(**{**settings.__dict__, "criticality": False})
    backoff = ""
    bump = 0.0 if previous is not None else pad_side(scenario) * scenario.planner.fov_yaw_start
    for attempt in range(len(BACKOFF) + 1):
        res = solve_scp(
            scenario,
            d,
            settings,
            solve=run,
            free=(base, free),
            previous=previous,
            t_start=t_start,
            yaw_bump=bump,
            accept=accept,
        )
        if screen is None or screen(res.trajectory):
            break
        if attempt == len(BACKOFF):
            # every weight gave a plan beyond a bound the FoV-free plan meets: that plan
            report = FovReport(
                requested=True,
                method="scp",
                scp={"status": "bounds", "weight": settings.weight, "wall_time_s": 0.0},
            )
            return base, free, report
        backoff = f"weight {settings.weight:g} broke a bound"
        weight = BACKOFF[attempt] * scenario.planner.fov_weight
        settings = ScpSettings(**{**settings.__dict__, "weight": weight})
    assert res.final_qp is not None and res.final_solution is not None
    pqp = PerchingQP(res.final_qp, scenario, d, base.degree)
    share, lowest = math.nan, math.nan
    if diagnostics:
        traj = res.trajectory
        dense_t = np.linspace(traj.t0 + res.times[0], traj.t0 + res.times[-1], 400)
        dense = exact_cone_margin(scenario, traj, dense_t)
        share, lowest = float(np.mean(dense >= 0.0)), float(dense.min())
    report = FovReport(
        requested=True,
        passes=res.accepted,
        times=res.times,
        kept=tuple(range(res.times.size)),
        exact_margin=res.margin,
        dense_share_in_view=share,
        dense_min_margin=lowest,
        method="scp",
        scp={
            "status": res.status,
            "subproblems": res.iterations,
            "accepted": res.accepted,
            "radius": res.radius,
            "criticality": res.criticality if math.isfinite(res.criticality) else None,
            "weight": res.weight,
            "spacing_s": settings.spacing,
            "view": settings.view,
            "warm_start": res.warm_start,
            "snap_cost": res.snap_cost,
            "snap_cost_ratio": res.snap_cost / res.reference_cost,
            "points_in_view_share": res.share_in_view,
            "wall_time_s": res.wall_time_s,
            **({"backoff": backoff} if backoff else {}),
        },
    )
    return pqp, res.final_solution, report
