"""The episode file (``avp_opt.episode/1``, conventions.md "Episode file"): its ``log`` block,
what a viewer needs, and the loader that reads a file back.

The log (:func:`log_block`) holds the true state sampled at ``rate_hz`` (the physics-rate samples
of :class:`~avp_opt.avp.result.EpisodeLog` decimated, the last one always kept), every flown plan
as a full ``avp_opt.trajectory/1`` document, every detection tick, and the context a viewer needs
without the scenario file: the true pad, the camera, the vehicle and the whole scenario (the
mapping a scenario TOML file holds). Every number is finite or ``null``.

Layout (units SI, ``R`` row-major body to world)::

    "log": {
      "rate_hz": 50.0, "physics_dt_s": 0.001, "stride": 20,
      "t": [...], "position": [[x, y, z], ...], "velocity": [...], "R": [[r11, ..., r33], ...],
      "Omega": [...], "tau": [...], "position_reference": [...],
      "replans": [{"t": ..., "t_planned": ...,
                   "trajectory": {"schema": "avp_opt.trajectory/1", ...}}],
      "detections": [{"t": ..., "detected": true, "pad_position": [...], "pad_normal": [...],
                      "distance_m": ...}],
      "contact": {"t": ..., "position": [...], "velocity": [...], "R": [...]} or null,
      "pad": {"position": [...], "velocity": [...], "normal": [...], "upslope": [...],
              "lateral": [...], "size": 0.3, "radius_m": 0.15},
      "camera": {"fov_deg": 70.0, "tilt_deg": 0.0, "offset": [...], "resolution": [640, 480]},
      "scenario": {"target": {...}, "start": {...}, ...}
    }
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..documents import check_document, read_json
from ..errors import AvpError, ScenarioError, finite_number
from ..scenario import Camera, Scenario, scenario_from_mapping
from ..trajectory import Trajectory
from ..viewpoint import PadPose

if TYPE_CHECKING:  # annotations only: the result module imports this one for as_dict(log=True)
    from .result import EpisodeResult

__all__ = [
    "SCHEMA",
    "LOG_RATE_HZ",
    "REQUIRED",
    "log_block",
    "scenario_mapping",
    "decimated",
    "EpisodeFile",
    "EpisodeTrace",
    "TracePlan",
    "TraceDetection",
    "episode_from_dict",
    "load_episode",
    "json_ready",
]

SCHEMA = "avp_opt.episode/1"

LOG_RATE_HZ = 50.0
"""Default sampling rate of the log's state samples, Hz."""

REQUIRED = (
    "success",
    "exit_status",
    "interception_error",
    "visibility",
    "tracking_rmse",
    "anticipation_rmse",
    "replans",
    "fov_dropped",
    "plan_latency_ms",
)
"""Top-level keys every ``avp_opt.episode/1`` document has (conventions.md)."""


# -- writing ----------------------------------------------------------------------------------
def json_ready(value: Any) -> Any:
    """``value`` as plain JSON: arrays as lists, numpy scalars as Python numbers, every
    non-finite float as ``None``."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    return value


def scenario_mapping(scenario: Scenario) -> dict[str, Any]:
    """The scenario as the mapping of tables a scenario TOML file holds (every field given;
    :func:`~avp_opt.scenario.scenario_from_mapping` reads it back)."""
    return {
        f.name: dataclasses.asdict(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)
    }


def decimated(t: Sequence[float], rate_hz: float) -> tuple[np.ndarray, float, int]:
    """Indices of the samples at times ``t`` (s, uniform step) kept at about ``rate_hz``: every
    ``stride``-th one and the last. Returns ``(indices, dt, stride)``, ``dt`` the sample step, s.

    Raises
    ------
    ScenarioError
        ``rate_hz`` not a positive finite number.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ScenarioError(f"the log's rate must be a positive number of Hz, got {rate_hz!r}")
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else float("nan")
    stride = max(1, round(1.0 / (rate_hz * dt))) if n > 1 and dt > 0.0 else 1
    idx = np.arange(0, n, stride)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx, dt, stride


