"""One-shot perching planner: QP on flat-output splines, exact thrust checks, time extension.

The loop of paper section "Perching Actuator Constraints":

1. allocate time (:func:`initial_duration`, equal segments);
2. build the QP (:func:`avp_opt.formulations.qp.build_perching_qp`) and solve it, with the FoV
   step of :mod:`avp_opt.fov_planning` when ``planner.fov`` is on;
3. check ``tau_min < tau(t) < tau_max`` exactly on every segment (Algorithm "GBC",
   :mod:`avp_opt.thrust_bounds`), and the vehicle's optional limits on thrust rate, body rate,
   angular acceleration and moments (:mod:`avp_opt.dynamic_bounds`, appendix bounds);
4. if a bound fails, add ``planner.extension_s`` to every segment and go to 2, at most
   ``planner.max_extensions`` times; then raise :class:`InfeasibleError` naming the bound.

Each QP goes down the fallback chain ``(solver, *planner.fallback)`` and every answer is
re-checked from the data (rows, KKT residuals, finiteness; the touchdown conditions on the
trajectory): a bad answer is never a plan (:func:`plan`, "Fallback chain and re-checks").
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from .duration_search import search_duration
from .dynamic_bounds import (
    SAMPLE_STEP_S,
    DynamicCheck,
    DynamicLimits,
    check_limits,
    sample_dynamics,
)
from .errors import AvpError, InfeasibleError, SolverError
from .formulations.elastic import conflicting_groups
from .formulations.kkt import KKTResiduals
from .formulations.problem import QPData
from .formulations.qp import FUNCTIONS, SHARED_FUNCTIONS, PerchingQP, ProgramFunctions
from .formulations.reduce import EqualityCache
from .fov_elastic import plan_with_scp
from .fov_lookat import plan_with_look_at
from .fov_planning import FovReport, plan_with_fov
from .metrics import TrajectoryMetrics, compute_metrics
from .scenario import G, Scenario, Vehicle
from .solvers import Solution, SolverOptions, SolveStatus, get_backend, solve_qp
from .threads import one_blas_thread
from .thrust_bounds import ThrustCheck, check_thrust
from .trajectory import Trajectory, scenario_blocks

__all__ = [
    "A_REF",
    "COMPLEMENTARITY_TOL",
    "Extended",
    "KKT_TOL",
    "PlanContext",
    "PlanResult",
    "ROW_TOL",
    "TOUCHDOWN_TOL",
    "check_hover_and_touchdown",
    "extension_loop",
    "at_static_duration",
    "initial_duration",
    "plan",
    "solve_checked",
    "summary",
    "unsolved_error",
]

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
    dynamic_checks: tuple[DynamicCheck, ...]
    extensions: int
    build_time_s: float
    """Planning time of the successful attempt outside the final QP solve (QP builds, FoV passes,
    fallback analysis, bound checks excluded), s."""
    fov: FovReport
    precomputed_metrics: TrajectoryMetrics | None = field(default=None, repr=False, compare=False)
    """The figures of :attr:`metrics` when :func:`plan` computed them (``diagnostics=True``)."""

    @property
    def metrics(self) -> TrajectoryMetrics:
        """Dense-grid figures of the trajectory (:func:`~avp_opt.metrics.compute_metrics`); a plan
        made with ``diagnostics=False`` computes them on first use."""
        if self.precomputed_metrics is None:
            traj = self.trajectory
            m = compute_metrics(
                traj, traj.scenario if traj.scenario is not None else self.qp.scenario
            )
            object.__setattr__(self, "precomputed_metrics", m)
            return m
        return self.precomputed_metrics

    @property
    def kkt(self) -> KKTResiduals:
        """KKT residuals of the final QP answer, from the QP data alone."""
        return self.solution.kkt_residuals(self.qp.data)

    def nlp_fov_rows(self) -> tuple[float, np.ndarray, np.ndarray]:
        """What the discretised NLP takes of this plan's FoV rows, as ``avp-opt compare``
        passes them: the total duration (s), the FoV points as fractions of it, and their
        targets (m; ``-inf`` where a point has none)."""
        total = float(self.qp.durations.sum())
        frac = np.asarray(self.fov.times, float) / total
        raw = np.asarray(self.fov.targets, float)
        if raw.size != frac.size:
            raw = np.full(frac.size, np.nan)
        return total, frac, np.where(np.isfinite(raw), raw, -np.inf)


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


def at_static_duration(scenario: Scenario) -> Scenario:
    """``scenario`` with ``planner.duration`` fixed at the static rule's guess
    (:func:`initial_duration`; time extensions still apply) when its pad moves and the duration
    is free, so that :func:`plan` does not search it (:mod:`avp_opt.duration_search`); any
    other scenario as it is. For the closed loop's plans (one rule for AVP and one-shot) and the
    C library's reference (the C step does not search)."""
    if not scenario.moving or scenario.planner.duration is not None:
        return scenario
    pl = dataclasses.replace(scenario.planner, duration=initial_duration(scenario))
    return scenario.replace(planner=pl)


