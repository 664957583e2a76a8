"""Shared pieces of the three visibility studies (paper tables "FoV percent", "FoV ablation" and
"FoV lateral motion"): one planner run per table cell, and the figure of ours beside the paper's.

The quantities are those of :class:`avp_opt.metrics.TrajectoryMetrics`, in percent:

* ``time_pct``: share of the duration with the pad centre inside the exact camera cone of eq.
  "fov nonlinear" (2001 equally spaced times, ends included);
* ``path_pct``: share of the path length (m over m) travelled with the pad centre in view, the
  arc length summed over the same 2000 intervals, each counted when its start is in view.

Both are geometric: the planned trajectory's camera cone and the pad centre, no tag detector and
no closed loop. Everything here is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import AvpError
from ..fov_best import best_visibility
from ..models import evaluate_many, fov_function
from ..planner import plan
from ..scenario import Scenario
from .base import Comparison

__all__ = [
    "Cell",
    "agreement",
    "heatmaps",
    "ours_text",
    "paper_text",
    "plan_cell",
    "start_view",
]


@dataclass(frozen=True)
class Cell:
    """One cell of a table: its inputs as ``(column, value)`` pairs (copied into the row) and the
    scenario to plan. Picklable, so that any executor can run :func:`plan_cell` on it."""

    inputs: tuple[tuple[str, Any], ...]
    scenario: Scenario
    best: tuple[float, ...] = ()
    """Weights for :func:`avp_opt.fov_best.best_visibility` (empty: no search): the row then
    has ``best_time_pct``, the best share of time in view found at the same duration (an
    achievable value, not a bound)."""


def start_view(scenario: Scenario) -> tuple[bool, float]:
    """Whether the pad centre is inside the exact camera cone at the start state (position, yaw
    and acceleration of ``scenario.start``), and its angle off the optical axis there, deg.
    The paper's "-" cases of table "FoV lateral motion" are starts from which the tag cannot be
    identified."""
    st, cam = scenario.start, scenario.camera
    ratio = math.tan(math.radians(cam.fov_deg) / 2.0)
    front, cone = evaluate_many(
        fov_function(),
        np.asarray(st.position, float).reshape(1, 3),
        np.array([math.radians(st.yaw_deg)]),
        np.asarray(st.acceleration, float).reshape(1, 3),
        np.asarray(scenario.target.position, float),
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        ratio,
    )
    f, c = float(front[0]), float(cone[0])
    off_axis = ratio * abs(f) - c  # |n_d - n_proj|, m
    return f > 0.0 and c >= 0.0, math.degrees(math.atan2(off_axis, f))


def plan_cell(cell: Cell) -> dict[str, Any]:
    """Plan one cell and return its table row (the executors' task).

    The row holds the cell's inputs, ``method`` (``planner.fov_method``, or ``"off"``),
    ``start_in_view`` and ``start_off_axis_deg`` (deg, from
    :func:`start_view`), ``status`` (``"ok"`` or the error's class
    name), ``time_pct`` and ``path_pct`` (%), ``duration_s`` (s, after any time extension),
    ``extensions``, ``fov_kept`` (FoV points whose rows are in the final QP, of ``fov_points``),
    ``path_m`` (m) and ``detail`` (the FoV conflict, or the error's message). A planner failure
    becomes a row with NaN shares, never an exception.
    """
    row: dict[str, Any] = dict(cell.inputs)
    sc = cell.scenario
    row["method"] = sc.planner.fov_method if sc.planner.fov else "off"
    row["start_in_view"], row["start_off_axis_deg"] = start_view(sc)
    try:
        result = plan(sc)
    except AvpError as e:
        if cell.best:
            row["best_time_pct"] = math.nan
        row.update(
            status=type(e).__name__,
            time_pct=math.nan,
            path_pct=math.nan,
            duration_s=math.nan,
            extensions=math.nan,
            fov_kept=math.nan,
            fov_points=sc.planner.fov_points if sc.planner.fov else 0,
            path_m=math.nan,
            detail=str(e).splitlines()[0][:300],
        )
        return row
    if cell.best:
        try:
            found = best_visibility(sc, cell.best).share
        except AvpError:
            found = math.nan
        row["best_time_pct"] = 100.0 * found
    m, fov, traj = result.metrics, result.fov, result.trajectory
    pos = traj.evaluate(traj.sample(2001), 0)[:, :3]
    row.update(
        status="ok",
        time_pct=100.0 * m.visibility_time,
        path_pct=100.0 * m.visibility_space,
        duration_s=m.duration_s,
        extensions=result.extensions,
        fov_kept=len(fov.kept),
        fov_points=len(fov.times),
        path_m=float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()),
        detail=fov.conflict or "",
    )
    return row


def ours_text(row: dict[str, Any]) -> str:
    """``"time / path"`` in % as the paper prints it, or the failure status."""
    if row["status"] != "ok":
        return str(row["status"])
    return f"{row['time_pct']:.1f} / {row['path_pct']:.1f}"


def paper_text(pair: tuple[float, float] | None) -> str:
    """The paper's ``"time / path"`` in %, or ``"-"`` where it reports none."""
    return "-" if pair is None else f"{pair[0]:g} / {pair[1]:g}"


def agreement(
    rows: Sequence[dict[str, Any]], paper: Sequence[tuple[float, float] | None]
) -> list[Comparison]:
    """Summary comparisons over the cells where both we (status ok) and the paper have numbers:
    the mean absolute difference of the time and path shares (percentage points) and their
    Spearman rank correlation (does the ordering of the cells agree; NaN below three cells)."""
    from scipy.stats import spearmanr

    both = [
        (r, p) for r, p in zip(rows, paper, strict=True) if p is not None and r["status"] == "ok"
    ]
    out = []
    for k, key in enumerate(("time_pct", "path_pct")):
        ours = np.array([r[key] for r, _ in both])
        theirs = np.array([p[k] for _, p in both])
        name = key.split("_")[0]
        diff = float(np.mean(np.abs(ours - theirs))) if both else math.nan
        ours_minus = float(np.mean(ours - theirs)) if both else math.nan
        rho = math.nan
        if len(both) >= 3 and np.ptp(ours) > 0 and np.ptp(theirs) > 0:
            rho = float(spearmanr(ours, theirs).statistic)
        out += [
            Comparison(
                f"mean |ours - paper|, {name} in view",
                diff,
                None,
                "pp",
                note=f"{len(both)} cells; mean signed difference {ours_minus:+.1f} pp",
            ),
            Comparison(
                f"Spearman rank correlation, {name} in view",
                rho,
                None,
                note="1: the cells rank in the paper's order",
            ),
        ]
    return out


def heatmaps(
    title: str,
    row_labels: Sequence[str],
    col_labels: Sequence[str],
    ours: np.ndarray,
    paper: np.ndarray,
    marks: np.ndarray | None = None,
    mark_note: str = "",
) -> Any:
    """A 2 x 2 figure of heat maps: time (top) and path (bottom) share in %, ours (left) beside
    the paper's (right). ``ours`` and ``paper`` have shape (2, rows, cols), NaN where there is no
    number (shown "-"); ``marks`` (rows, cols) flags our cells annotated with ``*``, explained by
    ``mark_note``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows, cols = len(row_labels), len(col_labels)
    fig, axes = plt.subplots(
        2, 2, figsize=(2.0 + 1.3 * cols * 2, 1.2 + 0.45 * rows * 2), constrained_layout=True
    )
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    images = []
    for i, quantity in enumerate(("time in view", "path in view")):
        for j, (who, data) in enumerate((("ours", ours[i]), ("paper", paper[i]))):
            ax = axes[i, j]
            images.append(ax.imshow(np.ma.masked_invalid(data), cmap=cmap, vmin=0, vmax=100))
            for r in range(rows):
                for c in range(cols):
                    v = data[r, c]
                    text = "-" if not np.isfinite(v) else f"{v:.0f}"
                    if who == "ours" and marks is not None and marks[r, c]:
                        text += "*"
                    dark = not np.isfinite(v) or v > 60
                    ax.text(c, r, text, ha="center", va="center", color="k" if dark else "w")
            ax.set_xticks(range(cols), col_labels)
            ax.set_yticks(range(rows), row_labels)
            ax.set_title(f"{quantity} (%), {who}")
    fig.colorbar(images[0], ax=axes, shrink=0.6, label="% in view")
    fig.suptitle(title + (f"\n* {mark_note}" if mark_note else ""))
    return fig
