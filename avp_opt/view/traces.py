"""The pieces of the interactive viewer's figures (plotly): 3-D traces of a perching manoeuvre
(paths, the pad, ``b3`` arrows, camera frustums) and the 3-D scene's layout.

Every length is in m, every time in s, in the world frame (z up).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import plotly.graph_objects as go

from ..scenario import Camera, Vehicle
from ..sim.camera import PinholeCamera, camera_axis_body
from ..viewpoint import PadPose, fitted_box, view_direction

__all__ = [
    "polyline",
    "segments",
    "arrows",
    "frustum_points",
    "in_cone",
    "pad_traces",
    "scene_layout",
    "limit_line",
    "thrust_limit_lines",
    "body_rate_traces",
]


def polyline(points: np.ndarray) -> tuple[list[Any], list[Any], list[Any]]:
    """x, y, z lists of ``points`` (shape (K, 3); a NaN row is a gap, written ``None``)."""
    p = np.asarray(points, float).reshape(-1, 3)
    cols: list[list[Any]] = [[], [], []]
    for row in p:
        gap = not np.all(np.isfinite(row))
        for k in range(3):
            cols[k].append(None if gap else float(row[k]))
    return cols[0], cols[1], cols[2]


def segments(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Line segments ``starts[i] -> ends[i]`` (m, shape (K, 3)) as one polyline with gaps,
    shape (3 K, 3)."""
    a, b = np.asarray(starts, float).reshape(-1, 3), np.asarray(ends, float).reshape(-1, 3)
    out = np.full((3 * a.shape[0], 3), np.nan)
    out[0::3], out[1::3] = a, b
    return out


def arrows(points: np.ndarray, directions: np.ndarray, length: float) -> np.ndarray:
    """Arrows of ``length`` m from ``points`` along the unit ``directions`` (shape (K, 3)), with
    a small head, as a polyline with gaps."""
    p = np.asarray(points, float).reshape(-1, 3)
    d = np.asarray(directions, float).reshape(-1, 3)
    tip = p + length * d
    # a head: two short strokes back from the tip, in the plane of d and a perpendicular
    side = np.cross(d, np.array([0.0, 0.0, 1.0]))
    flat = np.linalg.norm(side, axis=1) < 1e-6
    side[flat] = np.cross(d[flat], np.array([1.0, 0.0, 0.0]))
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    back = tip - 0.25 * length * d
    heads = [segments(tip, back + 0.12 * length * s) for s in (side, -side)]
    return np.vstack([segments(p, tip), *heads])


def frustum_points(camera: Camera, x: np.ndarray, R: np.ndarray, depth: float) -> np.ndarray:
    """The camera's view pyramid at the body pose ``(x, R)`` (m, body to world) as a polyline
    with gaps, shape (15, 3): the image's rectangle ``depth`` m along the optical axis and the
    four rays from the camera centre ``x + R offset`` to its corners (pinhole model of
    :class:`~avp_opt.sim.camera.PinholeCamera`: the horizontal FoV is ``fov_deg``)."""
    pin = PinholeCamera.from_scenario(camera)
    R_wc, centre = pin.pose_world(x, R)
    w, h = pin.width, pin.height
    pix = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    rays = np.column_stack(
        [(pix[:, 0] - pin.cx) / pin.fx, (pix[:, 1] - pin.cy) / pin.fy, np.ones(4)]
    )
    k = centre + depth * rays @ R_wc.T
    gap = np.full(3, np.nan)
    return np.array(
        [
            k[0],
            k[1],
            k[2],
            k[3],
            k[0],
            centre,
            k[1],
            gap,
            centre,
            k[2],
            gap,
            centre,
            k[3],
            gap,
            k[0],
        ]
    )