def _plans(result: EpisodeResult) -> list[dict[str, Any]]:
    """Every flown plan: ``t`` when it was switched to (s), ``t_planned`` when its planning
    started (s; ``None`` when the records do not line up) and its trajectory document. The
    hovering one-shot's hold before its plan is no plan and is left out."""
    lg = result.log
    starts = [0.0, *lg.switch_times]
    flown = [(t, tr) for t, tr in zip(starts, lg.trajectories, strict=False)]
    planned = [(t, tr) for t, tr in flown if tr.scenario is not None or "solver" in tr.meta]
    plans = result.plans
    records = [p for p in plans if p.ok and (p.switched or p is plans[0])]
    aligned = len(records) == len(planned)
    return [
        {
            "t": t,
            "t_planned": records[i].t_rp if aligned else None,
            "trajectory": tr.to_dict(),
        }
        for i, (t, tr) in enumerate(planned)
    ]


def _detections(result: EpisodeResult) -> list[dict[str, Any]]:
    """Every detection tick; a successful one with the pad centre and normal it measured in the
    world frame (m, unit), ``None`` when the tag was not detected."""
    seen = iter(result.log.observations)
    out: list[dict[str, Any]] = []
    for t, ok in result.log.detections:
        obs = next(seen, None) if ok else None
        out.append(
            {
                "t": t,
                "detected": bool(ok),
                "pad_position": None if obs is None else obs.position,
                "pad_normal": None if obs is None else obs.normal,
                "distance_m": None if obs is None else obs.distance,
            }
        )
    return out


def log_block(result: EpisodeResult, rate_hz: float = LOG_RATE_HZ) -> dict[str, Any]:
    """The episode file's ``log`` (module docstring): the true state at ``rate_hz`` (Hz), the
    flown plans, the detections, and the pad, camera and scenario when the result holds its
    scenario. JSON-ready, every number finite or ``None``."""
    lg = result.log
    idx, dt, stride = decimated(lg.t, rate_hz)

    def rows(samples: Sequence[Any], shape: tuple[int, ...]) -> np.ndarray:
        if not len(samples):
            return np.zeros((0, *shape))
        return np.asarray([samples[i] for i in idx], float).reshape(len(idx), *shape)

    out: dict[str, Any] = {
        "rate_hz": 1.0 / (stride * dt) if math.isfinite(dt) and dt > 0.0 else rate_hz,
        "physics_dt_s": dt,
        "stride": stride,
        "t": [lg.t[i] for i in idx],
        "position": rows(lg.x, (3,)),
        "velocity": rows(lg.v, (3,)),
        "R": rows(lg.R, (9,)),
        "Omega": rows(lg.Omega, (3,)),
        "tau": rows(lg.tau, ()),
        "position_reference": rows(lg.x_ref, (3,)),
        "replans": _plans(result),
        "detections": _detections(result),
        "contact": None,
    }
    if lg.contact is not None:
        t_c, p_c, v_c, R_c = lg.contact
        out["contact"] = {
            "t": t_c,
            "position": p_c,
            "velocity": v_c,
            "R": np.asarray(R_c, float).reshape(9),
        }
    sc = result.scenario
    if sc is not None:
        pad = PadPose.from_scenario(sc)
        out["pad"] = {
            "position": pad.position,
            "velocity": pad.velocity,
            "normal": pad.normal,
            "upslope": pad.upslope,
            "lateral": pad.lateral,
            "size": pad.size,
            "radius_m": result.criteria.radius,
        }
        out["camera"] = dataclasses.asdict(sc.camera)
        out["scenario"] = scenario_mapping(sc)
    return dict(json_ready(out))


# -- reading ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class TracePlan:
    """A flown plan of the log: switched to at ``t`` (s), planned from ``t_planned`` (s, NaN
    when unknown)."""

    t: float
    t_planned: float
    trajectory: Trajectory


