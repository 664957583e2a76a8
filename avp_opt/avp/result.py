"""What an episode recorded and the metrics computed from it (the ``avp-opt simulate`` JSON)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import Scenario
from ..sim.controller import FlatReference
from ..sim.detection import PadObservation
from ..sim.dynamics import QuadState
from ..trajectory import Trajectory
from .episode_file import LOG_RATE_HZ, SCHEMA, json_ready, log_block
from .pad_filter import PadEstimate
from .settings import AvpSettings, SuccessCriteria
from .status import ExitStatus

__all__ = ["PlanRecord", "EpisodeLog", "EpisodeResult", "summarise", "SCHEMA"]


@dataclass
class PlanRecord:
    """One call of the planner inside the loop (the first plan has ``t_rp = t_ex = 0``)."""

    t_rp: float
    """Replanning start, s."""
    t_ex: float
    """Anticipated execution time (the new plan's ``t0``), s."""
    latency_s: float
    """Wall-clock time of the planner call, s."""
    ok: bool
    error: str = ""
    fov_requested: bool = False
    fov_points: int = 0
    fov_kept: int = 0
    extensions: int = 0
    duration_s: float = float("nan")
    switched: bool = False
    x_anticipated: np.ndarray | None = None
    """The anticipated position ``x_0`` of eq. "anti", m."""
    x_true_at_ex: np.ndarray | None = None
    """The true position at ``t_ex``, m."""
    aim_depth: float = float("nan")
    """Depth of the planned touchdown behind the estimated pad plane, m
    (:func:`~avp_opt.avp.pad_filter.touchdown_aim`)."""
    pad_estimate: PadEstimate | None = None
    """The pad estimate the plan aimed at."""

    @property
    def fov_dropped(self) -> bool:
        """The FoV constraint was asked for and at least one of its points was dropped."""
        return self.ok and self.fov_requested and self.fov_kept < self.fov_points


@dataclass
class EpisodeLog:
    """Samples at every physics step (truth, estimate, reference, applied inputs) and events."""

    t: list[float] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    R: list[np.ndarray] = field(default_factory=list)
    Omega: list[np.ndarray] = field(default_factory=list)
    x_est: list[np.ndarray] = field(default_factory=list)
    x_ref: list[np.ndarray] = field(default_factory=list)
    tau: list[float] = field(default_factory=list)
    M: list[np.ndarray] = field(default_factory=list)
    detections: list[tuple[float, bool]] = field(default_factory=list)
    observations: list[PadObservation] = field(default_factory=list)
    trajectories: list[Trajectory] = field(default_factory=list)
    switch_times: list[float] = field(default_factory=list)
    contact: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
    """``(t, p, v, R)`` at contact, interpolated within the step: ``p`` the contact point (the
    patch under the vehicle), ``v`` the centre of mass' velocity."""
    final: QuadState | None = None
    message: str = ""

    def record(
        self, truth: QuadState, est: QuadState, ref: FlatReference, tau: float, M: np.ndarray
    ) -> None:
        self.t.append(truth.t)
        self.x.append(truth.x)
        self.v.append(truth.v)
        self.R.append(truth.R)
        self.Omega.append(truth.Omega)
        self.x_est.append(est.x)
        self.x_ref.append(np.asarray(ref.x, float))
        self.tau.append(float(tau))
        self.M.append(np.asarray(M, float))


def _xyz(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


@dataclass(frozen=True)
class EpisodeResult:
    """The measured episode. ``as_dict(log=True)`` is the ``avp-opt simulate --json`` document
    (``avp_opt.episode/1``: the metrics and the log a viewer needs)."""

    mode: str
    detection: str
    seed: int
    exit_status: ExitStatus
    success: bool
    failed_criteria: tuple[str, ...]
    interception_error: dict[str, float]
    """Contact point minus the true pad centre in pad axes (``lateral``, ``upslope``, ``normal``,
    m); at the last state when there was no contact. A moving pad's centre is where it is then."""
    b3_angle_deg: float
    v_in: float
    """Speed into the pad at contact, m/s (relative to a moving pad)."""
    speed: float
    """Speed at contact, m/s (relative to a moving pad)."""
    contact_time_s: float
    visibility: dict[str, float]
    tracking_rmse: dict[str, float]
    anticipation_rmse: dict[str, float]
    replans: int
    replan_failures: int
    fov_dropped: int
    plan_latency_ms: dict[str, float]
    """Wall-clock latency of the replans (``p50``, ``p99``, ``max``) and of the first plan,
    made while hovering (``first_plan``), ms."""
    localisation_error_m: float
    """Distance between the last pad estimate used and the true pad centre (a moving pad's
    where it was at the estimate's last detection), m."""
    pad_estimate: dict[str, float]
    """The last pad estimate a flown plan aimed at: its error along the true normal in the frame
    the vehicle flies in (``error_normal_m``: the estimate minus the true pad centre minus the
    vehicle's own estimate error at the end; positive when the estimated plane is too near, in
    front of the true one), its standard deviation along the normal (``std_normal_m``), the
    depth of the planned touchdown behind it (``aim_depth_m``) and the detections fused
    (``detections``)."""
    path_length_m: float
    """Length of the flown path (the true centre of mass) to contact or the end, m."""
    message: str
    criteria: SuccessCriteria
    log: EpisodeLog = field(repr=False, compare=False)
    plans: tuple[PlanRecord, ...] = field(repr=False, compare=False)
    frames: tuple[tuple[float, np.ndarray, np.ndarray | None], ...] = field(
        repr=False, compare=False
    )
    scenario: Scenario | None = field(default=None, repr=False, compare=False)
    settings: AvpSettings | None = field(default=None, repr=False, compare=False)
    """The settings of the episode (``as_dict``'s ``settings`` block: with the seed and the
    scenario, what reproduces it); ``None``: unknown."""
    """The scenario flown (with the flight limits the loop added), the log's pad, camera and
    scenario blocks; ``None``: unknown."""

    def as_dict(self, log: bool = False, rate_hz: float = LOG_RATE_HZ) -> dict[str, Any]:
        """JSON-ready metrics (schema ``avp_opt.episode/1``), every number finite or ``None``.

        Parameters
        ----------
        log : bool
            Add the ``log`` a viewer needs (:func:`~avp_opt.avp.episode_file.log_block`: the
            true state at ``rate_hz``, the flown plans, the detections, the pad, camera and
            scenario); ``avp-opt simulate --json`` writes it. Off by default: the metrics
            alone, a few hundred bytes.
        rate_hz : float
            Sampling rate of the log's state samples, Hz (the physics samples decimated, the
            last one kept).
        """

        def clean(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        return {
            "schema": SCHEMA,
            "mode": self.mode,
            "detection": self.detection,
            "seed": self.seed,
            **(
                {"settings": json_ready(dataclasses.asdict(self.settings))}
                if self.settings is not None
                else {}
            ),
            "success": self.success,
            "exit_status": self.exit_status.value,
            "failed_criteria": list(self.failed_criteria),
            "interception_error": {k: clean(v) for k, v in self.interception_error.items()},
            "contact": {
                "time_s": clean(self.contact_time_s),
                "b3_angle_deg": clean(self.b3_angle_deg),
                "v_in": clean(self.v_in),
                "speed": clean(self.speed),
            },
            "success_criteria": {
                "radius_m": self.criteria.radius,
                "b3_angle_deg": self.criteria.b3_angle_deg,
                "v_in_range": [self.criteria.v_in_min, self.criteria.v_in_max],
                "speed_max": self.criteria.speed_max,
            },
            "visibility": {k: clean(v) for k, v in self.visibility.items()},
            "tracking_rmse": {k: clean(v) for k, v in self.tracking_rmse.items()},
            "anticipation_rmse": {k: clean(v) for k, v in self.anticipation_rmse.items()},
            "replans": self.replans,
            "replan_failures": self.replan_failures,
            "fov_dropped": self.fov_dropped,
            "plan_latency_ms": {k: clean(v) for k, v in self.plan_latency_ms.items()},
            "localisation_error_m": clean(self.localisation_error_m),
            "pad_estimate": {k: clean(v) for k, v in self.pad_estimate.items()},
            "path_length_m": clean(self.path_length_m),
            "message": self.message,
            **({"log": log_block(self, rate_hz)} if log else {}),
        }

    def table(self) -> str:
        """The metrics table printed by ``avp-opt simulate``."""
        ie, vis, tr, an, lat = (
            self.interception_error,
            self.visibility,
            self.tracking_rmse,
            self.anticipation_rmse,
            self.plan_latency_ms,
        )
        verdict = "SUCCESS" if self.success else "FAILURE"
        why = f" ({', '.join(self.failed_criteria)})" if self.failed_criteria else ""
        rows = [
            f"avp-opt simulate: {self.mode}, {self.detection} detection, seed {self.seed}",
            f"  outcome            {verdict}: {self.exit_status.value}{why}",
            f"  interception error lateral {ie['lateral']:+.3f} m, upslope {ie['upslope']:+.3f} m, "
            f"normal {ie['normal']:+.3f} m (pad radius {self.criteria.radius:g} m)",
            f"  at contact         t = {self.contact_time_s:.3f} s, b3 to normal "
            f"{self.b3_angle_deg:.1f} deg, v_in {self.v_in:.2f} m/s, speed {self.speed:.2f} m/s",
            f"  visibility         {100 * vis['time']:.0f} % of time, "
            f"{100 * vis['space']:.0f} % of path with the tag detected",
            f"  tracking RMSE      x {tr['x']:.4f}, y {tr['y']:.4f}, z {tr['z']:.4f} m",
            f"  anticipation RMSE  x {an['x']:.4f}, y {an['y']:.4f}, z {an['z']:.4f} m "
            f"over {self.replans} switches",
            f"  replans            {self.replans} ({self.replan_failures} failed, FoV points "
            f"dropped in {self.fov_dropped})",
            f"  plan latency       replans p50 {lat['p50']:.1f} ms, p99 {lat['p99']:.1f} ms; "
            f"first plan (hovering) {lat['first_plan']:.0f} ms",
            f"  pad estimate error {self.localisation_error_m:.3f} m (last estimate used; "
            f"{1e3 * self.pad_estimate['error_normal_m']:+.1f} mm along the normal, std "
            f"{1e3 * self.pad_estimate['std_normal_m']:.1f} mm, touchdown planned "
            f"{1e3 * self.pad_estimate['aim_depth_m']:.0f} mm behind it)",
            f"  path length        {self.path_length_m:.2f} m",
        ]
        if self.message:
            rows.append(f"  note               {self.message}")
        return "\n".join(rows)


def _visibility(lg: EpisodeLog, t_end: float) -> dict[str, float]:
    """Shares of time and of path length during which the last detection attempt succeeded."""
    if not lg.detections or t_end <= 0.0 or len(lg.t) < 2:
        return {"time": float("nan"), "space": float("nan")}
    t = np.asarray(lg.t)
    x = np.asarray(lg.x)
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    ticks = np.array([d[0] for d in lg.detections] + [t_end])
    seen = np.array([d[1] for d in lg.detections], dtype=bool)
    dur = np.clip(np.diff(ticks), 0.0, None)
    which = np.clip(np.searchsorted(ticks, t[:-1], side="right") - 1, 0, seen.size - 1)
    total = float(seg.sum())
    return {
        "time": float(np.sum(dur[seen]) / max(float(np.sum(dur)), 1e-12)),
        "space": float(np.sum(seg[seen[which]]) / total) if total > 0 else float("nan"),
    }


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def summarise(
    scenario: Scenario,
    settings: AvpSettings,
    seed: int,
    status: ExitStatus,
    lg: EpisodeLog,
    plans: list[PlanRecord],
    detector: object,
) -> EpisodeResult:
    """The metrics of a finished episode (see :class:`EpisodeResult`)."""
    crit = settings.criteria
    pad = scenario.pad
    if lg.contact is not None:
        t_c, x_c, v_c, R_c = lg.contact
    elif lg.final is not None:
        t_c, x_c, v_c, R_c = float("nan"), lg.final.x, lg.final.v, lg.final.R
    else:
        t_c, x_c, v_c, R_c = float("nan"), _nan3(), _nan3(), np.full((3, 3), np.nan)
    # a moving pad: its centre at the contact (or at the last state), the velocity relative to it
    t_end = float(t_c) if math.isfinite(t_c) else (lg.t[-1] if lg.t else 0.0)
    s_true = scenario.pad_centre_at(t_end)
    v_c = np.asarray(v_c, float) - np.asarray(scenario.target.velocity, float)
    e = x_c - s_true
    ie = {
        "lateral": float(e @ pad.lateral),
        "upslope": float(e @ pad.upslope),
        "normal": float(e @ pad.normal),
    }
    b3 = R_c[:, 2]
    b3_angle = float(np.degrees(np.arccos(np.clip(b3 @ pad.normal, -1.0, 1.0))))
    v_in = float(-(v_c @ pad.normal))
    speed = float(np.linalg.norm(v_c))
    failed: list[str] = []
    if status is not ExitStatus.CONTACT:
        failed.append(f"no contact ({status.value})")
    else:
        if math.hypot(ie["lateral"], ie["upslope"]) > crit.radius:
            failed.append("outside the pad")
        if b3_angle > crit.b3_angle_deg:
            failed.append("b3 off the normal")
        if not crit.v_in_min < v_in <= crit.v_in_max:
            failed.append("speed into the pad out of range")
        if speed > crit.speed_max:
            failed.append("too fast")

    if lg.t:
        err = np.asarray(lg.x) - np.asarray(lg.x_ref)
        tracking = np.sqrt(np.mean(err**2, axis=0))
    else:
        tracking = _nan3()
    pairs = [
        (p.x_anticipated, p.x_true_at_ex)
        for p in plans
        if p.switched and p.x_anticipated is not None and p.x_true_at_ex is not None
    ]
    if pairs:
        d = np.array([a - b for a, b in pairs])
        anticip = np.sqrt(np.mean(d**2, axis=0))
    else:
        anticip = _nan3()
    # the replans' latencies: the first plan is made while the vehicle hovers (reported apart)
    latencies = [1e3 * p.latency_s for p in plans[1:]]
    flown = [p for p in plans if p.ok and (p.switched or p is plans[0])]
    used = next((p for p in reversed(flown) if p.pad_estimate is not None), None)
    nan = float("nan")
    pad_info = {"error_normal_m": nan, "std_normal_m": nan, "aim_depth_m": nan, "detections": nan}
    loc = nan
    if used is not None and used.pad_estimate is not None:
        est = used.pad_estimate
        s_true = scenario.pad_centre_at(est.t)  # where the pad was at its last detection
        loc = float(np.linalg.norm(est.position - s_true))
        # in the frame the vehicle flies in: its own estimate error at the end taken out (a
        # drifting estimate moves the pad estimate and the vehicle alike)
        drift = np.asarray(lg.x_est[-1]) - np.asarray(lg.x[-1]) if lg.x else np.zeros(3)
        pad_info = {
            "error_normal_m": float(pad.normal @ (est.position - s_true - drift)),
            "std_normal_m": est.normal_std,
            "aim_depth_m": float(used.aim_depth),
            "detections": float(est.used),
        }
    if len(lg.x) > 1:
        pts = np.asarray(lg.x)
        if lg.contact is not None:  # the last step is cut at contact
            pts = np.vstack([pts, lg.contact[1] + settings.contact_offset * lg.contact[3][:, 2]])
        path = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    else:
        path = 0.0
    raw_frames = getattr(detector, "frames", None) or []
    frames = _spread(list(raw_frames), settings.keep_frames)
    return EpisodeResult(
        mode=settings.mode,
        detection=str(getattr(detector, "mode", settings.detection)),
        seed=int(seed),
        exit_status=status,
        success=not failed,
        failed_criteria=tuple(failed),
        interception_error=ie,
        b3_angle_deg=b3_angle,
        v_in=v_in,
        speed=speed,
        contact_time_s=float(t_c),
        visibility=_visibility(lg, t_end),
        tracking_rmse=_xyz(tracking),
        anticipation_rmse=_xyz(anticip),
        replans=sum(1 for p in plans[1:] if p.switched),
        replan_failures=sum(1 for p in plans if not p.ok),
        fov_dropped=sum(1 for p in plans if p.fov_dropped),
        plan_latency_ms={
            "p50": _percentile(latencies, 50),
            "p99": _percentile(latencies, 99),
            "max": max(latencies) if latencies else float("nan"),
            "first_plan": 1e3 * plans[0].latency_s if plans else float("nan"),
        },
        localisation_error_m=loc,
        pad_estimate=pad_info,
        path_length_m=path,
        message=lg.message,
        criteria=crit,
        log=lg,
        plans=tuple(plans),
        frames=tuple(frames),
        scenario=scenario,
        settings=settings,
    )


def _spread(frames: list[Any], n: int) -> list[Any]:
    """``n`` frames evenly spread over the list (first and last included)."""
    if n <= 0 or not frames:
        return []
    if len(frames) <= n:
        return frames
    idx = np.unique(np.linspace(0, len(frames) - 1, n).round().astype(int))
    return [frames[i] for i in idx]
