"""Figure "Sensor noise" (``fig:Sensor_noise``): tracking RMSE against the state-estimate noise,
one-shot and AVP.

The paper injects zero-mean Gaussian noise "with different variances ranging from 0-1" into the
state estimate of the controller (eq. "control"), perches on a 90-degree pad 1.7 m away, 5
trials per level, and plots the tracking RMSE between the planned and the true path. We inject
:meth:`~avp_opt.sim.estimator.EstimatorNoise.scaled` noise of standard deviation ``std`` (m on
position, m/s on velocity, ``0.1 std`` rad and rad/s on attitude and body rate; the paper gives
no units) at 300 Hz, and report the 3-D tracking RMSE ``sqrt(sum_axis RMSE_axis^2)`` of the true
position against the reference being flown (m), mean and 95 % Student-t interval over the
episodes that ended (an episode whose loop raised is counted as a failure, not averaged), and
the success rate with its Wilson interval. One-shot and AVP, and every level, share the trial's
seed.

Full run: 5 trials (the paper's) at std 0, 0.01, 0.02, 0.05, 0.1, 0.25 and 1, rendered detection
(dense where our vehicle stops perching, up to the paper's 1).
``--quick``: 1 trial at std 0 and 0.05 with the analytic detector.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import EpisodeTask, ci_or_none, run_task, success_ci
from .executor import task_seeds
from .stats import mean_ci

__all__ = ["DISTANCE", "EXPERIMENT", "LEVELS", "run"]

DISTANCE = 1.7
"""Distance to the pad, m (the paper's)."""
LEVELS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.25, 1.0)
"""Estimate-noise standard deviations of the full run (m, m/s)."""
QUICK_LEVELS = (0.0, 0.05)
MODES = ("oneshot", "avp")
_LABEL = {"oneshot": "one-shot", "avp": "AVP"}
_COLOUR = {"oneshot": "tab:red", "avp": "tab:blue"}


def _cells(rows: list[dict[str, Any]]) -> dict[tuple[float, str], list[dict[str, Any]]]:
    by: dict[tuple[float, str], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((float(r["noise_std"]), r["mode"]), []).append(r)
    return by


def _tracking(rows: list[dict[str, Any]]) -> tuple[float, float, float]:
    return mean_ci([r["tracking_rmse_m"] for r in rows])


def _errors(rows: list[dict[str, Any]]) -> int:
    return sum(r["exit_status"] == "error" for r in rows)


def _comparisons(by: dict[tuple[float, str], list[dict[str, Any]]]) -> list[Comparison]:
    out = []
    for (std, mode), rows in sorted(by.items()):
        m, lo, hi = _tracking(rows)
        n_err = _errors(rows)
        rate, slo, shi = success_ci(rows)
        note = f"success {100 * rate:.0f} % ({100 * slo:.0f}..{100 * shi:.0f})"
        if n_err:
            note += f"; {n_err} loop error(s), not averaged"
        out.append(
            Comparison(
                f"tracking RMSE, {_LABEL[mode]}, std {std:g}",
                m,
                None,
                "m",
                ci_or_none(lo, hi),
                len(rows) - n_err,
                note + "; paper: figure only",
            )
        )
    levels = sorted({s for s, _ in by if s > 0})
    lower = [s for s in levels if _tracking(by[(s, "avp")])[0] < _tracking(by[(s, "oneshot")])[0]]
    out.append(
        Comparison(
            "levels > 0 where AVP tracks better than one-shot",
            f"{len(lower)} of {len(levels)}",
            "all (AVP more robust)",
        )
    )
    return out


def _figure(by: dict[tuple[float, str], list[dict[str, Any]]]) -> Any:
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8))
    levels = sorted({s for s, _ in by})
    for mode in MODES:
        st = np.array([_tracking(by[(s, mode)]) for s in levels])
        ax.plot(levels, st[:, 0], "o-", color=_COLOUR[mode], label=_LABEL[mode])
        ax.fill_between(levels, st[:, 1], st[:, 2], color=_COLOUR[mode], alpha=0.2)
        sc = np.array([success_ci(by[(s, mode)]) for s in levels])
        bx.plot(levels, 100 * sc[:, 0], "o-", color=_COLOUR[mode], label=_LABEL[mode])
        bx.fill_between(levels, 100 * sc[:, 1], 100 * sc[:, 2], color=_COLOUR[mode], alpha=0.2)
    for a in (ax, bx):
        a.set_xscale("symlog", linthresh=0.01)
        a.set_xlim(left=0.0)
    ax.set_yscale("log")
    ax.set_xlabel("estimate noise std (m, m/s)")
    ax.set_ylabel("tracking RMSE (m)")
    ax.set_title("tracking RMSE, mean and 95 % CI")
    ax.legend()
    bx.set_xlabel("estimate noise std (m, m/s)")
    bx.set_ylabel("success (%)")
    bx.set_ylim(-5, 105)
    bx.set_title("perch success, Wilson 95 % CI")
    fig.suptitle(f'Sensor noise (figure "Sensor noise"): {DISTANCE:g} m, 90 deg pad')
    fig.tight_layout()
    return fig


