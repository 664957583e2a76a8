"""The linear programs of the infeasibility certificate (:mod:`.kkt`) and of the elastic analysis
(:mod:`.elastic`), and the one place that solves them.

:class:`LinearProgram` holds ``min c'x  s.t.  A_eq x = b_eq,  A_ub x <= b_ub,  lb <= x <= ub``
and, after :func:`solve_lp`, its answer. Both users solve the same LP in row multipliers
(:func:`multiplier_lp`, on rows equilibrated by :func:`equilibrate`) and try the same settings in
turn (:func:`lp_attempts`): HiGHS's dual simplex through ``highspy`` (vertex answers: exact zeros
in slacks and certificates), :func:`scipy.optimize.linprog` (scipy's copy of HiGHS) when
``highspy`` refuses an option or reports an error, HiGHS's interior point, then Clarabel through
CVXPY. It works on arrays (no :class:`~avp_opt.formulations.problem.QPData`) and imports
nothing of the package.

``highspy``, :mod:`scipy.optimize` and CVXPY are imported by the functions that use them, not
with the module: together they take over a second to load, every ``import avp_opt`` loads this
module (through the solver registry), and only a failed QP solve needs an LP.

State kept across calls: one ``highspy.Highs`` per thread (:data:`_HIGHS_LOCAL`, a solver
workspace: its options are reset and its model replaced on every LP) and a flag that the
process's first HiGHS object, whose creation prints a banner on stdout, has been made quietly.
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = [
    "LP_OPTIMAL",
    "LP_OPTIMAL_INACCURATE",
    "LP_INFEASIBLE",
    "LP_UNBOUNDED",
    "LP_INFEASIBLE_OR_UNBOUNDED",
    "LP_USER_LIMIT",
    "LP_SOLVER_ERROR",
    "LinearProgram",
    "equilibrate",
    "lp_attempts",
    "lp_solver",
    "multiplier_lp",
    "row_multipliers",
    "solve_lp",
]


LP_OPTIMAL = "optimal"
LP_OPTIMAL_INACCURATE = "optimal_inaccurate"
LP_INFEASIBLE = "infeasible"
LP_UNBOUNDED = "unbounded"
LP_INFEASIBLE_OR_UNBOUNDED = "infeasible_or_unbounded"
LP_USER_LIMIT = "user_limit"
LP_SOLVER_ERROR = "solver_error"
"""Status strings of :func:`solve_lp`, the same as CVXPY's (``cvxpy.OPTIMAL`` is ``"optimal"``)."""

_SCIPY_STATUS = {0: LP_OPTIMAL, 1: LP_USER_LIMIT, 2: LP_INFEASIBLE, 3: LP_UNBOUNDED}


