"""The QP every formulation hands to every backend, in one neutral form (OSQP's):

.. math:: \\min_z \\tfrac12 z^T P z + q^T z \\quad \\text{s.t.} \\quad l \\le A z \\le u,

with equality rows ``l = u`` and one :class:`~.rows.RowSpec` per row (its group, equality, the
derivative order, axis and sample it acts at; its text label ``"group[k]:detail"`` is derived).
The perching formulation (:mod:`.qp`) builds it, the equality reduction (:mod:`.reduce`), the
KKT and Farkas checks (:mod:`.kkt`) and the backends (:mod:`avp_opt.solvers`) read it; this
module imports nothing of the package but :mod:`.rows`, so that none of them has to import
another to share it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .rows import RowSpec

__all__ = ["QPData", "RowSpec"]


@dataclass(frozen=True)
class QPData:
    """A QP ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u`` with one :class:`RowSpec` per row."""

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray  # noqa: E741 - the standard name of the lower bound
    u: np.ndarray
    rows: tuple[RowSpec, ...]

    @functools.cached_property
    def labels(self) -> tuple[str, ...]:
        """The rows' text labels (:attr:`RowSpec.label`), for messages and reports."""
        return tuple(r.label for r in self.rows)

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
        """Row indices per constraint group (:attr:`RowSpec.key`: ``fov[2]`` for an indexed
        family), in order of first appearance."""
        out: dict[str, list[int]] = {}
        for i, r in enumerate(self.rows):
            out.setdefault(r.key, []).append(i)
        return {k: np.array(v, dtype=int) for k, v in out.items()}

    @functools.cached_property
    def group_specs(self) -> dict[str, RowSpec]:
        """The specification of each group's first row, by group (:attr:`RowSpec.key`): its
        family (:attr:`RowSpec.group`) and instance (:attr:`RowSpec.index`)."""
        out: dict[str, RowSpec] = {}
        for r in self.rows:
            out.setdefault(r.key, r)
        return out

    def groups_of_rows(self, mask: np.ndarray) -> tuple[str, ...]:
        """The groups (:attr:`RowSpec.key`) of the rows selected by the boolean ``mask`` (one
        entry per row), each once, in row order."""
        seen: dict[str, None] = {}
        for i in np.flatnonzero(mask):
            seen.setdefault(self.rows[int(i)].key, None)
        return tuple(seen)

    def select(self, rows: np.ndarray) -> QPData:
        """The same problem with only the rows ``rows`` (indices, in that order)."""
        idx = np.asarray(rows, dtype=int)
        return QPData(
            self.P,
            self.q,
            sp.csc_matrix(self.A[idx]),
            self.l[idx],
            self.u[idx],
            tuple(self.rows[int(i)] for i in idx),
        )

    def objective(self, z: np.ndarray) -> float:
        """``1/2 z'Pz + q'z``."""
        return float(0.5 * z @ (self.P @ z) + self.q @ z)