def check_hover_and_touchdown(scenario: Scenario) -> None:
    """Raise :class:`InfeasibleError` before any QP when the motors cannot hover or the
    touchdown thrust ``m alpha`` (eq. "acceleration constraint") lies outside the thrust
    limits: no time allocation can help then."""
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


_RETRY = (SolveStatus.MAX_ITER, SolveStatus.SOLVED_INACCURATE, SolveStatus.TIME_LIMIT)

KKT_TOL = 1e-5
"""Largest KKT stationarity residual accepted from a backend's "solved" answer, computed from
the QP data (:func:`~avp_opt.formulations.kkt.kkt_residuals`): ``|P z + q + A'y|_inf``
relative to ``1 + max(|P z|_inf, |q|_inf, |A'y|_inf)``; the same bound on the dual-feasibility
residual (a multiplier of the wrong sign) relative to ``1 + |y|_inf``.

Measured with the accurate options: over the QPs the planner solves for the six cases of
``tests/conftest.py`` (FoV off and on, every FoV pass) and the replans of a noiseless 1.5 m AVP
episode, the relative stationarity is at most 2.0e-10 for OSQP, DAQP and PIQP, 9.9e-10 for
ProxSuite, 3.3e-11 for CVXPY; over the replans of noisy AVP episodes (1.5 and 3.5 m walls,
estimate noise ``EstimatorNoise.scaled`` 0.05 with FoV and 0.3 without) ProxSuite's reaches
2.3e-8. Dual feasibility stays below 1e-22. The tolerance leaves a factor 400 over the worst."""

COMPLEMENTARITY_TOL = 1e-4
"""Largest KKT complementarity residual ``max_i |y_i| gap_i`` accepted from a "solved" answer,
relative to ``1 + |y|_inf`` (a gap in the rows' units, weighted by the row's share of the
largest multiplier). Measured as for :data:`KKT_TOL`: at most 1.0e-10 for OSQP, DAQP and PIQP,
1.5e-7 for CVXPY, 4.6e-8 for ProxSuite on the cases and up to 1.5e-6 on the noisy replans (a
row 1.5e-6 off its bound under a large multiplier, within ProxSuite's tolerance after the
reduction). The tolerance leaves a factor 70 over the worst."""

TOUCHDOWN_TOL = 1e-6
"""Largest error of the returned trajectory at ``t_f`` accepted on the touchdown conditions
(position, acceleration, yaw; the impact velocities ``v_in`` and ``v_slope`` when set), relative
to ``1 + |target|`` in each quantity's units (m, m/s^2, rad, m/s). It guards the map from the
QP variables back to the trajectory (the reduction's recovery, the change to seconds): on the
cases of ``tests/conftest.py`` the errors are at most 2e-9."""


def _defect(qp: QPData, sol: Solution) -> str | None:
    """Why the "solved" answer ``sol`` cannot be used on ``qp`` (``None``: it passes): a
    non-finite primal or dual, a row violated beyond :data:`ROW_TOL`, or a KKT residual beyond
    :data:`KKT_TOL` (stationarity, dual feasibility) or :data:`COMPLEMENTARITY_TOL`."""
    if sol.x.shape != (qp.n,) or not np.all(np.isfinite(sol.x)):
        return "a non-finite or misshapen primal x"
    if sol.y.shape != (qp.m,) or not np.all(np.isfinite(sol.y)):
        return "non-finite or misshapen duals y"
    Az = qp.A @ sol.x
    excess = np.maximum(qp.l - Az, 0.0) + np.maximum(Az - qp.u, 0.0)
    scale = 1.0 + np.minimum(np.abs(qp.l), np.abs(qp.u))
    rel = excess / scale
    if rel.size and float(rel.max()) > ROW_TOL:
        k = int(np.argmax(rel))
        return f"a solution violating '{qp.labels[k]}' by {excess[k]:.3g}"
    kkt = sol.kkt_residuals(qp)
    size = max(
        float(np.max(np.abs(qp.P @ sol.x), initial=0.0)),
        float(np.max(np.abs(qp.q), initial=0.0)),
        float(np.max(np.abs(qp.A.T @ sol.y), initial=0.0)),
    )
    y_scale = 1.0 + float(np.max(np.abs(sol.y), initial=0.0))
    for name, value, ref, tol in (
        ("stationarity", kkt.stationarity, 1.0 + size, KKT_TOL),
        ("complementarity", kkt.complementarity, y_scale, COMPLEMENTARITY_TOL),
        ("dual feasibility", kkt.dual, y_scale, KKT_TOL),
    ):
        if not value <= tol * ref:  # also NaN
            return (
                f"a solution with KKT {name} residual {value:.3g} "
                f"({value / ref:.3g} relative, tolerance {tol:g})"
            )
    return None


