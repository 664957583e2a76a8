"""Is a point a local minimum of an NLP? A check from the problem alone, whatever solver found it.

A non-convex program (the exact FoV cone makes both NLPs non-convex) can have several local
minima; two correct solvers started from the same point may end in different ones, and which one
can depend on round-off (the CPU's BLAS kernels, memory alignment). What is true of *every* correct
answer is checked here, at a given ``x`` with no multipliers from the solver:

1. **Primal feasibility**: every row of ``g`` and every variable bound within ``feas_tol`` (the
   rows' units).
2. **First-order conditions** (KKT): the multipliers are *estimated* from ``x`` alone, as the
   sign-constrained least-squares solution of the stationarity equation on the active set
   ``A(x)`` (rows within ``active_tol`` of a bound, every equality row, every active variable
   bound):

   .. math:: \\min_{\\lambda} \\|\\nabla f(x) + J_{A}(x)^T \\lambda_A\\|_2
             \\quad\\text{s.t.}\\quad \\lambda_i \\ge 0 \\text{ at an upper bound},
             \\; \\lambda_i \\le 0 \\text{ at a lower bound}

   (CasADi's convention, positive on an active upper bound); the four residuals of
   :func:`~avp_opt.formulations.nlp.problem.nlp_kkt_residuals` are then computed with them. The
   stationarity residual is judged relative to the size of the terms it sums,
   ``max(1, |grad f|_inf, max_ij |lambda_i dg_i/dx_j|)``: with multipliers in the hundreds, a
   solver's absolute residual grows with them.
3. **Second-order sufficient conditions**: the Hessian of the Lagrangian at those multipliers is
   positive definite on the null space of the Jacobian of the equality rows and of the
   *strongly* active inequalities (``|lambda_i| > mult_tol``). That subspace contains the
   critical cone, so a positive smallest eigenvalue proves a strict local minimum; a negative one
   with small KKT residuals marks a saddle or a maximum along some feasible direction (when every
   active inequality is strongly active, exactly).

The check is independent of the solver that produced ``x``: it reads only ``f``, ``g``, their
derivatives (CasADi's automatic differentiation) and the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import lsq_linear

from ..kkt import KKTResiduals
from .problem import NLPProblem, constraint_violation, nlp_kkt_residuals

__all__ = ["LocalMinimumCheck", "check_local_minimum"]


@dataclass(frozen=True)
class LocalMinimumCheck:
    """The outcome of :func:`check_local_minimum` at one point.

    Attributes
    ----------
    violation : largest violation (rows' units) of any row of ``g`` or variable bound.
    kkt : KKT residuals (scaled objective) with the estimated multipliers.
    stationarity_scale : ``max(1, |grad f|_inf, max_ij |lambda_i dg_i/dx_j|, max |lam_x|)``,
        the size of the terms of the stationarity residual.
    lam_g, lam_x : the estimated multipliers (CasADi convention).
    active : indices of the rows of ``g`` taken as active (equalities included).
    min_curvature : smallest eigenvalue of the reduced Hessian of the Lagrangian (scaled
        objective; ``+inf`` when the null space is empty: the point is then isolated by the
        active rows alone).
    curvature_scale : largest absolute eigenvalue of that reduced Hessian (at least 1), the
        scale against which ``min_curvature`` is judged.
    direction : unit step in ``x`` along the eigenvector of ``min_curvature`` (within the null
        space; sign: largest component positive, so deterministic), the way out of a saddle;
        zeros when the null space is empty.
    """

    violation: float
    kkt: KKTResiduals
    stationarity_scale: float
    lam_g: np.ndarray
    lam_x: np.ndarray
    active: np.ndarray
    min_curvature: float
    curvature_scale: float
    direction: np.ndarray

    def is_kkt_point(self, feas_tol: float = 1e-6, kkt_tol: float = 1e-6) -> bool:
        """Feasible within ``feas_tol``; stationarity within ``kkt_tol`` relative to
        :attr:`stationarity_scale`, dual feasibility and complementarity within ``kkt_tol``."""
        k = self.kkt
        worst = max(k.stationarity / self.stationarity_scale, k.dual, k.complementarity)
        return self.violation <= feas_tol and worst <= kkt_tol

    def is_strict_local_minimum(
        self, feas_tol: float = 1e-6, kkt_tol: float = 1e-6, curvature_tol: float = 1e-9
    ) -> bool:
        """A KKT point whose reduced Hessian is positive definite (relative ``curvature_tol``)."""
        return self.is_kkt_point(feas_tol, kkt_tol) and (
            self.min_curvature > curvature_tol * self.curvature_scale
        )


def check_local_minimum(
    problem: NLPProblem,
    x: np.ndarray,
    active_tol: float = 1e-7,
    mult_tol: float = 1e-9,
) -> LocalMinimumCheck:
    """Check ``x`` against the first- and second-order conditions of ``problem`` (module
    docstring). ``active_tol`` (rows' units, relative to ``1 + |bound|``) decides which
    inequalities are active; ``mult_tol`` which of those are strongly active."""
    xv = np.asarray(x, float).ravel()
    gv = problem.constraints(xv)
    lbg, ubg = problem.lbg, problem.ubg
    eq = np.isfinite(lbg) & (lbg == ubg)
    at_lo = ~eq & np.isfinite(lbg) & (gv - lbg <= active_tol * (1.0 + np.abs(lbg)))
    at_hi = ~eq & np.isfinite(ubg) & (ubg - gv <= active_tol * (1.0 + np.abs(ubg)))
    act_g = np.flatnonzero(eq | at_lo | at_hi)
    x_lo = np.isfinite(problem.lbx) & (xv - problem.lbx <= active_tol * (1 + np.abs(problem.lbx)))
    x_hi = np.isfinite(problem.ubx) & (problem.ubx - xv <= active_tol * (1 + np.abs(problem.ubx)))
    x_eq = x_lo & x_hi
    act_x = np.flatnonzero(x_lo | x_hi)

    grad = np.asarray(problem.function("grad_f")(xv), float).ravel()
    J = np.asarray(problem.function("jac_g")(xv).full(), float)
    # Columns: the active rows' gradients, then unit vectors of the active variable bounds.
    M = np.hstack([J[act_g].T, np.eye(problem.n)[:, act_x]])
    lo = np.full(M.shape[1], -np.inf)
    hi = np.full(M.shape[1], np.inf)
    # Signs: an inequality active only at its lower bound pushes with lambda <= 0, only at its
    # upper bound with lambda >= 0; equalities (and bounds active at both ends) are free.
    lower_only = np.concatenate([at_lo[act_g] & ~at_hi[act_g], x_lo[act_x] & ~x_hi[act_x]])
    upper_only = np.concatenate([at_hi[act_g] & ~at_lo[act_g], x_hi[act_x] & ~x_lo[act_x]])
    hi[lower_only] = 0.0
    lo[upper_only] = 0.0
    lam = np.zeros(M.shape[1])
    if M.shape[1]:
        fit = lsq_linear(M, -grad, bounds=(lo, hi), method="bvls")
        lam = np.asarray(fit.x, float)
    lam_g = np.zeros(problem.m)
    lam_g[act_g] = lam[: act_g.size]
    lam_x = np.zeros(problem.n)
    lam_x[act_x] = lam[act_g.size :]

    kkt = nlp_kkt_residuals(problem, xv, lam_g, lam_x)
    terms = np.abs(J[act_g] * lam_g[act_g, None])
    stat_scale = max(
        1.0,
        float(np.max(np.abs(grad), initial=0.0)),
        float(np.max(terms, initial=0.0)),
        float(np.max(np.abs(lam_x), initial=0.0)),
    )
    violation = max(constraint_violation(problem, xv).values(), default=0.0)

    strong_g = act_g[eq[act_g] | (np.abs(lam_g[act_g]) > mult_tol)]
    strong_x = act_x[x_eq[act_x] | (np.abs(lam_x[act_x]) > mult_tol)]
    C = np.vstack([J[strong_g], np.eye(problem.n)[strong_x]])
    Z = sla.null_space(C) if C.shape[0] else np.eye(problem.n)
    direction = np.zeros(problem.n)
    if Z.shape[1] == 0:
        min_curv, scale = float("inf"), 1.0
    else:
        H = np.asarray(problem.function("hess_lag")(xv, lam_g).full(), float)
        H = 0.5 * (H + H.T)
        ev, vecs = np.linalg.eigh(Z.T @ H @ Z)
        min_curv = float(ev[0])
        scale = max(1.0, float(np.max(np.abs(ev))))
        direction = Z @ vecs[:, 0]
        direction /= max(float(np.linalg.norm(direction)), 1e-300)
        if direction[np.argmax(np.abs(direction))] < 0.0:
            direction = -direction
    return LocalMinimumCheck(
        violation=violation,
        kkt=kkt,
        stationarity_scale=stat_scale,
        lam_g=lam_g,
        lam_x=lam_x,
        active=act_g,
        min_curvature=min_curv,
        curvature_scale=scale,
        direction=direction,
    )
