"""KKT residuals and infeasibility certificates of a QP, from the QP data alone (paper eq.
"KKT cond", section "Feasibility Conditions").

For ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u`` with multipliers ``y`` in the OSQP convention
(``y_i > 0`` pushes on the upper bound, ``y_i < 0`` on the lower bound; equality rows take any
sign), the KKT conditions are

* stationarity ``P z + q + A' y = 0``;
* primal feasibility ``l <= A z <= u``;
* dual feasibility: ``y_i <= 0`` when ``u_i = +inf`` and ``y_i >= 0`` when ``l_i = -inf``;
* complementarity ``y_i^+ (A z - u)_i = 0`` and ``y_i^- (l - A z)_i = 0``.

The paper writes the complementarity with the equality multiplier ``lambda_1``; it belongs to the
inequality multipliers (``lambda_2``), as implemented here.

When no ``z`` satisfies the constraints, the paper's KKT system has no solution and the section's
"flag" is raised. The proof of that is a **Farkas certificate**: a ``y`` with

.. math:: A^T y = 0, \\qquad u^T y_+ - l^T y_- < 0, \\qquad y_\\pm = \\max(\\pm y, 0),

and ``y_i^+ = 0`` where ``u_i = +inf``, ``y_i^- = 0`` where ``l_i = -inf``. For any ``z`` with
``l <= A z <= u``, ``0 = y'A z <= u'y_+ - l'y_-``, a contradiction. :func:`check_farkas`
verifies a certificate (e.g. OSQP's, :attr:`avp_opt.solvers.Solution.certificate`);
:func:`infeasibility_certificate` computes one by a linear program, independently of any QP
solver. Multipliers that diverge are what an infeasible QP's KKT system shows instead of a
solution: the certificate is their direction.
"""

from __future__ import annotations

import importlib.util
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from .qp import QPData

__all__ = [
    "KKTResiduals",
    "kkt_residuals",
    "FarkasCheck",
    "check_farkas",
    "polish_certificate",
    "infeasibility_certificate",
]


@dataclass(frozen=True)
class KKTResiduals:
    """Infinity norms of the four KKT residuals."""

    stationarity: float
    primal: float
    dual: float
    complementarity: float

    def max(self) -> float:
        """The largest of the four."""
        return max(self.stationarity, self.primal, self.dual, self.complementarity)


def kkt_residuals(qp: QPData, z: np.ndarray, y: np.ndarray) -> KKTResiduals:
    """KKT residuals of the primal-dual pair ``(z, y)`` for ``qp`` (see the module docstring)."""
    Az = qp.A @ z
    stat = qp.P @ z + qp.q + qp.A.T @ y
    primal = np.maximum(qp.l - Az, 0.0) + np.maximum(Az - qp.u, 0.0)
    y_pos, y_neg = np.maximum(y, 0.0), np.maximum(-y, 0.0)
    dual = np.where(np.isinf(qp.u), y_pos, 0.0) + np.where(np.isinf(qp.l), y_neg, 0.0)
    # A multiplier pushing on an infinite bound is a dual-feasibility defect (counted above), not
    # an infinite complementarity product.
    gap_u = np.where(np.isinf(qp.u), 0.0, qp.u - Az)
    gap_l = np.where(np.isinf(qp.l), 0.0, Az - qp.l)
    comp = y_pos * gap_u + y_neg * gap_l
    return KKTResiduals(_inf(stat), _inf(primal), _inf(dual), _inf(comp))


