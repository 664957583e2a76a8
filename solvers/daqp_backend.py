"""DAQP backend (dual active-set QP solver for dense problems).

DAQP solves the dual of the QP as a least-distance problem with an active-set method: each
iteration adds or removes one constraint of the working set and updates an LDL' factorisation,
and it stops when the working set is both primal and dual feasible, so an answer it calls
optimal is exact up to round-off and the tolerances ``primal_tol`` (how far a row may be
violated) and ``dual_tol`` (how negative a multiplier may be). Equality rows (``l == u``) are
passed with DAQP's equality sense flag (5), but through :func:`avp_opt.solvers.solve_qp` it gets
the equality-eliminated, whitened problem of :mod:`avp_opt.formulations.reduce` (identity
Hessian, no equalities), as OSQP and ProxSuite do. On the full problem DAQP stalls at its
iteration limit from degree 11 on the 3.5 m wall (then the fallback backend answers), while it
solves the reduced one at every degree the tests use, within 2e-6 of ProxSuite
(``tests/test_solvers_daqp_piqp.py``; timings in ``benchmarks/replan.py``).

Options: ``eps_abs`` is DAQP's ``primal_tol`` and ``max_iter`` its ``iter_limit``; ``eps_rel``,
``polish``, ``check_duality_gap`` and ``max_inner_iter`` have no DAQP counterpart and are ignored,
and DAQP prints nothing, whatever ``verbose`` says. Infinite bounds are passed as DAQP's
``+-1e30``.

Status: exit flag 1 (optimal) is ``SOLVED``; 2 (optimal with a soft constraint violated) and 4
(optimal, a row still violated beyond ``primal_tol`` after cycling, in DAQP versions that have
it) are ``SOLVED_INACCURATE``; -1 ``PRIMAL_INFEASIBLE``; -3 (unbounded) ``DUAL_INFEASIBLE``;
-4 ``MAX_ITER``; -7 ``TIME_LIMIT``; -2 (cycling), -5 (non-convex), -6 (equalities
overdetermine the initial working set), -8 (unsupported) and any other flag are ``ERROR``.

Multipliers: DAQP's ``info["lam"]`` (one per row) is positive on an active upper bound and
negative on an active lower bound, with stationarity ``H x + f + A' lam = 0``: the OSQP
convention of :class:`~avp_opt.formulations.solution.Solution`, used as is.

Infeasible problems: DAQP detects infeasibility (flag -1) when the dual of its least-distance
problem is unbounded, but the Python interface returns no Farkas certificate (``lam`` then holds the
working-set multipliers, which on the test problems fail
:func:`~avp_opt.formulations.kkt.check_farkas`), so
:attr:`~avp_opt.formulations.solution.Solution.certificate` is always ``None`` here, and ``x``/``y``
are NaN on ``PRIMAL_INFEASIBLE`` and ``DUAL_INFEASIBLE``. On an iteration limit (``MAX_ITER``) the
returned ``x`` is DAQP's last iterate, not an answer.
"""

from __future__ import annotations

import time

import daqp
import numpy as np

from ..formulations.problem import QPData
from ..formulations.solution import Solution, SolverOptions, SolveStatus, make_solution

__all__ = ["solve"]

_STATUS = {
    1: SolveStatus.SOLVED,
    2: SolveStatus.SOLVED_INACCURATE,
    4: SolveStatus.SOLVED_INACCURATE,
    -1: SolveStatus.PRIMAL_INFEASIBLE,
    -3: SolveStatus.DUAL_INFEASIBLE,
    -4: SolveStatus.MAX_ITER,
    -7: SolveStatus.TIME_LIMIT,
}
_NAMES = {
    1: "optimal",
    2: "soft optimal",
    4: "optimal inexact",
    -1: "infeasible",
    -2: "cycle",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial",
    -7: "time limit",
    -8: "unsupported",
}
_NO_ANSWER = (SolveStatus.PRIMAL_INFEASIBLE, SolveStatus.DUAL_INFEASIBLE)
_BIG = 1e30  # DAQP's DAQP_INF: bounds at or beyond it are absent
_EQUALITY = 5  # DAQP's sense flag of an equality row (IMMUTABLE | ACTIVE)


def solve(qp: QPData, options: SolverOptions) -> Solution:
    """Solve ``qp`` with DAQP; ``options`` left at ``None`` keep DAQP's defaults."""
    settings: dict[str, float | int] = {}
    if options.eps_abs is not None:
        settings["primal_tol"] = options.eps_abs
    if options.max_iter is not None:
        settings["iter_limit"] = options.max_iter
    t0 = time.perf_counter()
    H = np.ascontiguousarray(qp.P.toarray(), dtype=float)
    f = np.ascontiguousarray(qp.q, dtype=float)
    A = np.ascontiguousarray(qp.A.toarray(), dtype=float)
    bu = np.clip(qp.u, -_BIG, _BIG).astype(float)
    bl = np.clip(qp.l, -_BIG, _BIG).astype(float)
    sense = np.where(qp.equality_mask, _EQUALITY, 0).astype(np.int32)
    t1 = time.perf_counter()
    x, _, flag, info = daqp.solve(H, f, A, bu, bl, sense, **settings)
    t2 = time.perf_counter()
    flag = int(flag)
    status = _STATUS.get(flag, SolveStatus.ERROR)
    x = np.array(x, dtype=float)
    y = np.array(info["lam"], dtype=float)
    if status in _NO_ANSWER:
        x, y = np.full(qp.n, np.nan), np.full(qp.m, np.nan)
    # DAQP's own setup (Cholesky of H, the least-distance form) is timed inside solve()
    setup = float(info.get("setup_time", 0.0))
    return make_solution(
        qp,
        status,
        x,
        y,
        solver="daqp",
        native_status=f"{flag} ({_NAMES.get(flag, 'unknown')})",
        iterations=int(info.get("iterations", 0)),
        setup_time_s=(t1 - t0) + setup,
        solve_time_s=max((t2 - t1) - setup, 0.0),
        extra={"daqp_solve_time_s": float(info.get("solve_time", 0.0))},
    )