def solve_checked(
    pqp: PerchingQP,
    chain: tuple[str, ...],
    options: SolverOptions | None,
    retry_infeasible: bool = True,
    cache: EqualityCache | None = None,
) -> Solution:
    """Solve with the first backend of ``chain``, falling back along it (field ``fallback`` of
    :class:`~avp_opt.scenario.PlannerSettings`), and re-check every solved answer.

    The first backend gets ``options``, the others their accurate options. An answer is used
    only with status ``SOLVED`` and when :func:`_defect` finds nothing wrong with it (finite
    ``x`` and ``y``, every row within :data:`ROW_TOL`, KKT residuals within :data:`KKT_TOL` and
    :data:`COMPLEMENTARITY_TOL`);
    a rejected "solved" answer goes to the next backend, like a ``MAX_ITER``,
    ``SOLVED_INACCURATE``, ``TIME_LIMIT`` or ``ERROR`` one, whose ``x`` is never used. A final
    status other than solved is returned, not raised: the caller decides (the FoV step asks the
    elastic LP, the planner raises). A ``PRIMAL_INFEASIBLE`` answer goes to the next backend,
    and stands when that one does not solve either; with ``retry_infeasible=False`` it is
    returned at once (the FoV passes: their elastic LP decides, and a second backend on an
    infeasible QP only costs time, ProxSuite running to its iteration limit). ``cache``: the
    equality cache of the QPs solved together
    (:class:`~avp_opt.formulations.reduce.EqualityCache`; the planner keeps one per
    :func:`plan` call), ``None`` for none.

    Raises
    ------
    SolverError
        A backend's "solved" answer was rejected and no backend of the chain gave one that
        passes, nor claimed the QP infeasible (that answer is returned: the caller's elastic
        LP decides whether the claim holds); the message names each rejection.
    """
    data = pqp.data
    retry = (*_RETRY, SolveStatus.ERROR) + ((SolveStatus.PRIMAL_INFEASIBLE,) * retry_infeasible)
    sol: Solution | None = None  # the unsolved answer to return when nothing passes
    rejected: list[str] = []
    why = ""
    for k, backend in enumerate(chain):
        if k:
            log.info("%s; trying %s", why, backend)
        cand = solve_qp(data, backend, options if k == 0 else None, cache)
        if cand.status.ok:
            defect = _defect(data, cand)
            if defect is None:
                return cand
            why = f"{cand.solver} returned {defect}"
            log.warning("%s; refusing to use it", why)
            rejected.append(why)
            continue
        why = f"{cand.solver}: {cand.status.value}"
        if sol is not None and sol.status is SolveStatus.PRIMAL_INFEASIBLE:
            break  # both say infeasible (or the second failed on it): the claim stands
        sol = cand
        if sol.status not in retry:
            break
    # An infeasibility claim after a rejected answer is returned, not raised: no x of it is
    # used, and the callers ask the elastic LP about every claim (the FoV step drops the
    # points it names; unsolved_error makes it an InfeasibleError only when the LP needs slack).
    claim = sol is not None and sol.status is SolveStatus.PRIMAL_INFEASIBLE
    if rejected and not claim:
        last = "" if sol is None else f"; {sol.solver}: {sol.status.value}"
        raise SolverError(
            "no backend of "
            + " -> ".join(chain)
            + " gave an answer that passes the re-checks: "
            + "; ".join(rejected)
            + last
            + "; refusing to return it"
        )
    assert sol is not None
    return sol


class _SampledChecks:
    """:func:`~avp_opt.dynamic_bounds.sample_dynamics` that samples each distinct trajectory
    once, for one planning call: the SCP's screen and acceptance test and the final check see
    the same trajectories (3 distinct of 5 samplings in a step of the AVP loop). Keyed by the
    trajectory's numbers; one per call, so nothing is shared between threads."""

    def __init__(self) -> None:
        self._seen: dict[tuple, list[DynamicCheck]] = {}

    def __call__(
        self,
        traj: Trajectory,
        vehicle: Vehicle,
        limits: DynamicLimits,
        step_s: float = SAMPLE_STEP_S,
        exact_too: bool = True,
    ) -> list[DynamicCheck]:
        key = (traj.durations.tobytes(), traj.coeffs.tobytes(), float(traj.t0), step_s, exact_too)
        hit = self._seen.get(key)
        if hit is None:
            hit = self._seen[key] = sample_dynamics(traj, vehicle, limits, step_s, exact_too)
        return list(hit)


