"""Experiment ``fov-ablation``: the paper's table "FoV ablation" (label ``tbl:FoV_abalation``).

Temporal and spatial FoV percentage (share of time and of path length with the tag in view, %)
with the FoV constraint (eq. "FoV linear", ``n_p = 8``) on or off, and the impact velocity fixed
(the paper's setup values, ``v_in = 0.3`` m/s into the pad and ``v_slope = -2`` m/s along it) or
left free, on the 90-degree wall at 1.5, 3.5 and 7.5 m along the pad normal, the start aligned
with the pad. Each plan has the project's duration for its distance
(:func:`avp_opt.planner.initial_duration`: 1.18, 1.80, 2.64 s).
"""

from __future__ import annotations

import numpy as np

from ..scenario import Perch, PlannerSettings, scenario_from_flags
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .visibility import Cell, agreement, heatmaps, ours_text, paper_text, plan_cell

__all__ = ["CASES", "DISTANCES", "EXPERIMENT", "PAPER", "run"]

DISTANCES = (1.5, 3.5, 7.5)
"""Distances from the start to the pad along its normal, m."""
INCLINE_DEG = 90.0
"""Pad inclination, deg."""
CASES = ((False, False), (True, False), (False, True), (True, True))
"""``(FoV constraint on, impact velocity fixed)`` in the paper's row order."""
FIXED = Perch()
"""The fixed impact velocity: the paper's setup, 0.3 m/s into the pad, -2 m/s along it."""
FREE = Perch(v_in=None, v_slope=None)
"""Both impact-velocity components free."""

PAPER: dict[tuple[bool, bool], dict[float, tuple[float, float]]] = {
    (False, False): {1.5: (65, 44), 3.5: (71, 52), 7.5: (80, 74)},
    (True, False): {1.5: (72, 45), 3.5: (82, 53), 7.5: (89, 74)},
    (False, True): {1.5: (68, 47), 3.5: (80, 76), 7.5: (86, 83)},
    (True, True): {1.5: (70, 53), 3.5: (82, 76), 7.5: (87, 88)},
}
"""Table "FoV ablation": ``(fov, fixed) -> distance -> (time %, space %)``."""


def _case(fov: bool, fixed: bool) -> str:
    return f"FoV {'on' if fov else 'off'}, v {'fixed' if fixed else 'free'}"


BASELINES = ("passes", "look-at")
"""FoV steps planned beside the default (the elastic SCP) with the paper's fixed impact
velocity: the paper's linearised passes and the look-at yaw baseline."""
BEST_WEIGHTS = (20.0, 200.0, 2000.0)
"""Weights of the best-visibility search (:func:`avp_opt.fov_best.best_visibility`) on the
FoV-on, fixed-velocity cells; ``--quick`` uses the middle one alone."""


def _cells(quick: bool) -> list[Cell]:
    distances = (3.5,) if quick else DISTANCES
    best = BEST_WEIGHTS[1:2] if quick else BEST_WEIGHTS
    cells = [
        Cell(
            (("distance_m", d), ("fov", fov), ("velocity", "fixed" if fixed else "free")),
            scenario_from_flags(
                distance=d,
                incline_deg=INCLINE_DEG,
                perch=FIXED if fixed else FREE,
                planner=PlannerSettings(fov=fov),
            ),
            best if fov and fixed else (),
        )
        for fov, fixed in CASES
        for d in distances
    ]
    cells += [
        Cell(
            (("distance_m", d), ("fov", True), ("velocity", "fixed")),
            scenario_from_flags(
                distance=d,
                incline_deg=INCLINE_DEG,
                perch=FIXED,
                planner=PlannerSettings(fov_method=method),
            ),
        )
        for method in BASELINES
        for d in distances
    ]
    return cells


def _main(rows: list[dict]) -> list[dict]:
    """The rows of the paper's grid: FoV off, or on with the default method."""
    default = PlannerSettings().fov_method
    return [r for r in rows if r["method"] in ("off", default)]


