"""Equality elimination with whitening: the well-conditioned form handed to OSQP and ProxSuite.

Given ``min 1/2 z'Pz + q'z  s.t.  E z = b,  lo <= G z <= hi``, write ``z = z0 + N y`` with
``E z0 = b`` and ``N`` an orthonormal basis of ``ker E``; then whiten with the Cholesky factor
``N'PN = L L'`` and ``y = L^{-T} w``, i.e. ``z = z0 + T w`` with ``T = N L^{-T}``:

.. math:: \\min_w \\tfrac12 w^T w + (T^T (P z_0 + q))^T w
          \\quad\\text{s.t.}\\quad lo - G z_0 \\le G T w \\le hi - G z_0.

The reduced Hessian is the identity, so the first-order solvers converge in a few dozen
iterations whatever the time scaling (the monomial basis in seconds makes OSQP hit its iteration
limit on the 90-degree case). Two more scalings make the numbers O(1): the variable
``w = sigma v`` with ``sigma = max(1, |T'(P z0 + q)|_inf)`` (the objective is divided by
``sigma^2``), and every inequality row divided by its norm (``D``). Without them OSQP at tight
tolerances reports a false primal infeasibility on some time allocations. An inequality row
that the equalities fix (e.g. a bound on the touchdown position) is a zero row of the reduced
problem (see :data:`FIXED_ROW_TOL`).

The inequality multipliers of the full problem are ``lam = sigma^2 D mu`` from the reduced ones
``mu``; the equality multipliers are recovered from stationarity,
``P z + q + G'lam + E'nu = 0``, by least squares (:meth:`Reduction.recover`).

A Farkas certificate ``mu`` of the reduced rows (``(G T D)' mu = 0`` and a negative margin, see
:mod:`.kkt`) maps the same way up to a positive factor, ``lam = D mu``, and the equality part
solves ``E' nu = -G' lam`` (least squares; exact when ``T' G' lam = 0``, since the kernel of
``T' = L^{-1} N'`` is the range of ``E'``). The full certificate ``(nu, lam)`` then has
``A' y = 0`` and exactly the reduced margin, because ``b' nu = z0' E' nu = -(G z0)' lam``
(:meth:`Reduction.recover_certificate`).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import InfeasibleError
from .problem import QPData

__all__ = ["EqualityCache", "Reduction", "eliminate_equalities"]

FIXED_ROW_TOL = 1e-8
"""An inequality row ``g`` is fixed by the equalities when ``|g N| <= FIXED_ROW_TOL |g|`` (``N``
the orthonormal null-space basis). On the paper's cases rows in the range of ``E'`` give at most
2e-11 (round-off), every genuine row at least 1e-3."""


@dataclass(frozen=True)
class Reduction:
    """The reduced QP and the inverse map back to the full problem."""

    full: QPData
    reduced: QPData
    z0: np.ndarray
    T: np.ndarray
    """Map of the reduced variable: ``z = z0 + T v`` (whitening and ``sigma`` included)."""
    dual_scale: np.ndarray
    """``sigma^2 / |row|`` per inequality row: ``lam = dual_scale * mu`` (0 on fixed rows)."""
    eq_rows: np.ndarray
    in_rows: np.ndarray
    row_scale: np.ndarray
    """``|row|`` per inequality row, the divisor of its reduced row and bounds (``D^{-1}``)."""
    fixed_rows: np.ndarray
    """Inequality rows of ``full`` that the equalities fix (zero rows of ``reduced``)."""
    eq_pinv_t: np.ndarray
    """Pseudo-inverse of ``E'``: the least-squares equality multipliers ``nu = (E')^+ r``."""

    def recover(self, w: np.ndarray, y_reduced: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Full primal ``z`` and full duals (OSQP sign convention, one per row of ``full.A``)."""
        z = self.z0 + self.T @ w
        if self.eq_rows.size and np.all(np.isfinite(z)):
            # N is orthonormal to E only to round-off, and E N v leaks eps |E| |v|: on short
            # segments of high degree (|E| ~ 1e7) that reaches the row tolerance. One step of
            # the least-squares projection onto E z = b removes it.
            resid = (self.full.A @ z)[self.eq_rows] - self.full.l[self.eq_rows]
            z = z - self.eq_pinv_t.T @ resid
        y = np.zeros(self.full.m)
        if y_reduced is not None and self.in_rows.size:
            y[self.in_rows] = self.dual_scale * y_reduced
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(y))):
            y[self.eq_rows] = np.nan  # no answer (e.g. an infeasible problem): nothing to recover
            return z, y
        if self.eq_rows.size:
            A = self.full.A
            grad = self.full.P @ z + self.full.q
            if self.in_rows.size:
                grad = grad + A[self.in_rows].T @ y[self.in_rows]
            y[self.eq_rows] = self.eq_pinv_t @ -grad
        return z, y

    def recover_certificate(self, cert_reduced: np.ndarray) -> np.ndarray:
        """A Farkas certificate of the full problem (one entry per row of ``full.A``, scaled to
        ``max |y_i| = 1``) from one of the reduced problem (see the module docstring). The
        result is not verified here: use :func:`avp_opt.formulations.kkt.check_farkas`."""
        cert = np.asarray(cert_reduced, dtype=float).ravel()
        if cert.size != self.in_rows.size:
            raise ValueError(
                f"reduced certificate has {cert.size} entries, the reduced QP has "
                f"{self.in_rows.size} rows"
            )
        y = np.zeros(self.full.m)
        y[self.in_rows] = cert / self.row_scale  # lam = D mu
        if self.eq_rows.size and self.in_rows.size and np.all(np.isfinite(y)):
            A = self.full.A
            E = A[self.eq_rows].toarray()
            rhs = -(A[self.in_rows].T @ y[self.in_rows])
            y[self.eq_rows] = np.linalg.lstsq(E.T, rhs, rcond=None)[0]
        scale = float(np.max(np.abs(y))) if y.size else 0.0
        return y / scale if np.isfinite(scale) and scale > 0.0 else y


