"""The Python counterpart of the C library's ``sqp`` formulation (``avp_sqp.c``), for comparisons.

For each time allocation of Algorithm "GBC" (the planner's initial duration, then extensions):

1. the planner's FoV step with one pass (:func:`avp_opt.fov_planning.plan_with_fov`, ProxSuite at
   :data:`~avp_opt.codegen.binding.REFERENCE_OPTIONS`, drop-all): the FoV-free QP, then the QP
   linearised around the previous plan (or the FoV-free plan), whose policy targets ``target_k``
   the C library holds fixed;
2. when that pass is imposed, the coefficient NLP of
   :func:`~avp_opt.formulations.nlp.build_coefficient_nlp` at the same fixed time with those
   targets and no thrust samples, ``h_k >= target_k`` on the exact smooth cone, solved by ipopt
   (an interior-point method, independent of the C library's active-set SQP) from the pass's
   answer;
3. the exact Sturm thrust check (:func:`avp_opt.thrust_bounds.check_thrust`); a violated bound
   extends the duration: steps 1 and 2 are the pass of the planner's own loop
   (:func:`avp_opt.planner.extension_loop`).

The C library and this path must agree on the status, the extensions, whether the FoV rows were
imposed, and the coefficients (``tests/test_codegen.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import AvpError, SolverError
from ..formulations.nlp import FEAS_TOL, NLPProblem, NLPResult, build_coefficient_nlp, solve_nlp
from ..formulations.reduce import EqualityCache
from ..fov_planning import plan_with_fov
from ..planner import extension_loop, solve_checked, unsolved_error
from ..scenario import Scenario
from ..solvers import SolveStatus
from ..trajectory import Trajectory
from .binding import REFERENCE_OPTIONS, status_of
from .layout import REFERENCE_SOLVER, reference_scenario

__all__ = ["IPOPT_ACCEPTABLE_KKT_TOL", "SqpReference", "python_sqp_replan"]

IPOPT_ACCEPTABLE_KKT_TOL = 1e-6
"""Largest KKT residual (scaled objective) of an ipopt answer accepted at "acceptable level"."""


@dataclass(frozen=True)
class SqpReference:
    """The Python path's outcome: C status code, plan (starting at ``t0``), extensions used,
    whether the FoV rows were imposed, their targets ``target_k`` (m) and the NLP solve (``None``
    when they were not), or the error."""

    status: int
    trajectory: Trajectory | None
    extensions: int
    imposed: bool
    targets: np.ndarray | None
    nlp: NLPResult | None
    error: AvpError | None


def python_sqp_replan(
    scenario: Scenario,
    previous: Trajectory | None = None,
    t0: float = 0.0,
    tol: float = 1e-10,
) -> SqpReference:
    """Plan ``scenario`` as the C ``sqp`` formulation does (module docstring); ``previous`` and
    ``t0`` as in :func:`avp_opt.planner.plan`; ``tol`` is ipopt's tolerance."""
    sc = reference_scenario(scenario)
    sc = sc.replace(planner=dataclasses.replace(sc.planner, fov_passes=1))
    try:
        return _plan(sc, previous, t0, tol)
    except AvpError as e:
        code = status_of(e)
        if code is None:
            raise
        return SqpReference(code, None, 0, False, None, None, e)


def _solved(res: NLPResult) -> bool:
    """Solved, or ipopt's "acceptable level" with the KKT conditions met to
    :data:`IPOPT_ACCEPTABLE_KKT_TOL` anyway (its tolerance here is 1e-10, which the largest
    multipliers, ~1e6, keep it from reaching)."""
    if res.trajectory is None:
        return False
    if res.status is SolveStatus.SOLVED:
        return True
    k = res.kkt
    return (
        res.status is SolveStatus.SOLVED_INACCURATE
        and res.max_violation <= FEAS_TOL
        and max(k.stationarity, k.primal, k.dual, k.complementarity) <= IPOPT_ACCEPTABLE_KKT_TOL
    )


def _pass(
    sc: Scenario, durations: np.ndarray, previous: Trajectory | None, t0: float
) -> tuple[Trajectory, NLPProblem | None, np.ndarray | None]:
    """Step 1 and the program of step 2 (module docstring) on ``durations``: the pass's plan, and
    the coefficient NLP with the pass's targets when its FoV rows were imposed (else ``None``)."""
    chain = (REFERENCE_SOLVER,)
    cache = EqualityCache()  # the pass's QPs share their equality rows and cost
    pqp, sol, report = plan_with_fov(
        sc,
        durations,
        lambda q: solve_checked(q, chain, REFERENCE_OPTIONS, cache=cache),
        previous,
        t_start=t0 if previous is not None else None,
    )
    if not sol.status.ok:
        raise unsolved_error(pqp, chain, sol)
    if not report.imposed:
        return pqp.trajectory(sol.x), None, None
    nlp = build_coefficient_nlp(sc, durations, fov_targets=report.targets, thrust_samples=0)
    return pqp.trajectory(sol.x), nlp, report.targets


def reference_nlp(
    scenario: Scenario,
    durations: np.ndarray,
    previous: Trajectory | None = None,
    t0: float = 0.0,
) -> NLPProblem | None:
    """The coefficient NLP that the C ``sqp`` formulation solves on ``durations`` (s) for this
    request (``previous``, ``t0`` as in :func:`python_sqp_replan`), or ``None`` when its FoV
    pass imposes no row (the plan is then the convex QP's unique answer). Its answers, from
    any solver, are checked against it with
    :func:`~avp_opt.formulations.nlp.certificate.check_local_minimum`."""
    sc = reference_scenario(scenario)
    sc = sc.replace(planner=dataclasses.replace(sc.planner, fov_passes=1))
    return _pass(sc, np.asarray(durations, float), previous, t0)[1]


def _plan(sc: Scenario, previous: Trajectory | None, t0: float, tol: float) -> SqpReference:
    def run_pass(
        durations: np.ndarray,
    ) -> tuple[tuple[np.ndarray | None, NLPResult | None], Trajectory]:
        traj, nlp, targets = _pass(sc, durations, previous, t0)
        if nlp is None:
            return (None, None), traj
        res = solve_nlp(nlp, "ipopt", x0=nlp.x_from_trajectory(traj), tol=tol, max_iter=500)
        if not _solved(res) or res.trajectory is None:
            raise SolverError(f"ipopt did not solve the coefficient NLP: {res.native_status}")
        return (targets, res), res.trajectory

    # the planner's loop (time extensions until the exact thrust check holds; the reference
    # scenario sets no dynamic limit), around this formulation's pass
    done = extension_loop(sc, run_pass)
    targets, nlp_result = done.outcome
    traj = dataclasses.replace(done.trajectory, t0=float(t0)) if t0 else done.trajectory
    return SqpReference(0, traj, done.attempt, nlp_result is not None, targets, nlp_result, None)
