"""Plots of a closed-loop episode (matplotlib, Agg backend; nothing is shown on screen)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..scenario import Scenario
from ..viewpoint import PadPose, arrow_length, fit_axes_3d, side_arrows, side_coordinates
from .result import EpisodeResult

__all__ = ["plot_episode"]


def _figure(figsize: tuple[float, float]) -> tuple[Any, Any]:
    """pyplot (Agg backend unless one is already chosen) and a new figure of ``figsize`` in."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt, plt.figure(figsize=figsize)


def _path_3d(result: EpisodeResult, scenario: Scenario, out: Path) -> Path:
    """The flown path, the reference, the replans, ``b3`` arrows and the pad (a square of the
    success radius): in 3-D, fitted to the manoeuvre and seen from the side of the approach
    plane, and in that side view (along the approach against the height)."""
    lg = result.log
    pad = PadPose.from_scenario(scenario)
    t_end = float(lg.t[-1])
    plt, fig = _figure(figsize=(10, 8))
    grid = fig.add_gridspec(2, 1, height_ratios=(1.8, 1.0))
    ax = fig.add_subplot(grid[0], projection="3d")
    side = fig.add_subplot(grid[1])
    x, xr = np.asarray(lg.x), np.asarray(lg.x_ref)
    replans = [traj.evaluate(traj.sample(60))[:, :3] for traj in lg.trajectories[1:]]
    squares = [pad.square(0.0, 2.0 * result.criteria.radius)]
    if pad.moving:
        squares.append(pad.square(t_end, 2.0 * result.criteria.radius))
    length = arrow_length(np.vstack([x, *squares]))
    every = max(1, len(x) // 14)
    R = np.asarray(lg.R)
    b3 = R[::every, :, 2]
    ax.plot(*x.T, color="C0", label="flown (truth)")
    ax.plot(*xr.T, color="C1", ls="--", lw=1, label="reference")
    for i, p in enumerate(replans):
        ax.plot(*p.T, color="0.6", lw=0.5, label="replans" if i == 0 else None)
    ax.quiver(*x[::every].T, *b3.T, length=length, color="C3", lw=0.8, label="b3")
    for k, sq in enumerate(squares):
        ax.plot(*sq.T, color="k", lw=1.5, alpha=1.0 if k == 0 else 0.4, label=None if k else "pad")
    ax.quiver(*pad.position, *pad.normal, length=length, color="k", lw=1)
    fit_axes_3d(ax, np.vstack([x, *squares]), pad)
    ax.set_title(f"{result.mode}: {result.exit_status.value}, success {result.success}")
    ax.legend(loc="upper left", fontsize=8)

    # the side view: the plane of the approach d and e3, which holds the pad normal
    side.plot(*side_coordinates(x, pad), color="C0", label="flown (truth)")
    side.plot(*side_coordinates(xr, pad), color="C1", ls="--", lw=1, label="reference")
    for p in replans:
        side.plot(*side_coordinates(p, pad), color="0.6", lw=0.5)
    side_arrows(side, x[::every], b3, pad, length, color="C3", label="b3")
    for k, sq in enumerate(squares):
        side.plot(*side_coordinates(sq, pad), color="k", lw=2.5, alpha=1.0 if k == 0 else 0.4)
    side_arrows(side, pad.position, pad.normal, pad, length, color="k")
    side.set_aspect("equal", adjustable="datalim")
    side.set_xlabel("along the approach, from the pad centre (m)")
    side.set_ylabel("z (m)")
    side.set_title("side view (the approach plane)")
    side.grid(alpha=0.3)
    side.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = out / "path3d.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _inputs(result: EpisodeResult, scenario: Scenario, out: Path) -> Path:
    lg = result.log
    v = scenario.vehicle
    t = np.asarray(lg.t)
    plt, fig = _figure(figsize=(8, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, lg.tau, color="C0", label="thrust (applied)")
    ax1.axhline(v.thrust_max, color="r", ls="--", lw=1, label="limits")
    ax1.axhline(v.thrust_min, color="r", ls="--", lw=1)
    ax1.set_ylabel("thrust (N)")
    M = np.asarray(lg.M)
    for i, name in enumerate("xyz"):
        ax2.plot(t, M[:, i], label=f"M_{name}")
    ax2.plot(t, np.linalg.norm(M, axis=1), color="k", lw=0.8, label="|M|")
    if v.moment_max is not None:
        ax2.axhline(v.moment_max, color="r", ls="--", lw=1, label="|M| limit")
    if v.yaw_moment_max is not None:
        ax2.axhline(v.yaw_moment_max, color="C2", ls=":", lw=1, label="|M_z| limit")
        ax2.axhline(-v.yaw_moment_max, color="C2", ls=":", lw=1)
    ax2.set_ylabel("moment (N m)")
    ax2.set_xlabel("time (s)")
    for ax in (ax1, ax2):
        for ts in lg.switch_times:
            ax.axvline(ts, color="0.85", lw=0.5, zorder=0)
        ax.legend(fontsize=8, loc="upper left")
    ax1.set_title("inputs (grey lines: plan switches)")
    path = out / "inputs.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _body_rate(result: EpisodeResult, scenario: Scenario, out: Path) -> Path:
    lg = result.log
    t = np.asarray(lg.t)
    Om = np.degrees(np.asarray(lg.Omega))
    plt, fig = _figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    for i, name in enumerate("xyz"):
        ax.plot(t, Om[:, i], label=f"Omega_{name}")
    lim = scenario.vehicle.body_rate_max
    if lim is not None:
        ax.axhline(np.degrees(lim), color="r", ls="--", lw=1, label="limit")
        ax.axhline(-np.degrees(lim), color="r", ls="--", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("body rate (deg/s)")
    ax.legend(fontsize=8)
    path = out / "body_rate.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _visibility(result: EpisodeResult, out: Path) -> Path:
    lg = result.log
    plt, fig = _figure(figsize=(8, 2.6))
    ax = fig.add_subplot()
    ticks = [d[0] for d in lg.detections]
    seen = [d[1] for d in lg.detections]
    ax.step(ticks, seen, where="post", color="C2")
    ax.fill_between(ticks, seen, step="post", color="C2", alpha=0.3, label="tag detected")
    for p in result.plans[1:]:
        ax.axvline(p.t_ex, color="C1" if p.ok else "r", lw=0.5, alpha=0.6)
    ax.set_yticks([0, 1], ["no", "yes"])
    ax.set_xlabel("time (s)")
    vis = result.visibility
    ax.set_title(
        f"visibility: {100 * vis['time']:.0f} % of time, {100 * vis['space']:.0f} % of path "
        "(orange: replans, red: failed)"
    )
    path = out / "visibility.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _frames(result: EpisodeResult, out: Path) -> Path | None:
    frames = result.frames
    if not frames:
        return None
    plt, fig = _figure(figsize=(2.6 * len(frames), 2.4))
    axes = np.atleast_1d(fig.subplots(1, len(frames)))
    for ax, (t, img, corners) in zip(axes, frames, strict=True):
        ax.imshow(img, cmap="gray", vmin=0, vmax=255)
        if corners is not None:
            c = np.vstack([corners, corners[:1]])
            ax.plot(c[:, 0], c[:, 1], color="lime", lw=1.5)
        ax.set_title(f"t = {t:.2f} s" + ("" if corners is not None else " (lost)"), fontsize=8)
        ax.set_axis_off()
    path = out / "frames.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_episode(result: EpisodeResult, scenario: Scenario, folder: str | Path) -> list[Path]:
    """Write the episode's plots into ``folder`` (created): ``path3d.png`` (path, pad, ``b3``
    arrows, replans), ``inputs.png`` (thrust and moments against their limits), ``body_rate.png``,
    ``visibility.png`` (detection timeline) and, with rendered detection, ``frames.png`` (camera
    frames with the detected tag outlined). Returns the written paths."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    if not result.log.t:
        return []
    paths = [
        _path_3d(result, scenario, out),
        _inputs(result, scenario, out),
        _body_rate(result, scenario, out),
        _visibility(result, out),
    ]
    frames = _frames(result, out)
    if frames is not None:
        paths.append(frames)
    return paths