@dataclass(eq=False)
class LinearProgram:
    """The linear program ``min c'x  s.t.  A_eq x = b_eq,  A_ub x <= b_ub,  lb <= x <= ub`` in
    scipy's standard form (dense or sparse matrices, ``None`` for no such rows; ``lb`` defaults
    to 0, ``ub`` to ``+inf``, either may hold infinities), and, once :func:`solve_lp` has run,
    its answer.

    ``status`` is a CVXPY status string (``"optimal"``, ``"infeasible"``, ``"unbounded"``, ...,
    ``"solver_error"``); on an optimal answer ``x`` is the point, ``value`` the objective, and
    ``eq_marginals`` / ``ub_marginals`` the sensitivities ``d value / d b_eq`` and
    ``d value / d b_ub`` (scipy's sign convention: ``ub_marginals <= 0``; ``eq_marginals`` are the
    multipliers ``mu`` with ``c - A_eq' mu - A_ub' ub_marginals`` equal to the bounds' reduced
    costs). ``solver`` names what answered: ``"HIGHS"`` (dual simplex), ``"HIGHS-IPM"``
    (interior point with crossover) or a CVXPY solver name.
    """

    c: np.ndarray
    A_eq: Any = None
    b_eq: np.ndarray | None = None
    A_ub: Any = None
    b_ub: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    status: str = ""
    x: np.ndarray | None = None
    value: float = float("nan")
    eq_marginals: np.ndarray | None = None
    ub_marginals: np.ndarray | None = None
    solver: str = ""

    @property
    def size(self) -> int:
        """Number of variables."""
        return int(np.size(self.c))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lb, ub)`` with the defaults filled in."""
        n = self.size
        lb = np.zeros(n) if self.lb is None else np.asarray(self.lb, dtype=float)
        ub = np.full(n, np.inf) if self.ub is None else np.asarray(self.ub, dtype=float)
        return lb, ub

    def _clear(self) -> None:
        self.status, self.x, self.value, self.solver = "", None, float("nan"), ""
        self.eq_marginals = self.ub_marginals = None


def lp_solver() -> str:
    """The first solver of the linear programs of :mod:`.kkt` and :mod:`.elastic`: ``"HIGHS"``,
    the HiGHS dual simplex (vertex solutions: exact zeros in slacks and certificates), called
    through ``highspy`` (HiGHS's own bindings, a dependency of this package) or, when
    ``highspy`` refuses an option or reports an error, through :func:`scipy.optimize.linprog`
    (scipy's copy of HiGHS). The fallbacks are HiGHS's interior point
    (``solve_lp(lp, "HIGHS", method="highs-ipm")``) and Clarabel through CVXPY
    (``"CLARABEL"``)."""
    return "HIGHS"


_HIGHS_BANNER_SILENCED = False
"""Set once the process's first ``highspy.Highs`` has been made (:func:`_silence_highs_banner`)."""


def solve_lp(lp: LinearProgram, solver: str | None = None, **options: Any) -> str:
    """Solve ``lp``, store its answer on it and return its status string (CVXPY's:
    ``"optimal"``, ``"infeasible"``, ``"unbounded"``, ...).

    With ``solver="HIGHS"`` (the default, :func:`lp_solver`) it goes to HiGHS
    (:func:`_solve_highs`): ``method`` (``"highs-ds"``, the default dual simplex, or
    ``"highs-ipm"``, ``"highs"``) and ``presolve`` (default False: HiGHS's presolve costs more
    than it saves on these small LPs) are read from ``options``, the rest are HiGHS options
    (``dual_feasibility_tolerance``, ...; linprog's own names such as ``maxiter`` send the LP
    through linprog). Any other name is a CVXPY solver (``"CLARABEL"``): the LP is modelled in
    CVXPY and ``options`` go to that solver; a CVXPY solver error gives the status
    ``"solver_error"``.
    """
    lp._clear()
    name = solver or lp_solver()
    if name == "HIGHS":
        _solve_highs(lp, **options)
    else:
        _solve_cvxpy(lp, name, **options)
    return lp.status


def _solve_highs(
    lp: LinearProgram, method: str = "highs-ds", presolve: bool = False, **options: Any
) -> None:
    """``lp`` solved by HiGHS: through ``highspy`` (:func:`_solve_highspy`) when it is installed
    and takes the options, else, or when HiGHS reports an error there, through
    :func:`scipy.optimize.linprog` (:func:`_solve_linprog`). Both set the same options (dual
    simplex strategy, ``presolve``, the ``method``'s solver) and give the same answer to
    round-off, usually the same vertex (scipy 1.17 bundles HiGHS 1.12, highspy is 1.16)."""
    if not _solve_highspy(lp, method, presolve, options):
        _solve_linprog(lp, method, presolve, **options)


def _solve_linprog(
    lp: LinearProgram, method: str = "highs-ds", presolve: bool = False, **options: Any
) -> None:
    """``lp`` solved by :func:`scipy.optimize.linprog` (slower than ``highspy`` on the perching
    LPs by its per-call overhead: input checks, option validation, the copy into scipy's HiGHS)."""
    from scipy.optimize import linprog  # loaded on first use (module docstring)

    lb, ub = lp.bounds()
    res = linprog(
        lp.c,
        A_ub=lp.A_ub,
        b_ub=lp.b_ub,
        A_eq=lp.A_eq,
        b_eq=lp.b_eq,
        bounds=np.column_stack([lb, ub]),
        method=method,
        options={"presolve": presolve, **options},
    )
    status = _SCIPY_STATUS.get(int(res.status), LP_SOLVER_ERROR)
    if status == LP_SOLVER_ERROR and "unbounded or infeasible" in str(res.message).lower():
        status = LP_INFEASIBLE_OR_UNBOUNDED
    lp.status = status
    lp.solver = "HIGHS-IPM" if method == "highs-ipm" else "HIGHS"
    if status != LP_OPTIMAL or res.x is None:
        return
    lp.x = np.asarray(res.x, dtype=float)
    lp.value = float(res.fun)
    if lp.A_eq is not None:
        lp.eq_marginals = np.asarray(res.eqlin.marginals, dtype=float)
    if lp.A_ub is not None:
        lp.ub_marginals = np.asarray(res.ineqlin.marginals, dtype=float)


_HIGHS_METHOD = {"highs-ds": "simplex", "highs-ipm": "ipm", "highs": "choose"}
"""HiGHS's ``solver`` option per linprog ``method``, as linprog sets it."""

_HIGHS_LOCAL = threading.local()
"""One ``highspy.Highs`` per thread, reused (its options reset and the model replaced on each
LP; cheaper than a new object per LP)."""


def _highs_instance() -> Any:
    """This thread's ``highspy.Highs``, created quietly on first use (see
    :data:`_HIGHS_LOCAL`)."""
    h = getattr(_HIGHS_LOCAL, "highs", None)
    if h is not None:
        return h
    import highspy  # loaded on first use (module docstring)

    _silence_highs_banner()  # HiGHS's banner, printed when the process's first object is made
    h = highspy.Highs()
    _HIGHS_LOCAL.highs = h
    return h


def _lp_columns(lp: LinearProgram) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The rows ``[A_ub; A_eq]`` (linprog's order) as CSC arrays for HiGHS: ``(rows, start,
    index, value)``, explicit zeros dropped and row indices ascending in each column, exactly as
    linprog's ``csc_array`` gives them (a dense matrix directly, faster than through
    ``csc_array``)."""
    n = lp.size
    blocks = [M for M in (lp.A_ub, lp.A_eq) if M is not None]
    if not blocks:
        return 0, np.zeros(n + 1, dtype=np.int32), np.zeros(0, np.int32), np.zeros(0)
    if any(sp.issparse(M) for M in blocks):
        A = sp.csc_array(
            sp.vstack(blocks) if len(blocks) > 1 else blocks[0], dtype=float, copy=True
        )
        A.sum_duplicates()  # canonical: ascending row indices, one entry per position
        A.eliminate_zeros()
        start = A.indptr.astype(np.int32)
        return A.shape[0], start, A.indices.astype(np.int32), np.asarray(A.data, dtype=float)
    D = np.vstack(blocks) if len(blocks) > 1 else np.asarray(blocks[0], dtype=float)
    D = np.atleast_2d(np.asarray(D, dtype=float))
    T = D.T  # column j of D is row j of T; a boolean mask walks T in row-major order
    nz = T != 0.0
    start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.count_nonzero(nz, axis=1), out=start[1:])
    return D.shape[0], start, np.nonzero(nz)[1].astype(np.int32), T[nz]


def _solve_highspy(lp: LinearProgram, method: str, presolve: bool, options: dict[str, Any]) -> bool:
    """``lp`` solved through ``highspy``, the same options and the same reading of the answer as
    :func:`scipy.optimize.linprog` (``res.eqlin.marginals`` / ``res.ineqlin.marginals`` are
    HiGHS's ``row_dual``, ``res.fun`` its objective value). The model goes in through
    ``Highs.passModel``'s array form (the CSC arrays, bounds and costs as numpy buffers: much
    faster than filling a ``highspy.HighsLp`` element by element). False, with
    ``lp`` untouched, when there is no ``highspy``, the method is not one of HiGHS's, an option
    is not a HiGHS option or value, or HiGHS returns an error: then linprog answers. Except
    for "Solve error", the simplex or interior point giving up: that is the answer
    (``"solver_error"``, for :func:`lp_attempts` to try the next setting), since linprog would
    run the same algorithm from the same start (the one LP of the perching filters where the
    unpresolved dual simplex does so fails there too)."""
    h = _highs_instance() if method in _HIGHS_METHOD else None
    if h is None:
        return False
    import highspy  # loaded by _highs_instance already (module docstring)

    ok, error = highspy.HighsStatus.kOk, highspy.HighsStatus.kError
    settings: dict[str, Any] = {
        "output_flag": False,
        "solver": _HIGHS_METHOD[method],
        "simplex_strategy": 1,  # dual, as linprog sets it
        "presolve": "on" if presolve else "off",
        **options,
    }
    h.resetOptions()
    for key, value in settings.items():
        try:
            if h.setOptionValue(key, value) != ok:
                return False  # e.g. a linprog name (maxiter) or a bool for an on/off string
        except TypeError:  # a value of no HiGHS type
            return False
    try:
        m, start, index, entries = _lp_columns(lp)
        n = lp.size
        lb, ub = lp.bounds()
        m_ub = 0 if lp.A_ub is None or lp.b_ub is None else int(np.size(lp.b_ub))
        b_ub = np.asarray(lp.b_ub, dtype=float).ravel() if m_ub else np.zeros(0)
        b_eq = np.asarray(lp.b_eq, dtype=float).ravel() if lp.A_eq is not None else np.zeros(0)
        row_lower = np.concatenate([np.full(m_ub, -np.inf), b_eq])
        row_upper = np.concatenate([b_ub, b_eq])
        if row_lower.size != m:
            return False  # inconsistent shapes: linprog says which
        passed = h.passModel(
            n,
            m,
            int(entries.size),
            int(highspy.MatrixFormat.kColwise),
            int(highspy.ObjSense.kMinimize),
            0.0,
            np.ascontiguousarray(lp.c, dtype=float),
            np.ascontiguousarray(lb),
            np.ascontiguousarray(ub),
            row_lower,
            row_upper,
            start,
            index,
            np.ascontiguousarray(entries),
            np.zeros(n, dtype=np.int32),  # all continuous (HiGHS reads n entries if given)
        )
        if passed == error:
            return False
        ran = h.run()
        model_status = h.getModelStatus()
        if ran == error and model_status != highspy.HighsModelStatus.kSolveError:
            return False
    except (TypeError, ValueError, RuntimeError):  # e.g. another highspy's signatures
        _HIGHS_LOCAL.highs = None
        return False
    status = _HIGHSPY_STATUS.get(model_status.name, LP_SOLVER_ERROR)
    lp.status = status
    lp.solver = "HIGHS-IPM" if method == "highs-ipm" else "HIGHS"
    if status != LP_OPTIMAL:
        return True
    sol = h.getSolution()
    lp.x = np.array(sol.col_value, dtype=float)
    lp.value = float(h.getObjectiveValue())
    row_dual = np.array(sol.row_dual, dtype=float)
    if lp.A_eq is not None:
        lp.eq_marginals = row_dual[m_ub:]
    if lp.A_ub is not None:
        lp.ub_marginals = row_dual[:m_ub]
    return True


_HIGHSPY_STATUS = {
    "kOptimal": LP_OPTIMAL,
    "kInfeasible": LP_INFEASIBLE,
    "kUnbounded": LP_UNBOUNDED,
    "kUnboundedOrInfeasible": LP_INFEASIBLE_OR_UNBOUNDED,
    "kTimeLimit": LP_USER_LIMIT,
    "kIterationLimit": LP_USER_LIMIT,
}
"""HiGHS model statuses as :func:`_solve_linprog` reads them through scipy's table (any other:
``"solver_error"``)."""


def _solve_cvxpy(lp: LinearProgram, solver: str, **options: Any) -> None:
    """``lp`` modelled in CVXPY (the last fallback: the modelling costs more than the LP).
    CVXPY is loaded here (module docstring)."""
    import cvxpy as cp

    x = cp.Variable(lp.size)
    lb, ub = lp.bounds()
    cons: list[Any] = []
    eq = ub_rows = None
    if lp.A_eq is not None:
        eq = lp.A_eq @ x == np.asarray(lp.b_eq, dtype=float)
        cons.append(eq)
    if lp.A_ub is not None:
        ub_rows = lp.A_ub @ x <= np.asarray(lp.b_ub, dtype=float)
        cons.append(ub_rows)
    fixed = np.isfinite(lb) & (lb == ub)
    for mask, make in (
        (fixed, lambda k: x[k] == lb[k]),
        (np.isfinite(lb) & ~fixed, lambda k: x[k] >= lb[k]),
        (np.isfinite(ub) & ~fixed, lambda k: x[k] <= ub[k]),
    ):
        if mask.any():
            cons.append(make(np.flatnonzero(mask)))
    problem = cp.Problem(cp.Minimize(np.asarray(lp.c, dtype=float) @ x), cons)
    try:
        problem.solve(solver=solver, verbose=False, **options)
    except (cp.error.SolverError, ValueError, TypeError):  # "Cannot unpack invalid solution"
        lp.status, lp.solver = LP_SOLVER_ERROR, solver
        return
    lp.status, lp.solver = str(problem.status), solver
    if lp.status not in (LP_OPTIMAL, LP_OPTIMAL_INACCURATE) or x.value is None:
        return
    lp.x = np.asarray(x.value, dtype=float)
    lp.value = float(problem.value)
    # CVXPY's multipliers enter the Lagrangian as + nu'(A x - b): d value / d b = -nu.
    if eq is not None and eq.dual_value is not None:
        lp.eq_marginals = -np.asarray(eq.dual_value, dtype=float).ravel()
    if ub_rows is not None and ub_rows.dual_value is not None:
        lp.ub_marginals = -np.asarray(ub_rows.dual_value, dtype=float).ravel()


def _silence_highs_banner() -> None:
    """Create the process's first ``highspy.Highs`` with file descriptor 1 sent to
    ``/dev/null``: HiGHS writes a two-line banner on stdout then, whatever its options (from C,
    so redirecting ``sys.stdout`` does not catch it), and the command line's output must stay
    clean. Done once per process (:data:`_HIGHS_BANNER_SILENCED`)."""
    global _HIGHS_BANNER_SILENCED
    if _HIGHS_BANNER_SILENCED:
        return
    import highspy  # loaded on first use (module docstring)

    _HIGHS_BANNER_SILENCED = True
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real stdout (e.g. an embedding host): nothing to protect
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def equilibrate(A: sp.spmatrix) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """Rows of ``A`` to unit 2-norm, then columns: ``D_r^{-1} A D_c^{-1}`` with the row norms
    ``D_r`` and the column norms ``D_c`` of the row-scaled matrix (zero norms taken as 1).
    Returns the scaled matrix, the row norms and the column norms. (Computed on the CSR arrays
    directly, which is faster than through sparse products.)"""
    A = sp.csr_matrix(A, dtype=float, copy=True)
    A.sum_duplicates()
    m, n = A.shape
    row_of = np.repeat(np.arange(m), np.diff(A.indptr))
    rows = np.sqrt(np.bincount(row_of, weights=A.data * A.data, minlength=m))
    rows[rows == 0.0] = 1.0
    data = A.data / rows[row_of]
    cols = np.sqrt(np.bincount(A.indices, weights=data * data, minlength=n))
    cols[cols == 0.0] = 1.0
    data = data / cols[A.indices]
    return sp.csr_matrix((data, A.indices, A.indptr), shape=(m, n)), rows, cols


def multiplier_lp(
    AT: np.ndarray, lo: np.ndarray, hi: np.ndarray, rows: np.ndarray, cap: np.ndarray
) -> tuple[LinearProgram, np.ndarray, np.ndarray]:
    """The LP in row multipliers ``y`` shared by
    :func:`~avp_opt.formulations.kkt.infeasibility_certificate` and :mod:`.elastic`: for the rows
    ``rows`` of ``l <= A z <= u`` (``AT = A'``, dense),

    .. math:: \\min_y \\; u^T y_+ - l^T y_- \\quad \\text{s.t.} \\quad A^T y = 0,
              \\; -c_i \\le y_i \\le c_i,

    ``c = cap`` (``inf``: no bound), ``y_i^+ = 0`` where ``u_i = +inf``, ``y_i^- = 0`` where
    ``l_i = -inf``. A row with ``l_i = u_i`` has one free column ``y_i`` (cost ``l_i y_i``),
    any other row one column ``y_i^+ >= 0`` per finite upper bound (cost ``u_i``, column
    ``+a_i``) and one ``y_i^- >= 0`` per finite lower bound (cost ``-l_i``, column ``-a_i``).
    Returns the LP (variables ``x``, ``n`` equality rows), the row of each variable and its sign
    (``y = bincount(row, sign x)``).
    """
    fu, fl = np.isfinite(hi[rows]), np.isfinite(lo[rows])
    eq = fu & fl & (lo[rows] == hi[rows])
    free, plus, minus = rows[eq], rows[fu & ~eq], rows[fl & ~eq]
    col_rows = np.concatenate([free, plus, minus])
    sign = np.concatenate([np.ones(free.size + plus.size), -np.ones(minus.size)])
    cost = np.concatenate([lo[free], hi[plus], -lo[minus]])
    upper = cap[col_rows]
    lower = np.concatenate([-cap[free], np.zeros(plus.size + minus.size)])
    G = AT[:, col_rows] * sign
    lp = LinearProgram(c=cost, A_eq=G, b_eq=np.zeros(AT.shape[0]), lb=lower, ub=upper)
    return lp, col_rows, sign


def row_multipliers(x: np.ndarray, col_rows: np.ndarray, sign: np.ndarray, m: int) -> np.ndarray:
    """``y`` per row from the variables of :func:`multiplier_lp` (0 on rows left out)."""
    return np.bincount(col_rows, weights=sign * x, minlength=m)


def lp_attempts(first: str | None = None) -> list[tuple[str, dict[str, Any]]]:
    """The ``(solver, options)`` pairs tried in turn by
    :func:`~avp_opt.formulations.kkt.infeasibility_certificate` and :mod:`.elastic` until one
    answers: HiGHS's dual simplex without presolve (``first``, default :func:`lp_solver`), the same
    with presolve, HiGHS's interior point with presolve (and crossover: still a vertex), Clarabel
    through CVXPY at its defaults, then with more static regularisation. When ``first`` is
    ``"CLARABEL"`` only the Clarabel ones.

    Why presolve comes second: on one LP of the deletion filter of the 3.5 m wall's FoV conflict
    (80 rows, 198 columns, 49 of them free) the unpresolved dual simplex stops with "Solve
    error" at its first iteration; presolved, it solves."""
    out: list[tuple[str, dict[str, Any]]] = []
    if (first or lp_solver()) == "HIGHS":
        out += [
            ("HIGHS", {}),
            ("HIGHS", {"presolve": True}),
            ("HIGHS", {"method": "highs-ipm", "presolve": True}),
        ]
    out += [("CLARABEL", {}), ("CLARABEL", {"static_regularization_constant": 1e-7})]
    return out
