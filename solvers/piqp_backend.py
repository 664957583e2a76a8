"""PIQP backend (proximal interior-point QP solver, dense interface).

PIQP solves ``min 1/2 x'Px + c'x  s.t.  A x = b,  h_l <= G x <= h_u`` by a primal-dual interior
point method on the proximal-method-of-multipliers regularisation of the problem (which also
handles a singular ``P``). Equality rows (``l == u``) go to its
equality block, the others to ``G`` with their (possibly infinite) bounds. Through
:func:`avp_opt.solvers.solve_qp` it gets the equality-eliminated, whitened problem: on the full
perching QP (entries from 1e-17 to 5e3, singular ``P``) it needs an order of magnitude more
iterations than on the reduced one.

Options (``None`` keeps PIQP's default; ``eps_primal_inf``, below, is the exception):
``eps_abs``/``eps_rel`` are PIQP's ``eps_abs``/``eps_rel`` and, since PIQP also stops on the
duality gap (``check_duality_gap``, on by default in PIQP), its
``eps_duality_gap_abs``/``eps_duality_gap_rel``; ``max_iter``, ``check_duality_gap`` and
``verbose`` are PIQP's own; ``polish`` and ``max_inner_iter`` have no PIQP counterpart and are
ignored.

Status: ``PIQP_SOLVED`` is ``SOLVED``, ``PIQP_MAX_ITER_REACHED`` ``MAX_ITER``,
``PIQP_PRIMAL_INFEASIBLE``/``PIQP_DUAL_INFEASIBLE`` the matching statuses, and
``PIQP_NUMERICS``, ``PIQP_UNSOLVED``, ``PIQP_INVALID_SETTINGS`` (and anything else) ``ERROR``.

Multipliers: PIQP's Lagrangian is ``f + y'(A x - b) + z_u'(G x - h_u) + z_l'(h_l - G x)`` with
``z_l, z_u >= 0``, so the row multipliers of :class:`~avp_opt.formulations.solution.Solution` (OSQP
convention) are ``y`` on the equality rows and ``z_u - z_l`` on the others.

Infeasible problems: PIQP tests a Farkas condition on the step of its dual iterates, which stays in
its workspace; what the result holds on ``PIQP_PRIMAL_INFEASIBLE`` is the diverging dual iterate
``(y, z_u - z_l)``, whose direction is that step's up to the iterate it started from. It is returned
as the candidate certificate, and ``x``/``y`` as NaN (no answer). Through
:func:`avp_opt.solvers.solve_qp` the candidate is mapped to the full rows, projected on ``ker A'``
and verified (:func:`~avp_opt.formulations.kkt.check_farkas`); one that fails is dropped, so
:attr:`~avp_opt.formulations.solution.Solution.certificate` is either verified or ``None``. PIQP's
infeasibility tolerance ``eps_primal_inf`` is always set to 1e-6 (:data:`EPS_PRIMAL_INF`), the one
departure from its defaults: at its default 1e-4 it stops as soon as ``|A'y|`` is below 1e-4 of the
terms, and the candidate then fails the 1e-6 check (on the hand-made problem of the tests); at 1e-6
it runs a few more iterations and every candidate of the tests passes. A tighter test can only delay
a claim of infeasibility, never make one.
"""

from __future__ import annotations

import time

import numpy as np
import piqp

from ..formulations.problem import QPData
from ..formulations.solution import Solution, SolverOptions, SolveStatus, make_solution

__all__ = ["solve"]

_STATUS = {
    "PIQP_SOLVED": SolveStatus.SOLVED,
    "PIQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
    "PIQP_PRIMAL_INFEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "PIQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
}
_NO_ANSWER = (SolveStatus.PRIMAL_INFEASIBLE, SolveStatus.DUAL_INFEASIBLE)

EPS_PRIMAL_INF = 1e-6
"""PIQP's primal infeasibility tolerance here (PIQP's default 1e-4; module docstring)."""


def solve(qp: QPData, options: SolverOptions) -> Solution:
    """Solve ``qp`` with PIQP's dense solver; ``options`` left at ``None`` keep PIQP's
    defaults."""
    eq = qp.equality_mask
    n_eq, n_in = int(eq.sum()), int((~eq).sum())
    t0 = time.perf_counter()
    A = qp.A.toarray()
    solver = piqp.DenseSolver()
    s = solver.settings
    s.verbose = options.verbose
    s.eps_primal_inf = EPS_PRIMAL_INF
    if options.eps_abs is not None:
        s.eps_abs = options.eps_abs
        s.eps_duality_gap_abs = options.eps_abs
    if options.eps_rel is not None:
        s.eps_rel = options.eps_rel
        s.eps_duality_gap_rel = options.eps_rel
    if options.max_iter is not None:
        s.max_iter = options.max_iter
    if options.check_duality_gap is not None:
        s.check_duality_gap = options.check_duality_gap
    solver.setup(
        np.asfortranarray(qp.P.toarray(), dtype=float),
        np.asarray(qp.q, dtype=float),
        np.asfortranarray(A[eq]) if n_eq else None,
        np.asarray(qp.l[eq], dtype=float) if n_eq else None,
        np.asfortranarray(A[~eq]) if n_in else None,
        np.asarray(qp.l[~eq], dtype=float) if n_in else None,
        np.asarray(qp.u[~eq], dtype=float) if n_in else None,
    )
    t1 = time.perf_counter()
    native_status = solver.solve()
    t2 = time.perf_counter()
    res = solver.result
    native = str(native_status).split(".")[-1]
    status = _STATUS.get(native, SolveStatus.ERROR)
    x = np.array(res.x, dtype=float)
    y = np.zeros(qp.m)
    if n_eq:
        y[eq] = res.y
    if n_in:
        y[~eq] = np.asarray(res.z_u) - np.asarray(res.z_l)
    cert = y.copy() if status is SolveStatus.PRIMAL_INFEASIBLE else None
    if status in _NO_ANSWER:
        x, y = np.full(qp.n, np.nan), np.full(qp.m, np.nan)
    return make_solution(
        qp,
        status,
        x,
        y,
        solver="piqp",
        native_status=native,
        iterations=int(res.info.iter),
        setup_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        certificate=cert,
    )
