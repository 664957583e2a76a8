"""OSQP backend (operator-splitting QP solver).

On a primal infeasible problem OSQP returns a Farkas certificate, ``delta_y`` of its ADMM
iterates normalised to ``max |y_i| = 1`` and unscaled to the rows it was given (OSQP's test:
``|A' y|_inf < eps_prim_inf |y|_inf`` and ``u'y+ + l'min(y, 0) < 0``). The Python wrapper
exposes it as ``res.prim_inf_cert`` from osqp 1.1; osqp 1.0 computes the same vector but its
``solve()`` result drops it, so it is read from the extension's solution object there. When OSQP
has no answer (infeasible either way) it fills ``x``/``y`` with ``OSQP_NAN``, which the 1.x C
library defines as the integer ``0x7fc00000`` converted to a float, 2143289344.0, not a NaN;
those are returned as NaN here.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import osqp

from ..formulations.problem import QPData
from ..formulations.solution import Solution, SolverOptions, SolveStatus, make_solution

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
_NO_ANSWER = (SolveStatus.PRIMAL_INFEASIBLE, SolveStatus.DUAL_INFEASIBLE)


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
    x, y = res.x, res.y
    if status in _NO_ANSWER:
        x, y = np.full(qp.n, np.nan), np.full(qp.m, np.nan)
    cert = _prim_inf_cert(solver, res) if status is SolveStatus.PRIMAL_INFEASIBLE else None
    return make_solution(
        qp,
        status,
        x,
        y,
        solver="osqp",
        native_status=native,
        iterations=res.info.iter,
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        extra={"polished": float(getattr(res.info, "status_polish", 0))},
        certificate=cert,
    )


def _prim_inf_cert(solver: Any, res: Any) -> np.ndarray | None:
    """OSQP's primal infeasibility certificate: ``res.prim_inf_cert`` (osqp >= 1.1), else the
    extension's ``solution.prim_inf_cert`` (osqp 1.0)."""
    cert = getattr(res, "prim_inf_cert", None)
    if cert is None:
        inner = getattr(getattr(solver, "_solver", None), "solution", None)
        cert = getattr(inner, "prim_inf_cert", None)
    return None if cert is None else np.array(cert, dtype=float)
