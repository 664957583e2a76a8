"""Table "lateral error" (``tab:lateral_error``): AVP's interception error from starts off the
pad's axis, in simulation.

The paper flies AVP (Vicon for the vehicle, vision for the pad) from starts given in the pad's
axes, ``(s1, s2, s3)`` = (2.5, +1, -0.1) m, (2.5, -1, -0.1) m and (3.5, 0, 0) m (``s1`` along the
outward normal, ``s2`` the lateral axis, ``s3`` up the slope), on a 90-degree pad, and reports the
error of the contact point along ``s2`` and ``s3``. On a wall ``s3`` is up and ``s2 = n x s3``,
so the start ``(s1, s2, s3)`` is :func:`~avp_opt.scenario.scenario_from_flags` with ``distance =
s1``, ``lateral = -s2`` (the pad to the other side) and ``height = -s3`` (the pad above the start
by ``-s3``). Ours: the RMS over the episodes that made contact (interval of
:func:`~avp_opt.experiments.closed_loop.rms_ci`), the success rate with its Wilson interval, and
the mean flown path length.

Full run: 20 trials per start, rendered camera and the real AprilTag detector, the default
VIO-like estimate error (the paper's Vicon would be a smaller one). ``--quick``: 1 trial of the
first start, analytic detection.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import EpisodeTask, ci_or_none, rms_ci, run_task, success_ci
from .executor import task_seeds
from .stats import mean_ci

__all__ = ["EXPERIMENT", "PAPER", "STARTS", "run", "task_for"]

STARTS = ((2.5, 1.0, -0.1), (2.5, -1.0, -0.1), (3.5, 0.0, 0.0))
"""Starts in the pad's axes ``(s1, s2, s3)``, m (table "lateral error")."""
PAPER = {
    (2.5, 1.0, -0.1): (0.03, 0.05),
    (2.5, -1.0, -0.1): (0.03, 0.04),
    (3.5, 0.0, 0.0): (0.02, 0.05),
}
"""Table "lateral error": start -> (error s2, error s3), m."""


def task_for(start: tuple[float, float, float], seed: int, detection: str) -> EpisodeTask:
    """The AVP episode from ``start`` (pad axes, m) to a 90-degree pad (module docstring)."""
    s1, s2, s3 = start
    return EpisodeTask(s1, "avp", detection, seed, lateral=-s2, height=-s3)


def _name(start: tuple[float, float, float]) -> str:
    return "start (" + ", ".join(f"{v:+g}" for v in start) + ") m"


def run(config: RunConfig) -> ExperimentOutput:
    """Fly AVP from each start (module docstring)."""
    trials = config.trials_or(20, 1)
    detection = "analytic" if config.quick else "rendered"
    starts = STARTS[:1] if config.quick else STARTS
    seeds = task_seeds(config.seed, trials)
    tasks = [task_for(st, s, detection) for st in starts for s in seeds]
    labels = [_name(st) for st in starts for _ in seeds]
    rows = config.executor.map(run_task, tasks, desc="lateral-error")
    for r, label in zip(rows, labels, strict=True):
        r["start"] = label
    by = {_name(st): [r for r in rows if r["start"] == _name(st)] for st in starts}
    comparisons: list[Comparison] = []
    for st in starts:
        group = by[_name(st)]
        hits = [r for r in group if r["exit_status"] == "contact"]
        for k, (axis, key) in enumerate((("s2", "err_lateral_m"), ("s3", "err_upslope_m"))):
            rms, lo, hi = rms_ci([r[key] for r in hits])
            comparisons.append(
                Comparison(
                    f"{_name(st)}: {axis} error",
                    rms,
                    PAPER[st][k],
                    "m",
                    ci_or_none(lo, hi),
                    len(hits),
                    "RMS over contacts",
                )
            )
        rate, lo, hi = success_ci(group)
        comparisons.append(
            Comparison(
                f"{_name(st)}: success rate",
                100.0 * rate,
                None,
                "%",
                (100.0 * lo, 100.0 * hi),
                len(group),
                "Wilson",
            )
        )
        mean, lo, hi = mean_ci([r["path_length_m"] for r in group])
        comparisons.append(
            Comparison(
                f"{_name(st)}: flown path length",
                mean,
                None,
                "m",
                ci_or_none(lo, hi),
                len(group),
                "",
            )
        )
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=comparisons,
        summary=_summary(by, starts, trials, detection),
        figure=_figure(by, starts),
        settings={"trials per start": trials, "detection": detection, "quick": config.quick},
    )


def _summary(by: dict, starts: tuple, trials: int, detection: str) -> str:
    parts = []
    for st in starts:
        group = by[_name(st)]
        hits = [r for r in group if r["exit_status"] == "contact"]
        s2 = rms_ci([r["err_lateral_m"] for r in hits])[0]
        s3 = rms_ci([r["err_upslope_m"] for r in hits])[0]
        p2, p3 = PAPER[st]
        parts.append(
            f"{_name(st)}: s2 {100 * s2:.1f} cm (paper {100 * p2:g}), s3 {100 * s3:.1f} cm "
            f"(paper {100 * p3:g}), success {100 * success_ci(group)[0]:.0f} %"
        )
    return (
        f"AVP from off-axis starts, {trials} trial(s) per start, {detection} detection, RMS "
        "error of the contact point over the contacts: " + "; ".join(parts) + "."
    )


def _figure(by: dict, starts: tuple) -> Any:
    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    ax.add_patch(plt.Circle((0, 0), 15.0, fill=False, ls="--", color="0.5"))
    for st, marker in zip(starts, "o^s", strict=False):
        hits = [r for r in by[_name(st)] if r["exit_status"] == "contact"]
        ax.scatter(
            [100 * r["err_lateral_m"] for r in hits],
            [100 * r["err_upslope_m"] for r in hits],
            marker=marker,
            alpha=0.8,
            label=_name(st),
        )
    ax.set_aspect("equal")
    lim = 20.0
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("s2, lateral (cm)")
    ax.set_ylabel("s3, up-slope (cm)")
    ax.set_title('AVP contact points by start (pad: dashed)\n(table "lateral error")')
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


EXPERIMENT = Experiment(
    name="lateral-error",
    title='AVP interception error from off-axis starts (table "lateral error")',
    paper_ref='table "lateral error" (tab:lateral_error)',
    run=run,
)
