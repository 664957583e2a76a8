"""KKT residuals of a QP answer, computed from the QP data alone (paper eq. "KKT cond").

For ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u`` with multipliers ``y`` in the OSQP convention
(``y_i > 0`` pushes on the upper bound, ``y_i < 0`` on the lower bound; equality rows take any
sign), the KKT conditions are

* stationarity ``P z + q + A' y = 0``;
* primal feasibility ``l <= A z <= u``;
* dual feasibility: ``y_i <= 0`` when ``u_i = +inf`` and ``y_i >= 0`` when ``l_i = -inf``;
* complementarity ``y_i^+ (A z - u)_i = 0`` and ``y_i^- (l - A z)_i = 0``.

The paper writes the complementarity with the equality multiplier ``lambda_1``; it belongs to the
inequality multipliers (``lambda_2``), as implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp import QPData

__all__ = ["KKTResiduals", "kkt_residuals"]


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
    with np.errstate(invalid="ignore"):
        comp = np.nan_to_num(y_pos * (qp.u - Az)) + np.nan_to_num(y_neg * (Az - qp.l))
    return KKTResiduals(_inf(stat), _inf(primal), _inf(dual), _inf(comp))


def _inf(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0