@dataclass(frozen=True)
class _EqualityPart:
    """What the equality rows and the cost alone determine (shared, read-only arrays)."""

    z0: np.ndarray
    N: np.ndarray
    T: np.ndarray
    """``sigma N L^{-T}``."""
    q_w: np.ndarray
    sigma: float
    eq_pinv_t: np.ndarray


class EqualityCache:
    """The equality parts of the last few QPs eliminated, held by the caller that solves several
    QPs with the same equality rows and cost (not by this module: nothing is kept between calls
    of :func:`eliminate_equalities` that are not handed the same cache).

    The QPs of one planning step (the FoV-free QP, its FoV passes and their fallbacks) share the
    equality rows, the right-hand side and the cost, so the null space, the Cholesky factor and
    the pseudo-inverse are computed once per step instead of once per QP: the planner holds one
    cache per :func:`~avp_opt.planner.plan` call. Two steps of the replanning loop never share
    an entry (the start state is in the right-hand side), so a longer-lived cache gains nothing
    there. The keys are exact bytes, so a hit is the same computation: the null space and the
    particular solution are keyed by the equality rows and their right-hand side (the
    subproblems of one SCP call share them while their cost changes), the factor by those and
    ``P`` and ``q``; the ``size`` most recently used entries of each are kept.
    """

    def __init__(self, size: int = 8) -> None:
        if size < 1:
            raise ValueError(f"an equality cache holds at least one entry, got size {size}")
        self.size = size
        self._parts: OrderedDict[bytes, _EqualityPart] = OrderedDict()
        self._rows: OrderedDict[bytes, _NullSpacePart] = OrderedDict()

    def __len__(self) -> int:
        return len(self._parts)

    def part(self, qp: QPData, A: np.ndarray, eq: np.ndarray) -> _EqualityPart:
        """The equality part of ``qp`` (dense rows ``A``, equality rows ``eq``), from the cache
        or computed and kept. Its two halves are kept apart: the null space, particular solution
        and pseudo-inverse depend on the equality rows and their right-hand side alone (the
        SCP's subproblems share them while their cost changes), the factor on the cost too."""
        E, b = A[eq], qp.l[eq]
        P = qp.P.toarray()
        rows_key = b"".join((np.array(E.shape).tobytes(), E.tobytes(), b.tobytes()))
        key = b"".join((rows_key, P.tobytes(), qp.q.tobytes()))
        hit = self._parts.get(key)
        if hit is not None:
            self._parts.move_to_end(key)
            return hit
        rows = self._rows.get(rows_key)
        if rows is None:
            rows = _null_space_part(qp, E, b, eq)
            self._rows[rows_key] = rows
        else:
            self._rows.move_to_end(rows_key)
        part = _cost_part(qp, P, rows)
        self._parts[key] = part
        for kept in (self._parts, self._rows):
            while len(kept) > self.size:
                kept.popitem(last=False)
        return part