def _inf(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0


@dataclass(frozen=True)
class FarkasCheck:
    """Verdict of :func:`check_farkas` on a candidate certificate ``y`` (scaled to
    ``max |y_i| = 1`` first; every figure is invariant to a positive scaling of ``y``).

    ``residual`` is ``||A'y||_inf / || |A|'|y| ||_inf``: how far ``A'y`` is from zero relative to
    the size of the terms that cancel in it (0 exact, about 1 for an unrelated vector; invariant
    to scaling the rows of ``A``). ``margin`` is ``u'y_+ - l'y_-`` divided by
    ``sum_i |y_i| (1 + |b_i|)``, ``b_i`` the bound that ``y_i`` pushes on: in ``[-1, 1]``,
    negative for a certificate. ``radius`` is the rigorous reading of an inexact certificate: no
    ``z`` with ``||z||_inf < radius`` satisfies ``l <= A z <= u`` (``inf`` when ``A'y = 0``
    exactly, 0 when ``margin >= 0``), because ``|y'A z| <= ||A'y||_1 ||z||_inf``. ``groups`` are
    the constraint groups of the rows with ``|y_i| >= 1e-3`` (after scaling): those the
    certificate combines. ``valid`` when ``residual <= tol``, ``margin < -tol`` and no entry
    pushes on an infinite bound (beyond ``tol``).
    """

    valid: bool
    residual: float
    margin: float
    radius: float
    groups: tuple[str, ...]
    message: str


def check_farkas(qp: QPData, y: np.ndarray, tol: float = 1e-6) -> FarkasCheck:
    """Verify that ``y`` (one entry per row of ``qp.A``) proves ``l <= A z <= u`` infeasible.

    The check uses the QP data only (module docstring, :class:`FarkasCheck`). Entries that push
    on an infinite bound make ``y`` invalid unless below ``tol`` (relative to ``max |y|``); they
    are dropped before the residual and margin are computed (so those still inform).
    """
    y = np.asarray(y, dtype=float).ravel()
    if y.size != qp.m:
        raise ValueError(f"certificate has {y.size} entries, the QP has {qp.m} rows")
    nan = float("nan")
    if not np.all(np.isfinite(y)):
        return FarkasCheck(False, nan, nan, 0.0, (), "not a certificate: non-finite entries")
    scale = _inf(y)
    if scale == 0.0:
        return FarkasCheck(False, nan, nan, 0.0, (), "not a certificate: the zero vector")
    y = y / scale
    wrong = np.where(np.isposinf(qp.u), np.maximum(y, 0.0), 0.0) + np.where(
        np.isneginf(qp.l), np.maximum(-y, 0.0), 0.0
    )
    groups = _groups_of(qp, np.abs(y) >= 1e-3)
    signed = y
    y = np.where(wrong > 0.0, 0.0, y)  # pushes on an infinite bound: dropped (if small) or fatal
    y_pos, y_neg = np.maximum(y, 0.0), np.maximum(-y, 0.0)
    At = qp.A.T.tocsr()
    r = At @ y
    terms = _inf(abs(At) @ np.abs(y))
    residual = _inf(r) / terms if terms > 0.0 else 0.0
    u = np.where(y_pos > 0.0, qp.u, 0.0)
    lo = np.where(y_neg > 0.0, qp.l, 0.0)
    raw = float(u @ y_pos - lo @ y_neg)
    size = float(y_pos @ (1.0 + np.abs(u)) + y_neg @ (1.0 + np.abs(lo)))
    margin = raw / size if size > 0.0 else 0.0
    r1 = float(np.abs(r).sum())
    radius = 0.0 if raw >= 0.0 else (float("inf") if r1 == 0.0 else -raw / r1)
    bad_sign = bool(wrong.size) and float(wrong.max()) > tol
    valid = residual <= tol and margin < -tol and not bad_sign
    if bad_sign:
        k = int(np.argmax(wrong))
        side = "upper" if signed[k] > 0 else "lower"
        message = (
            f"not a certificate: an entry of size {wrong[k]:.3g} pushes on the infinite {side} "
            f"bound of '{qp.labels[k]}'"
        )
        radius = 0.0
    elif valid:
        message = (
            f"Farkas certificate combining {', '.join(groups)}: no z with |z|_inf < "
            f"{radius:.3g} satisfies the constraints (residual {residual:.2g}, "
            f"margin {margin:.3g})"
        )
    elif residual > tol:
        message = f"not a certificate: |A'y| is {residual:.3g} of its terms (tolerance {tol:g})"
    else:
        message = f"not a certificate: u'y+ - l'y- is not negative (margin {margin:.3g})"
    return FarkasCheck(valid, residual, margin, radius, groups, message)


def polish_certificate(qp: QPData, y: np.ndarray, rank_tol: float = 1e-10) -> np.ndarray:
    """``y`` projected onto ``ker A'``, scaled to ``max |y_i| = 1``.

    A first-order solver stops as soon as ``|A'y|`` is below its tolerance relative to ``|y|``
    (OSQP: ``eps_prim_inf = 1e-4``), so its certificate carries that much noise. The projection
    removes it and moves ``y`` by about as much, which leaves a clear margin's sign alone. It is
    computed on the equilibrated matrix ``D_r A D_c`` (unit rows, then unit columns; ``ker`` maps
    by ``D_r``) from an SVD, singular values below ``rank_tol`` times the largest counting as
    zero: the plain least squares on the perching rows (entries from 1e-17 to 5e3, rank 68 of
    80) is too ill-conditioned to help. The result proves nothing by itself: verify it with
    :func:`check_farkas` (a feasible problem has no vector that passes, however obtained).
    """
    y = np.asarray(y, dtype=float).ravel()
    A = qp.A.toarray()
    if not A.size or not np.all(np.isfinite(y)):
        return y
    rn = np.linalg.norm(A, axis=1)
    rn[rn == 0.0] = 1.0
    As = A / rn[:, None]
    cn = np.linalg.norm(As, axis=0)
    cn[cn == 0.0] = 1.0
    As = As / cn[None, :]
    U, sv, _ = np.linalg.svd(As, full_matrices=False)
    Ur = U[:, : int(np.sum(sv > rank_tol * sv[0]))] if sv.size and sv[0] > 0 else U[:, :0]
    w = y * rn  # A'y = 0  <=>  As' w = 0 with y = w / rn
    w = w - Ur @ (Ur.T @ w)
    out = w / rn
    scale = _inf(out)
    return out / scale if scale > 0.0 else out


def _groups_of(qp: QPData, mask: np.ndarray) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for i in np.flatnonzero(mask):
        seen.setdefault(qp.labels[int(i)].split(":", 1)[0], None)
    return tuple(seen)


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
    """The first solver of the linear programs here and in :mod:`.elastic`: ``"HIGHS"``, the
    HiGHS dual simplex (vertex solutions: exact zeros in slacks and certificates), called
    through ``highspy`` (HiGHS's own bindings, a dependency of CVXPY) or, without it, through
    :func:`scipy.optimize.linprog` (scipy's copy of HiGHS; always installed). The fallbacks are
    HiGHS's interior point (``solve_lp(lp, "HIGHS", method="highs-ipm")``) and Clarabel through
    CVXPY (``"CLARABEL"``)."""
    return "HIGHS"


_HIGHS_BANNER_SILENCED = False


def solve_lp(problem: Any, solver: str | None = None, **options: Any) -> str:
    """Solve a :class:`LinearProgram` (or, as before, a CVXPY problem) and return its status
    string (CVXPY's: ``"optimal"``, ``"infeasible"``, ``"unbounded"``, ...).

    A :class:`LinearProgram` gets its answer stored on it. With ``solver="HIGHS"`` (the default,
    :func:`lp_solver`) it goes to HiGHS (:func:`_solve_highs`): ``method`` (``"highs-ds"``, the
    default dual simplex, or ``"highs-ipm"``, ``"highs"``) and ``presolve`` (default False:
    HiGHS's presolve costs more than it saves on these small LPs) are read
    from ``options``, the rest are HiGHS options (``dual_feasibility_tolerance``, ...; linprog's
    own names such as ``maxiter`` send the LP through linprog). Any other name is a CVXPY
    solver (``"CLARABEL"``): the LP is modelled in CVXPY and ``options`` go to that solver; a
    CVXPY solver error gives the status ``"solver_error"``.

    A CVXPY problem is solved by ``solver`` (default HiGHS if CVXPY has it, else Clarabel),
    quietly. HiGHS prints a two-line banner on stdout the first time a solver object is created
    in a process, whatever its options; for CVXPY that first creation is done here with stdout
    redirected, so the command line's output stays clean (scipy's HiGHS prints nothing).
    """
    if isinstance(problem, LinearProgram):
        problem._clear()
        name = solver or lp_solver()
        if name == "HIGHS":
            _solve_highs(problem, **options)
        else:
            _solve_cvxpy(problem, name, **options)
        return problem.status
    import cvxpy as cp

    name = solver or ("HIGHS" if "HIGHS" in cp.installed_solvers() else "CLARABEL")
    if name == "HIGHS":
        _silence_highs_banner()
    problem.solve(solver=name, verbose=False, **options)
    return str(problem.status)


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
    from scipy.optimize import linprog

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

_HIGHSPY_MISSING = False


def _highs_instance() -> Any:
    """This thread's ``highspy.Highs``, created quietly on first use; ``None`` without
    ``highspy``."""
    global _HIGHSPY_MISSING
    h = getattr(_HIGHS_LOCAL, "highs", None)
    if h is not None or _HIGHSPY_MISSING:
        return h
    try:
        import highspy
    except ImportError:
        _HIGHSPY_MISSING = True
        return None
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
    import highspy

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
    """``lp`` modelled in CVXPY (the last fallback: the modelling costs more than the LP)."""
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
    global _HIGHS_BANNER_SILENCED
    if _HIGHS_BANNER_SILENCED or importlib.util.find_spec("highspy") is None:
        return
    import os
    import sys

    import highspy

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


def _multiplier_lp(
    AT: np.ndarray, lo: np.ndarray, hi: np.ndarray, rows: np.ndarray, cap: np.ndarray
) -> tuple[LinearProgram, np.ndarray, np.ndarray]:
    """The LP in row multipliers ``y`` shared by :func:`infeasibility_certificate` and
    :mod:`.elastic`: for the rows ``rows`` of ``l <= A z <= u`` (``AT = A'``, dense),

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


def _row_multipliers(x: np.ndarray, col_rows: np.ndarray, sign: np.ndarray, m: int) -> np.ndarray:
    """``y`` per row from the variables of :func:`_multiplier_lp` (0 on rows left out)."""
    return np.bincount(col_rows, weights=sign * x, minlength=m)


def lp_attempts(first: str | None = None) -> list[tuple[str, dict[str, Any]]]:
    """The ``(solver, options)`` pairs tried in turn by :func:`infeasibility_certificate` and
    :mod:`.elastic` until one answers: HiGHS's dual simplex without presolve (``first``, default
    :func:`lp_solver`), the same with presolve, HiGHS's interior point with presolve (and
    crossover: still a vertex), Clarabel through CVXPY at its defaults, then with more static
    regularisation. When ``first`` is ``"CLARABEL"`` only the Clarabel ones.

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


