"""Perching on a moving pad (issue 21; the paper's future work): AVP against one-shot.

The pad translates at a constant velocity (``[target] velocity``) at 0.5, 1 and 2 m/s, either
across the approach (``"lateral"``: along the pad's lateral axis) or along it (``"toward"``: from
the pad towards the start), at 3.5 and 7.5 m from a 90-degree pad and at 3.5 m from a 60-degree
pad. The simulator moves the pad and renders the tag where it is; the pad filter estimates its
centre and velocity from the detections (a constant-velocity Kalman filter,
:class:`~avp_opt.avp.pad_filter.PadFilter`); the planner meets the pad where the estimate
predicts it at touchdown (:func:`avp_opt.planner.plan` in the pad's frame).

* AVP plans from the first detection at ``t = 0`` (the pad's velocity then unknown: zero) and
  replans at 30 Hz, each replan aimed at the pad predicted to its start.
* One-shot hovers 0.5 s while it collects detections, estimates the pad's pose and velocity
  from them (the same filter) and plans once (:attr:`~avp_opt.avp.AvpSettings.oneshot_hover_s`).

Success is :class:`~avp_opt.avp.SuccessCriteria` relative to the moving pad: the contact point
within 0.15 m of the pad's centre where it is at contact, ``b3`` within 20 deg of its normal,
the speed into it and the speed relative to it in range. The interception error is the contact
point's in-plane distance from that centre (median, a miss infinite; RMS over contacts).

The replanning latency (wall clock, the whole step: anticipation, aim, plan, checks) is pooled
over AVP's replans; it is reported in the summary and settings, not in the table, which depends
on the seed alone.

Full run: 30 seeds per cell, rendered detection and the real AprilTag detector, the VIO-like
estimate error. ``--quick``: one seed at 3.5 m on the wall, 1 m/s in both directions, analytic
detection.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..avp import run_episode
from ..errors import AvpError
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import (
    PAD_DIRECTIONS,
    EpisodeTask,
    episode_row,
    episode_settings,
    interception,
    interception_comparison,
    scenario_for,
    success_ci,
)
from .executor import task_seeds

__all__ = ["CELLS", "EXPERIMENT", "HOVER_S", "SPEEDS", "TARGET_SUCCESS", "run", "run_moving_task"]

CELLS = ((3.5, 90.0), (7.5, 90.0), (3.5, 60.0))
"""``(distance m, inclination deg)`` of the full run."""
SPEEDS = (0.5, 1.0, 2.0)
"""Pad speeds of the full run, m/s."""
MODES = ("oneshot", "avp")
HOVER_S = 0.5
"""One-shot's hover while it collects detections, s (issue 21)."""
TARGET_SUCCESS = 90.0
"""Issue 21's target: AVP perches in at least this share of the episodes of every cell, %."""
PERIOD_MS = 1e3 / 30.0
"""The replanning period, ms: issue 21's bound on the replanning latency's p99."""
_LABEL = {"oneshot": "one-shot", "avp": "AVP"}
_LAT = "_latencies_ms"

Key = tuple[float, float, str, float, str]
"""``(distance, inclination, direction, speed, mode)``."""


def run_moving_task(task: EpisodeTask) -> dict[str, Any]:
    """Fly ``task`` (:func:`~avp_opt.experiments.closed_loop.run_task`'s row) and add the
    wall-clock latencies of its replans, ms, under ``_latencies_ms`` (taken out of the table by
    :func:`run`)."""
    scenario = scenario_for(task)
    try:
        result = run_episode(scenario, episode_settings(task), seed=task.seed)
    except AvpError as e:
        row = episode_row(task, scenario, None, f"{type(e).__name__}: {e}")
        row[_LAT] = []
        return row
    row = episode_row(task, scenario, result)
    row["contact_speed_mps"] = result.speed
    row["v_in_mps"] = result.v_in
    row[_LAT] = [1e3 * p.latency_s for p in result.plans[1:]]
    return row


def _key(r: dict[str, Any]) -> Key:
    return (
        float(r["distance_m"]),
        float(r.get("incline_deg", 90.0)),
        str(r["pad_direction"]),
        float(r["pad_speed_mps"]),
        str(r["mode"]),
    )


def _where(d: float, inc: float) -> str:
    return f"{d:g} m" + (" wall" if inc == 90.0 else f", {inc:g} deg")