@dataclass
class PlanContext:
    """What one planning call computes its numbers with, held by the caller instead of a
    module's cache: the program's QP functions (shared code, safe for every thread; compiled
    with ``ProgramFunctions(compiled=True)``), the equality cache of the call's QPs (their
    rows and cost are shared by the FoV passes and SCP iterations of one allocation) and the
    memo of its sampled dynamic checks. :func:`plan` makes a fresh one per call unless given
    one; a context is not meant to serve two threads at once."""

    functions: ProgramFunctions = SHARED_FUNCTIONS
    equalities: EqualityCache = field(default_factory=EqualityCache)
    samples: _SampledChecks = field(default_factory=_SampledChecks)


def _bounds_hold(
    traj: Trajectory,
    vehicle: Vehicle,
    limits: DynamicLimits,
    mode: str,
    sample: _SampledChecks,
) -> bool:
    """The exact thrust check and the vehicle's dynamic limits (Algorithm "GBC") on ``traj``,
    the latter checked as ``planner.dynamic_check`` says."""
    if not all(c.satisfied for c in check_thrust(traj, vehicle)):
        return False
    if not limits.any():
        return True
    return all(c.satisfied for c in check_limits(traj, vehicle, limits, mode, sample))


def _limits_sampled_hold(
    traj: Trajectory, vehicle: Vehicle, limits: DynamicLimits, sample: _SampledChecks
) -> bool:
    """The sampled check of every set dynamic limit: the SCP's acceptance test of an iterate."""
    return all(c.satisfied for c in sample(traj, vehicle, limits))


def _touchdown_defect(pqp: PerchingQP, traj: Trajectory) -> str | None:
    """Which touchdown condition the trajectory of a checked answer misses at ``t_f`` beyond
    :data:`TOUCHDOWN_TOL` (``None``: all hold), in the trajectory as returned."""
    sc = pqp.scenario
    tf = traj.t_final
    pos, vel, acc = (np.asarray(traj.evaluate(tf, order=k), float) for k in range(3))
    checks: list[tuple[str, np.ndarray, np.ndarray]] = [
        ("position", pos[:3], np.asarray(sc.touchdown_position, float)),
        ("acceleration", acc[:3], np.asarray(sc.touchdown_acceleration, float)),
        ("yaw", pos[3:], np.array([sc.touchdown_yaw])),
    ]
    pad = sc.pad
    if sc.perch.v_in is not None:
        checks.append(("v_in", np.array([-pad.normal @ vel[:3]]), np.array([sc.perch.v_in])))
    if sc.perch.v_slope is not None:
        checks.append(("v_slope", np.array([pad.upslope @ vel[:3]]), np.array([sc.perch.v_slope])))
    for name, got, want in checks:
        err = np.abs(got - want)
        if not np.all(err <= TOUCHDOWN_TOL * (1.0 + np.abs(want))):  # also NaN
            return f"{name} at t_f is {got.tolist()} instead of {want.tolist()}"
    return None


def unsolved_error(pqp: PerchingQP, chain: tuple[str, ...], sol: Solution) -> AvpError:
    """The error for an unsolved perching QP: the elastic LP decides whether it is infeasible
    (``InfeasibleError`` naming the conflicting groups) or the backends failed (``SolverError``)."""
    elastic = conflicting_groups(pqp.data)
    if elastic.feasible:
        return SolverError(
            f"{' and '.join(chain)} did not solve the perching QP: {sol.native_status} after "
            f"{sol.iterations} iterations, although it is feasible (try --solver cvxpy)"
        )
    proof = "; Farkas certificate verified" if sol.certificate is not None else ""
    return InfeasibleError(
        f"the perching QP is infeasible ({sol.solver}: {sol.native_status}{proof}): "
        f"{elastic.describe()}",
        {
            "solver": sol.solver,
            "status": sol.status.value,
            "groups": dict(elastic.conflict),
            "certificate": None if sol.certificate is None else sol.certificate.tolist(),
        },
    )


