"""Experiment ``start-offsets``: the paper's table "FoV lateral motion" (label
``tbl:FoV_lateral motion``).

Temporal and spatial visibility (share of time and of path length with the tag in view, %) when
the start moves off the pad's axis: lateral offsets ``s2`` of 0, +-0.5, +-2, +-4 m and height
offsets ``s3`` of -0.8 and +1 m, at 1.5, 3.5 and 7.5 m from the 90-degree wall along its normal,
every visibility constraint active (FoV rows, ``v_in = 0.3`` m/s, ``v_slope = -2`` m/s).

``s2`` and ``s3`` are the *vehicle's* offsets in pad axes (lateral ``l``, up-slope ``u``; at 90
deg ``u`` is up), so the pad sits at ``lateral = -s2`` and ``height = -s3`` from the start in
:func:`avp_opt.scenario.scenario_from_flags`. The start hovers with yaw 0, facing along the pad
normal, as the pad's touchdown yaw does. The paper prints "-" where the start does not allow
identifying the tag; ``start_in_view`` says whether our start sees it (project camera: 70 deg,
untilted) and ``start_in_view_code_camera`` whether the authors' public code's camera would
(75 deg cone tilted 0.25 rad down, NOTES.md), for comparison only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..scenario import Camera, PlannerSettings, scenario_from_flags
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .visibility import Cell, agreement, heatmaps, ours_text, paper_text, plan_cell, start_view

__all__ = ["CODE_CAMERA", "DISTANCES", "EXPERIMENT", "OFFSETS", "PAPER", "run"]

DISTANCES = (1.5, 3.5, 7.5)
"""Distances from the start to the pad along its normal, m."""
INCLINE_DEG = 90.0
"""Pad inclination, deg."""
OFFSETS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (0.5, 0.0),
    (2.0, 0.0),
    (4.0, 0.0),
    (-0.5, 0.0),
    (-2.0, 0.0),
    (-4.0, 0.0),
    (0.0, -0.8),
    (0.0, 1.0),
)
"""The vehicle's start offsets ``(s2, s3)`` in pad axes, m, in the paper's row order."""
CODE_CAMERA = Camera(fov_deg=75.0, tilt_deg=math.degrees(0.25))
"""The camera of the authors' public code (NOTES.md): a fact for comparison, not our model."""

_DASH = None
PAPER: dict[tuple[float, float], dict[float, tuple[float, float] | None]] = {
    (0.0, 0.0): {1.5: (70, 53), 3.5: (82, 71), 7.5: (87, 88)},
    (0.5, 0.0): {1.5: (70, 54), 3.5: (81, 76), 7.5: (85, 83)},
    (2.0, 0.0): {1.5: (68, 50), 3.5: (82, 75), 7.5: (86, 85)},
    (4.0, 0.0): {1.5: _DASH, 3.5: (85, 75), 7.5: (87, 84)},
    (-0.5, 0.0): {1.5: (70, 54), 3.5: (79, 76), 7.5: (84, 83)},
    (-2.0, 0.0): {1.5: (69, 50), 3.5: (82, 75), 7.5: (87, 84)},
    (-4.0, 0.0): {1.5: _DASH, 3.5: (85, 75), 7.5: (88, 84)},
    (0.0, -0.8): {1.5: _DASH, 3.5: (81, 73), 7.5: (86, 83)},
    (0.0, 1.0): {1.5: _DASH, 3.5: (80, 73), 7.5: (87, 85)},
}
"""Table "FoV lateral motion": ``(s2, s3) -> distance -> (time %, space %)``, ``None`` = "-"."""


BASELINES = ("passes", "look-at")
"""FoV steps planned beside the default (the elastic SCP) on the lateral offsets: the paper's
linearised passes and the look-at yaw baseline."""
BEST_WEIGHTS = (20.0, 200.0, 2000.0)
"""Weights of the best-visibility search (:func:`avp_opt.fov_best.best_visibility`) on the
lateral offsets up to 2 m at 3.5 and 7.5 m; none with ``--quick``."""


