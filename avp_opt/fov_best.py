"""What visibility is achievable: the best share of time in view found for a request (issue 17,
point 4).

Maximising the time in view is a counting objective (the measure of the set where the margin is
non-negative): not smooth, not convex. Its exact-penalty surrogate is the SCP of
:mod:`avp_opt.formulations.scp` with a large weight, where the snap cost only breaks ties. The
search runs it at the weights :data:`WEIGHTS` from several starts: the FoV-free optimum, the
look-at yaw baseline (:mod:`avp_opt.fov_lookat`), the FoV-free plan with its yaw turned late
either way (:data:`YAW_BUMP`) and the planner's own SCP plan at the default weight (each start
projected onto the rows and used whatever its cost), and that plan itself is a
candidate (so the best is never below what the planner gives); every answer is a trajectory
that meets every perching row, and one that fails the exact thrust check is discarded. The best
share of time inside the paper's exact cone (eq. "fov nonlinear", the dense grid of
:func:`~avp_opt.metrics.compute_metrics`) is an *achievable* value: a lower bound on the optimum,
not a certificate of it.

No certified upper bound is computed. A sample-by-sample relaxation would have to maximise the
margin at one time over the polytope of spline coefficients that meet the perching rows: a
non-concave function of the flat state (the cone lives in the body frame, whose attitude follows
the acceleration through the flatness map), so the relaxation itself needs a global method
(branch and bound over the flat state) before it bounds anything. The one instant that is out of
view for every feasible plan is the touchdown (``b3`` on the pad normal puts the pad centre in the
camera's focal plane), which bounds nothing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .errors import AvpError
from .formulations.scp import ScpSettings, solve_scp
from .metrics import compute_metrics
from .planner import plan
from .scenario import Scenario
from .threads import one_blas_thread
from .thrust_bounds import check_thrust
from .trajectory import Trajectory

__all__ = ["WEIGHTS", "BestVisibility", "best_visibility"]

YAW_BUMP = 2.0
"""Amplitude of the yaw-bump starts, rad, both ways (:mod:`avp_opt.formulations.scp`, "Starts")."""

WEIGHTS = (20.0, 200.0, 2000.0)
"""Weights ``w`` of the view deficit tried, (m s)^-1 (the default 20, then 10 and 100 times it)."""


@dataclass(frozen=True)
class BestVisibility:
    """The best plan found: its share of time in the exact cone, trajectory, weight and start,
    and every candidate's ``(weight, start, share or NaN)``."""

    share: float
    trajectory: Trajectory | None
    weight: float
    start: str
    candidates: tuple[tuple[float, str, float], ...]


def best_visibility(scenario: Scenario, weights: tuple[float, ...] = WEIGHTS) -> BestVisibility:
    """Search the plans of the module docstring for ``scenario`` at the planner's duration and
    return the best (its thrust checked exactly); with no ``weights``, the planner's own plan.

    Raises
    ------
    avp_opt.errors.AvpError
        The request cannot be planned without the FoV step either.
    """
    with one_blas_thread():  # small matrices, as in plan()
        return _search(scenario, weights)


def _search(scenario: Scenario, weights: tuple[float, ...]) -> BestVisibility:
    pl = scenario.planner
    free = plan(scenario.replace(planner=dataclasses.replace(pl, fov=False)), diagnostics=False)
    starts: dict[str, Trajectory | None] = {"fov-free": None}
    for name, method in (("look-at", "look-at"), ("scp", "scp")) if weights else (("scp", "scp"),):
        try:
            starts[name] = plan(
                scenario.replace(planner=dataclasses.replace(pl, fov=True, fov_method=method)),
                diagnostics=False,
            ).trajectory
        except AvpError:
            continue
    durations = free.qp.durations
    best: tuple[float, Trajectory | None, float, str] = (-1.0, None, float("nan"), "")
    candidates = []
    planner_plan = starts.get("scp")
    if planner_plan is not None and planner_plan.duration == free.trajectory.duration:
        # the planner's own plan (checked by plan()) is a candidate: the best is never below it
        share = compute_metrics(planner_plan, scenario).visibility_time
        candidates.append((pl.fov_weight, "planner", share))
        best = (share, planner_plan, pl.fov_weight, "planner")
    # every start forced (not only when it is cheaper at the start): the yaw bumps either way
    runs: list[tuple[str, Trajectory | None, float]] = [
        (name, start, 0.0) for name, start in starts.items() if name != "scp"
    ]
    runs += [("yaw bump +", None, YAW_BUMP), ("yaw bump -", None, -YAW_BUMP)]
    if starts.get("scp") is not None:
        runs.append(("scp", starts["scp"], 0.0))
    for w in weights:
        for name, start, bump in runs:
            settings = ScpSettings(weight=w, view=pl.fov_view, solver=pl.solver)
            try:
                res = solve_scp(
                    scenario,
                    durations,
                    settings,
                    previous=start,
                    force_previous=start is not None,
                    yaw_bump=bump,
                )
            except AvpError:
                candidates.append((w, name, float("nan")))
                continue
            traj = res.trajectory
            if not all(c.satisfied for c in check_thrust(traj, scenario.vehicle)):
                candidates.append((w, name, float("nan")))
                continue
            share = compute_metrics(traj, scenario).visibility_time
            candidates.append((w, name, share))
            if share > best[0]:
                best = (share, traj, w, name)
    share, traj, w, name = best
    return BestVisibility(
        share=float(share) if traj is not None else float("nan"),
        trajectory=traj,
        weight=w,
        start=name,
        candidates=tuple(candidates),
    )