@dataclass(frozen=True)
class TraceDetection:
    """A detection tick at ``t`` (s): the measured pad centre (m) and normal (unit) in the world
    frame, ``None`` when the tag was not detected."""

    t: float
    detected: bool
    pad_position: np.ndarray | None
    pad_normal: np.ndarray | None


@dataclass(frozen=True)
class EpisodeTrace:
    """The ``log`` of an episode file as arrays.

    Attributes
    ----------
    rate_hz : float
        Sampling rate of the state samples, Hz.
    t : numpy.ndarray
        Sample times, s, shape (N,).
    position, velocity : numpy.ndarray
        True centre of mass (m) and its velocity (m/s), shape (N, 3).
    R : numpy.ndarray
        True attitude, body to world, shape (N, 3, 3).
    Omega, tau, position_reference : numpy.ndarray or None
        Body rate (rad/s, (N, 3)), applied thrust (N, (N,)) and reference position (m, (N, 3))
        when the file holds them.
    replans, detections : tuple
        :class:`TracePlan` and :class:`TraceDetection` in time order.
    contact : dict or None
        The ``contact`` block as the file has it.
    pad : PadPose or None
        The true pad (centre at ``t = 0``).
    camera : Camera or None
        The front camera.
    scenario : Scenario or None
        The scenario flown.
    """

    rate_hz: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    R: np.ndarray
    Omega: np.ndarray | None
    tau: np.ndarray | None
    position_reference: np.ndarray | None
    replans: tuple[TracePlan, ...]
    detections: tuple[TraceDetection, ...]
    contact: dict[str, Any] | None
    pad: PadPose | None
    camera: Camera | None
    scenario: Scenario | None


@dataclass(frozen=True)
class EpisodeFile:
    """An ``avp_opt.episode/1`` document read back: ``doc`` as parsed, ``log`` its log as
    arrays (``None`` when the file has none), ``source`` where it came from (for messages)."""

    doc: dict[str, Any]
    log: EpisodeTrace | None
    source: str = "<dict>"


