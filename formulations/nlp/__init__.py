"""Nonlinear formulations generated from the same CasADi models as the QP (design card:
"formulations.nlp").

* :func:`build_coefficient_nlp` -- the QP's spline coefficients with the exact FoV cone instead of
  its linearisation (:mod:`.coefficients`), isolating the effect of linearising;
* :func:`build_discrete_nlp` -- flat-state setpoints with a held snap, as in the paper's ACADOS
  comparison (:mod:`.discrete`);
* :func:`build_rigid_body_nlp` -- the full rigid body (position, velocity, attitude, body rate;
  thrust and moments as inputs; the exact cone, the perch conditions on the state) on the same
  models, the reference that tests the flatness QP's assumptions on the real inputs
  (:mod:`.rigid_body`; :func:`compare_with_plan` measures an answer beside a QP plan,
  :mod:`.rigid_body_measures`);
* :func:`solve_nlp` / :func:`make_nlp_solver` -- CasADi ``sqpmethod`` (``qrqp`` or OSQP
  inside) and ``ipopt`` (:mod:`.solve`), each answer with status, iterations, time, cost and the
  KKT residuals of :mod:`avp_opt.formulations.kkt`;
* :func:`check_local_minimum` -- whether a point, from any solver, is a feasible KKT point and a
  strict local minimum (:mod:`.certificate`): what every correct answer of a non-convex program
  satisfies, whichever of its minima a solver reaches.

The coefficient and discrete NLPs take ``free_time=True`` for a time-optimal perch within the
same bounds.
"""

from .certificate import LocalMinimumCheck, check_local_minimum
from .coefficients import THRUST_SAMPLES, build_coefficient_nlp
from .discrete import build_discrete_nlp, zoh_matrices
from .problem import NLPProblem, constraint_violation, linearised_qp, nlp_kkt_residuals
from .rigid_body import build_rigid_body_nlp
from .rigid_body_measures import compare_with_plan
from .solve import (
    FEAS_TOL,
    NLP_SOLVERS,
    OCP_SOLVERS,
    NLPResult,
    NLPSolver,
    make_nlp_solver,
    solve_nlp,
)

__all__ = [
    "THRUST_SAMPLES",
    "build_coefficient_nlp",
    "LocalMinimumCheck",
    "check_local_minimum",
    "build_discrete_nlp",
    "zoh_matrices",
    "build_rigid_body_nlp",
    "compare_with_plan",
    "NLPProblem",
    "constraint_violation",
    "linearised_qp",
    "nlp_kkt_residuals",
    "FEAS_TOL",
    "NLP_SOLVERS",
    "OCP_SOLVERS",
    "NLPResult",
    "NLPSolver",
    "make_nlp_solver",
    "solve_nlp",
]
