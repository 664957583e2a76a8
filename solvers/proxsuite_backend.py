"""ProxSuite backend (ProxQP, dense augmented-Lagrangian QP solver).

ProxQP gives no infeasibility certificate (0.6.5 to 0.8.0): its results hold ``x``, ``y``, ``z``,
``info`` and the shifts ``se``/``si`` of its closest-feasible-problem mode, and the ``dy``/``dz`` it
tests for primal infeasibility stay in its workspace, so
:attr:`~avp_opt.formulations.solution.Solution.certificate` is always ``None`` here. On small
infeasible problems it often does not even report infeasibility: it stops at the iteration limit
(``MAX_ITER``) with diverging multipliers.
"""

from __future__ import annotations

import time

import numpy as np
from proxsuite import proxqp

from ..formulations.problem import QPData
from ..formulations.solution import Solution, SolverOptions, SolveStatus, make_solution

__all__ = ["solve"]

_STATUS = {
    "PROXQP_SOLVED": SolveStatus.SOLVED,
    "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": SolveStatus.SOLVED_INACCURATE,
    "PROXQP_PRIMAL_INFEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "PROXQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "PROXQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
}
_BIG = 1e20  # ProxQP's stand-in for an infinite bound


def solve(qp: QPData, options: SolverOptions) -> Solution:
    """Solve ``qp`` with dense ProxQP; equality rows (``l == u``) go to its equality block."""
    eq = qp.equality_mask
    A = qp.A.toarray()
    n_eq, n_in = int(eq.sum()), int((~eq).sum())
    t0 = time.perf_counter()
    solver = proxqp.dense.QP(qp.n, n_eq, n_in)
    s = solver.settings
    s.verbose = options.verbose
    if options.eps_abs is not None:
        s.eps_abs = options.eps_abs
    if options.eps_rel is not None:
        s.eps_rel = options.eps_rel
    if options.max_iter is not None:
        s.max_iter = options.max_iter
    if options.max_inner_iter is not None:
        s.max_iter_in = options.max_inner_iter
    if options.check_duality_gap:
        s.check_duality_gap = True
        s.eps_duality_gap_abs = options.eps_abs if options.eps_abs is not None else s.eps_abs
        s.eps_duality_gap_rel = options.eps_rel if options.eps_rel is not None else 0.0
    solver.init(
        qp.P.toarray(),
        qp.q,
        A[eq] if n_eq else None,
        qp.l[eq] if n_eq else None,
        A[~eq] if n_in else None,
        np.clip(qp.l[~eq], -_BIG, _BIG) if n_in else None,
        np.clip(qp.u[~eq], -_BIG, _BIG) if n_in else None,
    )
    t1 = time.perf_counter()
    solver.solve()
    t2 = time.perf_counter()
    res = solver.results
    native = str(res.info.status).split(".")[-1]
    status = _STATUS.get(native, SolveStatus.ERROR)
    y = np.zeros(qp.m)
    if n_eq:
        y[eq] = res.y
    if n_in:
        y[~eq] = res.z
    return make_solution(
        qp,
        status,
        res.x,
        y,
        solver="proxsuite",
        native_status=native,
        iterations=res.info.iter,
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
    )
