"""Figures of a planned trajectory (matplotlib, imported only by the CLI and notebooks).

:func:`plot_trajectory` draws the 3-D path with the pad as an inclined square, ``b3`` arrows along
the path and the visible part of the path highlighted (axes fitted to the manoeuvre at one scale,
seen from the side of the approach plane: :func:`~avp_opt.viewpoint.fit_axes_3d`), the same
in the side view of that plane, and the thrust against time with the limits.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .metrics import b3_along, visibility  # noqa: E402
from .models import evaluate_many, thrust_function  # noqa: E402
from .scenario import Scenario  # noqa: E402
from .trajectory import Trajectory  # noqa: E402
from .viewpoint import (  # noqa: E402
    PadPose,
    arrow_length,
    fit_axes_3d,
    side_arrows,
    side_coordinates,
)

__all__ = ["plot_trajectory", "plot_paths"]


def _save(fig: Figure, path: str | Path | None) -> None:
    """Write ``fig`` as a PNG when ``path`` is given (parent folders created)."""
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(p, dpi=110)


def plot_trajectory(
    traj: Trajectory, scenario: Scenario, path: str | Path | None = None, arrows: int = 14
) -> Figure:
    """Draw the path (m) and the thrust (N) of ``traj``; save to ``path`` (PNG) when given."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    t = traj.sample(600)
    pos = traj.evaluate(t, 0)[:, :3]
    (thrust,) = evaluate_many(thrust_function(), traj.evaluate(t, 2)[:, :3], scenario.vehicle.mass)
    vis = visibility(traj, scenario, t)

    fig = plt.figure(figsize=(12, 9))
    grid = fig.add_gridspec(2, 2, height_ratios=(1.6, 1.0))
    ax = fig.add_subplot(grid[0, :], projection="3d")
    ax.plot(*pos.T, color="0.6", lw=1.2, label="path")
    shown = np.where(vis, pos[:, 2], np.nan)
    ax.plot(pos[:, 0], pos[:, 1], shown, color="tab:green", lw=2.5, label="tag in view")
    ta = np.linspace(traj.t0, traj.t_final, arrows)
    pa = traj.evaluate(ta, 0)[:, :3]
    b3 = b3_along(traj, ta)
    side = max(scenario.target.size * 2.0, 0.4)
    pad = PadPose.from_scenario(scenario)
    corners = pad.square(0.0, side)[:4]
    scale = arrow_length(np.vstack([pos, corners]))
    ax.quiver(*pa.T, *(scale * b3).T, color="tab:red", lw=1.0, label="b3")
    ax.add_collection3d(Poly3DCollection([corners], facecolor="tab:blue", alpha=0.35))
    ax.scatter(*pos[0], color="k", s=20, label="start")
    ax.scatter(*scenario.target.position, color="tab:blue", s=25, label="pad centre")
    fit_axes_3d(ax, np.vstack([pos, corners]), pad)
    ax.set_title(f"{scenario.target.inclination_deg:g} deg pad, {traj.duration:.2f} s")
    ax.legend(loc="upper left", fontsize=8)

    # the side view: the plane of the approach d and e3, which holds the pad normal
    ax3 = fig.add_subplot(grid[1, 0])
    along, z = side_coordinates(pos, pad)
    ax3.plot(along, z, color="0.6", lw=1.2, label="path")
    ax3.plot(along, np.where(vis, z, np.nan), color="tab:green", lw=2.5, label="tag in view")
    side_arrows(ax3, pa, b3, pad, scale, color="tab:red", label="b3")
    ax3.plot(*side_coordinates(np.vstack([corners[0], corners[2]]), pad), color="tab:blue", lw=3)
    ax3.set_aspect("equal", adjustable="datalim")
    ax3.set(
        xlabel="along the approach, from the pad centre [m]",
        ylabel="z [m]",
        title="side view (the approach plane)",
    )
    ax3.grid(alpha=0.3)
    ax3.legend(fontsize=8)

    ax2 = fig.add_subplot(grid[1, 1])
    v = scenario.vehicle
    ax2.plot(t - traj.t0, thrust, color="k", label="thrust")
    ax2.axhline(v.thrust_max, color="tab:red", ls="--", label=f"thrust_max {v.thrust_max:g} N")
    ax2.axhline(v.thrust_min, color="tab:orange", ls="--", label=f"thrust_min {v.thrust_min:g} N")
    for b in traj.breaks[1:-1] - traj.t0:
        ax2.axvline(b, color="0.8", lw=0.8)
    ax2.axvspan(
        traj.duration - scenario.perch.t_k,
        traj.duration,
        color="tab:blue",
        alpha=0.12,
        label="attitude window",
    )
    ax2.set(xlabel="t [s]", ylabel="thrust [N]", title="thrust against the limits")
    ax2.set_ylim(0.0, max(v.thrust_max, float(thrust.max())) * 1.1)
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_paths(
    paths: dict[str, Trajectory], scenario: Scenario, path: str | Path | None = None
) -> Figure:
    """Several solutions of one scenario on one 3-D plot (m), with the visible part of each path
    drawn solid and the rest dotted; and their thrust (N) against time. Save as PNG when
    ``path`` is given (``avp-opt compare``)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(12, 5.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    side = max(scenario.target.size * 2.0, 0.4)
    ax.add_collection3d(
        Poly3DCollection(
            [PadPose.from_scenario(scenario).square(0.0, side)[:4]],
            facecolor="tab:blue",
            alpha=0.35,
        )
    )
    lo = np.asarray(scenario.target.position, float) - side
    hi = np.asarray(scenario.target.position, float) + side
    for i, (name, traj) in enumerate(paths.items()):
        colour = f"C{i}"
        t = traj.sample(600)
        pos = traj.evaluate(t, 0)[:, :3]
        vis = visibility(traj, scenario, t)
        ax.plot(*pos.T, color=colour, lw=0.8, ls=":")
        shown = np.where(vis, pos[:, 2], np.nan)
        ax.plot(pos[:, 0], pos[:, 1], shown, color=colour, lw=2.0, label=name)
        (thrust,) = evaluate_many(
            thrust_function(), traj.evaluate(t, 2)[:, :3], scenario.vehicle.mass
        )
        ax2.plot(t - traj.t0, thrust, color=colour, label=f"{name} ({traj.duration:.2f} s)")
        lo = np.minimum(lo, pos.min(axis=0))
        hi = np.maximum(hi, pos.max(axis=0))
    fit_axes_3d(ax, np.vstack([lo, hi]), PadPose.from_scenario(scenario))
    ax.set_title("paths (solid: tag in view)")
    ax.legend(loc="upper left", fontsize=8)
    v = scenario.vehicle
    ax2.axhline(v.thrust_max, color="tab:red", ls="--", lw=0.8)
    ax2.axhline(v.thrust_min, color="tab:orange", ls="--", lw=0.8)
    ax2.set(xlabel="t [s]", ylabel="thrust [N]", title="thrust against the limits")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return fig