def plan(
    scenario: Scenario,
    solver: str | None = None,
    options: SolverOptions | None = None,
    previous: Trajectory | None = None,
    t0: float = 0.0,
    diagnostics: bool = True,
    context: PlanContext | None = None,
) -> PlanResult:
    """Plan a perching trajectory for ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : the request.
    solver : backend name; default ``scenario.planner.solver``.
    options : solver options; default the backend's accurate options.
    previous : trajectory to linearise the FoV constraint around (replanning); default the
        FoV-free solution of the same request.
    t0 : absolute start time of the new plan, s: the returned trajectory starts there, and the
        FoV constraint is linearised around ``previous`` at ``t0 + t`` (replanning passes the
        anticipated switch time ``t_ex`` of eq. "anti").
    diagnostics : compute the reports that do not decide anything: the dense-grid
        :class:`~avp_opt.metrics.TrajectoryMetrics` (then in the trajectory's ``meta`` too) and
        the dense and re-linearised FoV figures of :class:`~avp_opt.fov_planning.FovReport`.
        The replanning loop passes False (they cost more than the plan): the checks that decide
        (every QP row re-checked, the exact thrust and dynamic bound checks, the extensions) run
        either way, ``meta`` then has no ``metrics`` block, and :attr:`PlanResult.metrics` is
        computed on first use. Either way the trajectory carries ``scenario``, so that its
        file (:meth:`~avp_opt.trajectory.Trajectory.save`) always has the ``metrics`` block:
        computed when written, if not here.
    context : the functions and caches the call works with (:class:`PlanContext`); default
        a fresh one.

    Fallback chain and re-checks
    ----------------------------
    Every QP (the FoV-free one, each FoV pass, each time extension) is solved by the chain
    ``(solver, *scenario.planner.fallback)``, duplicates dropped, in that order (default
    :data:`~avp_opt.solvers.DEFAULT_SOLVER` then :data:`~avp_opt.solvers.DEFAULT_FALLBACK`;
    e.g. ``PlannerSettings(solver="daqp", fallback=("osqp", "proxsuite"))`` tries DAQP, then
    OSQP, then ProxSuite; ``fallback=()`` uses one backend). Every backend of the chain must be
    available, checked before the first solve. The first backend gets ``options``, the
    fallbacks their accurate options. The next backend is tried when an answer

    * has a status other than ``solved`` (``solved_inaccurate``, ``max_iter_reached``,
      ``time_limit_reached``, ``error``: its ``x`` is never used; ``primal_infeasible`` too,
      and the claim stands when the next backend does not solve either), or
    * claims ``solved`` but fails the re-check from the QP data: a NaN or infinite ``x`` or
      ``y``; a row violated by more than :data:`ROW_TOL`; a KKT stationarity or
      dual-feasibility residual beyond :data:`KKT_TOL` or a complementarity residual beyond
      :data:`COMPLEMENTARITY_TOL` (relative figures, measured values in their docstrings).

    When no backend passes, a rejected "solved" answer is a :class:`SolverError` naming each
    rejection (the residual and its tolerance); an unsolved status is decided by the elastic
    LP: :class:`InfeasibleError` naming the conflicting groups, or :class:`SolverError` when
    the QP is feasible. A FoV pass the backend finds infeasible goes to the elastic LP at once
    (the whole chain solves it again only when the LP finds it feasible). Last, the trajectory
    mapped back from the accepted answer must meet the touchdown conditions at ``t_f``
    (position, acceleration, yaw; ``v_in`` and ``v_slope`` when set) to :data:`TOUCHDOWN_TOL`,
    else :class:`SolverError`. An answer that passes is returned unchanged: the re-checks never
    alter a plan.

    Raises
    ------
    InfeasibleError
        Motors too weak, touchdown thrust outside the limits, infeasible QP, or a thrust bound
        still violated after the last time extension (``details`` says which and by how much).
    SolverError, SolverNotFound
        No backend of the chain gave an answer that passes the re-checks (the message names
        the residual or status), the trajectory misses a touchdown condition, or a backend is
        not available.

    Notes
    -----
    Runs with BLAS limited to one thread (:func:`avp_opt.threads.one_blas_thread`), as the
    episode does: the matrices are small.

    Examples
    --------
    The paper's 3.5 m wall: the plan meets the thrust limits everywhere (exact Sturm check)
    and touches down at 0.3 m/s into the pad and 2 m/s down its slope.

    >>> import avp_opt
    >>> result = avp_opt.plan(avp_opt.scenario_from_flags(distance=3.5, incline_deg=90.0))
    >>> all(check.satisfied for check in result.thrust_checks)
    True
    >>> m = result.metrics
    >>> print(f"v_in {m.v_in:.2f} m/s, v_slope {m.v_slope:.2f} m/s")
    v_in 0.30 m/s, v_slope -2.00 m/s
    >>> result.trajectory.save("traj.json")  # avp_opt.trajectory/1
    """
    if scenario.moving:
        return _plan_moving(scenario, solver, options, previous, t0, diagnostics, context)
    ctx = PlanContext() if context is None else context
    token = FUNCTIONS.set(ctx.functions)
    try:
        with one_blas_thread():
            return _plan(scenario, solver, options, previous, t0, diagnostics, ctx)
    finally:
        FUNCTIONS.reset(token)


