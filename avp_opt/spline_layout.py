"""Where each spline coefficient sits in the planner's variable vector.

The program's variables (the QP's, the coefficient NLP's, the C library's ``coeffs``) are the
Bernstein coefficients of :mod:`avp_opt.spline`, segment by segment, axis by axis (x, y, z,
yaw), basis index fastest:

.. math::  z[((i \\cdot 4) + a)(N + 1) + k]

for segment ``i``, axis ``a`` and basis index ``k = 0..N``. :class:`CoefficientLayout` is the
one place that index is written; everything else asks it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["AXES", "CoefficientLayout"]

AXES = ("x", "y", "z", "yaw")
"""The spline's axes, in the order of the variable vector."""


@dataclass(frozen=True)
class CoefficientLayout:
    """The coefficient layout of ``segments`` segments of degree ``degree``."""

    segments: int
    degree: int

    @property
    def width(self) -> int:
        """Coefficients per segment and axis, ``N + 1``."""
        return self.degree + 1

    @property
    def n(self) -> int:
        """Number of coefficients, ``S * 4 * (N + 1)``."""
        return self.segments * len(AXES) * self.width

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(segments, 4, N + 1)``: the shape of :meth:`blocks` and of a trajectory's
        coefficients."""
        return (self.segments, len(AXES), self.width)

    def start(self, seg: int, axis: int) -> int:
        """Index of coefficient 0 of segment ``seg``, axis ``axis``."""
        return (seg * len(AXES) + axis) * self.width

    def block(self, seg: int, axis: int) -> slice:
        """Slice of the variables holding segment ``seg``, axis ``axis``."""
        s = self.start(seg, axis)
        return slice(s, s + self.width)

    def columns(self, seg: np.ndarray, axis: int) -> np.ndarray:
        """Indices ``(K, N + 1)`` of the blocks of ``(seg[k], axis)``, for many segments."""
        seg = np.asarray(seg, dtype=int)
        return ((seg * len(AXES) + axis) * self.width)[:, None] + np.arange(self.width)

    def blocks(self, z: Any) -> np.ndarray:
        """The first :attr:`n` entries of ``z`` as ``(segments, 4, N + 1)`` (variables after
        the coefficients, e.g. the slacks of an elastic formulation, are ignored)."""
        return np.asarray(z, float)[: self.n].reshape(self.shape)
