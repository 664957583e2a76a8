"""Figure "Sensor noise" (``fig:Sensor_noise``): tracking, success and interception against the
state-estimate error, one-shot and AVP, in two protocols.

The paper injects zero-mean Gaussian noise "with different variances ranging from 0-1" into the
control law (eq. "control", the sentence before the figure), perches on a 90-degree pad 1.7 m
away, 5 trials per level, and plots the tracking RMSE between the planned and the true path,
finding AVP the more robust. We run two protocols:

* ``control`` (the paper's): :meth:`~avp_opt.sim.estimator.EstimatorNoise.scaled` white noise of
  standard deviation ``std`` (m on position, m/s on velocity, ``0.1 std`` rad and rad/s on
  attitude and body rate; the paper gives no units) seen by the controller alone: the camera's
  mapping and the planner see the true state (``AvpSettings.noise_in = "control"``);
* ``estimate`` (ours): the default VIO-like error model
  (:data:`~avp_opt.avp.settings.VIO_NOISE`) times a scale, seen by the controller, the camera's
  mapping and the planner alike, as on a vehicle.

Per level and mode: the 3-D tracking RMSE ``sqrt(sum_axis RMSE_axis^2)`` of the true position
against the reference being flown (m; mean and 95 % Student-t interval over the episodes that
ended), the success rate with its Wilson interval, and the interception error: the median of the
in-plane error over all episodes with a miss counting as infinite, and the RMS over contacts.
One-shot and AVP, and every level, share the trial's seed.

Full run: 50 trials per level (the robust closed-loop issue's floor for every campaign cell),
rendered detection; ``control`` at std 0, 0.01, 0.02, 0.05, 0.1,
0.25 and 1, ``estimate`` at scales 0, 0.5, 1, 2, 4 and 8. ``--quick``: 1 trial, analytic
detection, ``control`` at 0.05 and ``estimate`` at 0 and 1.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import (
    EpisodeTask,
    ci_or_none,
    interception,
    interception_comparison,
    run_task,
    success_ci,
)
from .executor import task_seeds
from .stats import mean_ci

__all__ = ["DISTANCE", "EXPERIMENT", "LEVELS", "PROTOCOLS", "run"]

DISTANCE = 1.7
"""Distance to the pad, m (the paper's)."""
LEVELS = {
    "control": (0.0, 0.01, 0.02, 0.05, 0.1, 0.25, 1.0),
    "estimate": (0.0, 0.5, 1.0, 2.0, 4.0, 8.0),
}
"""Levels of the full run: white-noise std (m, m/s) in the control law; scale of the VIO-like
model in the estimate."""
QUICK_LEVELS = {"control": (0.05,), "estimate": (0.0, 1.0)}
FULL_TRIALS = 50
"""Trials per level and mode of the full run."""
PROTOCOLS = ("control", "estimate")
MODES = ("oneshot", "avp")
_LABEL = {"oneshot": "one-shot", "avp": "AVP"}
_COLOUR = {"oneshot": "tab:red", "avp": "tab:blue"}
_UNIT = {"control": "std", "estimate": "scale"}
Key = tuple[str, float, str]


def _task(protocol: str, level: float, mode: str, detection: str, seed: int) -> EpisodeTask:
    if protocol == "control":
        return EpisodeTask(DISTANCE, mode, detection, seed, noise_std=level, noise_in="control")
    return EpisodeTask(DISTANCE, mode, detection, seed, noise_scale=level)


def _key(r: dict[str, Any]) -> Key:
    protocol = str(r.get("noise_in", "estimate"))
    level = r["noise_std"] if protocol == "control" else r["noise_scale"]
    return (protocol, float(level), str(r["mode"]))


def _cells(rows: list[dict[str, Any]]) -> dict[Key, list[dict[str, Any]]]:
    by: dict[Key, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(_key(r), []).append(r)
    return by


def _tracking(rows: list[dict[str, Any]]) -> tuple[float, float, float]:
    return mean_ci([r["tracking_rmse_m"] for r in rows])


def _errors(rows: list[dict[str, Any]]) -> int:
    return sum(r["exit_status"] == "error" for r in rows)


def _level(protocol: str, level: float) -> str:
    return f"{protocol}, {_UNIT[protocol]} {level:g}"


def _at_least_as_good(by: dict[Key, list[dict[str, Any]]], protocol: str, level: float) -> bool:
    """AVP's success rate and interception error at least as good as one-shot's."""
    a, o = by[(protocol, level, "avp")], by[(protocol, level, "oneshot")]
    (ma, _), (mo, _) = interception(a), interception(o)
    better = ma <= mo or (math.isinf(ma) and math.isinf(mo))
    return success_ci(a)[0] >= success_ci(o)[0] and better


def _comparisons(by: dict[Key, list[dict[str, Any]]]) -> list[Comparison]:
    out = []
    for (protocol, level, mode), rows in sorted(by.items()):
        who = f"{_LABEL[mode]}, {_level(protocol, level)}"
        m, lo, hi = _tracking(rows)
        n_err = _errors(rows)
        rate, slo, shi = success_ci(rows)
        note = "paper: figure only" + (f"; {n_err} loop error(s), not averaged" if n_err else "")
        out.append(
            Comparison(
                f"tracking RMSE, {who}", m, None, "m", ci_or_none(lo, hi), len(rows) - n_err, note
            )
        )
        out.append(
            Comparison(f"success, {who}", 100 * rate, None, "%", (100 * slo, 100 * shi), len(rows))
        )
        out.append(interception_comparison(who, rows))
    for protocol in sorted({p for p, _, _ in by}):
        levels = sorted({lv for p, lv, _ in by if p == protocol})
        perched = [
            lv for lv in levels if max(success_ci(by[(protocol, lv, m)])[0] for m in MODES) > 0.0
        ]
        good = [lv for lv in perched if _at_least_as_good(by, protocol, lv)]
        out.append(
            Comparison(
                f"{protocol}: levels where either mode perches with AVP's success and "
                "interception at least one-shot's",
                f"{len(good)} of {len(perched)}",
                "all (AVP more robust)",
            )
        )
    return out


def _figure(by: dict[Key, list[dict[str, Any]]]) -> Any:
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for row, protocol in enumerate(PROTOCOLS):
        levels = sorted({lv for p, lv, _ in by if p == protocol})
        if not levels:
            continue
        ax, bx, cx = axes[row]
        for mode in MODES:
            st = np.array([_tracking(by[(protocol, s, mode)]) for s in levels])
            ax.plot(levels, st[:, 0], "o-", color=_COLOUR[mode], label=_LABEL[mode])
            ax.fill_between(levels, st[:, 1], st[:, 2], color=_COLOUR[mode], alpha=0.2)
            sc = np.array([success_ci(by[(protocol, s, mode)]) for s in levels])
            bx.plot(levels, 100 * sc[:, 0], "o-", color=_COLOUR[mode], label=_LABEL[mode])
            bx.fill_between(levels, 100 * sc[:, 1], 100 * sc[:, 2], color=_COLOUR[mode], alpha=0.2)
            med = [interception(by[(protocol, s, mode)])[0] for s in levels]
            cx.plot(
                levels,
                [100 * v if math.isfinite(v) else np.nan for v in med],
                "o-",
                color=_COLOUR[mode],
                label=_LABEL[mode],
            )
        unit = (
            "white std (m, m/s), control law only"
            if protocol == "control"
            else ("scale of the VIO-like model")
        )
        for a in (ax, bx, cx):
            a.set_xscale("symlog", linthresh=0.01 if protocol == "control" else 0.5)
            a.set_xlim(left=0.0)
            a.set_xlabel(unit)
        ax.set_yscale("log")
        ax.set_ylabel("tracking RMSE (m)")
        ax.set_title(f"{protocol}: tracking RMSE, mean and 95 % CI")
        ax.legend()
        bx.set_ylabel("success (%)")
        bx.set_ylim(-5, 105)
        bx.set_title(f"{protocol}: perch success, Wilson 95 % CI")
        cx.set_ylabel("median in-plane error (cm)")
        cx.set_title(f"{protocol}: interception (miss = infinite)")
    fig.suptitle(f'Sensor noise (figure "Sensor noise"): {DISTANCE:g} m, 90 deg pad')
    fig.tight_layout()
    return fig


def _summary(by: dict[Key, list[dict[str, Any]]], trials: int) -> str:
    parts = []
    for protocol in PROTOCOLS:
        levels = sorted({lv for p, lv, _ in by if p == protocol})
        if not levels:
            continue

        def cell(lv: float, mode: str, protocol: str = protocol) -> str:
            rows = by[(protocol, lv, mode)]
            med = interception(rows)[0]
            err = f"{100 * med:.1f} cm" if math.isfinite(med) else "miss"
            return (
                f"{_LABEL[mode]} {100 * _tracking(rows)[0]:.1f} cm tracking, "
                f"{100 * success_ci(rows)[0]:.0f} % perched, median error {err}"
            )

        curve = "; ".join(
            f"{_UNIT[protocol]} {lv:g}: {cell(lv, 'oneshot')} / {cell(lv, 'avp')}" for lv in levels
        )
        perched = [
            lv for lv in levels if max(success_ci(by[(protocol, lv, m)])[0] for m in MODES) > 0
        ]
        good = [lv for lv in perched if _at_least_as_good(by, protocol, lv)]
        verdict = (
            "AVP's success and interception are at least one-shot's at every level where either "
            "perches, as the paper finds"
            if perched and len(good) == len(perched)
            else f"AVP is at least as good as one-shot (success and interception) at "
            f"{len(good)} of the {len(perched)} levels where either perches"
        )
        parts.append(f"Protocol {protocol} ({curve}): {verdict}.")
    return (
        f"Over {trials} trial(s) per level and mode, one-shot / AVP. "
        + " ".join(parts)
        + " The tracking RMSE measures the distance to the reference being flown: AVP's reference "
        "is replanned from the (noisy) estimate at every switch, so it can be the larger while "
        "AVP perches more often and closer to the centre; the success rate and the interception "
        "error are the measures of robustness. The paper gives no numbers for its figure and does "
        "not say what its 0-1 variances perturb or in which units."
    )


def run(config: RunConfig) -> ExperimentOutput:
    """Sweep the estimate noise for one-shot and AVP (module docstring)."""
    trials = config.trials_or(FULL_TRIALS, 1)
    levels = QUICK_LEVELS if config.quick else LEVELS
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    tasks = [
        _task(protocol, lv, m, detection, s)
        for protocol in PROTOCOLS
        for lv in levels[protocol]
        for m in MODES
        for s in seeds
    ]
    rows = config.executor.map(run_task, tasks, desc="noise")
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
            "trials per level": trials,
            "control std": " ".join(f"{s:g}" for s in levels["control"]),
            "estimate scale": " ".join(f"{s:g}" for s in levels["estimate"]),
            "distance m": DISTANCE,
            "inclination deg": 90.0,
            "detection": detection,
            "seed": config.seed,
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="noise",
    title='Robustness to the state-estimate error, two protocols (figure "Sensor noise")',
    paper_ref='figure "Sensor noise" (fig:Sensor_noise)',
    run=run,
)
