"""QP against SQP on one scenario (``avp-opt compare``): what linearising the FoV cone costs or
gains, and what each formulation and solver takes to solve.

Rows (one per formulation and solver; every NLP starts from the QP's solution):

* ``qp``: the paper's final perception-aware QP (``planner.fov_method = "passes"``: linearised
  FoV rows eq. "FoV linear" and their trust region; planned with
  :data:`~avp_opt.solvers.DEFAULT_SOLVER`), solved again by each QP
  backend of :attr:`CompareSettings.qp_backends` (default: all of
  :data:`avp_opt.solvers.BACKENDS`); ``planner``: the whole planning step of
  :func:`avp_opt.planner.plan` with each of them (FoV-free solve, FoV pass, Sturm checks,
  metrics);
* ``coef-nlp``: the QP's variables with the *exact* cone at the QP's points and the QP's targets
  (:func:`~avp_opt.formulations.nlp.build_coefficient_nlp`): the effect of linearising alone;
  ``coef-nlp-strict``: the exact cone ``h >= 0`` at every point (the paper's intent);
* ``discrete-nlp``: flat-state setpoints at a step ``h`` (the paper's ACADOS comparison,
  :func:`~avp_opt.formulations.nlp.build_discrete_nlp`) with the QP's FoV rows;
  ``discrete-nlp-strict``: the exact cone at every node of the FoV span;
* ``scp``: sequential convex programming (SCvx) on the exact cone made elastic, at dense points
  (:func:`avp_opt.formulations.scp.solve_scp`), the perching rows exact;
  ``coef-nlp-elastic``: the same elastic problem as one NLP (ipopt from the QP's answer),
  ``coef-nlp-elastic-free-time`` with a free final time;
* ``*-free-time``: the same with a free final time (time-weighted snap, duration within
  ``[T/3, 3T]``): ``coef-nlp-strict-free-time`` asks whether more (or less) time makes the exact
  cone at every point feasible.

Per row: median and p90 wall time over ``repeats`` solves (the solver call only; CasADi's solver
construction is reported once in ``build_ms``), iterations, the snap cost of eq. "cost integral",
duration, the exact cone's worst violation at the QP's points (eq. "fov nonlinear"), how far the
exact margin falls short of the QP's targets there, the thrust bound's violation on a dense grid
and its exact Sturm check (eq. "global constraint", Algorithm "GBC"), the share of time in view,
whether the touchdown checks hold, and the KKT residual. Infeasible or failed solves are rows
too, with their status.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .formulations.free_time import TIME_WEIGHT
from .formulations.nlp import (
    FEAS_TOL,
    NLPProblem,
    build_coefficient_nlp,
    build_discrete_nlp,
    make_nlp_solver,
)
from .formulations.nlp.coefficients import ElasticFov
from .formulations.problem import QPData
from .formulations.qp import attitude_window
from .formulations.scp import ScpSettings, solve_scp
from .fov_planning import exact_cone_margin
from .metrics import TrajectoryMetrics, compute_metrics
from .planner import PlanResult, plan
from .plotting import plot_paths
from .scenario import Scenario
from .solvers import BACKENDS, DEFAULT_SOLVER, solve_qp
from .thrust_bounds import check_thrust
from .timing import timed
from .trajectory import Trajectory

__all__ = [
    "CompareSettings",
    "CompareRow",
    "CompareReport",
    "PAPER_SOLVING_TIME_MS",
    "run_compare",
    "write_report",
    "touchdown_ok",
    "window_violation",
]

PAPER_SOLVING_TIME_MS = {
    "OOQP (linearised QP), Intel i5-9300H": 11.0,
    "ACADOS SQP (1 ms setpoints), Intel i5-9300H": 13.0,
    "OOQP, Snapdragon (on board)": 29.0,
    "OOQP, Xavier NX": 28.0,
    "ACADOS SQP, Xavier NX": 40.0,
}
"""Table "solving time" of the paper, ms."""

SLOW_S = 1.0
"""A solve slower than this (s) is repeated only :data:`SLOW_REPEATS` times."""
SLOW_REPEATS = 3

TOUCHDOWN_TOL = 1e-5
"""Tolerance of the touchdown checks: m, m/s, m/s^2 and degrees."""


@dataclass(frozen=True)
class CompareSettings:
    """How much to run. ``steps`` are the discrete NLP's steps (s); ``fine_step`` an extra
    discretisation solved with ``fine_solvers`` only (the paper's 1 ms), ``None`` to skip it."""

    repeats: int = 15
    steps: tuple[float, ...] = (0.02,)
    fine_step: float | None = 0.001
    fine_solvers: tuple[str, ...] = ("sqp-qrqp", "ipopt", "fatrop", "sqp-hpipm")
    fine_repeats: int = 1
    qp_backends: tuple[str, ...] = tuple(BACKENDS)
    """QP backends that re-solve the final QP (``qp`` rows) and run the whole planning step
    (``planner`` rows): every registered one by default (:data:`avp_opt.solvers.BACKENDS`)."""
    coef_solvers: tuple[str, ...] = ("sqp-qrqp", "sqp-osqp", "ipopt")
    discrete_solvers: tuple[str, ...] = ("sqp-qrqp", "ipopt", "fatrop", "sqp-hpipm")
    """No ``sqp-osqp``: OSQP rejects the indefinite Hessian of the Lagrangian that the exact
    cone gives the discretised program (CasADi then prints the whole QP to stderr). ``fatrop``
    and ``sqp-hpipm`` exploit its stage structure (:data:`~avp_opt.formulations.nlp.OCP_SOLVERS`;
    no free-time row: a free final time couples the stages)."""
    strict_solvers: tuple[str, ...] = ("sqp-osqp", "ipopt")
    discrete_strict_solvers: tuple[str, ...] = ("sqp-qrqp", "ipopt", "fatrop")
    free_time_solvers: tuple[str, ...] = ("ipopt",)
    scp: bool = True
    """Add the ``scp`` row: sequential convex programming on the exact cone made elastic
    (:func:`avp_opt.formulations.scp.solve_scp`, SCvx) at the QP's durations."""
    elastic_solvers: tuple[str, ...] = ("ipopt",)
    """Solvers of the ``coef-nlp-elastic`` row: the same elastic problem as the SCP's, as one NLP
    (:class:`~avp_opt.formulations.nlp.coefficients.ElasticFov`); empty: no row."""
    elastic_free_time: bool = True
    """Add the ``coef-nlp-elastic-free-time`` row (the elastic problem with a free final time,
    :attr:`elastic_solvers`); off in :meth:`quick` (ipopt takes 15-20 s on it)."""
    time_weight: float = TIME_WEIGHT
    """``w_T`` of the free-time rows, in the snap cost's units per second (default
    :data:`~avp_opt.formulations.free_time.TIME_WEIGHT`)."""
    max_iter: int = 50
    """Iteration limit of the SQP solvers (the solved cases take far fewer; a diverging SQP on
    the 1.5 m case spends long iterations until the limit)."""
    max_iter_ipopt: int = 200
    """Iteration limit of the interior-point solvers, ipopt and fatrop (the solved cases take up
    to 70 and 120)."""

    def iteration_limit(self, solver: str) -> int:
        """The iteration limit of NLP ``solver``: :attr:`max_iter_ipopt` for the interior-point
        solvers, :attr:`max_iter` for the SQPs."""
        return self.max_iter_ipopt if solver in ("ipopt", "fatrop") else self.max_iter

    @classmethod
    def quick(cls) -> CompareSettings:
        """Seconds' worth: 2 repeats, a 50 ms step, no 1 ms discretisation, fewer solvers."""
        return cls(
            repeats=2,
            steps=(0.05,),
            fine_step=None,
            coef_solvers=("sqp-osqp", "ipopt"),
            discrete_solvers=("sqp-qrqp", "ipopt", "fatrop"),
            strict_solvers=("ipopt",),
            discrete_strict_solvers=("ipopt",),
            elastic_free_time=False,
        )


@dataclass(frozen=True)
class CompareRow:
    """One line of ``compare.csv`` (units in the names: ms, s, m, N)."""

    formulation: str
    solver: str
    status: str
    median_ms: float
    p90_ms: float
    build_ms: float
    iterations: int
    cost: float
    duration_s: float
    cone_violation_m: float
    qp_target_shortfall_m: float
    thrust_violation_N: float
    thrust_exact_ok: bool
    visibility: float
    touchdown_ok: bool
    window_violation: float
    kkt_max: float
    violation_max: float
    """Largest violation of any row of the solved program (rows' units: m, m/s, m/s^2, m^2/s^4)."""
    violated: str
    """Every constraint group violated beyond :data:`~avp_opt.formulations.nlp.FEAS_TOL`, as
    ``group=value`` separated by ``;`` (empty when none is): a zero cone violation says nothing
    of a row whose touchdown is violated."""
    variables: int
    note: str = ""

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


@dataclass
class CompareReport:
    """Rows, trajectories to draw, and the per-point FoV table."""

    scenario: Scenario
    rows: list[CompareRow] = field(default_factory=list)
    paths: dict[str, Trajectory] = field(default_factory=dict)
    fov_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The QP's FoV points, s from the start; on a trajectory of another duration (free time)
    the same fractions of its duration."""
    fov_total: float = 1.0
    """The QP's duration, s."""
    qp_targets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qp_active: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    margins: dict[str, np.ndarray] = field(default_factory=dict)
    """Exact cone margin ``min(front, cone)`` (m) at the QP's FoV points, per drawn row."""


def touchdown_ok(
    traj: Trajectory, scenario: Scenario, metrics: TrajectoryMetrics | None = None
) -> bool:
    """Touchdown position, thrust axis (b3 along the pad normal) and impact velocity hold on
    ``traj`` within :data:`TOUCHDOWN_TOL` (m, deg, m/s); ``metrics`` of ``traj`` when already
    computed (the touchdown figures do not depend on the sample count)."""
    m = metrics if metrics is not None else compute_metrics(traj, scenario, samples=201)
    per = scenario.perch
    ok = m.touchdown_position_error_m <= TOUCHDOWN_TOL and m.touchdown_b3_error_deg <= 1e-3
    if per.v_in is not None:
        ok = ok and abs(m.v_in - per.v_in) <= TOUCHDOWN_TOL
    if per.v_slope is not None:
        ok = ok and abs(m.v_slope - per.v_slope) <= TOUCHDOWN_TOL
    return bool(ok)


def window_violation(traj: Trajectory, scenario: Scenario, samples: int = 301) -> float:
    """Largest excursion (m/s^2) of the acceleration out of the attitude-window box
    (eq. "acceleration discrete ineq constraint") on a dense grid of the last ``t_k`` seconds:
    0 for the QP up to round-off between its samples' spacing, positive between the nodes of a
    coarse discretisation."""
    lo, hi = attitude_window(scenario)
    t = np.linspace(traj.t_final - min(scenario.perch.t_k, traj.duration), traj.t_final, samples)
    acc = traj.evaluate(t, 2)[:, :3]
    return float(np.max(np.maximum(lo - acc, 0.0) + np.maximum(acc - hi, 0.0)))


def _qp_violation(data: QPData, x: np.ndarray) -> dict[str, float]:
    """Largest violation per group (:meth:`~avp_opt.formulations.qp.QPData.groups`) of the QP's
    rows at ``x``, in the rows' units."""
    if not np.all(np.isfinite(x)):
        return {"all": float("inf")}
    az = data.A @ x
    excess = np.maximum(data.l - az, 0.0) + np.maximum(az - data.u, 0.0)
    return {name: float(excess[idx].max()) for name, idx in data.groups().items()}


def _stats(times: list[float]) -> tuple[float, float]:
    arr = 1e3 * np.asarray(times)
    return float(np.median(arr)), float(np.percentile(arr, 90))


def _row(
    report: CompareReport,
    formulation: str,
    solver: str,
    status: str,
    times: list[float],
    build_s: float,
    iterations: int,
    cost: float,
    traj: Trajectory | None,
    kkt_max: float,
    violation: dict[str, float],
    variables: int,
    note: str = "",
) -> CompareRow:
    sc = report.scenario
    nan = float("nan")
    med, p90 = _stats(times) if times else (nan, nan)
    worst = max(violation.values(), default=nan)
    by_group: dict[str, float] = {}
    for key, size in violation.items():  # fov[3] -> fov
        group = key.split("[", 1)[0]
        by_group[group] = max(by_group.get(group, 0.0), size)
    violated = ";".join(f"{k}={e:.3g}" for k, e in sorted(by_group.items()) if e > FEAS_TOL)
    if traj is None:
        return CompareRow(
            formulation, solver, status, med, p90, 1e3 * build_s, iterations, cost, nan, nan,
            nan, nan, False, nan, False, nan, kkt_max, worst, violated, variables, note,
        )  # fmt: skip
    t_pts = traj.t0 + report.fov_times * traj.duration / report.fov_total
    margin = exact_cone_margin(sc, traj, t_pts)
    shortfall = np.where(
        np.isfinite(report.qp_targets), np.maximum(report.qp_targets - margin, 0.0), 0.0
    )
    metrics = compute_metrics(traj, sc)
    v = sc.vehicle
    thrust_viol = max(0.0, metrics.thrust_max_N - v.thrust_max, v.thrust_min - metrics.thrust_min_N)
    exact = all(c.satisfied for c in check_thrust(traj, v))
    return CompareRow(
        formulation=formulation,
        solver=solver,
        status=status,
        median_ms=med,
        p90_ms=p90,
        build_ms=1e3 * build_s,
        iterations=iterations,
        cost=cost,
        duration_s=traj.duration,
        cone_violation_m=float(np.max(np.maximum(-margin, 0.0))),
        qp_target_shortfall_m=float(shortfall.max()) if shortfall.size else 0.0,
        thrust_violation_N=thrust_viol,
        thrust_exact_ok=exact,
        visibility=metrics.visibility_time,
        touchdown_ok=touchdown_ok(traj, sc, metrics),
        window_violation=window_violation(traj, sc),
        kkt_max=kkt_max,
        violation_max=worst,
        violated=violated,
        variables=variables,
        note=note,
    )


def _qp_rows(report: CompareReport, result: PlanResult, settings: CompareSettings) -> None:
    data = result.qp.data
    for backend in settings.qp_backends:
        times_ms, sol = timed(functools.partial(solve_qp, data, backend), settings.repeats)
        times = [1e-3 * t for t in times_ms]
        traj = result.qp.trajectory(sol.x) if np.all(np.isfinite(sol.x)) else None
        kkt = sol.kkt_residuals(data)
        row = _row(
            report, "qp", backend, sol.status.value, times, 0.0, sol.iterations,
            sol.objective, traj, kkt.max(), _qp_violation(data, sol.x), data.n,
            "linearised FoV rows + trust region",
        )  # fmt: skip
        report.rows.append(row)
        if sol.status.ok and traj is not None and "qp" not in report.paths:
            report.paths["qp"] = traj


def _planner_rows(
    report: CompareReport, settings: CompareSettings, backends: Iterable[str]
) -> None:
    sc = report.scenario
    for backend in backends:
        times_ms, res = timed(functools.partial(plan, sc, backend), settings.repeats)
        times = [1e-3 * t for t in times_ms]
        report.rows.append(
            _row(
                report,
                "planner",
                backend,
                res.solution.status.value,
                times,
                0.0,
                res.solution.iterations,
                res.solution.objective,
                res.trajectory,
                res.kkt.max(),
                _qp_violation(res.qp.data, res.solution.x),
                res.qp.data.n,
                f"full step: FoV pass, Sturm checks, {res.extensions} extensions",
            )  # fmt: skip
        )


def _nlp_rows(
    report: CompareReport,
    name: str,
    problem: NLPProblem,
    solvers: Iterable[str],
    start: Trajectory,
    repeats: int,
    note: str,
    draw: bool,
    max_iter: int,
) -> None:
    x0 = problem.x_from_trajectory(start)
    for solver_name in solvers:
        tic = time.perf_counter()
        solver = make_nlp_solver(problem, solver_name, max_iter=max_iter)
        build = time.perf_counter() - tic
        res = solver(x0)
        times = [res.solve_time_s]
        count = repeats if res.solve_time_s < SLOW_S else min(repeats, SLOW_REPEATS)
        for _ in range(count - 1):
            res = solver(x0)
            times.append(res.solve_time_s)
        traj = res.trajectory
        report.rows.append(
            _row(
                report,
                name,
                solver_name,
                res.status.value,
                times,
                build,
                res.iterations,
                res.snap_cost,
                traj,
                res.kkt.max(),
                res.violation,
                problem.n,
                note
                + ("" if res.status.ok else f" ({res.native_status})")
                + (f"; {count} repeats" if count < repeats else ""),
            )  # fmt: skip
        )
        if draw and res.status.ok and traj is not None and name not in report.paths:
            report.paths[name] = traj


def run_compare(
    scenario: Scenario,
    settings: CompareSettings | None = None,
    progress: Callable[[str], None] | None = None,
) -> CompareReport:
    """Plan with the QP, then solve every formulation of the module docstring from its answer.

    Raises the planner's errors (:class:`~avp_opt.errors.InfeasibleError`, ...) when the QP
    itself cannot be planned: there is nothing to start the NLPs from.

    Examples
    --------
    The QP against the coefficient NLP (exact FoV cone) solved by ipopt from its answer, on
    the 60-degree pad (a small run: one repeat, no discretised NLP):

    >>> import dataclasses
    >>> import avp_opt
    >>> settings = dataclasses.replace(
    ...     avp_opt.CompareSettings.quick(), repeats=1, steps=(), qp_backends=("daqp",),
    ...     coef_solvers=("ipopt",), strict_solvers=(), discrete_strict_solvers=(),
    ...     free_time_solvers=(), elastic_solvers=(), scp=False)
    >>> report = avp_opt.run_compare(avp_opt.scenario_from_flags(incline_deg=60.0), settings)
    >>> sorted({row.formulation for row in report.rows})
    ['coef-nlp', 'planner', 'qp']
    >>> all(row.violation_max < 1e-6 for row in report.rows if row.status == "solved")
    True
    """
    st = settings or CompareSettings()
    say = progress or (lambda _msg: None)
    say("planning the QP")
    # the rows compare the paper's linearised QP with the NLPs: its plan is the passes' one
    # (the planner's default elastic SCP is the ``scp`` row)
    scenario = scenario.replace(planner=dataclasses.replace(scenario.planner, fov_method="passes"))
    result = plan(scenario, DEFAULT_SOLVER)
    traj = result.trajectory
    report = CompareReport(scenario=scenario)
    fov = result.fov
    total = float(result.qp.durations.sum())
    n_p = len(fov.times)
    report.fov_times = np.asarray(fov.times, float)
    report.fov_total = total
    report.qp_targets = (
        np.asarray(fov.targets, float) if fov.targets.size == n_p else np.full(n_p, np.nan)
    )
    report.qp_active = _active_fov_rows(result, n_p)
    _, frac, targets = result.nlp_fov_rows()

    say("QP backends")
    _qp_rows(report, result, st)
    _planner_rows(report, st, st.qp_backends)
    D = result.qp.durations
    kw = {"time_weight": st.time_weight}

    def nlp_rows(
        name: str, problem: NLPProblem, solvers: Iterable[str], note: str, draw: bool = False
    ) -> None:
        repeats = st.fine_repeats if name.endswith(f"-{fine_tag}") else st.repeats
        for solver_name in solvers:
            limit = st.iteration_limit(solver_name)
            _nlp_rows(report, name, problem, (solver_name,), traj, repeats, note, draw, limit)

    fine_tag = "none" if st.fine_step is None else f"{1e3 * st.fine_step:g}ms"
    if st.scp:
        say("sequential convex programming")
        _scp_row(report, scenario, D, st.repeats)
    if st.elastic_solvers:
        say("elastic coefficient NLP")
        elastic = build_coefficient_nlp(scenario, D, elastic=ElasticFov())
        nlp_rows(
            "coef-nlp-elastic",
            elastic,
            st.elastic_solvers,
            "exact cone elastic at dense points (the SCP's problem as one NLP)",
            draw=True,
        )
    if st.elastic_solvers and st.elastic_free_time:
        say("elastic coefficient NLP, free final time")
        elastic_free = build_coefficient_nlp(
            scenario, D, elastic=ElasticFov(), free_time=True, **kw
        )
        nlp_rows(
            "coef-nlp-elastic-free-time",
            elastic_free,
            st.elastic_solvers,
            "exact cone elastic at dense points, free final time",
            draw=True,
        )
    say("coefficient NLP")
    match = build_coefficient_nlp(scenario, D, targets)
    nlp_rows("coef-nlp", match, st.coef_solvers, "QP's FoV rows, exact cone", draw=True)
    strict = build_coefficient_nlp(scenario, D)
    nlp_rows("coef-nlp-strict", strict, st.strict_solvers, "exact cone h >= 0 at every point")
    strict_free = build_coefficient_nlp(scenario, D, free_time=True, **kw)
    nlp_rows(
        "coef-nlp-strict-free-time",
        strict_free,
        st.free_time_solvers,
        "exact cone at every point, free final time",
        draw=True,
    )
    free = build_coefficient_nlp(scenario, D, targets, free_time=True, **kw)
    nlp_rows(
        "coef-nlp-free-time", free, st.free_time_solvers, "QP's FoV rows, free final time", True
    )
    for step in st.steps:
        tag = f"{1e3 * step:g}ms"
        say(f"discrete NLP, {tag}")
        disc = build_discrete_nlp(scenario, total, step, fov_points=frac, fov_targets=targets)
        nlp_rows(
            f"discrete-nlp-{tag}",
            disc,
            st.discrete_solvers,
            "QP's FoV rows at the nearest nodes",
            draw=True,
        )
        every = build_discrete_nlp(scenario, total, step)
        nlp_rows(
            f"discrete-nlp-strict-{tag}",
            every,
            st.discrete_strict_solvers,
            "exact cone at every node of the FoV span",
        )
        free_d = build_discrete_nlp(
            scenario, total, step, fov_points=frac, fov_targets=targets, free_time=True, **kw
        )
        nlp_rows(
            f"discrete-nlp-free-time-{tag}",
            free_d,
            st.free_time_solvers,
            "QP's FoV rows, free final time",
        )
    if st.fine_step is not None:
        say(f"discrete NLP, {fine_tag}")
        fine = build_discrete_nlp(
            scenario, total, st.fine_step, fov_points=frac, fov_targets=targets
        )
        nlp_rows(
            f"discrete-nlp-{fine_tag}",
            fine,
            st.fine_solvers,
            "the paper's 1 ms setpoints, QP's FoV rows",
        )
    for name, path in report.paths.items():
        t = path.t0 + report.fov_times * path.duration / total
        report.margins[name] = exact_cone_margin(scenario, path, t)
    return report


_SCP_STATUS = {
    "converged": "solved",
    "stalled": "solved_inaccurate",
    "radius_min": "solved_inaccurate",
    "max_iter": "max_iter_reached",
}
"""SCvx's stop -> a :class:`~avp_opt.solvers.SolveStatus` value: a stop on the predicted
decrease is a stationary point of the exact-penalty problem; a trust region shrunk to its floor
is not proven stationary."""


def _scp_row(
    report: CompareReport, scenario: Scenario, durations: np.ndarray, repeats: int
) -> None:
    """The ``scp`` row: SCvx from the FoV-free optimum (the elastic cone at dense points, the
    perching rows exact); ``kkt_max`` is its last predicted decrease (scaled cost)."""
    times, res = [], None
    for _ in range(min(repeats, SLOW_REPEATS)):
        res = solve_scp(scenario, durations)
        times.append(res.wall_time_s)
    assert res is not None
    report.rows.append(
        _row(
            report,
            "scp",
            "scvx",
            _SCP_STATUS.get(res.status, "error"),
            times,
            0.0,
            res.iterations,
            res.snap_cost,
            res.trajectory,
            res.predicted_decrease,
            _qp_violation(res.qp.data, res.z),
            int(res.z.size),
            f"exact cone elastic at {res.times.size} points, view {ScpSettings().view}, weight "
            f"{res.weight:g}; {res.accepted} accepted steps, stop: {res.status}",
        )  # fmt: skip
    )
    if res.status in _SCP_STATUS and "scp" not in report.paths:
        report.paths["scp"] = res.trajectory


def _active_fov_rows(result: PlanResult, n_p: int) -> np.ndarray:
    """Which of the QP's linearised FoV rows ``fov[k]:cone`` hold with equality at its answer."""
    data = result.qp.data
    active = np.zeros(n_p, bool)
    az = data.A @ result.solution.x
    for i, spec in enumerate(data.rows):
        if spec.group == "fov" and spec.index is not None:
            k = spec.index
            slack = az[i] - data.l[i]
            active[k] = bool(slack <= 1e-6 * (1.0 + abs(data.l[i])))
    return active


def _fmt(v: object) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.4g}"
    return str(v)