def _cells(quick: bool) -> list[Cell]:
    distances = (3.5,) if quick else DISTANCES
    offsets = ((0.0, 0.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 1.0)) if quick else OFFSETS

    def best(d: float, s2: float, s3: float) -> tuple[float, ...]:
        if quick:
            return ()
        return BEST_WEIGHTS if d in (3.5, 7.5) and s3 == 0.0 and abs(s2) <= 2.0 else ()

    def cell(d: float, s2: float, s3: float, method: str | None = None) -> Cell:
        sc = scenario_from_flags(distance=d, incline_deg=INCLINE_DEG, lateral=-s2, height=-s3)
        if method is not None:
            sc = sc.replace(planner=dataclasses.replace(sc.planner, fov_method=method))
        return Cell(
            (("distance_m", d), ("s2_m", s2), ("s3_m", s3)),
            sc,
            best(d, s2, s3) if method is None else (),
        )

    cells = [cell(d, s2, s3) for s2, s3 in offsets for d in distances]
    cells += [
        cell(d, s2, s3, m)
        for m in BASELINES
        for s2, s3 in offsets
        if s3 == 0.0 and abs(s2) <= 2.0
        for d in distances
    ]
    return cells


def _baseline_comparisons(every: list[dict]) -> list[Comparison]:
    """Per distance and lateral offset: every FoV step's time share, the best found, and the
    drop from the aligned start's (issue 17's target: within 5 pp)."""
    out = []
    by = {(r["method"], r["distance_m"], r["s2_m"], r["s3_m"]): r for r in every}
    for (method, d, s2, s3), r in sorted(by.items(), key=lambda kv: (kv[0][1], kv[0][2])):
        if s3 != 0.0 or r["status"] != "ok":
            continue
        aligned = by.get((method, d, 0.0, 0.0))
        drop = r["time_pct"] - aligned["time_pct"] if aligned is not None else math.nan
        out.append(
            Comparison(
                f"{d:g} m, s2 {s2:+g}, FoV step '{method}': time in view",
                r["time_pct"],
                None,
                "%",
                note=f"{drop:+.1f} pp from its aligned start" if s2 else "aligned start",
            )
        )
        if "best_time_pct" in r:
            out.append(
                Comparison(
                    f"{d:g} m, s2 {s2:+g}: best time in view found (achievable, not a bound)",
                    r["best_time_pct"],
                    None,
                    "%",
                    note="SCP at weights up to 2000 from several starts; no certified bound",
                )
            )
    return out


def _note(row: dict, pair: tuple[float, float] | None) -> str:
    seen, angle = row["start_in_view"], row["start_off_axis_deg"]
    if row["status"] != "ok":
        return row["detail"]
    if pair is None and not seen:
        return f"agrees: the tag is {angle:.0f} deg off axis at the start, outside the cone"
    if pair is None:
        return f"paper '-', but our start sees the tag ({angle:.0f} deg off axis)"
    if not seen:
        return f"our start does not see the tag ({angle:.0f} deg off axis); the paper's does"
    return ""


