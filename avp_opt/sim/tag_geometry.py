"""The pad's tag in the world, without an image: its corners and the rendering limits the
detectors share (no OpenCV here: :mod:`avp_opt.sim.detection`'s analytic mode uses it)."""

from __future__ import annotations

import numpy as np

from ..scenario import PadFrame

__all__ = ["DEFAULT_EXPOSURE_S", "MIN_DEPTH", "tag_corners_world"]

MIN_DEPTH = 0.05
"""Smallest depth of a pad corner for the pad to be rendered, m."""
DEFAULT_EXPOSURE_S = 0.004
"""Default exposure time, s."""


def tag_corners_world(target_position: np.ndarray, pad: PadFrame, side: float) -> np.ndarray:
    """World corners of a square of side ``side`` (m) centred on the pad centre in the pad plane.

    Returns
    -------
    numpy.ndarray
        Shape (4, 3), m, in the bitmap's order top-left, top-right, bottom-right, bottom-left
        as seen upright from the ``+n`` side: ``s + h (l + u)``, ``s + h (-l + u)``,
        ``s - h (l + u)``, ``s + h (l - u)`` with ``h = side / 2``.
    """
    s = np.asarray(target_position, dtype=float).reshape(3)
    h = 0.5 * float(side)
    lat = np.asarray(pad.lateral, dtype=float)
    up = np.asarray(pad.upslope, dtype=float)
    return np.array(
        [s + h * (lat + up), s + h * (-lat + up), s - h * (lat + up), s + h * (lat - up)]
    )
