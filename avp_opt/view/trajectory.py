"""The interactive figure of a planned trajectory (an ``avp_opt.trajectory/1`` file).

Left, the 3-D scene: the planned path (green where the pad centre is inside the camera's cone,
eq. "fov nonlinear"), ``b3`` arrows and the camera's view pyramid along it, the pad at the
plan's start (a moving pad's motion and its pose at touchdown too). Right, against the time
from the plan's start: the thrust with the vehicle's limits and the body rate.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..errors import ScenarioError
from ..metrics import flatness_along
from ..scenario import Camera, Scenario, Vehicle
from ..trajectory import Trajectory, scenario_blocks
from ..viewpoint import PadPose, arrow_length
from .traces import (
    arrows,
    body_rate_traces,
    frustum_points,
    in_cone,
    markers,
    pad_traces,
    polyline,
    scene_layout,
    thrust_limit_lines,
)

__all__ = ["trajectory_figure", "PLANNED"]

PLANNED = "planned path"
"""Name of the trace of the planned positions."""

_SAMPLES = 400
_ARROWS = 16
_FRUSTUMS = 6


def _line(points: np.ndarray, name: str, **kw: Any) -> go.Scatter3d:
    x, y, z = polyline(points)
    return go.Scatter3d(x=x, y=y, z=z, mode="lines", name=name, **kw)


def _blocks(traj: Trajectory) -> tuple[dict[str, Any], dict[str, Any]]:
    """The trajectory's ``target`` and ``vehicle`` blocks: its own, or its scenario's."""
    meta = dict(traj.meta)
    if ("target" not in meta or "vehicle" not in meta) and traj.scenario is not None:
        for key, value in scenario_blocks(traj.scenario).items():
            meta.setdefault(key, value)
    missing = [k for k in ("target", "vehicle") if not isinstance(meta.get(k), dict)]
    if missing:
        raise ScenarioError(
            f"the trajectory has no {' or '.join(missing)} block (an avp_opt.trajectory/1 "
            "file has both): load it with load_trajectory, or give it its scenario"
        )
    return meta["target"], meta["vehicle"]


def trajectory_figure(traj: Trajectory, scenario: Scenario | None = None) -> go.Figure:
    """The interactive figure of a planned trajectory (module docstring).

    Parameters
    ----------
    traj : Trajectory
        The plan (:func:`~avp_opt.trajectory.load_trajectory`, or the planner's own).
    scenario : Scenario, optional
        Supplies what a trajectory file does not hold: the camera (default: the
        conventions' 70 deg front camera, untilted), the tag's size, the vehicle's inertia and
        body-rate limit and the attitude window ``perch.t_k``. Default: the trajectory's own
        scenario when it has one. The pad and the thrust limits are the file's (``target``,
        ``vehicle``).

    Returns
    -------
    plotly.graph_objects.Figure
        Lengths in m, times in s from the plan's start, thrust in N, body rates in deg/s.

    Raises
    ------
    ScenarioError
        A trajectory without its ``target`` or ``vehicle`` block, or malformed ones.
    """
    known = scenario if scenario is not None else traj.scenario
    target, block = _blocks(traj)
    size = known.target.size if known is not None else 0.3
    pad = PadPose.from_block(target, t_ref=traj.t0, size=size, source="target")
    camera = known.camera if known is not None else Camera()
    base = known.vehicle if known is not None else Vehicle()
    try:
        vehicle = dataclasses.replace(
            base,
            mass=float(block["mass"]),
            thrust_min=float(block["thrust_min"]),
            thrust_max=float(block["thrust_max"]),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ScenarioError(
            f"the trajectory's vehicle block needs mass (kg), thrust_min and thrust_max (N): {e}"
        ) from e

    t = traj.sample(_SAMPLES)
    pos = np.asarray(traj.evaluate(t)[:, :3])
    R, tau, _, Omega = flatness_along(traj, vehicle, t)[:4]
    seen = in_cone(camera, pos, R, pad.at(t))
    cloud = np.vstack([pos, pad.square(traj.t0), pad.square(traj.t_final)])
    length = arrow_length(cloud)

    fig = make_subplots(
        rows=2,
        cols=2,
        column_widths=[0.62, 0.38],
        horizontal_spacing=0.07,
        vertical_spacing=0.12,
        specs=[[{"type": "scene", "rowspan": 2}, {"type": "xy"}], [None, {"type": "xy"}]],
        subplot_titles=("", "thrust against the limits", "body rate"),
    )
    fig.add_trace(
        go.Scatter3d(
            x=pos[:, 0],
            y=pos[:, 1],
            z=pos[:, 2],
            mode="lines",
            name=PLANNED,
            line={"color": "rgb(120, 120, 120)", "width": 4},
            text=[f"t = {v - traj.t0:.3f} s" for v in t],
            hoverinfo="text+x+y+z",
        ),
        row=1,
        col=1,
    )
    shown = np.where(seen[:, None], pos, np.nan)
    fig.add_trace(
        _line(shown, "pad in the camera's cone", line={"color": "rgb(44, 160, 44)", "width": 8}),
        row=1,
        col=1,
    )
    idx = np.unique(np.linspace(0, t.size - 1, _ARROWS).round().astype(int))
    fig.add_trace(
        _line(
            arrows(pos[idx], R[idx, :, 2], length),
            "b3 (thrust axis)",
            line={"color": "rgb(214, 39, 40)", "width": 3},
        ),
        row=1,
        col=1,
    )
    fr = np.unique(np.linspace(0, t.size - 1, _FRUSTUMS).round().astype(int))
    note = "" if known is not None else ", default camera"
    fig.add_trace(
        _line(
            np.vstack([frustum_points(camera, pos[i], R[i], length) for i in fr]),
            f"camera view (at {len(fr)} instants{note})",
            opacity=0.7,
            line={"color": "rgb(148, 103, 189)", "width": 2},
        ),
        row=1,
        col=1,
    )
    label = "pad" + (" at the start" if pad.moving else "")
    for trace in pad_traces(pad, traj.t0, label, "rgb(31, 119, 180)"):
        fig.add_trace(trace, row=1, col=1)
    if pad.moving:
        fig.add_trace(
            _line(
                pad.at(t),
                "pad centre's motion",
                line={"color": "rgb(31, 119, 180)", "dash": "dot"},
            ),
            row=1,
            col=1,
        )
        for trace in pad_traces(pad, traj.t_final, "pad at touchdown", "rgb(31, 119, 180)", 0.2):
            fig.add_trace(trace, row=1, col=1)
    for trace in markers([(pos[0], "start", "black"), (pos[-1], "touchdown", "rgb(214,39,40)")]):
        fig.add_trace(trace, row=1, col=1)

    tl = t - traj.t0
    fig.add_trace(
        go.Scatter(x=tl, y=tau, mode="lines", line={"color": "black"}, name="thrust, N"),
        row=1,
        col=2,
    )
    for trace in thrust_limit_lines(0.0, traj.duration, vehicle):
        fig.add_trace(trace, row=1, col=2)
    traces, om_range = body_rate_traces(tl, Omega, vehicle.body_rate_max)
    for trace in traces:
        fig.add_trace(trace, row=2, col=2)
    top = 1.08 * max(vehicle.thrust_max, float(tau.max()))
    if known is not None:
        # the attitude window as a filled trace (plotly's add_vrect fails in 5.20 and 6.0 on a
        # figure with 3-D subplots)
        t1 = traj.duration
        t0 = t1 - min(known.perch.t_k, t1)
        fig.add_trace(
            go.Scatter(
                x=[t0, t1, t1, t0, t0],
                y=[0.0, 0.0, top, top, 0.0],
                mode="lines",
                fill="toself",
                fillcolor="rgba(31, 119, 180, 0.12)",
                line={"width": 0},
                hoverinfo="skip",
                name=f"attitude window, last {1e3 * (t1 - t0):.0f} ms",
            ),
            row=1,
            col=2,
        )
    fig.update_yaxes(title_text="thrust (N)", range=[0.0, top], row=1, col=2)
    fig.update_yaxes(title_text="body rate (deg/s)", range=list(om_range), row=2, col=2)
    fig.update_xaxes(title_text="t from the plan's start (s)", row=2, col=2)
    solver = traj.meta.get("solver", {})
    name = solver.get("name", "?") if isinstance(solver, dict) else "?"
    fig.update_layout(
        title={
            "text": f"planned trajectory: {traj.duration:.2f} s, {len(traj.durations)} segments, "
            f"solver {name}; pad centre in view {100 * float(np.mean(seen)):.0f} % of the time",
            "x": 0.01,
        },
        scene=scene_layout(cloud, pad),
        height=800,
        legend={"x": 0.0, "y": -0.08, "yanchor": "top", "orientation": "h", "font": {"size": 10}},
        margin={"l": 10, "r": 10, "t": 60, "b": 120},
    )
    return fig