@dataclass(frozen=True)
class _NullSpacePart:
    """What the equality rows and their right-hand side alone determine: a particular solution
    ``z0``, the null-space basis ``N`` and the transposed pseudo-inverse of the rows."""

    z0: np.ndarray
    N: np.ndarray
    eq_pinv_t: np.ndarray


def _compute_equality_part(
    qp: QPData, P: np.ndarray, E: np.ndarray, b: np.ndarray, eq: np.ndarray
) -> _EqualityPart:
    return _cost_part(qp, P, _null_space_part(qp, E, b, eq))


def _null_space_part(qp: QPData, E: np.ndarray, b: np.ndarray, eq: np.ndarray) -> _NullSpacePart:
    if eq.size:
        # Variables that no equality row touches (e.g. the slacks of an elastic formulation)
        # are free: the null space is block diagonal, ker E = ker E1 (+) those coordinates,
        # and only E1 (the columns the equalities use) needs the SVD and the pseudo-inverse.
        used = np.flatnonzero(np.any(E != 0.0, axis=0))
        free_cols = np.setdiff1d(np.arange(qp.n), used)
        E1 = E[:, used]
        # one SVD gives the null space, the pseudo-inverse and the minimum-norm particular
        # solution (three factorisations of E1 before; rank as scipy.linalg.null_space's)
        U, sv, Vt = sla.svd(E1, full_matrices=True)
        rank = int(np.sum(sv > 1e-12 * sv.max())) if sv.size else 0
        E1_pinv = (Vt[:rank].T / sv[:rank]) @ U[:, :rank].T  # (used, eq)
        z0 = np.zeros(qp.n)
        z0[used] = E1_pinv @ b
        resid = float(np.max(np.abs(E @ z0 - b)))
        scale = 1.0 + float(np.max(np.abs(b)))
        if resid > 1e-8 * scale:
            worst = qp.labels[int(eq[np.argmax(np.abs(E @ z0 - b))])]
            # The least-squares residual r = E z0 - b is a Farkas certificate of the equalities:
            # E'r = 0 (normal equations) and b'r = -|r|^2 < 0.
            cert = np.zeros(qp.m)
            cert[eq] = (E @ z0 - b) / resid
            raise InfeasibleError(
                f"the equality constraints cannot all hold (residual {resid:.3g} at '{worst}'): "
                "raise planner.degree or planner.segments",
                {"residual": resid, "row": worst, "certificate": cert},
            )
        N1 = Vt[rank:].T
        N = np.zeros((qp.n, N1.shape[1] + free_cols.size))
        N[used, : N1.shape[1]] = N1
        N[free_cols, N1.shape[1] + np.arange(free_cols.size)] = 1.0
        pinv_t = np.zeros((eq.size, qp.n))
        pinv_t[:, used] = E1_pinv.T  # pinv(E1') = pinv(E1)
    else:
        z0 = np.zeros(qp.n)
        N = np.eye(qp.n)
        pinv_t = np.zeros((0, qp.n))
    for arr in (z0, N, pinv_t):
        arr.setflags(write=False)
    return _NullSpacePart(z0, N, pinv_t)