def _summary(by: dict[tuple[float, str], list[dict[str, Any]]], trials: int) -> str:
    levels = sorted({s for s, _ in by})
    pos = [s for s in levels if s > 0]
    track = {(s, m): _tracking(by[(s, m)])[0] for s in levels for m in MODES}
    lower = [s for s in pos if track[(s, "avp")] < track[(s, "oneshot")]]
    curve = "; ".join(
        f"std {s:g}: one-shot {100 * track[(s, 'oneshot')]:.1f} cm "
        f"({100 * success_ci(by[(s, 'oneshot')])[0]:.0f} % perched), AVP "
        f"{100 * track[(s, 'avp')]:.1f} cm ({100 * success_ci(by[(s, 'avp')])[0]:.0f} %)"
        for s in levels
    )

    def grows(mode: str) -> bool:
        v = [track[(s, mode)] for s in levels if math.isfinite(track[(s, mode)])]
        return len(v) > 1 and all(b > a for a, b in zip(v, v[1:], strict=False))

    growth = [_LABEL[m] for m in MODES if grows(m)]
    grow_text = (
        f"Like the paper, the tracking error grows with the injected noise ({' and '.join(growth)})"
        if growth
        else "Unlike the paper, the tracking error does not grow steadily with the noise"
    )
    if pos and len(lower) == len(pos):
        verdict = "AVP tracks better than one-shot at every level, as in the paper."
    else:
        verdict = (
            f"Unlike the paper, AVP tracks better than one-shot at only {len(lower)} of "
            f"{len(pos)} noisy level(s): AVP replans from the noisy estimate, so every new "
            "reference starts where the estimate, not the vehicle, is, and the error against "
            "the reference being flown inherits the estimate noise at each switch, while the "
            "one-shot reference is smooth and the vehicle's dynamics filter the noise."
        )
    errors = sum(_errors(by[(s, m)]) for s in levels for m in MODES)
    ended = [float(r["noise_std"]) for r in _rows_of(by, "avp") if r["exit_status"] != "error"]
    raised = (
        f" {errors} episode(s) ended with the loop raising instead of an exit status (the "
        "anticipated start from a noisy estimate lands behind the pad plane and the scenario "
        "check rejects it); they count as failures and are not averaged, and the largest "
        f"level at which an AVP episode still ended normally is std {max(ended, default=0):g}."
        if errors
        else ""
    )
    bad = [s for s in pos if all(success_ci(by[(s, m)])[0] < 0.5 for m in MODES)]
    rarely = (
        f" From std {bad[0]:g} on, both modes perch in fewer than half of the trials, so the "
        "paper's 0-1 range probably stands for a smaller noise than ours."
        if bad
        else ""
    )
    return (
        f"Over {trials} trial(s) per level, the 3-D tracking RMSE is {curve}. {grow_text}. "
        f"{verdict}{raised} Where we differ and why: our noise is white at 300 Hz on "
        "position and velocity (and a tenth of it on attitude and rate), while the paper "
        "does not say what it perturbs, in which units, or whether 0-1 are variances or "
        f"deviations, and its figure gives no numbers to compare against.{rarely}"
    )


def _rows_of(by: dict[tuple[float, str], list[dict[str, Any]]], mode: str) -> list[dict[str, Any]]:
    """All rows of ``mode``, every level."""
    return [r for (_, m), rows in sorted(by.items()) if m == mode for r in rows]


def run(config: RunConfig) -> ExperimentOutput:
    """Sweep the estimate noise for one-shot and AVP (module docstring)."""
    trials = config.trials_or(5, 1)
    levels = QUICK_LEVELS if config.quick else LEVELS
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    tasks = [
        EpisodeTask(DISTANCE, m, detection, s, noise_std=std)
        for std in levels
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
            "noise std": " ".join(f"{s:g}" for s in levels),
            "distance m": DISTANCE,
            "inclination deg": 90.0,
            "detection": detection,
            "seed": config.seed,
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="noise",
    title='Tracking RMSE against the state-estimate noise (figure "Sensor noise")',
    paper_ref='figure "Sensor noise" (fig:Sensor_noise)',
    run=run,
)
