"""Experiment ``fov-closed-loop``: the paper's protocol for tables "FoV ablation" and "FoV lateral
motion", closed-loop flights with 30 Hz replanning that count the camera frames with the tag
detected (issue 17, point 6; the one-shot protocol, planned paths against the exact geometric
cone, is that of ``fov-ablation`` and ``start-offsets``).

Each cell is a pad (90-degree walls at 3.5 and 7.5 m, a 60-degree pad at 3.5 m) flown by AVP
with each FoV step: off, the paper's linearised passes, the look-at yaw baseline and the elastic
SCP (``planner.fov_method``); the starts 2 m to the side (:data:`LATERAL`, table "FoV lateral
motion") are flown with FoV off and the SCP. The figure is the share of frames (one detection
attempt every 0.1 s, from the first plan to contact) in which the detector found the tag, mean
over trials with a 95 % t interval; the success rate has a Wilson interval. Trial ``i`` of
every method shares one seed (the same noise and first detection).

Full run: 20 trials per cell and method, rendered camera and the real AprilTag detector
(320 episodes). ``--quick``: the
3.5 m wall, FoV off and SCP, 1 trial, analytic detection.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import EpisodeTask, ci_or_none, run_task, success_ci
from .executor import task_seeds
from .stats import mean_ci

__all__ = [
    "ALIGNED",
    "EXPERIMENT",
    "LATERAL",
    "METHODS",
    "PAPER_GAIN_PP",
    "Cell",
    "run",
    "run_cells",
]

ALIGNED = ((3.5, 90.0, 0.0), (7.5, 90.0, 0.0), (3.5, 60.0, 0.0))
"""``(distance m, inclination deg, lateral m)`` of the aligned cells."""
LATERAL = ((3.5, 90.0, 2.0), (7.5, 90.0, 2.0))
"""The lateral-offset cells of the full run: the largest offset of the issue's target, on one
side (the one-shot plans of ``start-offsets`` mirror to within round-off)."""
METHODS = ("off", "passes", "look-at", "scp")
"""FoV steps flown: none, the paper's passes, the look-at yaw baseline, the elastic SCP."""
PAPER_GAIN_PP = 5.3
"""Table "FoV ablation": the mean gain of the temporal FoV percentage with the constraint on."""
_LABEL = {"off": "FoV off", "passes": "passes", "look-at": "look-at yaw", "scp": "SCP"}


def _cell(r: dict[str, Any]) -> tuple[float, float, float]:
    return (float(r["distance_m"]), float(r["incline_deg"]), float(r["lateral_m"]))


def _name(cell: tuple[float, float, float]) -> str:
    d, inc, y = cell
    return f"{d:g} m, {inc:g} deg" + (f", lateral {y:+g} m" if y else "")


Cell = tuple[float, float, float]


def run(config: RunConfig) -> ExperimentOutput:
    """Fly the aligned cells with every method and the lateral ones with FoV off and the SCP
    (module docstring)."""
    if config.quick:
        return run_cells(config, ((ALIGNED[0], ("off", "scp")),))
    groups = [(c, METHODS) for c in ALIGNED] + [(c, ("off", "scp")) for c in LATERAL]
    return run_cells(config, tuple(groups))