def _effect(rows: list[dict], key: str, factor: str, index: int) -> tuple[float, float]:
    """Mean change of ``key`` (ours) and of the paper's ``index`` (0 time, 1 space) when the
    ``factor`` ("fov" or "fixed") is switched on, the other factor and the distance held, pp."""
    ours, theirs = [], []
    by = {(r["fov"], r["velocity"] == "fixed", r["distance_m"]): r for r in rows}
    for (fov, fixed, d), on in by.items():
        if (factor == "fov" and not fov) or (factor == "fixed" and not fixed):
            continue
        off = by.get((False, fixed, d) if factor == "fov" else (fov, False, d))
        if off is None or on["status"] != "ok" or off["status"] != "ok":
            continue
        ours.append(on[key] - off[key])
        p_on = PAPER[(fov, fixed)][d][index]
        p_off = (
            PAPER[(False, fixed)][d][index] if factor == "fov" else PAPER[(fov, False)][d][index]
        )
        theirs.append(p_on - p_off)
    return (float(np.mean(ours)), float(np.mean(theirs))) if ours else (np.nan, np.nan)


def run(config: RunConfig) -> ExperimentOutput:
    """Plan the four constraint cases at each distance (3.5 m only when quick) and compare with
    table "FoV ablation"."""
    cells = _cells(config.quick)
    every = config.executor.map(plan_cell, cells, desc="fov-ablation")
    for row in every:
        row["paper_time_pct"], row["paper_path_pct"] = PAPER[
            (row["fov"], row["velocity"] == "fixed")
        ][row["distance_m"]]
    rows = _main(every)
    paper = [PAPER[(r["fov"], r["velocity"] == "fixed")][r["distance_m"]] for r in rows]
    comparisons = [
        Comparison(
            f"{r['distance_m']:g} m, {_case(r['fov'], r['velocity'] == 'fixed')}: time / space",
            ours_text(r),
            paper_text(p),
            "%",
            note=_note(r),
        )
        for r, p in zip(rows, paper, strict=True)
    ]
    effects = {}
    for factor, label in (("fov", "switching the FoV constraint on"), ("fixed", "fixing v")):
        for k, key in enumerate(("time_pct", "path_pct")):
            ours, theirs = _effect(rows, key, factor, k)
            effects[(factor, k)] = (ours, theirs)
            comparisons.append(
                Comparison(
                    f"effect of {label}: {('time', 'space')[k]} in view",
                    ours,
                    theirs,
                    "pp",
                    note="mean change, other factor and distance held",
                )
            )
    comparisons += _method_comparisons(every)
    comparisons += agreement(rows, paper)
    distances = sorted({r["distance_m"] for r in rows})
    grid = np.full((2, 2, len(CASES), len(distances)), np.nan)
    for r, p in zip(rows, paper, strict=True):
        i, j = CASES.index((r["fov"], r["velocity"] == "fixed")), distances.index(r["distance_m"])
        grid[0, :, i, j] = r["time_pct"], r["path_pct"]
        grid[1, :, i, j] = p
    figure = heatmaps(
        'Table "FoV ablation": tag in view, 90 deg wall',
        [_case(*c) for c in CASES],
        [f"{d:g} m" for d in distances],
        grid[0],
        grid[1],
    )
    return ExperimentOutput(
        name="fov-ablation",
        title='FoV constraint and impact velocity ablation (table "FoV ablation")',
        paper_ref='Table "FoV ablation" (label tbl:FoV_abalation), section "Active Visual '
        'Perching Evaluation"',
        rows=every,
        comparisons=comparisons,
        summary=_summary(rows, effects) + _method_summary(every),
        figure=figure,
        settings={
            "incline_deg": INCLINE_DEG,
            "distances_m": ", ".join(f"{d:g}" for d in distances),
            "fixed_v_in_mps": FIXED.v_in,
            "fixed_v_slope_mps": FIXED.v_slope,
            "fov_method": cells[0].scenario.planner.fov_method,
            "fov_weight": cells[0].scenario.planner.fov_weight,
            "fov_view": cells[0].scenario.planner.fov_view,
            "baselines": ", ".join(BASELINES),
            "camera_fov_deg": cells[0].scenario.camera.fov_deg,
            "cells": len(cells),
            "quick": config.quick,
        },
    )