def infeasibility_certificate(qp: QPData, tol: float = 1e-7) -> np.ndarray | None:
    """A Farkas certificate of ``l <= A z <= u`` computed by a linear program, or ``None`` when
    the constraints are feasible (to ``tol``).

    Independent of the QP backends: with the rows scaled to unit norm (``a_i / |a_i|``; the
    columns are equilibrated too, which only rescales the equations ``A'y = 0``), solve

    .. math:: \\min_{y_+, y_- \\ge 0} \\; u^T y_+ - l^T y_- \\quad \\text{s.t.} \\quad
              A^T (y_+ - y_-) = 0, \\; y_+ \\le 1, \\; y_- \\le 1,

    with ``y_+ = 0`` on rows without a finite upper bound and ``y_- = 0`` on rows without a
    finite lower bound, and one free ``y_i`` in ``[-1, 1]`` on a row with ``l_i = u_i``
    (:func:`_multiplier_lp`). It is the dual of the elastic program ``min sum_i |s_i|`` over
    ``l <= A z + s <= u`` in the scaled rows: its value is minus the least total violation,
    negative exactly when the constraints are infeasible. (Bounding ``y_+ + y_- <= 1`` instead,
    as the dual has it, gives the same value when ``l <= u``: lowering both of a row's
    multipliers leaves ``A'y`` alone and lowers the cost by ``(u_i - l_i) min(y_+, y_-)``; the
    box keeps the LP at ``n`` rows.) The answer is scaled back to the rows of ``qp.A`` and to
    ``max |y_i| = 1``; it is returned only if :func:`check_farkas` accepts it.

    Solved by HiGHS's dual simplex through ``highspy`` (80 rows and about 220 columns on the
    FoV perching QPs; faster than :func:`scipy.optimize.linprog`, which stays the fallback, and
    than the CVXPY model before it), then the fallbacks of :func:`lp_attempts` if that gives no
    answer.

    Raises
    ------
    SolverError
        The LP did not solve with any of them (it is always feasible: ``y = 0``).
    """
    m = qp.m
    if m == 0:
        return None
    As, norms, _ = equilibrate(qp.A)  # the column scaling scales the equations A'y = 0 only
    hi, lo = qp.u / norms, qp.l / norms
    fu, fl = np.isfinite(hi), np.isfinite(lo)
    if not (fu.any() or fl.any()):
        return None
    lp, col_rows, sign = _multiplier_lp(As.T.toarray(), lo, hi, np.arange(m), np.ones(m))
    for solver, options in lp_attempts():
        try:
            status = solve_lp(lp, solver, **options)
        except (SolverError, ValueError, TypeError):
            continue
        if status in (LP_OPTIMAL, LP_OPTIMAL_INACCURATE) and lp.x is not None:
            break
    else:
        raise SolverError("the phase-one LP of the infeasibility certificate did not solve")
    assert lp.x is not None
    scale = 1.0 + float(np.max(np.abs(np.concatenate([hi[fu], lo[fl]]))))
    if lp.value >= -tol * scale:
        return None
    y = _row_multipliers(lp.x, col_rows, sign, m) / norms
    if _inf(y) == 0.0:
        return None
    y = y / _inf(y)
    return y if check_farkas(qp, y).valid else None