def run(config: RunConfig) -> ExperimentOutput:
    """Plan every start offset at each distance (four offsets at 3.5 m when quick) and compare
    with table "FoV lateral motion"."""
    cells = _cells(config.quick)
    every = config.executor.map(plan_cell, cells, desc="start-offsets")
    for row, cell in zip(every, cells, strict=True):
        pair = PAPER[(row["s2_m"], row["s3_m"])][row["distance_m"]]
        row["start_in_view_code_camera"] = start_view(cell.scenario.replace(camera=CODE_CAMERA))[0]
        row["paper_time_pct"], row["paper_path_pct"] = pair if pair else (math.nan, math.nan)
    default = PlannerSettings().fov_method
    rows = [r for r in every if r["method"] == default]
    cells = [c for c, r in zip(cells, every, strict=True) if r["method"] == default]
    paper = [PAPER[(r["s2_m"], r["s3_m"])][r["distance_m"]] for r in rows]
    comparisons = [
        Comparison(
            f"{r['distance_m']:g} m, s2 {r['s2_m']:+g}, s3 {r['s3_m']:+g}: time / space",
            ours_text(r) if r["start_in_view"] else f"- ({ours_text(r)} planned)",
            paper_text(p),
            "%",
            note=_note(r, p),
        )
        for r, p in zip(rows, paper, strict=True)
    ]
    comparisons += _baseline_comparisons(every)
    comparisons += agreement(
        [r for r in rows if r["start_in_view"]],
        [p for r, p in zip(rows, paper, strict=True) if r["start_in_view"]],
    )
    distances = sorted({r["distance_m"] for r in rows})
    offsets = list(dict.fromkeys((r["s2_m"], r["s3_m"]) for r in rows))
    grid = np.full((2, 2, len(offsets), len(distances)), np.nan)
    marks = np.zeros((len(offsets), len(distances)), dtype=bool)
    for r, p in zip(rows, paper, strict=True):
        i, j = offsets.index((r["s2_m"], r["s3_m"])), distances.index(r["distance_m"])
        grid[0, :, i, j] = r["time_pct"], r["path_pct"]
        grid[1, :, i, j] = p if p else (np.nan, np.nan)
        marks[i, j] = not r["start_in_view"]
    figure = heatmaps(
        'Table "FoV lateral motion": tag in view, 90 deg wall',
        [f"s2 {a:+g}, s3 {b:+g} m" for a, b in offsets],
        [f"{d:g} m" for d in distances],
        grid[0],
        grid[1],
        marks,
        "our start does not see the tag",
    )
    return ExperimentOutput(
        name="start-offsets",
        title='Visibility against the start offset (table "FoV lateral motion")',
        paper_ref='Table "FoV lateral motion" (label tbl:FoV_lateral motion), section "Active '
        'Visual Perching Evaluation"',
        rows=every,
        comparisons=comparisons,
        summary=_summary(rows, paper, cells[0].scenario.camera.fov_deg / 2.0)
        + _baseline_summary(every),
        figure=figure,
        settings={
            "incline_deg": INCLINE_DEG,
            "distances_m": ", ".join(f"{d:g}" for d in distances),
            "v_in_mps": cells[0].scenario.perch.v_in,
            "v_slope_mps": cells[0].scenario.perch.v_slope,
            "start_yaw_deg": cells[0].scenario.start.yaw_deg,
            "camera_fov_deg": cells[0].scenario.camera.fov_deg,
            "camera_tilt_deg": cells[0].scenario.camera.tilt_deg,
            "fov_method": cells[0].scenario.planner.fov_method,
            "baselines": ", ".join(BASELINES),
            "cells": len(cells),
            "quick": config.quick,
        },
    )


