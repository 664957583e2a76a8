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
tolerances reports a false primal infeasibility on some time allocations.

The inequality multipliers of the full problem are ``lam = sigma^2 D mu`` from the reduced ones
``mu``; the equality multipliers are recovered from stationarity,
``P z + q + G'lam + E'nu = 0``, by least squares (:meth:`Reduction.recover`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import InfeasibleError
from .qp import QPData

__all__ = ["Reduction", "eliminate_equalities"]


@dataclass(frozen=True)
class Reduction:
    """The reduced QP and the inverse map back to the full problem."""

    full: QPData
    reduced: QPData
    z0: np.ndarray
    T: np.ndarray
    """Map of the reduced variable: ``z = z0 + T v`` (whitening and ``sigma`` included)."""
    dual_scale: np.ndarray
    """``sigma^2 / |row|`` per inequality row: ``lam = dual_scale * mu``."""
    eq_rows: np.ndarray
    in_rows: np.ndarray

    def recover(self, w: np.ndarray, y_reduced: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Full primal ``z`` and full duals (OSQP sign convention, one per row of ``full.A``)."""
        z = self.z0 + self.T @ w
        y = np.zeros(self.full.m)
        if y_reduced is not None and self.in_rows.size:
            y[self.in_rows] = self.dual_scale * y_reduced
        if self.eq_rows.size:
            A = self.full.A
            grad = self.full.P @ z + self.full.q
            if self.in_rows.size:
                grad = grad + A[self.in_rows].T @ y[self.in_rows]
            E = A[self.eq_rows].toarray()
            y[self.eq_rows] = np.linalg.lstsq(E.T, -grad, rcond=None)[0]
        return z, y


def eliminate_equalities(qp: QPData) -> Reduction:
    """Eliminate the equality rows of ``qp`` (see the module docstring).

    Raises
    ------
    InfeasibleError
        The equalities are inconsistent (e.g. a polynomial degree too low for the number of
        conditions), or the cost is not strictly convex on their solution set.
    """
    eq = np.flatnonzero(qp.equality_mask)
    ineq = np.flatnonzero(~qp.equality_mask)
    A = qp.A.toarray()
    P = qp.P.toarray()
    E, b = A[eq], qp.l[eq]
    if eq.size:
        z0, *_ = np.linalg.lstsq(E, b, rcond=None)
        resid = float(np.max(np.abs(E @ z0 - b)))
        scale = 1.0 + float(np.max(np.abs(b)))
        if resid > 1e-8 * scale:
            worst = qp.labels[int(eq[np.argmax(np.abs(E @ z0 - b))])]
            raise InfeasibleError(
                f"the equality constraints cannot all hold (residual {resid:.3g} at '{worst}'): "
                "raise planner.degree or planner.segments",
                {"residual": resid, "row": worst},
            )
        N = sla.null_space(E, rcond=1e-12)
    else:
        z0 = np.zeros(qp.n)
        N = np.eye(qp.n)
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
    G = A[ineq]
    GT = G @ T
    norms = np.linalg.norm(GT, axis=1)
    norms[norms == 0.0] = 1.0
    Gz0 = G @ z0
    reduced = QPData(
        P=sp.identity(T.shape[1], format="csc"),
        q=q_w / sigma,
        A=sp.csc_matrix(GT / norms[:, None]),
        l=(qp.l[ineq] - Gz0) / norms,
        u=(qp.u[ineq] - Gz0) / norms,
        labels=tuple(qp.labels[i] for i in ineq),
    )
    return Reduction(
        full=qp,
        reduced=reduced,
        z0=z0,
        T=T,
        dual_scale=sigma**2 / norms,
        eq_rows=eq,
        in_rows=ineq,
    )
