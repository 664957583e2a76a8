"""Closed-loop episodes as experiment tasks, shared by the experiments "anticipation" (table
"anti error"), "oneshot-vs-avp" (table "sim center error") and "noise" (figure "Sensor noise").

A task is one :func:`avp_opt.avp.run_episode` of a 90-degree pad straight ahead of the start
(``scenario_from_flags(distance, incline_deg)``), described by a picklable :class:`EpisodeTask`
that carries its own seed; :func:`run_task` (module level, so other processes can import it)
flies it and returns one flat, deterministic table row (no wall-clock figures). An episode that
raises instead of ending with an :class:`~avp_opt.avp.ExitStatus` (the loop can reject a noisy
anticipated start with a ``ScenarioError``) becomes a row with ``exit_status = "error"``, its
message, and NaN metrics: it is counted, never dropped.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..avp import AvpSettings, EpisodeResult, run_episode
from ..avp.settings import VIO_NOISE
from ..errors import AvpError
from ..scenario import Scenario, scenario_from_flags
from ..sim.estimator import EstimatorNoise
from .base import Comparison
from .stats import mean_ci, wilson_ci

__all__ = [
    "AXES",
    "PAD_DIRECTIONS",
    "EpisodeTask",
    "ci_or_none",
    "episode_row",
    "episode_settings",
    "first_detection_error",
    "no_anticipation_errors",
    "pad_velocity",
    "rms_ci",
    "run_task",
    "scenario_for",
    "interception",
    "interception_comparison",
    "success_ci",
]

AXES = ("x", "y", "z")
_PAD_AXES = ("normal", "upslope", "lateral")
_NAN = float("nan")


@dataclass(frozen=True)
class EpisodeTask:
    """One closed-loop episode: ``distance`` (m) to a pad of ``incline_deg`` (deg), the loop
    ``mode`` ("oneshot" or "avp"), the ``detection`` ("analytic" or "rendered"), the ``seed``, and
    the estimate noise: ``None`` for the default VIO-like noise
    (:data:`avp_opt.avp.settings.VIO_NOISE`), else the ``std`` of
    :meth:`EstimatorNoise.scaled` (m on position, m/s on velocity, a tenth in rad and rad/s on
    attitude and body rate)."""

    distance: float
    mode: str
    detection: str
    seed: int
    noise_std: float | None = None
    incline_deg: float = 90.0
    fov: str | None = None
    """``None``: the scenario's default FoV step; ``"off"``: no FoV step; else a
    ``planner.fov_method`` (``"passes"``, ``"scp"``, ``"look-at"``)."""
    lateral: float = 0.0
    """The pad this far to the side of the start (``lateral`` of
    :func:`~avp_opt.scenario.scenario_from_flags`), m."""
    noise_scale: float | None = None
    """With ``noise_std`` None: the default VIO-like model times this
    (:meth:`EstimatorNoise.times`); None: the model itself."""
    noise_in: str = "estimate"
    """Where the noise acts (:attr:`AvpSettings.noise_in`: ``"control"`` is the paper's
    protocol)."""
    height: float = 0.0
    """The pad this much above the start, m."""
    pad_speed: float = 0.0
    """The pad's speed, m/s (issue 21: a moving pad; 0: static)."""
    pad_direction: str = "lateral"
    """Where it moves (:data:`PAD_DIRECTIONS`): ``"lateral"``, along the pad's lateral axis
    (across the approach); ``"toward"``, from the pad towards the start (along the approach)."""
    oneshot_hover_s: float = 0.0
    """The one-shot's hover before its plan (:attr:`AvpSettings.oneshot_hover_s`), s."""


PAD_DIRECTIONS = ("lateral", "toward")
"""The directions of :attr:`EpisodeTask.pad_direction`."""


def pad_velocity(scenario: Scenario, speed: float, direction: str) -> tuple[float, float, float]:
    """The velocity (m/s, world) of a pad of ``scenario`` moving at ``speed`` (m/s) in
    ``direction`` (:attr:`EpisodeTask.pad_direction`)."""
    if direction == "lateral":
        u = np.asarray(scenario.pad.lateral, float)
    elif direction == "toward":
        u = np.subtract(scenario.start.position, scenario.target.position)
        u = u / np.linalg.norm(u)
    else:
        raise ValueError(f"pad direction must be one of {PAD_DIRECTIONS}, got {direction!r}")
    vx, vy, vz = (float(speed * x) for x in u)
    return vx, vy, vz


