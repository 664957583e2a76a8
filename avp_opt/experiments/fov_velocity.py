"""Experiment ``fov-velocity``: the paper's table "FoV percent" (label ``FoV_percent``).

Share of time and share of path length with the tag in view (%) against the impact velocity, on
the 90-degree wall, every trajectory given the same duration (the paper: "we set the same time
for each of the trajectories"), FoV constraint on with ``n_p = 8`` points. The paper names the
two components ``v_S1`` (normal to the pad) and ``v_S3`` (along it) in that section; here they
are ``v_in = v_S1`` (m/s into the pad) and ``v_slope = v_S3`` (m/s along the up-slope axis,
negative = sliding down), "Null" being free (conventions.md).

The paper does not state the distance of this table; we use its main case, 3.5 m, and the
project's duration for it, :func:`avp_opt.planner.initial_duration` = 1.80 s.
"""

from __future__ import annotations

import numpy as np

from ..planner import initial_duration
from ..scenario import Perch, PlannerSettings, scenario_from_flags
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .visibility import Cell, agreement, heatmaps, ours_text, paper_text, plan_cell

__all__ = ["EXPERIMENT", "PAPER", "V_IN", "V_SLOPE", "DISTANCE", "run"]

DISTANCE = 3.5
"""Horizontal distance from the start to the pad, m."""
INCLINE_DEG = 90.0
"""Pad inclination, deg (the wall)."""
V_IN = (0.0, 1.0, 2.0)
"""Speeds into the pad, m/s (the paper's columns ``v_S1``)."""
V_SLOPE: tuple[float | None, ...] = (None, -3.0, -2.0, -1.0, 0.0, 1.0)
"""Up-slope velocities at touchdown, m/s, ``None`` = free (the paper's rows ``v_S3``)."""

PAPER: dict[tuple[float, float | None], tuple[float, float]] = {
    (0.0, None): (65.5, 70.3),
    (1.0, None): (78.1, 63.9),
    (2.0, None): (85.1, 65.1),
    (0.0, -3.0): (68.9, 72.5),
    (1.0, -3.0): (79.8, 62.5),
    (2.0, -3.0): (85.6, 65.8),
    (0.0, -2.0): (77.5, 83.7),
    (1.0, -2.0): (85.1, 75.1),
    (2.0, -2.0): (53.4, 60.7),
    (0.0, -1.0): (29.8, 33.4),
    (1.0, -1.0): (41.3, 48.3),
    (2.0, -1.0): (43.6, 45.0),
    (0.0, 0.0): (22.4, 10.4),
    (1.0, 0.0): (33.9, 27.9),
    (2.0, 0.0): (38.5, 34.2),
    (0.0, 1.0): (17.8, 8.04),
    (1.0, 1.0): (27.0, 20.4),
    (2.0, 1.0): (25.1, 29.7),
}
"""Table "FoV percent": ``(v_in, v_slope) -> (time %, path %)``."""


def _label(v_slope: float | None) -> str:
    return "free" if v_slope is None else f"{v_slope:g}"


def _cells(quick: bool) -> list[Cell]:
    v_in = (0.0, 2.0) if quick else V_IN
    v_slope = (None, -2.0) if quick else V_SLOPE
    duration = initial_duration(scenario_from_flags(distance=DISTANCE, incline_deg=INCLINE_DEG))
    return [
        Cell(
            (("v_slope_mps", _label(vs)), ("v_in_mps", vi)),
            scenario_from_flags(
                distance=DISTANCE,
                incline_deg=INCLINE_DEG,
                perch=Perch(v_in=vi, v_slope=vs),
                planner=PlannerSettings(duration=duration),
            ),
        )
        for vs in v_slope
        for vi in v_in
    ]


def run(config: RunConfig) -> ExperimentOutput:
    """Plan every ``(v_in, v_slope)`` cell (the sub-grid ``v_in`` in {0, 2} x ``v_slope`` in
    {free, -2} when quick) and compare with table "FoV percent"."""
    cells = _cells(config.quick)
    rows = config.executor.map(plan_cell, cells, desc="fov-velocity")
    keys = [(float(dict(c.inputs)["v_in_mps"]), c.scenario.perch.v_slope) for c in cells]
    paper = [PAPER[k] for k in keys]
    for row, (t, p) in zip(rows, paper, strict=True):
        row["paper_time_pct"], row["paper_path_pct"] = t, p
    comparisons = [
        Comparison(
            f"v_in {vi:g}, v_slope {_label(vs)}: time / path in view",
            ours_text(row),
            paper_text(pair),
            "%",
            note="" if row["status"] == "ok" else row["detail"],
        )
        for (vi, vs), row, pair in zip(keys, rows, paper, strict=True)
    ]
    comparisons += agreement(rows, paper)
    ok = [(k, r) for k, r in zip(keys, rows, strict=True) if r["status"] == "ok"]
    best_paper = max(keys, key=lambda k: PAPER[k][0] + PAPER[k][1])
    if ok:
        best = max(ok, key=lambda kr: kr[1]["time_pct"] + kr[1]["path_pct"])[0]
        comparisons.append(
            Comparison(
                "best cell by time + path",
                f"v_in {best[0]:g}, v_slope {_label(best[1])}",
                f"v_in {best_paper[0]:g}, v_slope {_label(best_paper[1])}",
                note="within the cells run",
            )
        )
    v_in = sorted({k[0] for k in keys})
    v_slope = list(dict.fromkeys(k[1] for k in keys))
    grid = np.full((2, 2, len(v_slope), len(v_in)), np.nan)
    for (vi, vs), row, pair in zip(keys, rows, paper, strict=True):
        r, c = v_slope.index(vs), v_in.index(vi)
        grid[0, :, r, c] = row["time_pct"], row["path_pct"]
        grid[1, :, r, c] = pair
    figure = heatmaps(
        f'Table "FoV percent": tag in view, {INCLINE_DEG:g} deg wall at {DISTANCE:g} m',
        [f"v_slope {_label(v)}" for v in v_slope],
        [f"v_in {v:g}" for v in v_in],
        grid[0],
        grid[1],
    )
    durations = sorted({round(float(r["duration_s"]), 3) for r in rows if r["status"] == "ok"})
    return ExperimentOutput(
        name="fov-velocity",
        title='Tag in view against the impact velocity (table "FoV percent")',
        paper_ref='Table "FoV percent" (label FoV_percent), section "Perching Physical and '
        'Perception Constraints"',
        rows=rows,
        comparisons=comparisons,
        summary=_summary(keys, rows, paper, durations),
        figure=figure,
        settings={
            "distance_m": DISTANCE,
            "incline_deg": INCLINE_DEG,
            "duration_s": cells[0].scenario.planner.duration,
            "fov_points": cells[0].scenario.planner.fov_points,
            "fov_policy": cells[0].scenario.planner.fov_policy,
            "camera_fov_deg": cells[0].scenario.camera.fov_deg,
            "camera_tilt_deg": cells[0].scenario.camera.tilt_deg,
            "cells": len(cells),
            "quick": config.quick,
        },
    )