def _cost_part(qp: QPData, P: np.ndarray, rows: _NullSpacePart) -> _EqualityPart:
    z0, N = rows.z0, rows.N
    H = N.T @ P @ N
    H = 0.5 * (H + H.T)
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError as e:
        raise InfeasibleError(
            "the cost is not strictly convex on the constraint set: the trajectory is "
            "under-determined (lower planner.degree or raise planner.cost_derivative)"
        ) from e
    T = sla.solve_triangular(L, N.T, lower=True).T  # N L^{-T}
    q_w = T.T @ (P @ z0 + qp.q)
    sigma = max(1.0, float(np.max(np.abs(q_w))) if q_w.size else 1.0)
    T = sigma * T
    for arr in (T, q_w):
        arr.setflags(write=False)
    return _EqualityPart(z0, N, T, q_w, sigma, rows.eq_pinv_t)


def eliminate_equalities(qp: QPData, cache: EqualityCache | None = None) -> Reduction:
    """Eliminate the equality rows of ``qp`` (see the module docstring), taking the part that
    only the equality rows and the cost determine from ``cache`` when it holds it (and keeping
    it there otherwise); without a cache it is computed afresh.

    Raises
    ------
    InfeasibleError
        The equalities are inconsistent (e.g. a polynomial degree too low for the number of
        conditions), or the cost is not strictly convex on their solution set.
    """
    eq = np.flatnonzero(qp.equality_mask)
    ineq = np.flatnonzero(~qp.equality_mask)
    A = qp.A.toarray()
    if cache is not None:
        part = cache.part(qp, A, eq)
    else:
        part = _compute_equality_part(qp, qp.P.toarray(), A[eq], qp.l[eq], eq)
    z0, N, T = part.z0, part.N, part.T
    G = A[ineq]
    GT = G @ T
    norms = np.linalg.norm(GT, axis=1)
    # Rows that the equalities fix (g_i in the range of E', so g_i N = 0): only round-off is
    # left of g_i T, and dividing by its norm would give a random unit row with bounds of order
    # 1e10 (OSQP then reports "solved" with the row violated, ProxQP runs for minutes). They
    # become exact zero rows, scaled by |g_i|; a fixed value inside its bounds up to round-off
    # is made exactly feasible, one outside stays an infeasible zero row (its certificate is
    # that row alone, plus the equalities that fix it).
    g_norm = np.linalg.norm(G, axis=1)
    fixed = np.linalg.norm(G @ N, axis=1) <= FIXED_ROW_TOL * g_norm
    norms[fixed] = np.where(g_norm[fixed] > 0.0, g_norm[fixed], 1.0)
    GT[fixed] = 0.0
    Gz0 = G @ z0
    lo = (qp.l[ineq] - Gz0) / norms
    hi = (qp.u[ineq] - Gz0) / norms
    slack = FIXED_ROW_TOL * (1.0 + float(np.linalg.norm(z0)))
    ok = fixed & (lo <= slack) & (hi >= -slack)
    lo[ok] = np.minimum(lo[ok], 0.0)
    hi[ok] = np.maximum(hi[ok], 0.0)
    sigma = part.sigma
    dual_scale = sigma**2 / norms
    dual_scale[fixed] = 0.0  # the equalities carry a fixed row's force (recover: least squares)
    reduced = QPData(
        P=sp.identity(T.shape[1], format="csc"),
        q=part.q_w / sigma,
        A=sp.csc_matrix(GT / norms[:, None]),
        l=lo,
        u=hi,
        rows=tuple(qp.rows[i] for i in ineq),
    )
    return Reduction(
        full=qp,
        reduced=reduced,
        z0=z0,
        T=T,
        dual_scale=dual_scale,
        eq_rows=eq,
        in_rows=ineq,
        row_scale=norms,
        fixed_rows=ineq[fixed],
        eq_pinv_t=part.eq_pinv_t,
    )
