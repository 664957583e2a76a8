"""The QP every formulation hands to every backend, in one neutral form (OSQP's):

.. math:: \\min_z \\tfrac12 z^T P z + q^T z \\quad \\text{s.t.} \\quad l \\le A z \\le u,

with equality rows ``l = u`` and one label ``"group:detail"`` per row. The perching formulation
(:mod:`.qp`) builds it, the equality reduction (:mod:`.reduce`), the KKT and Farkas checks
(:mod:`.kkt`) and the backends (:mod:`avp_opt.solvers`) read it; this module imports nothing of
the package, so that none of them has to import another to share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["QPData", "group_of"]


def group_of(label: str) -> str:
    """The constraint group of a row label: the part before ``:`` (``"fov[2]:cone"`` is in
    ``"fov[2]"``)."""
    return label.split(":", 1)[0]


@dataclass(frozen=True)
class QPData:
    """A QP ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u`` with one label per row."""

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray  # noqa: E741 - the standard name of the lower bound
    u: np.ndarray
    labels: tuple[str, ...]

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.q.size)

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return int(self.l.size)

    @property
    def equality_mask(self) -> np.ndarray:
        """Rows with ``l == u``."""
        return np.asarray(self.l == self.u)

    def groups(self) -> dict[str, np.ndarray]:
        """Row indices per constraint group (:func:`group_of` of each label), in order of first
        appearance."""
        out: dict[str, list[int]] = {}
        for i, lab in enumerate(self.labels):
            out.setdefault(group_of(lab), []).append(i)
        return {k: np.array(v, dtype=int) for k, v in out.items()}

    def groups_of_rows(self, mask: np.ndarray) -> tuple[str, ...]:
        """The groups of the rows selected by the boolean ``mask`` (one entry per row), each once,
        in row order."""
        seen: dict[str, None] = {}
        for i in np.flatnonzero(mask):
            seen.setdefault(group_of(self.labels[int(i)]), None)
        return tuple(seen)

    def objective(self, z: np.ndarray) -> float:
        """``1/2 z'Pz + q'z``."""
        return float(0.5 * z @ (self.P @ z) + self.q @ z)