def _array(value: Any, shape: tuple[int, ...], what: str, unit: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (``-1``: any length)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is not None and a.size == 0 and shape[0] in (0, -1):  # no samples: an empty list
        a = a.reshape(0, *shape[1:])
    ok = a is not None and a.ndim == len(shape)
    if ok and a is not None:
        ok = all(want in (-1, got) for want, got in zip(shape, a.shape, strict=True))
    if not ok or a is None:
        dims = " x ".join("N" if s == -1 else str(s) for s in shape)
        got = f"shape {a.shape}" if a is not None else "a ragged or non-numeric list"
        raise ScenarioError(f"{what} must be a {dims} array of numbers ({unit}), got {got}")
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{what} must hold finite numbers ({unit}); it has null or NaN")
    return a


def _vector_or_none(value: Any, what: str) -> np.ndarray | None:
    return None if value is None else _array(value, (3,), what, "world frame")


def _trace(log: Any, source: str) -> EpisodeTrace:
    where = f"{source}: log"
    if not isinstance(log, Mapping):
        raise ScenarioError(f"{where} must be a JSON object, got {type(log).__name__}")
    for key in ("t", "position", "velocity", "R", "replans", "detections"):
        if key not in log:
            raise ScenarioError(
                f"{where} lacks '{key}' (required: t, position, velocity, R, replans, detections)"
            )
    t = _array(log["t"], (-1,), f"{where}.t", "s")
    n = t.size
    position = _array(log["position"], (n, 3), f"{where}.position", "m")
    velocity = _array(log["velocity"], (n, 3), f"{where}.velocity", "m/s")
    R = _array(log["R"], (n, 9), f"{where}.R", "row-major 3x3").reshape(n, 3, 3)
    optional = {}
    for key, shape, unit in (
        ("Omega", (n, 3), "rad/s"),
        ("tau", (n,), "N"),
        ("position_reference", (n, 3), "m"),
    ):
        optional[key] = (
            _array(log[key], shape, f"{where}.{key}", unit) if log.get(key) is not None else None
        )
    rate = log.get("rate_hz", math.nan)
    rate = finite_number(rate, f"{where}.rate_hz") if rate is not None else math.nan
    replans = log["replans"]
    if not isinstance(replans, list):
        raise ScenarioError(f"{where}.replans must be a list of {{t, trajectory}} objects")
    plans = []
    for i, item in enumerate(replans):
        what = f"{where}.replans[{i}]"
        if not isinstance(item, Mapping) or "t" not in item or "trajectory" not in item:
            raise ScenarioError(f"{what} must be an object with 't' (s) and 'trajectory'")
        tp = item.get("t_planned")
        plans.append(
            TracePlan(
                t=finite_number(item["t"], f"{what}.t"),
                t_planned=math.nan if tp is None else finite_number(tp, f"{what}.t_planned"),
                trajectory=Trajectory.from_dict(item["trajectory"], source=f"{what}.trajectory"),
            )
        )
    detections = log["detections"]
    if not isinstance(detections, list):
        raise ScenarioError(f"{where}.detections must be a list of objects")
    dets = []
    for i, item in enumerate(detections):
        what = f"{where}.detections[{i}]"
        if not isinstance(item, Mapping) or "t" not in item or "detected" not in item:
            raise ScenarioError(f"{what} must be an object with 't' (s) and 'detected'")
        if not isinstance(item["detected"], bool):
            raise ScenarioError(f"{what}.detected must be true or false")
        dets.append(
            TraceDetection(
                t=finite_number(item["t"], f"{what}.t"),
                detected=item["detected"],
                pad_position=_vector_or_none(item.get("pad_position"), f"{what}.pad_position"),
                pad_normal=_vector_or_none(item.get("pad_normal"), f"{what}.pad_normal"),
            )
        )
    contact = log.get("contact")
    if contact is not None and not isinstance(contact, Mapping):
        raise ScenarioError(f"{where}.contact must be a JSON object or null")
    pad = None
    if log.get("pad") is not None:
        pad = PadPose.from_block(log["pad"], source=f"{where}.pad")
    camera = None
    if log.get("camera") is not None:
        cam = log["camera"]
        if not isinstance(cam, Mapping):
            raise ScenarioError(f"{where}.camera must be a JSON object")
        try:
            camera = scenario_from_mapping({"camera": cam}, source=f"{where}.camera").camera
        except AvpError as e:
            raise ScenarioError(f"{where}.camera: {e}") from e
    scenario = None
    if log.get("scenario") is not None:
        scenario = scenario_from_mapping(log["scenario"], source=f"{where}.scenario")
    return EpisodeTrace(
        rate_hz=rate,
        t=t,
        position=position,
        velocity=velocity,
        R=R,
        Omega=optional["Omega"],
        tau=optional["tau"],
        position_reference=optional["position_reference"],
        replans=tuple(plans),
        detections=tuple(dets),
        contact=dict(contact) if contact is not None else None,
        pad=pad,
        camera=camera,
        scenario=scenario,
    )


def episode_from_dict(doc: Any, source: str = "<dict>") -> EpisodeFile:
    """Check an ``avp_opt.episode/1`` document and read its log.

    Raises
    ------
    ScenarioError
        Not an object, wrong schema, a missing required key (conventions.md), or a malformed
        log (the message names the key, e.g. ``log.position``, or the replan's trajectory).
    """
    doc = check_document(doc, source, SCHEMA, REQUIRED, "episode")
    log = _trace(doc["log"], source) if doc.get("log") is not None else None
    return EpisodeFile(doc=dict(doc), log=log, source=source)


def load_episode(path: str | Path) -> EpisodeFile:
    """Read an ``avp_opt.episode/1`` JSON file (``avp-opt simulate --json``).

    Raises
    ------
    ScenarioError
        Missing or unreadable file, invalid JSON, or any error of :func:`episode_from_dict`.
    """
    return episode_from_dict(read_json(path, "episode"), source=str(path))
