"""How to look at a perching manoeuvre: the pad's pose over time, a box fitted to the data and a
viewing direction from the approach and the pad normal.

Shared by the matplotlib figures (:mod:`avp_opt.plotting`, :mod:`avp_opt.avp.plots`) and the
interactive viewer (:mod:`avp_opt.view`); it imports neither matplotlib nor plotly.

The manoeuvre happens in the vertical plane of the approach: the path swoops along the approach
direction ``d`` and ``b3`` turns towards the pad normal ``n = cos(theta) e3 - sin(theta) d``,
both in the plane spanned by ``d`` and ``e3`` whose normal is the pad's lateral axis ``l``
(conventions.md, "Frames"). The default view looks at that plane from the ``-l`` side (the
approach then runs left to right), a little from behind the start and from above.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ScenarioError, finite_number
from .scenario import Scenario

__all__ = [
    "PadPose",
    "fitted_box",
    "arrow_length",
    "view_direction",
    "view_angles",
    "fit_axes_3d",
    "side_coordinates",
    "side_arrows",
    "MIN_EXTENT_M",
]

E3 = np.array([0.0, 0.0, 1.0])

MIN_EXTENT_M = 0.3
"""Smallest side of a fitted box, m (a flat path still gets a box with some depth)."""


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not (math.isfinite(n) and n > 0.0):
        raise ScenarioError(f"{what} must be a finite nonzero vector, got {v.tolist()}")
    return np.asarray(v, float) / n


@dataclass(frozen=True)
class PadPose:
    """The pad's centre and axes (world frame), and its constant velocity.

    Attributes
    ----------
    position : numpy.ndarray
        Pad centre at time ``t_ref``, m, shape (3,).
    normal, upslope, lateral : numpy.ndarray
        Unit pad axes ``n``, ``u``, ``l`` (conventions.md), shape (3,).
    velocity : numpy.ndarray
        Velocity of a moving pad, m/s, shape (3,) (zero: static).
    t_ref : float
        Time at which the centre is ``position``, s.
    size : float
        Side of the drawn square (the tag's black square), m.
    """

    position: np.ndarray
    normal: np.ndarray
    upslope: np.ndarray
    lateral: np.ndarray
    velocity: np.ndarray
    t_ref: float = 0.0
    size: float = 0.3

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> PadPose:
        """The true pad of a scenario (centre at ``t = 0``, the scenario's clock)."""
        pad = scenario.pad
        return cls(
            position=np.asarray(scenario.target.position, float),
            normal=pad.normal.copy(),
            upslope=pad.upslope.copy(),
            lateral=pad.lateral.copy(),
            velocity=np.asarray(scenario.target.velocity, float),
            t_ref=0.0,
            size=float(scenario.target.size),
        )

    @classmethod
    def from_block(
        cls, block: Mapping[str, Any], t_ref: float = 0.0, size: float = 0.3, source: str = ""
    ) -> PadPose:
        """A pad from a ``target`` block (trajectory file) or a ``pad`` block (episode log):
        ``position``, ``normal``, ``upslope``, ``lateral`` and the optional ``velocity``
        (m, unit vectors, m/s); the block's ``size`` (m) wins over ``size``.

        Raises
        ------
        ScenarioError
            A missing key or a value that is not three finite numbers (nonzero for the axes).
        """
        where = f"{source}: " if source else ""

        def vec(key: str, default: Any = None) -> np.ndarray:
            value = block.get(key, default)
            if not isinstance(value, (list, tuple)) or len(value) != 3:
                raise ScenarioError(f"{where}{key} must be a list of three numbers, got {value!r}")
            return np.array([finite_number(x, f"{where}{key}") for x in value])

        if not isinstance(block, Mapping):
            raise ScenarioError(f"{where}the pad block must be a JSON object")
        side = block.get("size", size)
        return cls(
            position=vec("position"),
            normal=_unit(vec("normal"), f"{where}normal"),
            upslope=_unit(vec("upslope"), f"{where}upslope"),
            lateral=_unit(vec("lateral"), f"{where}lateral"),
            velocity=vec("velocity", [0.0, 0.0, 0.0]),
            t_ref=float(t_ref),
            size=finite_number(side, f"{where}size"),
        )

    @property
    def moving(self) -> bool:
        """The pad translates."""
        return bool(np.any(self.velocity != 0.0))

    @property
    def approach(self) -> np.ndarray:
        """Horizontal approach direction ``d = l x e3`` (unit; conventions.md: ``l = e3 x d``)."""
        d = np.cross(self.lateral, E3)
        if np.linalg.norm(d) < 1e-9:  # a lateral axis along e3: fall back on the normal
            d = -self.normal * np.array([1.0, 1.0, 0.0])
        if np.linalg.norm(d) < 1e-9:
            return np.array([1.0, 0.0, 0.0])
        return d / np.linalg.norm(d)

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Pad centre at the time(s) ``t``, s: shape (3,) or ``t.shape + (3,)``, m."""
        tt = np.asarray(t, float)
        return self.position + (tt - self.t_ref)[..., None] * self.velocity

    def square(self, t: float = 0.0, side: float | None = None) -> np.ndarray:
        """The pad's square at time ``t`` (s) as a closed outline, shape (5, 3), m: corners
        ``s + side/2 (a l + b u)``."""
        h = 0.5 * (self.size if side is None else side)
        s = self.at(float(t))
        signs = ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))
        return np.array([s + h * (a * self.lateral + b * self.upslope) for a, b in signs])


def fitted_box(
    points: np.ndarray, min_extent: float = MIN_EXTENT_M
) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box around ``points`` (m, shape (K, 3), NaN rows ignored): 5 % margin,
    each side at least ``min_extent`` m and at least a fifth of the longest side, so that a
    flat path is not drawn as a degenerate sheet. Returns ``(lo, hi)``, m."""
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.size == 0:
        return -np.full(3, 0.5 * min_extent), np.full(3, 0.5 * min_extent)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre, span = 0.5 * (lo + hi), 1.05 * (hi - lo)
    side = np.maximum(span, max(min_extent, 0.2 * float(span.max())))
    return centre - 0.5 * side, centre + 0.5 * side


def arrow_length(points: np.ndarray) -> float:
    """A length for ``b3`` arrows and camera pyramids in a scene holding ``points`` (m): 8 % of
    the longest side of its :func:`fitted_box`, between 0.1 and 0.6 m."""
    lo, hi = fitted_box(points)
    return float(np.clip(0.08 * float(np.max(hi - lo)), 0.1, 0.6))


def view_direction(
    pad: PadPose, elevation_deg: float = 20.0, behind_deg: float = 30.0
) -> np.ndarray:
    """Unit vector from the scene towards the viewer: from the ``-l`` side of the approach
    plane, turned ``behind_deg`` towards the start (``-d``) and raised ``elevation_deg``."""
    b, e = math.radians(behind_deg), math.radians(elevation_deg)
    w = -math.cos(b) * pad.lateral - math.sin(b) * pad.approach
    w = w - (w @ E3) * E3
    w = w / max(float(np.linalg.norm(w)), 1e-12)
    return math.cos(e) * w + math.sin(e) * E3


def view_angles(direction: np.ndarray) -> tuple[float, float]:
    """matplotlib's ``(elev, azim)`` (deg) of a viewer in the unit ``direction``."""
    d = np.asarray(direction, float)
    elev = math.degrees(math.asin(float(np.clip(d[2], -1.0, 1.0))))
    azim = math.degrees(math.atan2(float(d[1]), float(d[0])))
    return elev, azim


def fit_axes_3d(ax: Any, points: np.ndarray, pad: PadPose) -> None:
    """Fit a matplotlib 3-D axes to the manoeuvre: limits of :func:`fitted_box`, a box aspect
    proportional to its sides (equal scale on every axis) and the view of
    :func:`view_direction`; labels in m."""
    lo, hi = fitted_box(points)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(float(v) for v in hi - lo), zoom=1.2)
    elev, azim = view_angles(view_direction(pad))
    ax.view_init(elev=elev, azim=azim)
    for axis, side in zip((ax.xaxis, ax.yaxis, ax.zaxis), hi - lo, strict=True):
        # about one tick per fifth of the longest side: a short side gets few, legible ones
        axis.get_major_locator().set_params(nbins=max(2, round(5 * side / max(hi - lo))))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def side_coordinates(points: np.ndarray, pad: PadPose) -> tuple[np.ndarray, np.ndarray]:
    """Points (m, shape (K, 3)) in the side view of the approach plane: the distance along the
    approach ``d`` from the pad centre (at ``t_ref``) and the height ``z``, m."""
    p = np.asarray(points, float).reshape(-1, 3)
    return (p - pad.position) @ pad.approach, p[:, 2]


def side_arrows(
    ax: Any,
    points: np.ndarray,
    directions: np.ndarray,
    pad: PadPose,
    length: float,
    **style: Any,
) -> Any:
    """Draw arrows (unit ``directions`` at ``points``, m, shape (K, 3)) of ``length`` m in the
    side view on the matplotlib axes ``ax``, to the scale of its axes; ``style`` goes to
    ``quiver`` (colour, label). Returns the quiver."""
    along, z = side_coordinates(points, pad)
    u = np.asarray(directions, float).reshape(-1, 3)
    return ax.quiver(
        along,
        z,
        u @ pad.approach,
        u[:, 2],
        angles="xy",
        scale_units="xy",
        scale=1.0 / length,
        width=0.004,
        **style,
    )