def _cells(rows: list[dict[str, Any]]) -> dict[Key, list[dict[str, Any]]]:
    by: dict[Key, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(_key(r), []).append(r)
    return by


def _comparisons(by: dict[Key, list[dict[str, Any]]], latencies: list[float]) -> list[Comparison]:
    out: list[Comparison] = []
    for (d, inc, direction, speed, mode), rows in sorted(by.items()):
        who = f"{_LABEL[mode]}, {_where(d, inc)}, {direction} {speed:g} m/s"
        rate, lo, hi = success_ci(rows)
        target = f"; target >= {TARGET_SUCCESS:g} %" if mode == "avp" else ""
        out.append(
            Comparison(
                f"success rate, {who}",
                100.0 * rate,
                None,
                "%",
                (100.0 * lo, 100.0 * hi),
                len(rows),
                "Wilson" + target,
            )
        )
        out.append(interception_comparison(who, rows))
    if latencies:
        lat = np.asarray(latencies, float)
        out.append(
            Comparison(
                "replanning latency p99, AVP",
                float(np.percentile(lat, 99)),
                None,
                "ms",
                None,
                int(lat.size),
                f"median {np.median(lat):.1f} ms, max {lat.max():.1f} ms; "
                f"bound: the {PERIOD_MS:.1f} ms period; wall clock of this run",
            )
        )
    return out


def _figure(by: dict[Key, list[dict[str, Any]]]) -> Any:
    cells = sorted({(k[0], k[1]) for k in by}, key=lambda c: (-c[1], c[0]))
    fig, axes = plt.subplots(2, len(cells), figsize=(4.4 * len(cells), 6.4), squeeze=False)
    colours = {"oneshot": "tab:red", "avp": "tab:blue"}
    styles = {"lateral": "-", "toward": "--"}
    markers = {"lateral": "o", "toward": "s"}
    for j, (d, inc) in enumerate(cells):
        top, bottom = axes[0, j], axes[1, j]
        for mode in MODES:
            for direction in PAD_DIRECTIONS:
                keys = sorted(k for k in by if k[:3] == (d, inc, direction) and k[4] == mode)
                if not keys:
                    continue
                v = np.array([k[3] for k in keys])
                sc = np.array([success_ci(by[k]) for k in keys])
                err = np.array([100 * (sc[:, 0] - sc[:, 1]), 100 * (sc[:, 2] - sc[:, 0])])
                shift = (-0.03 if mode == "oneshot" else 0.03) + (
                    -0.01 if direction == "lateral" else 0.01
                )
                label = f"{_LABEL[mode]}, {direction}"
                top.errorbar(
                    v + shift,
                    100 * sc[:, 0],
                    yerr=err,
                    color=colours[mode],
                    ls=styles[direction],
                    marker=markers[direction],
                    ms=4,
                    capsize=2,
                    label=label,
                )
                med, rms = zip(*(interception(by[k]) for k in keys), strict=True)
                bottom.plot(
                    v + shift,
                    [100 * m if math.isfinite(m) else np.nan for m in med],
                    color=colours[mode],
                    ls=styles[direction],
                    marker=markers[direction],
                    ms=4,
                    label=label,
                )
                bottom.plot(v + shift, 100 * np.asarray(rms), color=colours[mode], ls=":", lw=0.8)
        top.axhline(TARGET_SUCCESS, color="0.4", lw=0.8, ls=":")
        top.set_ylim(0, 105)
        top.set_title(_where(d, inc))
        top.set_ylabel("success (%), Wilson 95 % CI")
        bottom.axhline(15.0, color="0.4", lw=0.8, ls=":")
        bottom.set_xlabel("pad speed (m/s)")
        bottom.set_ylabel("in-plane error (cm): median; dotted RMS")
        for ax in (top, bottom):
            ax.set_xticks(SPEEDS)
            ax.grid(alpha=0.3)
        if j == 0:
            top.legend(fontsize=7, loc="lower left")
    fig.suptitle(
        "Moving pad: AVP (blue) vs one-shot after a 0.5 s hover (red); solid across the "
        "approach, dashed toward the start; dotted lines: the 90 % target and the pad radius"
    )
    fig.tight_layout()
    return fig


def _summary(by: dict[Key, list[dict[str, Any]]], trials: int, latencies: list[float]) -> str:
    avp = {k[:4]: rows for k, rows in by.items() if k[4] == "avp"}
    one = {k[:4]: rows for k, rows in by.items() if k[4] == "oneshot"}

    def rate(rows: list[dict[str, Any]]) -> float:
        return 100.0 * success_ci(rows)[0]

    def name(c: tuple[float, float, str, float]) -> str:
        return f"{_where(c[0], c[1])} {c[2]} {c[3]:g} m/s"

    below = [f"{name(c)} ({rate(r):.0f} %)" for c, r in sorted(avp.items()) if rate(r) < 90.0]
    better = [c for c in avp if c in one and rate(avp[c]) > rate(one[c])]
    equal = [c for c in avp if c in one and rate(avp[c]) == rate(one[c])]
    worse = [f"{name(c)}" for c in sorted(avp) if c in one and rate(avp[c]) < rate(one[c])]
    fails = [
        f"{_LABEL[k[4]]} {name(k[:4])} seed {r['seed']}: {r['exit_status']}"
        + (f" ({r['failed']})" if r["failed"] else "")
        for k, rows in sorted(by.items())
        for r in rows
        if not r["success"]
    ]
    lat = np.asarray(latencies, float)
    latency = (
        f" AVP's replanning step took {np.median(lat):.1f} ms (median) and "
        f"{np.percentile(lat, 99):.1f} ms (p99) over {lat.size} replans, "
        + ("within" if np.percentile(lat, 99) <= PERIOD_MS else "beyond")
        + f" the {PERIOD_MS:.1f} ms period (wall clock of this run, its workers sharing the "
        "machine)."
        if lat.size
        else ""
    )
    target = (
        f"AVP perched in at least {TARGET_SUCCESS:g} % of the episodes of every cell"
        if not below
        else f"AVP perched in fewer than {TARGET_SUCCESS:g} % of the episodes in "
        + "; ".join(below)
    )
    failed = (
        " Failed episodes: " + "; ".join(fails[:40]) + ("; ..." if len(fails) > 40 else "") + "."
        if fails
        else " Every episode perched."
    )
    return (
        f"Over {trials} seed(s) per cell and mode: {target}. AVP perched more often than "
        f"one-shot in {len(better)} of {len(avp)} cells, as often in {len(equal)}"
        + (f", less often in {', '.join(worse)}" if worse else "")
        + ". One-shot's single plan meets the pad where its velocity estimate, from 0.5 s of "
        "detections at the start, puts it at touchdown: the error of that velocity grows into "
        "an interception error over the flight, more at higher speed and across the "
        "approach. AVP starts with no velocity at all and corrects the aim 30 times a "
        "second as the estimate converges and the range closes. Both plan in the pad's frame "
        "(the Galilean change of frame keeps thrust, attitude, body rates and the view), so "
        "the impact velocity, the attitude window and the FoV cone are those relative to the "
        f"moving pad.{latency}{failed}"
    )


def run(config: RunConfig) -> ExperimentOutput:
    """Fly one-shot and AVP onto the moving pad in each cell (module docstring)."""
    trials = config.trials_or(30, 1)
    cells = ((3.5, 90.0),) if config.quick else CELLS
    speeds = (1.0,) if config.quick else SPEEDS
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    tasks = [
        EpisodeTask(
            d,
            m,
            detection,
            s,
            incline_deg=inc,
            pad_speed=v,
            pad_direction=direction,
            oneshot_hover_s=HOVER_S if m == "oneshot" else 0.0,
        )
        for d, inc in cells
        for direction in PAD_DIRECTIONS
        for v in speeds
        for m in MODES
        for s in seeds
    ]
    rows = config.executor.map(run_moving_task, tasks, desc="moving-pad")
    latencies = [x for r in rows if r["mode"] == "avp" for x in r[_LAT]]
    rows = [{k: v for k, v in r.items() if k != _LAT} for r in rows]
    by = _cells(rows)
    lat = np.asarray(latencies, float)
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=_comparisons(by, latencies),
        summary=_summary(by, trials, latencies),
        figure=_figure(by),
        settings={
            "trials per cell": trials,
            "cells (m, deg)": " ".join(f"{d:g}/{inc:g}" for d, inc in cells),
            "pad speeds m/s": " ".join(f"{v:g}" for v in speeds),
            "directions": " ".join(PAD_DIRECTIONS),
            "one-shot hover s": HOVER_S,
            "detection": detection,
            "estimate error": "VIO-like (VIO_NOISE)",
            "replan latency p99 ms": float(np.percentile(lat, 99)) if lat.size else math.nan,
            "seed": config.seed,
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="moving-pad",
    title="Perching on a moving pad: success and interception error, AVP vs one-shot",
    paper_ref="none (the paper's future work; issue 21)",
    run=run,
)
