"""OSQP backend (operator-splitting QP solver)."""

from __future__ import annotations

import time

import osqp

from ..formulations.qp import QPData
from .base import Solution, SolverOptions, SolveStatus, make_solution

__all__ = ["solve"]

# OSQP's own status strings (identical in the C library and every 1.x Python wrapper).
_STATUS = {
    "solved": SolveStatus.SOLVED,
    "solved inaccurate": SolveStatus.SOLVED_INACCURATE,
    "primal infeasible": SolveStatus.PRIMAL_INFEASIBLE,
    "primal infeasible inaccurate": SolveStatus.PRIMAL_INFEASIBLE,
    "dual infeasible": SolveStatus.DUAL_INFEASIBLE,
    "dual infeasible inaccurate": SolveStatus.DUAL_INFEASIBLE,
    "maximum iterations reached": SolveStatus.MAX_ITER,
    "run time limit reached": SolveStatus.TIME_LIMIT,
}


def solve(qp: QPData, options: SolverOptions) -> Solution:
    """Solve ``qp`` with OSQP; ``options`` left at ``None`` keep OSQP's defaults."""
    settings: dict[str, object] = {"verbose": options.verbose}
    for key, name in (
        ("eps_abs", "eps_abs"),
        ("eps_rel", "eps_rel"),
        ("max_iter", "max_iter"),
        ("polish", "polishing"),
    ):
        value = getattr(options, key)
        if value is not None:
            settings[name] = value
    t0 = time.perf_counter()
    solver = osqp.OSQP()
    solver.setup(qp.P, qp.q, qp.A, qp.l, qp.u, **settings)
    t1 = time.perf_counter()
    res = solver.solve(raise_error=False)
    t2 = time.perf_counter()
    native = str(res.info.status)
    status = _STATUS.get(native.strip().lower(), SolveStatus.ERROR)
    return make_solution(
        qp,
        status,
        res.x,
        res.y,
        solver="osqp",
        native_status=native,
        iterations=res.info.iter,
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        extra={"polished": float(getattr(res.info, "status_polish", 0))},
    )