def _summary(rows: list[dict], paper: list, half_deg: float) -> str:
    ok = [(r, p) for r, p in zip(rows, paper, strict=True) if r["status"] == "ok"]
    dash_agree = sum(p is None and not r["start_in_view"] for r, p in ok)
    dash_ours_sees = [r for r, p in ok if p is None and r["start_in_view"]]
    paper_sees = [r for r, p in ok if p is not None and not r["start_in_view"]]
    by = {(r["distance_m"], r["s2_m"], r["s3_m"]): r for r, _ in ok}
    mirror = [
        abs(r[k] - by[(d, -s2, s3)][k])
        for (d, s2, s3), r in by.items()
        if s2 > 0 and (d, -s2, s3) in by
        for k in ("time_pct", "path_pct")
    ]
    drops = []
    for (d, s2, s3), r in by.items():
        centre, p_centre = by.get((d, 0.0, 0.0)), PAPER[(0.0, 0.0)][d]
        pair = PAPER[(s2, s3)][d]
        if centre is None or p_centre is None or pair is None or (s2, s3) == (0.0, 0.0):
            continue
        if r["start_in_view"]:
            drops.append((r["time_pct"] - centre["time_pct"], pair[0] - p_centre[0], d, s2, s3))
    text = f"{len(ok)} of {len(rows)} cells planned. "
    if drops:
        worst = min(drops)  # (ours pp, paper pp, distance, s2, s3)
        text += (
            "Among the offset starts that see the tag, the time share moves from the aligned "
            f"start's by {min(o[0] for o in drops):+.0f} to {max(o[0] for o in drops):+.0f} pp "
            f"for us and by {min(o[1] for o in drops):+.0f} to {max(o[1] for o in drops):+.0f} "
            f"pp in the paper (worst ours {worst[0]:+.0f} pp, at {worst[2]:g} m, s2 "
            f"{worst[3]:+g}, s3 {worst[4]:+g}): "
            + (
                "like the paper, offsets hardly matter"
                if worst[0] > -10.0
                else "unlike the paper, which finds offsets of no major impact, our largest "
                "offsets at short range cost visibility: the pad starts far off the optical axis "
                "and the time to turn the camera towards it, within the touchdown yaw and the "
                "thrust limits, is short"
            )
            + ". "
        )
    if mirror:
        text += (
            f"Lateral offsets of opposite sign give mirror results (largest difference "
            f"{max(mirror):.2g} pp), while the paper's flights differ by up to 3 pp. "
        )
    text += (
        f"On the paper's '-' (starts that cannot identify the tag) we agree in {dash_agree} "
        "cells"
        + (
            "; in "
            + ", ".join(
                f"{r['distance_m']:g} m s3 {r['s3_m']:+g}"
                if r["s3_m"]
                else f"{r['distance_m']:g} m s2 {r['s2_m']:+g}"
                for r in dash_ours_sees
            )
            + f" the paper prints '-' but our untilted camera ({half_deg:g} deg half angle) sees "
            "the tag from the start "
            + "(the authors' code camera, 75 deg tilted 0.25 rad down, would see it in "
            + f"{sum(r['start_in_view_code_camera'] for r in dash_ours_sees)} of them)"
            if dash_ours_sees
            else ""
        )
        + (
            "; conversely, from "
            + ", ".join(f"{r['distance_m']:g} m s2 {r['s2_m']:+g}" for r in paper_sees)
            + f" our start does not see the tag (more than {half_deg:g} deg off axis) although "
            "the paper "
            "reports visibility, so the paper's start presumably faced the pad or its camera "
            "saw wider; "
            "we plan these cells anyway and mark them '-'"
            if paper_sees
            else ""
        )
        + ". "
    )
    return text + (
        "Our numbers are one-shot plans against the exact geometric cone, the paper's are "
        "flights counting tag detections with 30 Hz replanning; nothing was tuned towards the "
        "paper's values."
    )


def _baseline_summary(every: list[dict]) -> str:
    parts = []
    methods = list(dict.fromkeys(r["method"] for r in every))
    for m in methods:
        by = {(r["distance_m"], r["s2_m"]): r for r in every if r["method"] == m and not r["s3_m"]}
        drops = [
            r["time_pct"] - by[(d, 0.0)]["time_pct"]
            for (d, s2), r in by.items()
            if s2 and (d, 0.0) in by and r["status"] == "ok"
        ]
        if drops:
            parts.append(
                f"'{m}' {min(drops):+.1f} to {max(drops):+.1f} pp"
                + (" (within 5 pp or above)" if min(drops) >= -5.0 else "")
            )
    if not parts:
        return ""
    return (
        " Lateral offsets up to 2 m against the aligned start, time in view, by FoV step: "
        + "; ".join(parts)
        + "."
    )


EXPERIMENT = Experiment(
    name="start-offsets",
    title='Visibility against the start offset (table "FoV lateral motion")',
    paper_ref='Table "FoV lateral motion" (label tbl:FoV_lateral motion)',
    run=run,
)
