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
:func:`infeasibility_certificate` computes one by a linear program (:mod:`.lp`), independently of
any QP solver. Multipliers that diverge are what an infeasible QP's KKT system shows instead of a
solution: the certificate is their direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from .lp import (
    LP_OPTIMAL,
    LP_OPTIMAL_INACCURATE,
    equilibrate,
    lp_attempts,
    multiplier_lp,
    row_multipliers,
    solve_lp,
)
from .problem import QPData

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
    groups = qp.groups_of_rows(np.abs(y) >= 1e-3)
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


def infeasibility_certificate(qp: QPData, tol: float = 1e-7) -> np.ndarray | None:
    """A Farkas certificate of ``l <= A z <= u`` computed by a linear program, or ``None`` when
    the constraints are feasible (to ``tol``).

    Independent of the QP backends: with the rows scaled to unit norm (``a_i / |a_i|``; the
    columns are equilibrated too, which only rescales the equations ``A'y = 0``), solve

    .. math:: \\min_{y_+, y_- \\ge 0} \\; u^T y_+ - l^T y_- \\quad \\text{s.t.} \\quad
              A^T (y_+ - y_-) = 0, \\; y_+ \\le 1, \\; y_- \\le 1,

    with ``y_+ = 0`` on rows without a finite upper bound and ``y_- = 0`` on rows without a finite
    lower bound, and one free ``y_i`` in ``[-1, 1]`` on a row with ``l_i = u_i``
    (:func:`~avp_opt.formulations.lp.multiplier_lp`). It is the dual of the elastic program ``min
    sum_i |s_i|`` over ``l <= A z + s <= u`` in the scaled rows: its value is minus the least total
    violation, negative exactly when the constraints are infeasible. (Bounding ``y_+ + y_- <= 1``
    instead, as the dual has it, gives the same value when ``l <= u``: lowering both of a row's
    multipliers leaves ``A'y`` alone and lowers the cost by ``(u_i - l_i) min(y_+, y_-)``; the box
    keeps the LP at ``n`` rows.) The answer is scaled back to the rows of ``qp.A`` and to ``max
    |y_i| = 1``; it is returned only if :func:`check_farkas` accepts it.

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
    lp, col_rows, sign = multiplier_lp(As.T.toarray(), lo, hi, np.arange(m), np.ones(m))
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
    y = row_multipliers(lp.x, col_rows, sign, m) / norms
    if _inf(y) == 0.0:
        return None
    y = y / _inf(y)
    return y if check_farkas(qp, y).valid else None
