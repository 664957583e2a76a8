"""The perception-aware step of the planner (paper section "Field of View Constraint").

For one time allocation:

1. the FoV-free QP is solved first (it is the fallback, and the first linearisation point);
2. ``K = planner.fov_passes`` times, the FoV margin is expanded around the current trajectory at
   ``n_p`` points (:func:`~avp_opt.formulations.fov.linearize_fov`) and the QP is solved again with
   the FoV rows and their trust regions;
3. when a pass is infeasible, an elastic relaxation of the FoV groups alone
   (:func:`~avp_opt.formulations.elastic.conflicting_groups`) names the points that conflict with
   the perching constraints; with ``fov_fallback = "drop-conflicting"`` those points (an
   irreducible conflict, found by a deletion filter over several LPs) are dropped and the pass is
   solved again, with ``"drop-relaxed"`` (the replanning loop's default,
   :attr:`avp_opt.avp.AvpSettings.fov_fallback`) every point whose FoV or trust-region rows need
   slack in the first elastic LP is dropped (one LP; it may drop more points than needed), with
   ``"drop-all"`` (the paper's policy, section "Feasibility Conditions") every FoV row is
   dropped. The report records what happened.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from .formulations.elastic import conflicting_groups
from .formulations.fov import flat_state, fov_times, linearize_fov
from .formulations.problem import QPData
from .formulations.qp import FOV_GROUPS, PerchingQP, build_perching_qp
from .metrics import fov_margins
from .scenario import Scenario
from .solvers import Solution, SolveStatus
from .trajectory import Trajectory

__all__ = ["FovReport", "plan_with_fov", "exact_cone_margin"]

SolveFn = Callable[[PerchingQP], Solution]


@dataclass(frozen=True)
class FovReport:
    """What the FoV step did, and how the exact cone fares on the result.

    ``times`` (s from the plan start) and ``exact_margin`` (m, the exact cone margin of eq. "fov
    nonlinear" on the final trajectory, negative = out of view) are per requested point;
    ``kept`` lists the points whose rows are in the final QP.
    """

    requested: bool
    passes: int = 0
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kept: tuple[int, ...] = ()
    dropped_all: bool = False
    conflict: str | None = None
    conflict_groups: tuple[str, ...] = ()
    exact_margin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    linear_margin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The last pass's linearised margin ``h0 + grad (xi - xi0)`` on the final trajectory at the
    kept points (m; NaN at dropped points)."""
    nonlinear_margin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The same margin ``h`` evaluated exactly on the final trajectory (m): the linearisation
    error is ``|linear_margin - nonlinear_margin|``."""
    targets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Right-hand side ``target_k`` of the last pass's rows ``h_lin >= target_k`` at the kept
    points (m; NaN at dropped points): what the QP demanded of the margin there."""
    dense_share_in_view: float = float("nan")
    """Share of a dense grid over ``[t_1, t_np]`` with the tag inside the exact cone."""
    dense_min_margin: float = float("nan")
    """Smallest exact cone margin on that grid, m."""
    method: str = "passes"
    """``planner.fov_method`` that made the plan: ``"passes"`` (this module), ``"scp"``
    (:mod:`avp_opt.fov_elastic`; then ``passes`` counts accepted SCP steps and ``times`` are
    its penalty points, all kept) or ``"look-at"`` (:mod:`avp_opt.fov_lookat`, no FoV row)."""
    scp: dict[str, object] = field(default_factory=dict)
    """``"scp"``: the iteration's figures (status, subproblems, accepted steps, final trust
    radius, criticality, weight, warm start, snap cost and its ratio to the FoV-free plan);
    ``"look-at"``: its weight, snap cost and ratio, and the rms yaw error to the bearing."""

    @property
    def imposed(self) -> bool:
        """FoV rows are part of the final QP."""
        return bool(self.kept)

    def as_dict(self) -> dict[str, object]:
        return {
            "requested": self.requested,
            "method": self.method,
            **({"scp": dict(self.scp)} if self.scp else {}),
            "imposed": self.imposed,
            "passes": self.passes,
            "points": len(self.times),
            "kept": list(self.kept),
            "dropped_all": self.dropped_all,
            "conflict": self.conflict,
            "conflict_groups": list(self.conflict_groups),
            "points_in_view": (
                int(np.sum(self.exact_margin >= 0.0))
                if np.all(np.isfinite(self.exact_margin))
                else None
            ),
            "linearisation_error_max_m": _finite(
                float(np.nanmax(np.abs(self.linear_margin - self.nonlinear_margin)))
                if np.isfinite(self.linear_margin - self.nonlinear_margin).any()
                else None
            ),
            "exact_margin_min_m": _finite(
                float(self.exact_margin.min()) if self.exact_margin.size else None
            ),
            "dense_share_in_view": _finite(self.dense_share_in_view),
            "dense_min_margin_m": _finite(self.dense_min_margin),
        }


def _finite(x: float | None) -> float | None:
    """JSON-safe number: ``None`` for a missing or non-finite value."""
    return float(x) if x is not None and math.isfinite(float(x)) else None


def exact_cone_margin(scenario: Scenario, traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """Exact FoV margin (m) at absolute times ``t``: ``min(front, cone)`` of eq. "fov nonlinear",
    non-negative exactly when the pad centre is visible."""
    front, cone = fov_margins(traj, scenario, t)
    return np.minimum(front, cone)


def _fov_points_of(data: QPData, groups: Iterable[str]) -> set[int]:
    """The FoV points whose cone or trust-region group is among ``groups``."""
    points = set()
    for g in groups:
        spec = data.group_specs[g]
        if spec.group in FOV_GROUPS and spec.index is not None:
            points.add(spec.index)
    return points


def plan_with_fov(
    scenario: Scenario,
    durations: np.ndarray,
    solve: SolveFn,
    previous: Trajectory | None = None,
    t_start: float | None = None,
    diagnostics: bool = True,
    solve_pass: SolveFn | None = None,
) -> tuple[PerchingQP, Solution, FovReport]:
    """Run the FoV step for one time allocation (module docstring).

    ``solve`` solves a :class:`PerchingQP` and returns its :class:`Solution` whatever the status;
    a FoV pass that is not solved goes to the elastic LP, which decides whether the rows conflict.
    ``previous`` is the trajectory to linearise around (the FoV-free solution when ``None``),
    ``t_start`` the absolute time at which the new plan starts on ``previous``'s clock, s
    (default ``previous.t0``; replanning passes the anticipated switch time ``t_ex``).
    ``solve_pass`` solves the FoV passes (default ``solve``): the planner passes one that
    reports an infeasible pass at once, without trying its fallback backends, because the
    elastic LP decides; only a pass the LP finds feasible is solved again with ``solve``.
    Returns the final QP, its solution and the report; with ``diagnostics=False`` the report
    leaves out the figures that decide nothing and cost more than the step (``exact_margin``,
    ``nonlinear_margin``, ``dense_share_in_view`` and ``dense_min_margin`` stay NaN).
    """
    pl = scenario.planner
    pass_solve = solve if solve_pass is None else solve_pass
    # The FoV-free QP is the fallback and, for a first plan, the linearisation point. A replan
    # linearises around ``previous``, so there it is built and solved only when it is needed: when
    # every FoV point is dropped, or when the elastic LP finds the perching rows infeasible by
    # themselves (then it fails too, and its failure is the answer). A FoV pass that solves shows
    # it feasible, as it only adds rows. One or two QPs fewer per step, the same plan.
    cache: list[tuple[PerchingQP, Solution]] = []

    def fallback() -> tuple[PerchingQP, Solution]:
        if not cache:
            qp = build_perching_qp(scenario, durations)
            cache.append((qp, solve(qp)))
        return cache[0]

    if previous is None or not pl.fov or pl.fov_points == 0:
        base, base_sol = fallback()
        if base_sol.status is not SolveStatus.SOLVED or not pl.fov or pl.fov_points == 0:
            return base, base_sol, FovReport(requested=pl.fov)

    total = float(np.sum(durations))
    times = fov_times(total, pl.fov_points)
    around = previous if previous is not None else base.trajectory(base_sol.x)
    if previous is None:
        t_start = None
    elif t_start is None:
        t_start = previous.t0
    keep = list(range(pl.fov_points))
    pqp: PerchingQP | None = None
    sol: Solution | None = None
    kept: tuple[int, ...] = ()
    used = None
    conflict, conflict_groups, passes = None, (), 0
    for _ in range(pl.fov_passes):
        lin = linearize_fov(scenario, around, times, t_start=t_start, policy=pl.fov_policy)
        while keep:
            trial = build_perching_qp(scenario, durations, lin.subset(keep))
            trial_sol = pass_solve(trial)
            if trial_sol.status is SolveStatus.SOLVED:
                break
            hard = [g for g, r in trial.data.group_specs.items() if r.group not in FOV_GROUPS]
            elastic = conflicting_groups(
                trial.data, hard=hard, minimal=pl.fov_fallback == "drop-conflicting"
            )
            if not elastic.hard_feasible:  # the perching rows alone fail: so does the fallback
                base, base_sol = fallback()
                if base_sol.status is not SolveStatus.SOLVED:
                    return base, base_sol, FovReport(requested=pl.fov)
            if elastic.feasible and pass_solve is not solve:
                # the LP finds the pass feasible: give it the whole fallback chain
                trial_sol = solve(trial)
                if trial_sol.status is SolveStatus.SOLVED:
                    break
            names = _fov_points_of(trial.data, elastic.conflict)
            conflict = elastic.describe()
            if elastic.feasible:  # the backend failed on a QP the LP shows to be feasible
                conflict = (
                    f"{trial_sol.solver} stopped with '{trial_sol.status.value}' on FoV rows that "
                    "the elastic LP finds feasible: a solver failure, not a conflict"
                )
            conflict_groups = tuple(sorted(elastic.conflict))
            if pl.fov_fallback == "drop-all" or not names:
                keep = []
            else:
                keep = [k for k in keep if k not in names]
        if not keep:
            break  # keep the last feasible pass (the FoV-free plan when there was none)
        pqp, sol, kept, used = trial, trial_sol, tuple(keep), lin.subset(keep)
        passes += 1
        around, t_start = pqp.trajectory(sol.x), None
    if pqp is None or sol is None:  # no pass solved: the FoV-free plan
        pqp, sol = fallback()
    traj = pqp.trajectory(sol.x)
    margin = np.full(times.size, np.nan)
    if diagnostics:
        margin = exact_cone_margin(scenario, traj, traj.t0 + times)
    linear = np.full(times.size, np.nan)
    nonlinear = np.full(times.size, np.nan)
    targets = np.full(times.size, np.nan)
    if used is not None:
        targets[used.ids] = used.targets
        xi = flat_state(traj, traj.t0 + used.times)
        linear[used.ids] = used.h0 + np.sum(used.grad * (xi - used.xi0), axis=1)
        if diagnostics:
            exact_lin = linearize_fov(scenario, traj, used.times, policy=pl.fov_policy)
            nonlinear[used.ids] = exact_lin.h0
    share, lowest = math.nan, math.nan
    if diagnostics:
        dense_t = np.linspace(traj.t0 + times[0], traj.t0 + times[-1], 400)
        dense = exact_cone_margin(scenario, traj, dense_t)
        share, lowest = float(np.mean(dense >= 0.0)), float(dense.min())
    report = FovReport(
        requested=True,
        passes=passes,
        times=times,
        kept=kept,
        dropped_all=not kept,
        conflict=conflict,
        conflict_groups=conflict_groups,
        exact_margin=margin,
        linear_margin=linear,
        nonlinear_margin=nonlinear,
        targets=targets,
        dense_share_in_view=share,
        dense_min_margin=lowest,
    )
    return pqp, sol, report