def _method_comparisons(rows: list[dict]) -> list[Comparison]:
    """Per distance, v fixed: every FoV step's time share beside the paper's FoV-on value, and
    the best share found (achievable; :mod:`avp_opt.fov_best`)."""
    out = []
    for r in rows:
        if not r["fov"] or r["velocity"] != "fixed":
            continue
        d = r["distance_m"]
        paper = PAPER[(True, True)][d][0]
        out.append(
            Comparison(
                f"{d:g} m, v fixed, FoV step '{r['method']}': time in view",
                r["time_pct"],
                paper,
                "%",
                note="the paper's FoV-on value",
            )
        )
        if "best_time_pct" in r:
            out.append(
                Comparison(
                    f"{d:g} m, v fixed: best time in view found (achievable, not a bound)",
                    r["best_time_pct"],
                    paper,
                    "%",
                    note="SCP at weights up to 2000 from several starts; no certified bound",
                )
            )
    return out


def _method_summary(rows: list[dict]) -> str:
    parts = []
    for d in sorted({r["distance_m"] for r in rows}):
        on = [r for r in rows if r["distance_m"] == d and r["velocity"] == "fixed"]
        text = ", ".join(f"{r['method']} {r['time_pct']:.1f} %" for r in on)
        best = [r["best_time_pct"] for r in on if "best_time_pct" in r]
        parts.append(f"{d:g} m: {text}" + (f", best found {best[0]:.1f} %" if best else ""))
    return (
        " By FoV step, v fixed (share of time in the exact cone): "
        + "; ".join(parts)
        + ". The best found is an achievable value (a plan that meets every perch condition), "
        "not an upper bound: none is certified (avp_opt.fov_best says why)."
    )


def _note(row: dict) -> str:
    if row["status"] != "ok":
        return row["detail"]
    if row["fov"] and row["fov_kept"] < row["fov_points"]:
        return f"FoV rows kept at {row['fov_kept']} of {row['fov_points']} points"
    return ""


def _summary(rows: list[dict], effects: dict[tuple[str, int], tuple[float, float]]) -> str:
    ok = sum(r["status"] == "ok" for r in rows)
    (ft, ft_p), (fs, fs_p) = effects[("fov", 0)], effects[("fov", 1)]
    (vt, vt_p), (vs, vs_p) = effects[("fixed", 0)], effects[("fixed", 1)]
    method = PlannerSettings().fov_method
    return (
        f"{ok} of {len(rows)} cells planned (FoV on: the default step, '{method}'). Fixing the "
        f"impact velocity changes the space share by {vs:+.1f} pp on average (paper "
        f"{vs_p:+.1f} pp) and the time share by {vt:+.1f} pp (paper {vt_p:+.1f} pp): "
        + (
            "we agree that the paper's impact velocity improves spatial visibility"
            if vs > 0 and vs_p > 0
            else "we do not reproduce the paper's gain in spatial visibility"
        )
        + (
            ", and differ on time: in our fixed-velocity plans the tag is out of view over a "
            "larger share of time than of path, that is while the vehicle moves slowly. "
            if vt * vt_p < 0
            else ". "
        )
        + f"Switching the FoV step on changes the time share by {ft:+.1f} pp (paper "
        f"{ft_p:+.1f} pp) and the space share by {fs:+.1f} pp (paper {fs_p:+.1f} pp): "
        + (
            "our one-shot FoV step barely moves the plan. "
            if abs(ft) < 0.5 * abs(ft_p)
            else "more than the paper's gain: the elastic SCP keeps the tag's bounding sphere "
            "in the image wherever the perch allows, for a higher snap cost (the weight is the "
            "user's to trade), where the paper's one linearised pass moves each point only "
            "within its trust region (the 'passes' rows below). "
            if ft > 2.0 * ft_p
            else "the effect is of the paper's order. "
        )
        + "Our absolute shares also differ (untilted 70 deg camera, pad centre as the point "
        "seen, durations of avp_opt.planner.initial_duration); nothing was tuned towards the "
        "paper's values."
    )


EXPERIMENT = Experiment(
    name="fov-ablation",
    title='FoV constraint and impact velocity ablation (table "FoV ablation")',
    paper_ref='Table "FoV ablation" (label tbl:FoV_abalation)',
    run=run,
)