def write_report(report: CompareReport, out: str | Path) -> dict[str, Path]:
    """Write ``compare.csv``, ``compare.md`` and ``compare_paths.png`` into ``out``."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [r.as_dict() for r in report.rows]
    csv_path = out_dir / "compare.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    md_path = out_dir / "compare.md"
    md_path.write_text(_markdown(report), encoding="utf-8")
    png_path = out_dir / "compare_paths.png"
    plot_paths(report.paths, report.scenario, png_path)
    return {"csv": csv_path, "md": md_path, "png": png_path}


def _markdown(report: CompareReport) -> str:
    sc = report.scenario
    cols = [
        ("formulation", "formulation"), ("solver", "solver"), ("status", "status"),
        ("median_ms", "median ms"), ("p90_ms", "p90 ms"), ("iterations", "iter"),
        ("cost", "snap cost"), ("duration_s", "T s"), ("cone_violation_m", "cone viol. m"),
        ("qp_target_shortfall_m", "short of QP targets m"),
        ("thrust_violation_N", "thrust viol. N"), ("thrust_exact_ok", "Sturm ok"),
        ("visibility", "in view"), ("touchdown_ok", "touchdown ok"),
        ("window_violation", "window viol. m/s2"), ("kkt_max", "KKT"),
        ("violated", "violated groups"),
    ]  # fmt: skip
    lines = [
        f"# QP against SQP: {sc.target.inclination_deg:g} deg pad at "
        f"{list(sc.target.position)} m, start {list(sc.start.position)} m",
        "",
        "Times are wall-clock medians and 90th percentiles of repeated solves from the QP's "
        "solution, on this machine. *cone viol.* is the exact cone's worst violation "
        '(eq. "fov nonlinear") at the QP\'s FoV points; *short of QP targets* is how far the exact '
        "margin falls below what the QP's linearised rows demanded there.",
        "",
        "| " + " | ".join(h for _, h in cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for r in report.rows:
        d = r.as_dict()
        lines.append("| " + " | ".join(_fmt(d[k]) for k, _ in cols) + " |")
    lines += ["", "## FoV points", ""]
    names = list(report.margins)
    lines.append("| k | t (QP) s | QP target m | QP row active | " + " | ".join(
        f"{n} margin m" for n in names) + " |")  # fmt: skip
    lines.append("|" + "---|" * (4 + len(names)))
    for k, t in enumerate(report.fov_times):
        cells = [str(k), f"{t:.3f}", _fmt(float(report.qp_targets[k])),
                 _fmt(bool(report.qp_active[k]))]  # fmt: skip
        cells += [_fmt(float(report.margins[n][k])) for n in names]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", _active_statement(report), "", '## The paper\'s table "solving time"', ""]
    lines += ["| setting | ms |", "|---|---|"]
    lines += [f"| {k} | {v:g} |" for k, v in PAPER_SOLVING_TIME_MS.items()]
    ours = [r for r in report.rows if r.formulation in ("qp", "planner") or "1ms" in r.formulation]
    lines += ["", "Ours, on this machine:", "", "| formulation | solver | status | median ms |"]
    lines += ["|---|---|---|---|"]
    lines += [f"| {r.formulation} | {r.solver} | {r.status} | {_fmt(r.median_ms)} |" for r in ours]
    return "\n".join(lines) + "\n"


def _active_statement(report: CompareReport) -> str:
    """Where the QP's linearised rows were active, does each SQP answer satisfy the exact cone
    (``margin >= 0``) and the exact version of the QP's row (``margin >= target``)?"""
    act = np.flatnonzero(report.qp_active)
    if act.size == 0:
        return "No linearised FoV row was active at the QP's answer."
    parts = [f"The QP's linearised FoV rows were active at points {act.tolist()}."]
    for name, margin in report.margins.items():
        if name == "qp":
            continue
        m = margin[act]
        tg = report.qp_targets[act]
        in_view = int(np.sum(m >= -1e-6))
        meets = int(np.sum(m >= tg - 1e-6))
        parts.append(
            f"{name}: exact cone satisfied at {in_view}/{act.size} of them, the exact version "
            f"of the QP's row at {meets}/{act.size}."
        )
    return " ".join(parts)
