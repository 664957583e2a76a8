"""Table "sim center error" (``tab:sim_center_error``): where the vehicle meets the pad, one-shot
against AVP, and how often it perches.

For each cell (1.5, 3.5 and 7.5 m from a 90-degree pad, and 3.5 m from a 60-degree pad) and
mode, the paper's number is the RMSE over trials of the contact point's offset from the pad
centre along the two in-plane axes, s2 (our ``lateral``) and s3 (our ``upslope``); the paper
simulates the 90-degree cells only. Ours is the same RMS over the episodes that made contact,
with the interval of :func:`~avp_opt.experiments.closed_loop.rms_ci`; the success rate (contact
on the pad with the criteria of :class:`~avp_opt.avp.SuccessCriteria`) gets a Wilson interval,
with the paper's real-flight success rates beside it (one-shot / AVP: 80 / 90 % at 1.5 m, 70 /
90 % at 3.5 m, 0 / 60 % at 4.5 m, 10 trials each); the interception error over all episodes is
the median in-plane error with a miss counting as infinite. One-shot and AVP share the seed of
a trial, so they start from the same first detection. The tracking RMSE per axis is set beside
the real-flight table "avp oneshot" (``tab:avp_oneshot``, Vicon localisation, 1.5 and 3.5 m; we
do not fly its 4.5 m).

Full run: 50 trials per cell, rendered detection, the default VIO-like estimate error.
``--quick``: 1 trial at 1.5 m with the analytic detector.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import (
    AXES,
    EpisodeTask,
    ci_or_none,
    interception,
    interception_comparison,
    rms_ci,
    run_task,
    success_ci,
)
from .executor import task_seeds

__all__ = ["CELLS", "EXPERIMENT", "PAPER_REAL", "PAPER_SIM", "PAPER_SUCCESS", "run"]

MODES = ("oneshot", "avp")
CELLS = ((1.5, 90.0), (3.5, 90.0), (7.5, 90.0), (3.5, 60.0))
"""``(distance m, inclination deg)`` of the full run."""
PAPER_SUCCESS = {
    (1.5, "oneshot"): 80.0,
    (1.5, "avp"): 90.0,
    (3.5, "oneshot"): 70.0,
    (3.5, "avp"): 90.0,
}
"""The paper's real-flight success rates, %, 10 trials each (section "Real-world experiments"; at
4.5 m, a distance we do not fly, one-shot fails and AVP succeeds in 60 %)."""
PAPER_SIM = {
    ("s2", 1.5, "oneshot"): 0.03,
    ("s2", 1.5, "avp"): 0.02,
    ("s2", 3.5, "oneshot"): 0.04,
    ("s2", 3.5, "avp"): 0.02,
    ("s2", 7.5, "oneshot"): 0.1,
    ("s2", 7.5, "avp"): 0.03,
    ("s3", 1.5, "oneshot"): 0.04,
    ("s3", 1.5, "avp"): 0.05,
    ("s3", 3.5, "oneshot"): 0.06,
    ("s3", 3.5, "avp"): 0.05,
    ("s3", 7.5, "oneshot"): 0.25,
    ("s3", 7.5, "avp"): 0.09,
}
"""Table "sim center error", m, by (axis, distance m, mode); 5 trials per cell."""
PAPER_REAL = {
    ("x", 1.5, "oneshot"): 0.08,
    ("x", 1.5, "avp"): 0.07,
    ("x", 3.5, "oneshot"): 0.05,
    ("x", 3.5, "avp"): 0.05,
    ("y", 1.5, "oneshot"): 0.03,
    ("y", 1.5, "avp"): 0.02,
    ("y", 3.5, "oneshot"): 0.01,
    ("y", 3.5, "avp"): 0.01,
    ("z", 1.5, "oneshot"): 0.04,
    ("z", 1.5, "avp"): 0.03,
    ("z", 3.5, "oneshot"): 0.03,
    ("z", 3.5, "avp"): 0.01,
    ("s2", 1.5, "oneshot"): 0.02,
    ("s2", 1.5, "avp"): 0.03,
    ("s2", 3.5, "oneshot"): 0.05,
    ("s2", 3.5, "avp"): 0.02,
    ("s3", 1.5, "oneshot"): 0.11,
    ("s3", 1.5, "avp"): 0.05,
    ("s3", 3.5, "oneshot"): 0.15,
    ("s3", 3.5, "avp"): 0.05,
}
"""Table "avp oneshot" (real flights, Vicon), m: tracking RMSE x, y, z and end error s2, s3."""
_KEY = {"s2": "err_lateral_m", "s3": "err_upslope_m"}
_LABEL = {"oneshot": "one-shot", "avp": "AVP"}


Cell = tuple[float, float, str]


def _cells(rows: list[dict[str, Any]]) -> dict[Cell, list[dict[str, Any]]]:
    by: dict[Cell, list[dict[str, Any]]] = {}
    for r in rows:
        key = (float(r["distance_m"]), float(r.get("incline_deg", 90.0)), r["mode"])
        by.setdefault(key, []).append(r)
    return by


def _contacts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["exit_status"] == "contact"]


def _where(d: float, inc: float) -> str:
    return f"{d:g} m" + ("" if inc == 90.0 else f", {inc:g} deg")


def _comparisons(by: dict[Cell, list[dict[str, Any]]]) -> list[Comparison]:
    out = []
    for (d, inc, mode), rows in by.items():
        hits = _contacts(rows)
        who = f"{_LABEL[mode]}, {_where(d, inc)}"
        wall = inc == 90.0
        for axis, key in _KEY.items():
            rms, lo, hi = rms_ci([r[key] for r in hits])
            real = PAPER_REAL.get((axis, d, mode)) if wall else None
            note = "RMS over contacts" + ("" if real is None else f"; real flights: {real:g} m")
            out.append(
                Comparison(
                    f"{axis} error, {who}",
                    rms,
                    PAPER_SIM.get((axis, d, mode)) if wall else None,
                    "m",
                    ci_or_none(lo, hi),
                    len(hits),
                    note,
                )
            )
        rate, lo, hi = success_ci(rows)
        paper = PAPER_SUCCESS.get((d, mode)) if wall else None
        out.append(
            Comparison(
                f"success rate, {who}",
                100.0 * rate,
                paper,
                "%",
                (100.0 * lo, 100.0 * hi),
                len(rows),
                "Wilson" + ("; paper: real flights, 10 trials" if paper is not None else ""),
            )
        )
        out.append(interception_comparison(who, rows))
    for (d, inc, mode), rows in by.items():
        for a in AXES:
            if inc != 90.0 or (a, d, mode) not in PAPER_REAL:
                continue
            rms, lo, hi = rms_ci([r[f"tracking_{a}_m"] for r in rows])
            out.append(
                Comparison(
                    f"tracking RMSE {a}, {_LABEL[mode]}, {d:g} m",
                    rms,
                    PAPER_REAL[(a, d, mode)],
                    "m",
                    ci_or_none(lo, hi),
                    sum(math.isfinite(r[f"tracking_{a}_m"]) for r in rows),
                    'vs real flights (table "avp oneshot")',
                )
            )
    return out


def _figure(by: dict[Cell, list[dict[str, Any]]]) -> Any:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    cells = sorted({(d, inc) for d, inc, _ in by}, key=lambda c: (-c[1], c[0]))
    markers = dict(zip(cells, "o^sD", strict=False))
    colours = {"oneshot": "tab:red", "avp": "tab:blue"}
    ax = axes[0]
    ax.add_patch(plt.Circle((0, 0), 15.0, fill=False, ls="--", color="0.5"))
    for (d, inc, mode), rows in sorted(by.items()):
        hits = _contacts(rows)
        ax.scatter(
            [100 * r["err_lateral_m"] for r in hits],
            [100 * r["err_upslope_m"] for r in hits],
            c=colours[mode],
            marker=markers.get((d, inc), "o"),
            label=f"{_LABEL[mode]} {_where(d, inc)}",
            alpha=0.6,
            s=14,
        )
    ax.set_aspect("equal")
    ax.set_xlim(-20, 20)
    ax.set_ylim(-20, 20)
    ax.set_xlabel("s2, lateral (cm)")
    ax.set_ylabel("s3, up-slope (cm)")
    ax.set_title("contact points (pad: dashed)")
    ax.legend(fontsize=6, loc="lower left", ncol=2)
    pos = np.arange(len(cells))
    names = [_where(d, inc) for d, inc in cells]
    bx, cx = axes[1:]
    for shift, mode in ((-0.2, "oneshot"), (0.2, "avp")):
        sc = np.array([success_ci(by[(d, inc, mode)]) for d, inc in cells])
        err = np.array([100 * (sc[:, 0] - sc[:, 1]), 100 * (sc[:, 2] - sc[:, 0])])
        bx.bar(pos + shift, 100 * sc[:, 0], 0.4, yerr=err, color=colours[mode], alpha=0.7)
        paper = [
            PAPER_SUCCESS.get((d, mode), np.nan) if inc == 90.0 else np.nan for d, inc in cells
        ]
        bx.plot(pos + shift, paper, "k*", ms=10)
        med = [interception(by[(d, inc, mode)])[0] for d, inc in cells]
        cx.bar(
            pos + shift,
            [100 * v if math.isfinite(v) else 0.0 for v in med],
            0.4,
            color=colours[mode],
            alpha=0.7,
        )
    bx.set_xticks(pos, names)
    bx.set_ylim(0, 105)
    bx.set_ylabel("success (%)")
    bx.set_title("success, Wilson 95 % CI; stars: paper (real flights)")
    cx.set_xticks(pos, names)
    cx.set_ylabel("median in-plane error (cm)")
    cx.set_title("interception error, median (a miss infinite)")
    fig.suptitle('One-shot (red) vs AVP (blue) (table "sim center error")')
    fig.tight_layout()
    return fig


def _summary(by: dict[Cell, list[dict[str, Any]]], trials: int) -> str:
    cells = sorted({(d, inc) for d, inc, _ in by}, key=lambda c: (-c[1], c[0]))

    def rate(c: tuple[float, float], mode: str) -> float:
        return 100 * success_ci(by[(*c, mode)])[0]

    def med(c: tuple[float, float], mode: str) -> float:
        return interception(by[(*c, mode)])[0]

    def cm(v: float) -> str:
        return f"{100 * v:.1f} cm" if math.isfinite(v) else "a miss"

    text = "; ".join(
        f"{_where(*c)}: success one-shot {rate(c, 'oneshot'):.0f} %, AVP {rate(c, 'avp'):.0f} %; "
        f"median error {cm(med(c, 'oneshot'))} / {cm(med(c, 'avp'))}"
        for c in cells
    )
    often = [c for c in cells if rate(c, "avp") >= rate(c, "oneshot")]
    closer = [c for c in cells if med(c, "avp") <= med(c, "oneshot")]
    fails = [
        f"{_LABEL[m]} {_where(d, inc)} seed {r['seed']}: {r['exit_status']}"
        + (f" ({r['failed']})" if r["failed"] else "")
        + _pad_note(r)
        for (d, inc, m), rows in sorted(by.items())
        for r in rows
        if not r["success"]
    ]
    pairs = [
        (c, a)
        for c in cells
        for a in AXES
        if all(any(math.isfinite(r[f"tracking_{a}_m"]) for r in by[(*c, m)]) for m in MODES)
    ]
    tracks = [
        (c, a)
        for c, a in pairs
        if rms_ci([r[f"tracking_{a}_m"] for r in by[(*c, "avp")]])[0]
        <= rms_ci([r[f"tracking_{a}_m"] for r in by[(*c, "oneshot")]])[0]
    ]
    tracking = (
        f" AVP's tracking RMSE (true position against the reference being flown) is at most "
        f"one-shot's in {len(tracks)} of {len(pairs)} cell-axis pairs; in the paper's real "
        'flights (table "avp oneshot") in all six. The protocols differ: the paper localised '
        "the vehicle with Vicon, ours flies on the VIO-like estimate, and AVP's reference is "
        "rebuilt every 33 ms from that estimate and the newest pad estimate: a replan toward a "
        "pad estimate that moved is a step of the reference that the controller has to catch "
        "up with, which one-shot's single plan never takes."
        if pairs
        else ""
    )
    failed = (
        " Failed episodes: " + "; ".join(fails[:40]) + ("; ..." if len(fails) > 40 else "") + "."
        if fails
        else " Every episode perched."
    )
    return (
        f"Over {trials} trial(s) per cell and mode (rendered AprilTag detection in the full run, "
        f"the VIO-like estimate error), {text}. AVP perches at least as often as one-shot in "
        f"{len(often)} of {len(cells)} cells and meets the pad at least as close to the centre "
        f"(median in-plane error, a miss infinite) in {len(closer)} of {len(cells)}, the "
        "paper's claim. Both modes aim the touchdown a margin behind the estimated pad plane "
        "(three standard deviations of the pad estimate along its normal, predicted to the "
        "touchdown; none below about 66 deg, where gravity keeps the vehicle closing): "
        "without it a pad estimated a centimetre too near is never touched. Both raise the "
        "speed into the pad (at most 1 m/s) so that such an error moves the contact less "
        "along the pad and the margin fits the attitude window. The vehicle flies with a "
        "250 g quadrotor's moment, yaw-moment and body-rate "
        "limits (avp_opt.sim.flight_limits), which every plan respects. "
        "The paper's one-shot errors come from a detector and a simulator we do not have; the "
        "success criteria (a 0.15 m pad disc, b3 within 20 deg, speed bounds) are ours, the "
        f"paper does not state its own.{tracking}{failed}"
    )


def _pad_note(row: dict[str, Any]) -> str:
    """``; pad estimate +1.2 cm along the normal`` for a row that has it."""
    e = row.get("pad_error_normal_m", math.nan)
    try:
        e = float(e)
    except (TypeError, ValueError):
        return ""
    return f"; pad estimate {100 * e:+.1f} cm along the normal" if math.isfinite(e) else ""


def run(config: RunConfig) -> ExperimentOutput:
    """Fly one-shot and AVP in each cell (module docstring) and compare."""
    trials = config.trials_or(50, 1)
    cells = ((1.5, 90.0),) if config.quick else CELLS
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    tasks = [
        EpisodeTask(d, m, detection, s, incline_deg=inc)
        for d, inc in cells
        for m in MODES
        for s in seeds
    ]
    rows = config.executor.map(run_task, tasks, desc="oneshot-vs-avp")
    by = _cells(rows)
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=_comparisons(by),
        summary=_summary(by, trials),
        figure=_figure(by),
        settings={
            "trials per cell": trials,
            "cells (m, deg)": " ".join(f"{d:g}/{inc:g}" for d, inc in cells),
            "detection": detection,
            "estimate error": "VIO-like (VIO_NOISE)",
            "pad radius m": 0.15,
            "seed": config.seed,
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="oneshot-vs-avp",
    title='Interception error and success, one-shot vs AVP (table "sim center error")',
    paper_ref='table "sim center error" (tab:sim_center_error); table "avp oneshot"',
    run=run,
)
