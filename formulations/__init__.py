"""Problem formulations, in two layers.

The neutral QP layer, re-exported here: the problem (:mod:`.problem`, :class:`QPData`), what a
backend returns (:mod:`.solution`), the equality elimination that conditions it (:mod:`.reduce`),
solver-independent KKT and Farkas checks (:mod:`.kkt`) and the linear programs of the
certificates and the elastic analysis (:mod:`.lp`). It imports nothing of the package but
:mod:`avp_opt.errors`, so that the backends (:mod:`avp_opt.solvers`) and the perching formulation
can both import it.

The perching formulation, imported from its modules (this package runs whenever the layer
loads, so it does not load them): the linearised QP (:mod:`.qp`) with its FoV rows
(:mod:`.fov`), the sequential convex programme on the exact cone (:mod:`.scp`), the elastic
analysis of conflicting groups (:mod:`.elastic`) and the nonlinear programs (:mod:`.nlp`).
"""

from .kkt import (
    FarkasCheck,
    KKTResiduals,
    check_farkas,
    infeasibility_certificate,
    kkt_residuals,
    polish_certificate,
)
from .lp import LinearProgram, solve_lp
from .problem import QPData
from .reduce import EqualityCache, Reduction, eliminate_equalities
from .solution import Solution, SolverOptions, SolveStatus, make_solution

__all__ = [
    "FarkasCheck",
    "KKTResiduals",
    "check_farkas",
    "infeasibility_certificate",
    "kkt_residuals",
    "polish_certificate",
    "LinearProgram",
    "solve_lp",
    "QPData",
    "EqualityCache",
    "Reduction",
    "eliminate_equalities",
    "Solution",
    "SolverOptions",
    "SolveStatus",
    "make_solution",
]
