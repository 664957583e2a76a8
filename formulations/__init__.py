"""Problem formulations generated from the models: the linearised QP (:mod:`.qp`), the equality
elimination that conditions it (:mod:`.reduce`), and solver-independent KKT checks (:mod:`.kkt`)."""

from .kkt import KKTResiduals, kkt_residuals
from .qp import PerchingQP, QPData, attitude_window, build_perching_qp, window_times
from .reduce import Reduction, eliminate_equalities

__all__ = [
    "KKTResiduals",
    "kkt_residuals",
    "PerchingQP",
    "QPData",
    "attitude_window",
    "build_perching_qp",
    "window_times",
    "Reduction",
    "eliminate_equalities",
]
