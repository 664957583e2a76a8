"""Table "sim center error" (``tab:sim_center_error``): where the vehicle meets the pad, one-shot
against AVP, and how often it perches.

For each distance (1.5, 3.5, 7.5 m from a 90-degree pad) and mode, the paper's number is the
RMSE over trials of the contact point's offset from the pad centre along the two in-plane axes,
s2 (our ``lateral``) and s3 (our ``upslope``). Ours is the same RMS over the episodes that made
contact, with the interval of :func:`~avp_opt.experiments.closed_loop.rms_ci`; the success rate
(contact on the pad with the criteria of :class:`~avp_opt.avp.SuccessCriteria`) gets a Wilson
interval. One-shot and AVP share the seed of a trial, so they start from the same first
detection. The tracking RMSE per axis is set beside the real-flight table "avp oneshot"
(``tab:avp_oneshot``, Vicon localisation, 1.5 and 3.5 m; we do not fly its 4.5 m).

Full run: 5 trials per cell (the paper's count), rendered detection, the default VIO-like
estimate noise. ``--quick``: 1 trial at 1.5 m with the analytic detector.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .closed_loop import AXES, EpisodeTask, ci_or_none, rms_ci, run_task, success_ci
from .executor import task_seeds
from .stats import mean_ci

__all__ = ["EXPERIMENT", "PAPER_SIM", "PAPER_REAL", "run"]

MODES = ("oneshot", "avp")
DISTANCES = (1.5, 3.5, 7.5)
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


def _cells(rows: list[dict[str, Any]]) -> dict[tuple[float, str], list[dict[str, Any]]]:
    by: dict[tuple[float, str], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((float(r["distance_m"]), r["mode"]), []).append(r)
    return by


def _contacts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["exit_status"] == "contact"]


def _comparisons(by: dict[tuple[float, str], list[dict[str, Any]]]) -> list[Comparison]:
    out = []
    for (d, mode), rows in by.items():
        hits = _contacts(rows)
        who = f"{_LABEL[mode]}, {d:g} m"
        for axis, key in _KEY.items():
            rms, lo, hi = rms_ci([r[key] for r in hits])
            real = PAPER_REAL.get((axis, d, mode))
            note = "RMS over contacts" + ("" if real is None else f"; real flights: {real:g} m")
            out.append(
                Comparison(
                    f"{axis} error, {who}",
                    rms,
                    PAPER_SIM[(axis, d, mode)],
                    "m",
                    ci_or_none(lo, hi),
                    len(hits),
                    note,
                )
            )
        rate, lo, hi = success_ci(rows)
        out.append(
            Comparison(
                f"success rate, {who}",
                100.0 * rate,
                None,
                "%",
                (100.0 * lo, 100.0 * hi),
                len(rows),
                "Wilson; not tabled by the paper",
            )
        )
    for (d, mode), rows in by.items():
        for a in AXES:
            if (a, d, mode) not in PAPER_REAL:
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


def _figure(by: dict[tuple[float, str], list[dict[str, Any]]]) -> Any:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    dists = sorted({d for d, _ in by})
    markers = dict(zip(DISTANCES, "o^s", strict=True))
    colours = {"oneshot": "tab:red", "avp": "tab:blue"}
    ax = axes[0]
    ax.add_patch(plt.Circle((0, 0), 15.0, fill=False, ls="--", color="0.5"))
    for (d, mode), rows in sorted(by.items()):
        hits = _contacts(rows)
        ax.scatter(
            [100 * r["err_lateral_m"] for r in hits],
            [100 * r["err_upslope_m"] for r in hits],
            c=colours[mode],
            marker=markers.get(d, "o"),
            label=f"{_LABEL[mode]} {d:g} m",
            alpha=0.8,
        )
    ax.set_aspect("equal")
    ax.set_xlim(-20, 20)
    ax.set_ylim(-20, 20)
    ax.set_xlabel("s2, lateral (cm)")
    ax.set_ylabel("s3, up-slope (cm)")
    ax.set_title("contact points (pad: dashed)")
    ax.legend(fontsize=6, loc="lower left", ncol=2)
    pos = np.arange(len(dists))
    for ax, axis in zip(axes[1:], _KEY, strict=True):
        for shift, mode in ((-0.2, "oneshot"), (0.2, "avp")):
            st = [rms_ci([r[_KEY[axis]] for r in _contacts(by[(d, mode)])]) for d in dists]
            m = np.array([s[0] for s in st])
            err = np.nan_to_num(np.array([[s[0] - s[1], s[2] - s[0]] for s in st]).T)
            ax.bar(pos + shift, 100 * m, 0.4, yerr=100 * err, color=colours[mode], alpha=0.7)
            paper = [PAPER_SIM[(axis, d, mode)] for d in dists]
            ax.plot(pos + shift, 100 * np.array(paper), "k*", ms=10)
        ax.set_xticks(pos, [f"{d:g} m" for d in dists])
        ax.set_ylabel(f"{axis} RMS error (cm)")
        ax.set_title(f"{axis}: bars ours (95 % CI), stars the paper")
    fig.suptitle('Interception error, one-shot (red) vs AVP (blue) (table "sim center error")')
    fig.tight_layout()
    return fig


def _summary(by: dict[tuple[float, str], list[dict[str, Any]]], trials: int) -> str:
    dists = sorted({d for d, _ in by})

    def inplane(d: float, mode: str) -> float:
        hits = _contacts(by[(d, mode)])
        return math.hypot(
            rms_ci([r["err_lateral_m"] for r in hits])[0],
            rms_ci([r["err_upslope_m"] for r in hits])[0],
        )

    def rate(d: float, mode: str) -> float:
        return 100 * success_ci(by[(d, mode)])[0]

    cells = "; ".join(
        f"{d:g} m: one-shot {100 * inplane(d, 'oneshot'):.1f} cm, AVP "
        f"{100 * inplane(d, 'avp'):.1f} cm, success {rate(d, 'oneshot'):.0f} % / "
        f"{rate(d, 'avp'):.0f} %"
        for d in dists
    )
    better = sum(inplane(d, "avp") < inplane(d, "oneshot") for d in dists)
    gaps = [inplane(d, "oneshot") - inplane(d, "avp") for d in dists]
    widens = len(gaps) > 1 and all(b > a for a, b in zip(gaps, gaps[1:], strict=False))
    gap = "the gap widens with the distance" if widens else "but the gap does not widen steadily"
    often = all(rate(d, "avp") >= rate(d, "oneshot") for d in dists)
    oneshot = [r for d in dists for r in by[(d, "oneshot")]]
    misses = sum(r["exit_status"] == "timeout" for r in oneshot)
    s2 = max(rms_ci([r["err_lateral_m"] for r in _contacts(by[(d, "avp")])])[0] for d in dists)
    rng = ", ".join(
        f"{100 * mean_ci([r['first_det_normal_m'] for r in by[(d, 'oneshot')]])[0]:+.1f}"
        for d in dists
    )
    return (
        f"Over {trials} trial(s) per cell (rendered AprilTag detection in the full run, "
        f"VIO-like estimate noise), the in-plane RMS interception error (over the contacts) "
        f"and the success rates are {cells}. AVP meets the pad closer to its centre than "
        f"one-shot at {better} of {len(dists)} distance(s) and perches "
        f"{'at least as often at every distance' if often else 'less often somewhere'}; "
        "like the paper, our errors are mostly along s3, "
        f"{gap}, and AVP's s3 error (a few cm) is of the paper's size. Where we differ: our s2 "
        "errors are much smaller than "
        f"the paper's (AVP at most {100 * s2:.1f} cm against 2-3 cm; our start is exactly "
        "aligned and nothing pushes the vehicle sideways), and our one-shot fails in a way "
        "the paper does not report. The one-shot plan aims at its single first detection, "
        "whose error along the pad normal (the range) is on average "
        f"{rng} cm at the distances above (positive: the pad estimated too near); the "
        "planned impact goes 0.3 m/s into the pad while sliding 2 m/s along it, so a range "
        "error moves the contact along s3 by several times itself (up when the pad is "
        "estimated too far), and when the pad is estimated more than about a "
        "centimetre too near, the touchdown acceleration turns the vehicle away before the "
        f"patch touches: {misses} of {len(oneshot)} one-shot episodes end that way, as a "
        "time-out. The sign of our rendered detector's range error changes with the "
        "distance, hence one-shot failures that do not grow monotonically with it. AVP "
        "re-detects at shorter range and replans, which removes most of that error. The "
        "paper's one-shot errors come from a detector and a simulator we do not have; the "
        "success criteria (a 0.15 m pad disc, b3 within 20 deg, speed bounds) are ours, the "
        "paper does not state its own."
    )


def run(config: RunConfig) -> ExperimentOutput:
    """Fly one-shot and AVP at each distance (module docstring) and compare."""
    trials = config.trials_or(5, 1)
    distances = (1.5,) if config.quick else DISTANCES
    detection = "analytic" if config.quick else "rendered"
    seeds = task_seeds(config.seed, trials)
    tasks = [EpisodeTask(d, m, detection, s) for d in distances for m in MODES for s in seeds]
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
            "distances m": " ".join(f"{d:g}" for d in distances),
            "inclination deg": 90.0,
            "detection": detection,
            "estimate noise": "VIO-like (5 mm, 2 cm/s)",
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
