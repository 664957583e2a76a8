"""What every QP backend returns for a :class:`~avp_opt.formulations.problem.QPData`: one status
enum (:class:`SolveStatus`, every native code mapped into it), the common options
(:class:`SolverOptions`) and one :class:`Solution`, built by :func:`make_solution`.

Part of the neutral QP layer: the backends (:mod:`avp_opt.solvers`) implement it, the perching
formulation and the NLP solvers read it, and it imports only the problem and the KKT residuals.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .kkt import KKTResiduals, kkt_residuals
from .problem import QPData

__all__ = ["SolveStatus", "Solution", "SolverOptions", "make_solution"]


class SolveStatus(enum.Enum):
    """Backend-independent outcome. Native codes map here; unknown ones map to ``ERROR``."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    DUAL_INFEASIBLE = "dual_infeasible"
    MAX_ITER = "max_iter_reached"
    TIME_LIMIT = "time_limit_reached"
    ERROR = "error"

    @property
    def ok(self) -> bool:
        """True only for a converged, accurate answer."""
        return self is SolveStatus.SOLVED


@dataclass(frozen=True)
class SolverOptions:
    """Options common to the backends; ``None`` keeps the backend's own default.

    ``eps_abs``/``eps_rel`` are the absolute and relative stopping tolerances (dimensionless, in
    the units of the QP), ``max_iter`` the iteration limit, ``polish`` OSQP's solution polishing,
    ``check_duality_gap`` ProxQP's duality-gap stopping test (off by default in ProxQP; without it
    ProxQP can stop 0.2 % above the optimum with a wrong active set on this problem).
    """

    eps_abs: float | None = None
    eps_rel: float | None = None
    max_iter: int | None = None
    polish: bool | None = None
    check_duality_gap: bool | None = None
    max_inner_iter: int | None = None
    """ProxQP only: inner iterations per outer one (ProxQP's default 1500 lets an infeasible
    problem run for minutes even with a small ``max_iter``)."""
    verbose: bool = False


@dataclass(frozen=True)
class Solution:
    """A backend's answer to a :class:`~avp_opt.formulations.problem.QPData`.

    ``x`` is the primal, ``y`` the duals in the OSQP sign convention (one per row of ``A``;
    ``y > 0`` on an active upper bound), times in seconds. A backend without an answer (e.g. OSQP
    or CVXPY on an infeasible problem) leaves ``x`` and ``y`` NaN.

    ``certificate``: on ``PRIMAL_INFEASIBLE``, a Farkas certificate of infeasibility when the
    backend gives one (one entry per row of ``A``, ``max |y_i| = 1``; see
    :func:`avp_opt.formulations.kkt.check_farkas`), else ``None``. Through
    :func:`avp_opt.solvers.solve_qp` it is in the rows of the full problem and has been verified
    (a candidate that fails :func:`~avp_opt.formulations.kkt.check_farkas` is dropped and its
    figures are left in ``extra``: ``certificate_residual``, ``certificate_margin``).
    """

    status: SolveStatus
    x: np.ndarray
    y: np.ndarray
    solver: str
    native_status: str
    iterations: int
    setup_time_s: float
    solve_time_s: float
    objective: float
    extra: dict[str, float] = field(default_factory=dict)
    certificate: np.ndarray | None = None

    def kkt_residuals(self, qp: QPData) -> KKTResiduals:
        """KKT residuals of this answer for ``qp`` (computed from the data, not the solver)."""
        return kkt_residuals(qp, self.x, self.y)


def make_solution(
    qp: QPData,
    status: SolveStatus,
    x: np.ndarray,
    y: np.ndarray,
    *,
    solver: str,
    native_status: str,
    iterations: int,
    setup_time_s: float,
    solve_time_s: float,
    extra: dict[str, float] | None = None,
    certificate: np.ndarray | None = None,
) -> Solution:
    """Build a backend's :class:`Solution`: a "solved" answer with a non-finite primal or dual is
    downgraded to ``ERROR``, and the objective is evaluated on ``qp`` (NaN without a primal).
    A ``certificate`` is kept only on ``PRIMAL_INFEASIBLE``, and only when it is finite,
    nonzero and has one entry per row; it is scaled to ``max |y_i| = 1``."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    cert = None
    if status is SolveStatus.PRIMAL_INFEASIBLE and certificate is not None:
        c = np.asarray(certificate, dtype=float).ravel()
        scale = float(np.max(np.abs(c))) if c.size else 0.0
        if c.size == qp.m and np.isfinite(scale) and scale > 0.0:
            cert = c / scale
    finite_x = bool(np.all(np.isfinite(x)))
    if status is SolveStatus.SOLVED and not (finite_x and np.all(np.isfinite(y))):
        status = SolveStatus.ERROR
    return Solution(
        status=status,
        x=x,
        y=y,
        solver=solver,
        native_status=native_status,
        iterations=int(iterations),
        setup_time_s=setup_time_s,
        solve_time_s=solve_time_s,
        objective=qp.objective(x) if finite_x else float("nan"),
        extra=dict(extra or {}),
        certificate=cert,
    )
