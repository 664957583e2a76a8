"""The interactive figure of a closed-loop episode (an ``avp_opt.episode/1`` file with its log).

Left, the 3-D scene: the flown path (truth), every flown plan (faint), ``b3`` arrows, the camera's
view pyramid at a few instants, the true pad (a moving pad's motion too) and the pad centres the
detector measured. A time slider steps through the plans: at each step the plan switched to
then, the path flown up to then, the vehicle's ``b3`` and camera pyramid, and (a moving pad)
the pad where it was. Right, against time: the detection timeline with the plan switches, the
applied thrust with its limits and the body rate.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..avp.episode_file import EpisodeFile, EpisodeTrace
from ..errors import ScenarioError
from ..scenario import Camera, Scenario, Vehicle
from ..viewpoint import PadPose, arrow_length
from .traces import (
    arrows,
    body_rate_traces,
    frustum_points,
    markers,
    pad_traces,
    polyline,
    scene_layout,
    thrust_limit_lines,
)

__all__ = ["episode_figure"]

FLOWN = "flown path (truth)"
"""Name of the trace of the logged positions."""

_PLAN_SAMPLES = 80
_ARROWS = 16
_FRUSTUMS = 5


def _context(
    log: EpisodeTrace, scenario: Scenario | None, source: str
) -> tuple[PadPose, Camera, Vehicle, str]:
    """The pad, camera and vehicle of the figure: the file's blocks first, then the file's
    scenario, then ``scenario``, then the defaults (the last named in the returned note)."""
    known = log.scenario if log.scenario is not None else scenario
    pad = log.pad
    if pad is None and known is not None:
        pad = PadPose.from_scenario(known)
    if pad is None:
        raise ScenarioError(
            f"{source}: the episode holds no pad pose (no log.pad, no log.scenario): give the "
            "scenario it was flown on (--scenario FILE.toml)"
        )
    note = ""
    camera = log.camera
    if camera is None:
        camera = known.camera if known is not None else Camera()
        note = "" if known is not None else " (default camera)"
    vehicle = known.vehicle if known is not None else Vehicle()
    return pad, camera, vehicle, note


def _pose_at(log: EpisodeTrace, t: float) -> int:
    """Index of the last sample at or before ``t`` (s)."""
    return int(np.clip(np.searchsorted(log.t, t + 1e-9, side="right") - 1, 0, log.t.size - 1))


def _plan_path(log: EpisodeTrace, k: int) -> np.ndarray:
    traj = log.replans[k].trajectory
    return np.asarray(traj.evaluate(traj.sample(_PLAN_SAMPLES))[:, :3])


def _scatter(points: np.ndarray, name: str, mode: str = "lines", **kw: Any) -> go.Scatter3d:
    """A 3-D line through ``points`` (m; NaN rows are gaps)."""
    x, y, z = polyline(points)
    return go.Scatter3d(x=x, y=y, z=z, mode=mode, name=name, **kw)


def _dynamic(
    log: EpisodeTrace,
    k: int,
    plan: np.ndarray,
    pad: PadPose,
    camera: Camera,
    length: float,
    lims: dict[str, tuple[float, float]],
) -> tuple[list[Any], list[Any]]:
    """The traces the slider moves, at plan ``k`` (its path ``plan``, m, from :func:`_plan_path`;
    empty when the log holds no plan): those of the 3-D scene and the time cursors of the three
    time panels."""
    t = log.replans[k].t if log.replans else float(log.t[-1])
    i = _pose_at(log, t)
    x, R = log.position[i], log.R[i]
    flown = log.position[: i + 1]
    traces: list[Any] = [
        go.Scatter3d(
            x=flown[:, 0],
            y=flown[:, 1],
            z=flown[:, 2],
            mode="lines",
            line={"color": "rgb(31, 119, 180)", "width": 9},
            name="flown up to the slider's time",
        ),
        _scatter(
            plan,
            "plan switched to at the slider's time",
            line={"color": "rgb(255, 127, 14)", "width": 6},
        ),
        _scatter(
            frustum_points(camera, x, R, 1.5 * length),
            "camera view at the slider's time",
            line={"color": "rgb(148, 103, 189)", "width": 4},
        ),
        _scatter(
            np.vstack([x[None], arrows(x[None], R[None, :, 2], 1.5 * length)]),
            "vehicle and b3 at the slider's time",
            mode="lines+markers",
            line={"color": "rgb(214, 39, 40)", "width": 7},
            marker={"size": [6] + [0] * 9, "color": "rgb(214, 39, 40)"},
        ),
    ]
    if pad.moving:
        mesh, _ = pad_traces(pad, t, "pad at the slider's time", "rgb(44, 160, 44)", 0.7)
        traces.append(mesh)
    cursors: list[Any] = []
    for row in ("det", "tau", "omega"):
        lo, hi = lims[row]
        cursors.append(
            go.Scatter(
                x=[t, t],
                y=[lo, hi],
                mode="lines",
                line={"color": "rgb(255, 127, 14)"},
                showlegend=False,
                hoverinfo="skip",
                name=f"slider time ({row})",
            )
        )
    return traces, cursors


def _timeline(
    fig: go.Figure, log: EpisodeTrace, vehicle: Vehicle
) -> dict[str, tuple[float, float]]:
    """The time panels (detections, thrust, body rate); returns each panel's y range."""
    ticks = np.array([d.t for d in log.detections])
    seen = np.array([1.0 if d.detected else 0.0 for d in log.detections])
    fig.add_trace(
        go.Scatter(
            x=ticks,
            y=seen,
            mode="lines+markers",
            line={"shape": "hv", "color": "rgb(44,160,44)"},
            marker={"color": np.where(seen > 0, "rgb(44,160,44)", "rgb(214,39,40)"), "size": 6},
            name="tag detected (1) or not (0)",
        ),
        row=1,
        col=2,
    )
    if log.replans:
        fig.add_trace(
            go.Scatter(
                x=[p.t for p in log.replans],
                y=[0.5] * len(log.replans),
                mode="markers",
                marker={"symbol": "line-ns-open", "size": 10, "color": "rgb(255,127,14)"},
                name="plan switches",
            ),
            row=1,
            col=2,
        )
    t_end = float(log.t[-1])
    tau_hi = vehicle.thrust_max
    if log.tau is not None:
        fig.add_trace(
            go.Scatter(
                x=log.t,
                y=log.tau,
                mode="lines",
                line={"color": "black"},
                name="thrust (applied), N",
            ),
            row=2,
            col=2,
        )
        tau_hi = max(tau_hi, float(log.tau.max()))
    for trace in thrust_limit_lines(0.0, t_end, vehicle):
        fig.add_trace(trace, row=2, col=2)
    om_range = (-1.0, 1.0)
    if log.Omega is not None:
        traces, om_range = body_rate_traces(log.t, log.Omega, vehicle.body_rate_max)
        for trace in traces:
            fig.add_trace(trace, row=3, col=2)
    fig.update_yaxes(title_text="detected", range=[-0.1, 1.1], tickvals=[0, 1], row=1, col=2)
    fig.update_yaxes(title_text="thrust (N)", range=[0.0, 1.08 * tau_hi], row=2, col=2)
    fig.update_yaxes(title_text="body rate (deg/s)", range=list(om_range), row=3, col=2)
    fig.update_xaxes(title_text="t (s)", range=[0.0, t_end], row=3, col=2)
    fig.update_xaxes(range=[0.0, t_end], row=1, col=2)
    fig.update_xaxes(range=[0.0, t_end], row=2, col=2)
    return {"det": (-0.1, 1.1), "tau": (0.0, 1.08 * tau_hi), "omega": om_range}