def _plan_moving(
    scenario: Scenario,
    solver: str | None,
    options: SolverOptions | None,
    previous: Trajectory | None,
    t0: float,
    diagnostics: bool,
    context: PlanContext | None,
) -> PlanResult:
    """A translating pad (issue 21): planned in its frame, where it is at rest
    (:meth:`~avp_opt.scenario.Scenario.in_pad_frame`: the Galilean change of frame leaves the
    accelerations, so thrust, attitude, body rates and the camera's view, unchanged, and makes
    the touchdown point the pad's at touchdown and the impact velocity relative to the pad),
    then moved back to the world frame. Every check of :func:`plan` runs in the pad frame,
    where it means the same; ``qp`` and ``solution`` are that frame's, the trajectory and its
    metrics the world's (computed in the pad frame, :func:`~avp_opt.metrics.compute_metrics`).
    When the planner chooses the duration (``planner.duration`` is ``None``), it is searched:
    the minimum of ``snap cost + w_T T`` over FoV-free plans of the pad frame at each duration,
    ``w_T`` calibrated on the world-frame request with the pad at rest, then one full plan at
    the chosen duration (:mod:`avp_opt.duration_search`, recorded in the trajectory's
    ``planner`` block); a duration set by the caller (the closed loop's replans) is kept."""
    rel = scenario.in_pad_frame()
    v = np.asarray(scenario.target.velocity, float)
    prev = None if previous is None else previous.drifted(-v, t0, rel)
    if rel.planner.duration is None:
        report = diagnostics  # the request's, for the final plan

        def plan_at(sc: Scenario, *, diagnostics: bool) -> PlanResult:
            # the FoV-free evaluations (diagnostics False) do not read ``prev``
            return plan(sc, solver, options, prev, t0, diagnostics and report, context)

        still = dataclasses.replace(scenario.target, velocity=(0.0, 0.0, 0.0))
        res = search_duration(
            rel, plan_at, initial_duration(rel), at_rest=scenario.replace(target=still)
        ).result
    else:
        res = plan(rel, solver, options, prev, t0, diagnostics, context)
    return dataclasses.replace(res, trajectory=res.trajectory.drifted(v, t0, scenario))


R = TypeVar("R")


@dataclass(frozen=True)
class Extended(Generic[R]):
    """The answer of :func:`extension_loop`: the accepted pass's own ``outcome`` and
    ``trajectory``, the exact thrust checks and the dynamic checks that accepted it, the number
    of time extensions it took (``attempt``) and the accepted pass's wall time, s."""

    outcome: R
    trajectory: Trajectory
    thrust: tuple[ThrustCheck, ...]
    dynamic: tuple[DynamicCheck, ...]
    attempt: int
    elapsed_s: float


def extension_loop(
    scenario: Scenario,
    run_pass: Callable[[np.ndarray], tuple[R, Trajectory]],
    sample: _SampledChecks | None = None,
) -> Extended[R]:
    """The planning loop of Algorithm "GBC", around one planning pass.

    After the hover and touchdown thrust checks, ``run_pass(durations)`` plans on the equal
    allocation of :func:`initial_duration` (the planner's pass: the FoV method's QPs with the
    fallback chain; the SQP reference's: one QP pass and the coefficient NLP) and returns its
    outcome and trajectory. The exact thrust check (eq. "global constraint") and, when the
    vehicle sets them, the dynamic limits (``planner.dynamic_check``; ``sample`` memoises the
    sampled ones) decide: the answer is accepted, or every segment is extended by
    ``planner.extension_s`` and the pass runs again, ``planner.max_extensions`` times at most.

    Raises
    ------
    InfeasibleError
        Motors too weak or touchdown thrust out of range (before any pass), or a bound still
        violated after the last extension (``details``: thrust extremes and duration).
    """
    check_hover_and_touchdown(scenario)
    pl, v = scenario.planner, scenario.vehicle
    durations = np.full(pl.segments, initial_duration(scenario) / pl.segments)
    limits = DynamicLimits.of(v)
    sample = _SampledChecks() if sample is None else sample
    checks: tuple[ThrustCheck, ...] = ()
    dyn: tuple[DynamicCheck, ...] = ()
    traj: Trajectory | None = None
    for attempt in range(pl.max_extensions + 1):
        tic = time.perf_counter()
        outcome, traj = run_pass(durations)
        elapsed = time.perf_counter() - tic
        checks = tuple(check_thrust(traj, v))
        dyn = ()
        if all(c.satisfied for c in checks) and limits.any():
            dyn = tuple(check_limits(traj, v, limits, pl.dynamic_check, sample))
        if all(c.satisfied for c in checks) and all(c.satisfied for c in dyn):
            return Extended(outcome, traj, checks, dyn, attempt, elapsed)
        log.info(
            "attempt %d: bounds violated (%s); adding %.3f s per segment",
            attempt,
            ", ".join(
                [f"thrust on segment {c.segment}" for c in checks if not c.satisfied]
                + [f"{c.quantity} on segment {c.segment}" for c in dyn if not c.satisfied]
            ),
            pl.extension_s,
        )
        durations = durations + pl.extension_s
    assert traj is not None  # max_extensions >= 0: at least one pass ran
    raise _bound_failure(scenario, checks, dyn, pl.max_extensions, traj.duration)