def in_cone(camera: Camera, x: np.ndarray, R: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The pad centre ``target`` (m, shape (K, 3) or (3,)) inside the camera's cone at the body
    poses ``x`` (m, (K, 3)), ``R`` ((K, 3, 3)): eq. "fov nonlinear" (conventions.md), shape
    (K,)."""
    x = np.asarray(x, float).reshape(-1, 3)
    R = np.asarray(R, float).reshape(-1, 3, 3)
    e_c = R @ camera_axis_body(math.radians(camera.tilt_deg))
    n_d = np.asarray(target, float) - (x + R @ np.asarray(camera.offset, float))
    front = np.einsum("ij,ij->i", n_d, e_c)
    lateral = np.linalg.norm(n_d - front[:, None] * e_c, axis=1)
    ratio = math.tan(0.5 * math.radians(camera.fov_deg))
    return np.asarray((front > 0.0) & (lateral <= ratio * np.abs(front)))


def pad_traces(
    pad: PadPose, t: float, name: str, colour: str, opacity: float = 0.45, legend: bool = True
) -> tuple[go.Mesh3d, go.Scatter3d]:
    """The pad's square at time ``t`` (s): a filled mesh and its outline with the normal."""
    sq = pad.square(t)
    mesh = go.Mesh3d(
        x=sq[:4, 0],
        y=sq[:4, 1],
        z=sq[:4, 2],
        i=[0, 0],
        j=[1, 2],
        k=[2, 3],
        color=colour,
        opacity=opacity,
        name=name,
        legendgroup=name,
        showlegend=legend,
        hoverinfo="name",
        flatshading=True,
    )
    s = pad.at(t)
    x, y, z = polyline(
        np.vstack([sq, [np.nan] * 3, arrows(s[None], pad.normal[None], 0.5 * pad.size)])
    )
    line = go.Scatter3d(
        x=x,
        y=y,
        z=z,
        mode="lines",
        line={"color": colour, "width": 5},
        name=f"{name}: outline and normal",
        legendgroup=name,
        showlegend=False,
        hoverinfo="skip",
    )
    return mesh, line


def scene_layout(points: np.ndarray, pad: PadPose) -> dict[str, Any]:
    """The 3-D scene: axis ranges of the box fitted to ``points`` (m), ``aspectmode="data"``
    (one scale on every axis, so the manoeuvre is not squashed) and a camera looking at the
    approach plane from its side (:func:`~avp_opt.viewpoint.view_direction`)."""
    lo, hi = fitted_box(points)
    sides = hi - lo
    # plotly's "data" mode scales the box to the sides over their geometric mean: keep the eye
    # outside the box, as far as plotly's default eye is from its unit cube
    ratio = sides / float(np.prod(sides)) ** (1.0 / 3.0)
    eye = (1.1 * float(ratio.max()) + 1.0) * view_direction(pad)
    axis = {"showspikes": False, "backgroundcolor": "rgb(245, 245, 248)"}
    return {
        "xaxis": {**axis, "range": [float(lo[0]), float(hi[0])], "title": {"text": "x (m)"}},
        "yaxis": {**axis, "range": [float(lo[1]), float(hi[1])], "title": {"text": "y (m)"}},
        "zaxis": {**axis, "range": [float(lo[2]), float(hi[2])], "title": {"text": "z (m)"}},
        "aspectmode": "data",
        "camera": {
            "eye": {"x": float(eye[0]), "y": float(eye[1]), "z": float(eye[2])},
            "up": {"x": 0.0, "y": 0.0, "z": 1.0},
            "center": {"x": 0.0, "y": 0.0, "z": 0.0},
        },
    }


def markers(points: list[tuple[np.ndarray, str, str]]) -> list[go.Scatter3d]:
    """One 3-D marker trace per ``(position m, name, colour)`` (the start, the touchdown)."""
    return [
        go.Scatter3d(
            x=[p[0]],
            y=[p[1]],
            z=[p[2]],
            mode="markers",
            name=name,
            marker={"size": 5, "color": colour},
        )
        for p, name, colour in points
    ]


def limit_line(t0: float, t1: float, value: float, name: str, **kw: Any) -> go.Scatter:
    """A dashed horizontal line at ``value`` from ``t0`` to ``t1`` (s): a limit in a time
    panel."""
    return go.Scatter(
        x=[t0, t1],
        y=[value, value],
        mode="lines",
        line={"color": "rgb(214, 39, 40)", "dash": "dash", "width": 1},
        name=name,
        **kw,
    )


def thrust_limit_lines(t0: float, t1: float, vehicle: Vehicle) -> list[go.Scatter]:
    """The vehicle's thrust limits (N) as :func:`limit_line` from ``t0`` to ``t1`` (s)."""
    return [
        limit_line(t0, t1, value, f"{what} {value:g} N")
        for value, what in ((vehicle.thrust_max, "thrust_max"), (vehicle.thrust_min, "thrust_min"))
    ]


def body_rate_traces(
    t: np.ndarray, omega: np.ndarray, limit: float | None
) -> tuple[list[go.Scatter], tuple[float, float]]:
    """The body-rate panel: the components and the norm of ``omega`` (rad/s, shape (K, 3)) in
    deg/s against ``t`` (s), and the limit ``limit`` (rad/s) when one is set; returns the
    traces and the panel's y range (deg/s). A limit beyond twice the peak rate is left off
    scale (listed in the legend, hidden) so that it does not flatten the curves."""
    om = np.degrees(np.asarray(omega, float).reshape(-1, 3))
    norm = np.linalg.norm(om, axis=1)
    traces = [
        go.Scatter(x=t, y=om[:, k], mode="lines", name=f"Omega_{axis}, deg/s")
        for k, axis in enumerate("xyz")
    ]
    traces.append(
        go.Scatter(
            x=t, y=norm, mode="lines", line={"color": "black", "width": 1}, name="|Omega|, deg/s"
        )
    )
    lo = min(float(om.min()), 0.0) if om.size else 0.0
    hi = max(float(norm.max()) if norm.size else 0.0, 1.0)
    if limit is not None:
        lim = float(np.degrees(limit))
        shown = lim <= 2.0 * hi
        hi = max(hi, lim) if shown else hi
        t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
        name = f"body rate limit {lim:.0f} deg/s" + ("" if shown else " (off scale)")
        traces.append(limit_line(t0, t1, lim, name, visible=True if shown else "legendonly"))
    return traces, (1.08 * lo, 1.08 * hi)