def scenario_for(task: EpisodeTask) -> Scenario:
    """The task's scenario: the pad ``distance`` m ahead (``lateral`` m to the side), moving
    at ``pad_speed`` (:func:`pad_velocity`), the FoV step ``fov``, every other field the
    default."""
    sc = scenario_from_flags(
        distance=task.distance,
        incline_deg=task.incline_deg,
        lateral=task.lateral,
        height=task.height,
    )
    if task.pad_speed:
        v = pad_velocity(sc, task.pad_speed, task.pad_direction)
        sc = sc.replace(target=dataclasses.replace(sc.target, velocity=v))
    if task.fov is None:
        return sc
    pl = sc.planner
    planner = (
        dataclasses.replace(pl, fov=False)
        if task.fov == "off"
        else dataclasses.replace(pl, fov=True, fov_method=task.fov)
    )
    return sc.replace(planner=planner)


def episode_settings(task: EpisodeTask) -> AvpSettings:
    """The task's :class:`AvpSettings`: the defaults with its mode, detection and noise and no
    frames kept (the loop's backend is the default, :data:`avp_opt.solvers.DEFAULT_SOLVER`)."""
    s = AvpSettings(
        mode=task.mode,
        detection=task.detection,
        keep_frames=0,
        noise_in=task.noise_in,
        oneshot_hover_s=task.oneshot_hover_s,
    )
    if task.noise_std is not None:
        s = dataclasses.replace(s, noise=EstimatorNoise.scaled(task.noise_std))
    elif task.noise_scale is not None:
        s = dataclasses.replace(s, noise=VIO_NOISE.times(task.noise_scale))
    return s


def no_anticipation_errors(result: EpisodeResult) -> np.ndarray:
    """Per switch, the estimate at ``t_rp`` minus the true position at ``t_ex``, m, shape (k, 3):
    the start error of a plan made from ``x_n`` without eq. "anti" (its ablation)."""
    t = np.asarray(result.log.t)
    x_est = np.asarray(result.log.x_est)
    rows = []
    for p in result.plans:
        if p.switched and p.x_true_at_ex is not None:
            i = int(np.argmin(np.abs(t - p.t_rp)))
            rows.append(x_est[i] - p.x_true_at_ex)
    return np.asarray(rows, float).reshape(-1, 3)


def _rms_axes(d: np.ndarray) -> list[float]:
    if d.size == 0:
        return [_NAN] * 3
    return [float(v) for v in np.sqrt(np.mean(d**2, axis=0))]


def first_detection_error(result: EpisodeResult, scenario: Scenario) -> dict[str, float]:
    """The first detection's pad centre minus the true one in pad axes, m: the target of the
    one-shot plan (and of AVP's first), keys ``first_det_{normal,upslope,lateral}_m``."""
    if not result.log.observations:
        return {f"first_det_{k}_m": _NAN for k in _PAD_AXES}
    e = result.log.observations[0].position - np.asarray(scenario.target.position, float)
    pad = scenario.pad
    axes = {"normal": pad.normal, "upslope": pad.upslope, "lateral": pad.lateral}
    return {f"first_det_{k}_m": float(e @ axes[k]) for k in _PAD_AXES}


def episode_row(
    task: EpisodeTask, scenario: Scenario, result: EpisodeResult | None, error: str = ""
) -> dict[str, Any]:
    """The row of :func:`run_task` for the episode ``result`` of ``task`` flown on ``scenario``,
    or, when ``result`` is None, the failure row that reports ``error``."""
    row: dict[str, Any] = {
        "distance_m": task.distance,
        "mode": task.mode,
        "detection": task.detection,
        "noise_std": "vio" if task.noise_std is None else task.noise_std,
        "seed": task.seed,
    }
    if task.noise_scale is not None or task.noise_in != "estimate":
        row.update(noise_scale=task.noise_scale, noise_in=task.noise_in)
    if task.height:
        row.update(height_m=task.height)
    if task.pad_speed:
        row.update(pad_speed_mps=task.pad_speed, pad_direction=task.pad_direction)
    if task.fov is not None or task.lateral or task.incline_deg != 90.0:
        row.update(incline_deg=task.incline_deg, lateral_m=task.lateral, fov=task.fov or "default")
    if result is None:
        row.update(exit_status="error", success=False, failed=error)
        for k in ("err_lateral_m", "err_upslope_m", "err_normal_m", "tracking_rmse_m"):
            row[k] = _NAN
        for prefix in ("tracking", "anti", "noanti"):
            row.update({f"{prefix}_{a}_m": _NAN for a in AXES})
        row.update(switches=0, replan_failures=0, visibility_time=_NAN, contact_time_s=_NAN)
        row.update(frames_detected=_NAN, frames=0)
        row.update({f"first_det_{k}_m": _NAN for k in _PAD_AXES})
        row.update(path_length_m=_NAN, pad_error_normal_m=_NAN, aim_depth_m=_NAN)
        return row
    ie, tr = result.interception_error, result.tracking_rmse
    row.update(
        exit_status=result.exit_status.value,
        success=result.success,
        failed="; ".join(result.failed_criteria),
        err_lateral_m=ie["lateral"],
        err_upslope_m=ie["upslope"],
        err_normal_m=ie["normal"],
        tracking_rmse_m=float(math.sqrt(sum(tr[a] ** 2 for a in AXES))),
    )
    row.update({f"tracking_{a}_m": tr[a] for a in AXES})
    row.update({f"anti_{a}_m": result.anticipation_rmse[a] for a in AXES})
    no_anti = _rms_axes(no_anticipation_errors(result))
    row.update({f"noanti_{a}_m": v for a, v in zip(AXES, no_anti, strict=True)})
    row.update(
        switches=result.replans,
        replan_failures=result.replan_failures,
        visibility_time=result.visibility["time"],
        contact_time_s=result.contact_time_s,
    )
    seen = [ok for _, ok in result.log.detections]
    # the paper's protocol for the FoV tables: the share of the camera frames (one per
    # detection attempt, at detection_hz, from the first plan to the end) with the tag detected
    row.update(frames_detected=float(np.mean(seen)) if seen else _NAN, frames=len(seen))
    row.update(first_detection_error(result, scenario))
    row.update(
        path_length_m=result.path_length_m,
        pad_error_normal_m=result.pad_estimate["error_normal_m"],
        aim_depth_m=result.pad_estimate["aim_depth_m"],
    )
    return row


