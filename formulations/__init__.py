"""Problem formulations generated from the models: the linearised QP (:mod:`.qp`) with its FoV rows
(:mod:`.fov`), the equality elimination that conditions it (:mod:`.reduce`), solver-independent KKT
and Farkas checks (:mod:`.kkt`), and the elastic analysis of conflicting groups
(:mod:`.elastic`)."""

from .elastic import ElasticResult, conflicting_groups
from .fov import FovLinearization, fov_times, linearize_fov
from .kkt import (
    FarkasCheck,
    KKTResiduals,
    check_farkas,
    infeasibility_certificate,
    kkt_residuals,
    polish_certificate,
)
from .qp import PerchingQP, QPData, attitude_window, build_perching_qp, window_times
from .reduce import Reduction, eliminate_equalities

__all__ = [
    "ElasticResult",
    "conflicting_groups",
    "FovLinearization",
    "fov_times",
    "linearize_fov",
    "FarkasCheck",
    "check_farkas",
    "infeasibility_certificate",
    "polish_certificate",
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