def _plan(
    scenario: Scenario,
    solver: str | None,
    options: SolverOptions | None,
    previous: Trajectory | None,
    t0: float,
    diagnostics: bool,
    ctx: PlanContext,
) -> PlanResult:
    name = solver or scenario.planner.solver
    pl = scenario.planner
    chain = (name, *(b for b in pl.fallback if b != name))
    cache = ctx.equalities  # the QPs of this call share their equality rows and cost
    limits = DynamicLimits.of(scenario.vehicle)
    sample = ctx.samples
    t_start = t0 if previous is not None else None
    checked = False

    def solve(q: QPData) -> Solution:
        return solve_checked(q, chain, options, cache=cache)

    def run_pass(
        durations: np.ndarray,
    ) -> tuple[tuple[PerchingQP, Solution, FovReport], Trajectory]:
        nonlocal checked
        if not checked:  # an unknown or missing backend fails before the first solve
            for backend in chain:
                get_backend(backend)
            checked = True
        if pl.fov and pl.fov_method == "scp":
            pqp, sol, report = plan_with_scp(
                scenario,
                durations,
                solve,
                previous,
                t_start,
                diagnostics,
                solve,
                screen=lambda tr: _bounds_hold(
                    tr, scenario.vehicle, limits, pl.dynamic_check, sample
                ),
                accept=(
                    (lambda tr: _limits_sampled_hold(tr, scenario.vehicle, limits, sample))
                    if limits.any()
                    else None
                ),
            )
        elif pl.fov and pl.fov_method == "look-at":
            pqp, sol, report = plan_with_look_at(
                scenario, durations, solve, previous, t_start, diagnostics
            )
        else:
            pqp, sol, report = plan_with_fov(
                scenario,
                durations,
                solve,
                previous,
                t_start=t_start,
                diagnostics=diagnostics,
                solve_pass=lambda q: solve_checked(q, chain, options, False, cache),
            )
        if not sol.status.ok:
            raise unsolved_error(pqp, chain, sol)
        traj = pqp.trajectory(sol.x)
        miss = _touchdown_defect(pqp, traj)
        if miss is not None:
            raise SolverError(
                f"the trajectory of {sol.solver}'s answer misses a touchdown condition: {miss} "
                f"(tolerance {TOUCHDOWN_TOL:g} relative); refusing to return it"
            )
        return (pqp, sol, report), traj

    done = extension_loop(scenario, run_pass, sample)
    pqp, sol, report = done.outcome
    # the scenario goes with the trajectory: without diagnostics, its file's metrics are
    # computed from it when it is written (Trajectory.to_dict), not here
    traj = dataclasses.replace(done.trajectory, t0=float(t0), scenario=scenario)
    metrics = compute_metrics(traj, scenario) if diagnostics else None
    build = max(done.elapsed_s - sol.solve_time_s - sol.setup_time_s, 0.0)
    traj.meta.update(_meta(scenario, sol, build, metrics, done.attempt, report))
    return PlanResult(
        traj, sol, pqp, done.thrust, done.dynamic, done.attempt, build, report, metrics
    )