def _row_means(
    keys: list[tuple[float, float | None]], values: list[float]
) -> dict[float | None, float]:
    """Mean over ``v_in`` of ``values`` for each ``v_slope`` (% of time)."""
    out: dict[float | None, list[float]] = {}
    for (_, vs), v in zip(keys, values, strict=True):
        out.setdefault(vs, []).append(v)
    return {vs: float(np.mean(v)) for vs, v in out.items()}


def _summary(
    keys: list[tuple[float, float | None]],
    rows: list[dict],
    paper: list[tuple[float, float]],
    durations: list[float],
) -> str:
    ok = [i for i, r in enumerate(rows) if r["status"] == "ok"]
    k_ok = [keys[i] for i in ok]
    ours = _row_means(k_ok, [rows[i]["time_pct"] for i in ok])
    theirs = _row_means(k_ok, [paper[i][0] for i in ok])
    worst_o, worst_p = min(ours, key=ours.__getitem__), min(theirs, key=theirs.__getitem__)
    text = (
        f"{len(ok)} of {len(rows)} cells planned, all with the same duration "
        f"({', '.join(f'{d:g}' for d in durations)} s). "
        f"Averaged over v_in, the time share is lowest at v_slope {_label(worst_o)} for us "
        f"({ours[worst_o]:.0f} %) and at v_slope {_label(worst_p)} in the paper "
        f"({theirs[worst_p]:.0f} %); by v_slope, ours against the paper's: "
        + ", ".join(f"{_label(v)}: {ours[v]:.0f} vs {theirs[v]:.0f} %" for v in ours)
        + ". "
    )
    if -2.0 in ours and -1.0 in ours:
        text += (
            "The paper's sharp loss of the tag between v_slope -2 and -1 "
            f"({theirs[-2.0]:.0f} to {theirs[-1.0]:.0f} % of the time) is "
            + (
                "also ours. "
                if ours[-1.0] < ours[-2.0] - 15.0
                else f"not in ours ({ours[-2.0]:.0f} to {ours[-1.0]:.0f} %): our loss comes only "
                "at v_slope >= 0. "
            )
        )
    if -2.0 in ours and 1.0 in ours:
        same = (ours[1.0] < ours[-2.0]) == (theirs[1.0] < theirs[-2.0])
        text += (
            ("Like the paper" if same else "Unlike the paper")
            + ", climbing onto the pad at touchdown (v_slope +1) keeps the tag in view "
            + ("less" if ours[1.0] < ours[-2.0] else "more")
            + " than sliding down it (v_slope -2). "
        )
    dt = np.mean([abs(rows[i]["time_pct"] - paper[i][0]) for i in ok])
    dp = np.mean([abs(rows[i]["path_pct"] - paper[i][1]) for i in ok])
    return text + (
        f"Cell by cell we differ from the paper by {dt:.0f} percentage points of time and "
        f"{dp:.0f} of path on average. Reasons we can name: ours are planned one-shot "
        "trajectories measured against the exact geometric cone (70 deg full field of view, "
        "untilted camera, the pad centre as the point seen, yaw fixed to face the pad), "
        "whereas the paper does not say whether its shares are of planned paths or of "
        "flights counting tag detections (its ablation tables are flights with 30 Hz "
        "replanning); it states neither the distance of this table nor the common duration "
        "(we use 3.5 m and 1.80 s); and our FoV step is one pass of the project's "
        "'progressive' policy, since the paper's strict rows cannot change a first plan "
        "linearised around the FoV-free optimum (avp_opt.formulations.fov). Nothing was "
        "tuned towards the paper's values."
    )


EXPERIMENT = Experiment(
    name="fov-velocity",
    title='Tag in view against the impact velocity (table "FoV percent")',
    paper_ref='Table "FoV percent" (label FoV_percent)',
    run=run,
)
