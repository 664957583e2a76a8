"""CVXPY reference backend: the same QP written as a modelling-language problem.

It receives the *full* problem (equalities kept, no elimination, no whitening) and solves it
with Clarabel's interior-point method, so that its agreement with OSQP and ProxSuite also checks
the reduction of :mod:`avp_opt.formulations.reduce`. No conditioning is applied: on short
allocations (total under about 1.1 s) the unreduced problem is ill-conditioned enough that
Clarabel reports "solved inaccurate", which is itself a finding the reference is there to show.

CVXPY returns no duals on an infeasible problem (Clarabel's certificate stays in its own conic
rows), so on ``PRIMAL_INFEASIBLE`` the certificate is computed from the data by the phase-one
linear program :func:`avp_opt.formulations.kkt.infeasibility_certificate`.
"""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np

from ..errors import AvpError
from ..formulations.kkt import infeasibility_certificate
from ..formulations.problem import QPData
from ..formulations.solution import Solution, SolverOptions, SolveStatus, make_solution

__all__ = ["solve"]

_STATUS = {
    cp.OPTIMAL: SolveStatus.SOLVED,
    cp.OPTIMAL_INACCURATE: SolveStatus.SOLVED_INACCURATE,
    cp.INFEASIBLE: SolveStatus.PRIMAL_INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: SolveStatus.PRIMAL_INFEASIBLE,
    cp.UNBOUNDED: SolveStatus.DUAL_INFEASIBLE,
    cp.UNBOUNDED_INACCURATE: SolveStatus.DUAL_INFEASIBLE,
    cp.USER_LIMIT: SolveStatus.MAX_ITER,
}


def solve(qp: QPData, options: SolverOptions) -> Solution:
    """Model ``qp`` in CVXPY and solve it with Clarabel."""
    t0 = time.perf_counter()
    z = cp.Variable(qp.n)
    eq = qp.equality_mask
    A = qp.A.tocsr()
    cons = []
    rows_eq = np.flatnonzero(eq)
    rows_in = np.flatnonzero(~eq)
    if rows_eq.size:
        cons.append(A[rows_eq] @ z == qp.l[rows_eq])
    up = rows_in[np.isfinite(qp.u[rows_in])]
    lo = rows_in[np.isfinite(qp.l[rows_in])]
    if up.size:
        cons.append(A[up] @ z <= qp.u[up])
    if lo.size:
        cons.append(A[lo] @ z >= qp.l[lo])
    objective = 0.5 * cp.quad_form(z, cp.psd_wrap(qp.P)) + qp.q @ z
    problem = cp.Problem(cp.Minimize(objective), cons)
    kwargs: dict[str, object] = {"verbose": options.verbose}
    if options.eps_abs is not None:
        kwargs["tol_gap_abs"] = options.eps_abs
        kwargs["tol_feas"] = options.eps_abs
    if options.eps_rel is not None:
        kwargs["tol_gap_rel"] = options.eps_rel
    if options.max_iter is not None:
        kwargs["max_iter"] = options.max_iter
    t1 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status says so, and is mapped
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL, **kwargs)
        native = str(problem.status)
    except cp.error.SolverError as e:
        native = f"solver_error: {e}"
    t2 = time.perf_counter()
    status = _STATUS.get(native, SolveStatus.ERROR)
    x = np.asarray(z.value, dtype=float) if z.value is not None else np.full(qp.n, np.nan)
    y = np.zeros(qp.m)
    k = 0
    if rows_eq.size:
        y[rows_eq] = _dual(cons[k], rows_eq.size)
        k += 1
    if up.size:
        y[up] += _dual(cons[k], up.size)
        k += 1
    if lo.size:
        y[lo] -= _dual(cons[k], lo.size)
    stats = problem.solver_stats
    cert = None
    if status is SolveStatus.PRIMAL_INFEASIBLE:
        try:
            cert = infeasibility_certificate(qp)
        except AvpError:  # the phase-one LP failed: report the status without a certificate
            cert = None
    return make_solution(
        qp,
        status,
        x,
        y,
        solver="cvxpy",
        native_status=native,
        iterations=int(stats.num_iters or 0) if stats is not None else 0,
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        extra={"clarabel_solve_time_s": float(stats.solve_time or 0.0) if stats else 0.0},
        certificate=cert,
    )


def _dual(con: cp.Constraint, size: int) -> np.ndarray:
    value = con.dual_value
    return np.zeros(size) if value is None else np.asarray(value, dtype=float).reshape(size)