def episode_figure(episode: EpisodeFile, scenario: Scenario | None = None) -> go.Figure:
    """The interactive figure of an episode (module docstring).

    Parameters
    ----------
    episode : EpisodeFile
        An ``avp_opt.episode/1`` document with its log
        (:func:`~avp_opt.avp.episode_file.load_episode`).
    scenario : Scenario, optional
        Supplies the pad, camera and vehicle limits when the file holds none of them (its
        ``log.pad``, ``log.camera`` and ``log.scenario`` win).

    Returns
    -------
    plotly.graph_objects.Figure
        Lengths in m, times in s, thrust in N, body rates in deg/s.

    Raises
    ------
    ScenarioError
        No log, a log without samples, or no pad pose in the file nor in ``scenario``.
    """
    log = episode.log
    if log is None:
        raise ScenarioError(
            f"{episode.source}: the episode has no 'log' to view: write it with `avp-opt "
            "simulate --json FILE` (EpisodeResult.as_dict(log=True))"
        )
    if log.t.size == 0:
        raise ScenarioError(
            f"{episode.source}: the episode's log has no samples (exit status "
            f"{episode.doc.get('exit_status')!r} before the first step): nothing to view"
        )
    pad, camera, vehicle, note = _context(log, scenario, episode.source)
    doc = episode.doc
    t_end = float(log.t[-1])
    contact = log.contact or {}
    end = [np.asarray(contact["position"], float)] if contact.get("position") else []
    plans = [_plan_path(log, k) for k in range(len(log.replans))]
    cloud = np.vstack([log.position, pad.square(0.0), pad.square(t_end), *plans, *end])
    length = arrow_length(cloud)

    fig = make_subplots(
        rows=3,
        cols=2,
        column_widths=[0.62, 0.38],
        horizontal_spacing=0.07,
        vertical_spacing=0.09,
        specs=[
            [{"type": "scene", "rowspan": 3}, {"type": "xy"}],
            [None, {"type": "xy"}],
            [None, {"type": "xy"}],
        ],
        subplot_titles=("", "detections", "thrust", "body rate"),
    )
    pos = log.position
    fig.add_trace(
        go.Scatter3d(
            x=pos[:, 0],
            y=pos[:, 1],
            z=pos[:, 2],
            mode="lines",
            name=FLOWN,
            line={"color": "rgb(31, 119, 180)", "width": 4},
            text=[f"t = {t:.3f} s" for t in log.t],
            hoverinfo="text+x+y+z",
        ),
        row=1,
        col=1,
    )
    if log.position_reference is not None:
        fig.add_trace(
            _scatter(
                log.position_reference,
                "reference",
                visible="legendonly",
                line={"color": "rgb(255, 127, 14)", "width": 2, "dash": "dash"},
            ),
            row=1,
            col=1,
        )
    if plans:
        gap = np.full((1, 3), np.nan)
        every = np.vstack([np.vstack([p, gap]) for p in plans])
        fig.add_trace(
            _scatter(
                every,
                f"flown plans ({len(plans)})",
                opacity=0.5,
                line={"color": "rgb(170, 170, 170)", "width": 2},
            ),
            row=1,
            col=1,
        )
    idx = np.unique(np.linspace(0, log.t.size - 1, _ARROWS).round().astype(int))
    fig.add_trace(
        _scatter(
            arrows(pos[idx], log.R[idx, :, 2], length),
            "b3 (thrust axis)",
            line={"color": "rgb(214, 39, 40)", "width": 3},
        ),
        row=1,
        col=1,
    )
    fr = np.unique(np.linspace(0, log.t.size - 1, _FRUSTUMS).round().astype(int))
    pyramids = np.vstack([frustum_points(camera, pos[i], log.R[i], length) for i in fr])
    fig.add_trace(
        _scatter(
            pyramids,
            f"camera view (at {len(fr)} instants){note}",
            opacity=0.6,
            line={"color": "rgb(148, 103, 189)", "width": 2},
        ),
        row=1,
        col=1,
    )
    for trace in pad_traces(
        pad, 0.0, "pad (true)" + (", at t = 0" if pad.moving else ""), "rgb(44, 160, 44)"
    ):
        fig.add_trace(trace, row=1, col=1)
    if pad.moving:
        centres = pad.at(np.linspace(0.0, t_end, 50))
        fig.add_trace(
            _scatter(
                centres, "pad centre's motion", line={"color": "rgb(44,160,44)", "dash": "dot"}
            ),
            row=1,
            col=1,
        )
        for trace in pad_traces(pad, t_end, f"pad at t = {t_end:.2f} s", "rgb(44,160,44)", 0.2):
            fig.add_trace(trace, row=1, col=1)
    measured = [d for d in log.detections if d.pad_position is not None]
    if measured:
        mp = np.array([d.pad_position for d in measured])
        fig.add_trace(
            go.Scatter3d(
                x=mp[:, 0],
                y=mp[:, 1],
                z=mp[:, 2],
                mode="markers",
                name="detected pad centre",
                marker={"size": 3, "color": "rgb(23, 190, 207)"},
                text=[f"detection at t = {d.t:.3f} s" for d in measured],
                hoverinfo="text",
            ),
            row=1,
            col=1,
        )
    marks = [(pos[0], "start", "black")]
    if end:
        marks.append((end[0], f"contact at t = {contact.get('t', 0.0):.3f} s", "rgb(214, 39, 40)"))
    for trace in markers(marks):
        fig.add_trace(trace, row=1, col=1)
    lims = _timeline(fig, log, vehicle)

    # the slider's traces: their initial state is the first plan's
    first = len(fig.data)
    first_plan = plans[0] if plans else np.zeros((0, 3))
    scene, cursors = _dynamic(log, 0, first_plan, pad, camera, length, lims)
    for trace in scene:
        fig.add_trace(trace, row=1, col=1)
    for row, trace in enumerate(cursors, start=1):
        fig.add_trace(trace, row=row, col=2)
    moving = list(range(first, len(fig.data)))
    steps = []
    frames = []
    for k, plan in enumerate(log.replans):
        name = f"plan {k}"
        scene, cursors = _dynamic(log, k, plans[k], pad, camera, length, lims)
        frames.append(go.Frame(name=name, data=scene + cursors, traces=moving))
        steps.append(
            {
                "method": "animate",
                "label": f"{plan.t:.3f}",
                "args": [
                    [name],
                    {
                        "mode": "immediate",
                        "frame": {"duration": 0, "redraw": True},
                        "transition": {"duration": 0},
                    },
                ],
            }
        )
    fig.frames = frames
    ie = doc.get("interception_error") or {}
    err = ", ".join(f"{k} {100 * v:+.1f} cm" for k, v in ie.items() if isinstance(v, (int, float)))
    title = (
        f"{doc.get('mode', '?')} episode, {doc.get('detection', '?')} detection, seed "
        f"{doc.get('seed', '?')}: {doc.get('exit_status')}, success {doc.get('success')}"
        + (
            f"<br><sub>interception error {err}; {len(log.replans)} flown plans</sub>"
            if err
            else ""
        )
    )
    fig.update_layout(
        title={"text": title, "x": 0.01},
        scene=scene_layout(cloud, pad),
        # below the plots: the play buttons and the slider under the scene, then the legend
        height=1000,
        legend={
            "x": 0.0,
            "y": -0.2,
            "yanchor": "top",
            "orientation": "h",
            "font": {"size": 10},
        },
        margin={"l": 10, "r": 10, "t": 70, "b": 300},
        sliders=[
            {
                "active": 0,
                "steps": steps,
                "x": 0.1,
                "len": 0.5,
                "y": 0.0,
                "yanchor": "top",
                "currentvalue": {"prefix": "plan switched to at t = ", "suffix": " s"},
                "pad": {"t": 30},
            }
        ]
        if steps
        else [],
        updatemenus=[
            {
                "type": "buttons",
                "showactive": False,
                "direction": "left",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "left",
                "yanchor": "top",
                "pad": {"t": 60},
                "buttons": [
                    {
                        "label": "play",
                        "method": "animate",
                        "args": [
                            None,
                            {
                                "frame": {"duration": 120, "redraw": True},
                                "fromcurrent": True,
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                    {
                        "label": "pause",
                        "method": "animate",
                        "args": [[None], {"mode": "immediate", "frame": {"duration": 0}}],
                    },
                ],
            }
        ]
        if steps
        else [],
    )
    return fig
