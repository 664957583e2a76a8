"""OSQP backend (operator-splitting QP solver)."""

from __future__ import annotations

import time

import numpy as np
import osqp

from ..formulations.qp import QPData
from .base import Solution, SolverOptions, SolveStatus

__all__ = ["solve"]

_STATUS = {
    "OSQP_SOLVED": SolveStatus.SOLVED,
    "OSQP_SOLVED_INACCURATE": SolveStatus.SOLVED_INACCURATE,
    "OSQP_PRIMAL_INFEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": SolveStatus.PRIMAL_INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": SolveStatus.DUAL_INFEASIBLE,
    "OSQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
    "OSQP_TIME_LIMIT_REACHED": SolveStatus.TIME_LIMIT,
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
    try:
        native = osqp.SolverStatus(int(res.info.status_val)).name
    except (ValueError, AttributeError):
        native = str(res.info.status)
    status = _STATUS.get(native, SolveStatus.ERROR)
    x = np.asarray(res.x, dtype=float)
    y = np.asarray(res.y, dtype=float)
    if status is SolveStatus.SOLVED and not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        status = SolveStatus.ERROR
    objective = qp.objective(x) if np.all(np.isfinite(x)) else float("nan")
    return Solution(
        status=status,
        x=x,
        y=y,
        solver="osqp",
        native_status=native,
        iterations=int(res.info.iter),
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        objective=objective,
        extra={"polished": float(getattr(res.info, "status_polish", 0))},
    )