def run_task(task: EpisodeTask) -> dict[str, Any]:
    """Fly ``task`` and return its row: the task's fields, ``exit_status``, ``success``, the
    interception error in pad axes (``err_lateral_m`` = the paper's s2, ``err_upslope_m`` = s3,
    ``err_normal_m``), the tracking RMSE per axis and in 3-D (m), the anticipation RMSE per axis
    (``anti_*``, eq. "anti") and the same without anticipation (``noanti_*``), m, the number of
    switches and failed replans, the share of time in view, the contact time (s) and the first
    detection's error in pad axes (:func:`first_detection_error`, m)."""
    scenario = scenario_for(task)
    try:
        result = run_episode(scenario, episode_settings(task), seed=task.seed)
    except AvpError as e:
        return episode_row(task, scenario, None, f"{type(e).__name__}: {e}")
    return episode_row(task, scenario, result)


def _inplane(r: dict[str, Any]) -> float:
    return math.hypot(float(r["err_lateral_m"]), float(r["err_upslope_m"]))


def interception(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """``(median, rms)`` of the in-plane interception error, m: the median over all episodes, a
    miss (no perch) counting as infinite; the RMS over the contacts."""
    med = [(_inplane(r) if r["success"] else math.inf) for r in rows]
    hits = [_inplane(r) for r in rows if r["exit_status"] == "contact"]
    median = float(np.median(med)) if med else math.nan
    rms = float(math.sqrt(np.mean(np.square(hits)))) if hits else math.nan
    return median, rms


def interception_comparison(who: str, rows: list[dict[str, Any]]) -> Comparison:
    """The ``interception error, {who}`` row of ``rows``: the median of :func:`interception`,
    its RMS over the contacts in the note."""
    med, rms = interception(rows)
    return Comparison(
        f"interception error, {who}",
        med,
        None,
        "m",
        None,
        len(rows),
        f"median in-plane, a miss infinite; RMS over contacts {rms:.3f} m",
    )


def rms_ci(values: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """Root mean square of the finite ``values`` and its interval ``(rms, low, high)``: the
    Student-t interval of the mean square (:func:`mean_ci` of the squares), square-rooted
    (a monotone map, so the coverage is that of the mean square's interval; a negative lower
    bound becomes 0)."""
    sq = [v * v for v in values if math.isfinite(v)]
    m, lo, hi = mean_ci(sq, level)
    if not math.isfinite(m):
        return _NAN, _NAN, _NAN
    if not math.isfinite(lo):
        return math.sqrt(m), _NAN, _NAN
    return math.sqrt(m), math.sqrt(max(lo, 0.0)), math.sqrt(hi)


def success_ci(rows: Sequence[dict[str, Any]]) -> tuple[float, float, float]:
    """Success rate of ``rows`` and its Wilson interval ``(rate, low, high)``."""
    return wilson_ci(sum(bool(r["success"]) for r in rows), len(rows))


def ci_or_none(low: float, high: float) -> tuple[float, float] | None:
    """``(low, high)`` when both are finite (two trials or more), else ``None``."""
    return (low, high) if math.isfinite(low) and math.isfinite(high) else None