def _bound_failure(
    scenario: Scenario,
    checks: tuple[ThrustCheck, ...],
    dyn: tuple[DynamicCheck, ...],
    extensions: int,
    duration: float,
) -> InfeasibleError:
    v = scenario.vehicle
    hi = max(c.thrust_max for c in checks)
    lo = min(c.thrust_min for c in checks)
    parts = []
    if any(not c.upper.satisfied for c in checks):
        parts.append(f"thrust reaches {hi:.3f} N > thrust_max {v.thrust_max:g} N")
    if any(not c.lower.satisfied for c in checks):
        parts.append(f"thrust falls to {lo:.3f} N < thrust_min {v.thrust_min:g} N")
    for c in dyn:
        if not c.satisfied:
            parts.append(
                f"{c.quantity} on segment {c.segment}: reaches {c.sampled_max:.3g} "
                f"(bound {c.bound_max:.3g}) against the limit {c.limit:g} ({c.detail})"
            )
    return InfeasibleError(
        f"bounds still violated after {extensions} time extensions "
        f"(duration {duration:.2f} s): "
        + "; ".join(parts)
        + " (raise planner.max_extensions or planner.extension_s, or relax the vehicle limits)",
        {"thrust_max_N": hi, "thrust_min_N": lo, "duration_s": duration},
    )


def _meta(
    scenario: Scenario,
    sol: Solution,
    build: float,
    metrics: TrajectoryMetrics | None,
    ext: int,
    fov: FovReport,
) -> dict:
    return {
        **scenario_blocks(scenario),
        "solver": {
            "name": sol.solver,
            "status": sol.status.value,
            "solve_time_s": sol.solve_time_s,
            "build_time_s": build + sol.setup_time_s,
            "iterations": sol.iterations,
        },
        **({} if metrics is None else {"metrics": metrics.as_dict()}),
        "fov": fov.as_dict(),
        "planner": {
            "time_extensions": ext,
            "fov_constraint": fov.imposed,
            "fov_method": fov.method if fov.requested else None,
            # the snap cost (eq. "cost integral"): an SCP answer's objective also has the penalty
            "cost": fov.scp["snap_cost"] if "snap_cost" in fov.scp else sol.objective,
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
    k = result.kkt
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
        f"{100 * m.visibility_space:.1f} % of path inside the exact cone",
        f"  FoV constraint  {_fov_line(result.fov)}",
        f"  solver          {sol.solver}: {sol.status.value} in {sol.iterations} iterations, "
        f"final QP setup {1e3 * sol.setup_time_s:.2f} ms, solve {1e3 * sol.solve_time_s:.2f} ms; "
        f"building and FoV passes {1e3 * result.build_time_s:.1f} ms",
        f"  KKT residuals   stationarity {k.stationarity:.1e}, primal {k.primal:.1e}, "
        f"dual {k.dual:.1e}, complementarity {k.complementarity:.1e}",
    ]
    if result.fov.conflict:
        lines.append(f"  FoV conflict    {result.fov.conflict}")
    return "\n".join(lines)


def _fov_line(fov: FovReport) -> str:
    if not fov.requested:
        return "off (--no-fov)"
    n = len(fov.times)
    in_view = int(np.sum(fov.exact_margin >= 0.0))
    if fov.method == "look-at" and fov.scp:
        return (
            f"look-at yaw baseline (FoV-free path, yaw tracking the bearing to the pad, rms "
            f"{fov.scp['yaw_rms_error_rad']:.2f} rad off it); {in_view}/{n} points in view"
        )
    if fov.scp.get("status") == "bounds":
        return (
            "elastic exact cone (SCP): every weight gave a plan beyond a bound that the "
            f"FoV-free plan meets; the FoV-free plan ({in_view}/{n} points in view)"
        )
    if fov.scp:
        s: dict[str, Any] = fov.scp
        crit = s["criticality"]
        return (
            f"elastic exact cone (SCP, view '{s['view']}', weight {s['weight']:g} per m s) at "
            f"{n} points every "
            f"{1e3 * float(s['spacing_s']):.0f} ms: {s['status']} after {s['subproblems']} "
            f"subproblems ({s['accepted']} steps"
            + (f", criticality {float(crit):.1e}" if isinstance(crit, float) else "")
            + f"); {in_view}/{n} points in view; snap cost x{float(s['snap_cost_ratio']):.2f} "
            "the FoV-free plan's"
        )
    if not fov.imposed:
        return f"DROPPED (incompatible with the perching constraints); {in_view}/{n} points in view"
    err = fov.as_dict()["linearisation_error_max_m"]
    lin = f", linearisation error {1e3 * err:.1f} mm" if isinstance(err, float) else ""
    return (
        f"imposed at {len(fov.kept)}/{n} points, {fov.passes} pass(es); {in_view}/{n} points "
        f"in view, {100 * fov.dense_share_in_view:.0f} % of their span{lin}"
    )