def run_cells(
    config: RunConfig, groups: tuple[tuple[Cell, tuple[str, ...]], ...]
) -> ExperimentOutput:
    """Fly each cell ``(distance m, inclination deg, lateral m)`` of ``groups`` with its
    methods (FoV steps, ``"off"`` first when the paired gains are wanted)."""
    trials = config.trials_or(20, 1)
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    cells = tuple(c for c, _ in groups)
    methods = tuple(dict.fromkeys(m for _, ms in groups for m in ms))
    tasks = [
        EpisodeTask(d, "avp", detection, s, incline_deg=inc, fov=m, lateral=y)
        for (d, inc, y), ms in groups
        for m in ms
        for s in seeds
    ]
    rows = config.executor.map(run_task, tasks, desc="fov-closed-loop")
    by: dict[tuple[tuple[float, float, float], str], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((_cell(r), r["fov"]), []).append(r)
    comparisons: list[Comparison] = []
    for cell, cell_methods in groups:
        for m in cell_methods:
            group = by[(cell, m)]
            mean, lo, hi = mean_ci([100.0 * r["frames_detected"] for r in group])
            comparisons.append(
                Comparison(
                    f"{_name(cell)}, {_LABEL[m]}: frames with the tag detected",
                    mean,
                    None,
                    "%",
                    ci_or_none(lo, hi),
                    len(group),
                    f"success {100 * success_ci(group)[0]:.0f} %",
                )
            )
        if "off" in cell_methods:
            base = {r["seed"]: r["frames_detected"] for r in by[(cell, "off")]}
            for m in (m for m in cell_methods if m != "off"):
                gains = [
                    100.0 * (r["frames_detected"] - base[r["seed"]])
                    for r in by[(cell, m)]
                    if r["seed"] in base
                ]
                mean, lo, hi = mean_ci(gains)
                comparisons.append(
                    Comparison(
                        f"{_name(cell)}, {_LABEL[m]} - FoV off (paired by seed)",
                        mean,
                        PAPER_GAIN_PP if cell[2] == 0.0 else None,
                        "pp",
                        ci_or_none(lo, hi),
                        len(gains),
                        'paper: mean gain of table "FoV ablation"' if cell[2] == 0.0 else "",
                    )
                )
    return ExperimentOutput(
        name="fov-closed-loop",
        title="FoV step in closed loop: frames with the tag detected (paper protocol)",
        paper_ref='Tables "FoV ablation" and "FoV lateral motion" (their closed-loop protocol)',
        rows=rows,
        comparisons=comparisons,
        summary=_summary(by, cells, methods, trials, detection),
        figure=_figure(by, cells, methods),
        settings={
            "trials per cell": trials,
            "detection": detection,
            "methods": ", ".join(methods),
            "cells": len(cells),
            "quick": config.quick,
        },
    )


def _means(by: dict, cell: Cell, m: str) -> tuple[float, float, float]:
    if (cell, m) not in by:  # a method this cell was not flown with
        return (np.nan, np.nan, np.nan)
    return mean_ci([100.0 * r["frames_detected"] for r in by[(cell, m)]])


def _figure(by: dict, cells: tuple, methods: tuple) -> Any:
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(cells) * len(methods) / 2), 3.8))
    width = 0.8 / len(methods)
    pos = np.arange(len(cells))
    for k, m in enumerate(methods):
        st = [_means(by, c, m) for c in cells]
        mean = np.array([s[0] for s in st])
        err = np.nan_to_num(np.array([[s[0] - s[1], s[2] - s[0]] for s in st]).T)
        ax.bar(pos + (k - (len(methods) - 1) / 2) * width, mean, width, yerr=err, label=_LABEL[m])
    ax.set_xticks(pos, [_name(c).replace(", lateral", "\nlat.") for c in cells], fontsize=7)
    ax.set_ylabel("frames with the tag detected (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=7, ncol=len(methods))
    ax.set_title("AVP closed loop, mean and 95 % interval per cell")
    fig.tight_layout()
    return fig


def _summary(by: dict, cells: tuple, methods: tuple, trials: int, detection: str) -> str:
    parts = []
    for cell in cells:
        cells_text = ", ".join(
            f"{_LABEL[m]} {_means(by, cell, m)[0]:.1f} %" for m in methods if (cell, m) in by
        )
        parts.append(f"{_name(cell)}: {cells_text}")
    return (
        f"AVP flights, {trials} trial(s) per cell, {detection} detection; share of the camera "
        "frames with the tag detected: " + "; ".join(parts) + "."
    )


EXPERIMENT = Experiment(
    name="fov-closed-loop",
    title="FoV step in closed loop (paper protocol)",
    paper_ref='Tables "FoV ablation" and "FoV lateral motion"',
    run=run,
)
