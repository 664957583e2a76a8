"""Experiment ``robustness``: a randomised campaign of the one-shot planner (no paper table).

Each task draws one scenario from its own seed (:func:`~avp_opt.experiments.executor.task_seeds`)
and plans it with :func:`avp_opt.planner.plan` (the default backend chain,
:data:`~avp_opt.solvers.DEFAULT_SOLVER` then :data:`~avp_opt.solvers.DEFAULT_FALLBACK`):

* geometry: horizontal distance 1..8 m, inclination 0..90 deg, lateral offset -4..4 m, height
  -1..1 m (a floor-like pad above the start is "behind" it: a :class:`ScenarioError`), approach
  azimuth -180..180 deg;
* start state: yaw -180..180 deg, velocity -2..2 m/s along each horizontal axis and -1..1 m/s
  vertically (acceleration and higher derivatives zero), all well inside
  :data:`avp_opt.scenario.LIMITS`;
* touchdown: ``v_in`` 0..1 m/s, ``v_slope`` -3..1 m/s or free (25 %);
* vehicle: mass 0.15..0.6 kg, ``thrust_max`` 1.3..4.5 ``m g``, ``thrust_min`` 0..4.4 ``m``
  (N; above ``m alpha`` = 4 ``m`` the touchdown thrust is out of range), weak motors
  (``thrust_max`` 0.5..1 ``m g``, which cannot hover) on every 20th task and 6 % of the others;
  each optional dynamic limit (thrust rate, body rate, angular acceleration, moment) set on
  10 % of the draws each;
* the FoV constraint on in 75 % of the draws.

Every returned trajectory is checked *independently* of the planner's own checks, on the
returned :class:`~avp_opt.trajectory.Trajectory` against the scenario (:func:`dense_check`):
start state, continuity up to snap at the inner breaks (both sides, from the coefficients),
touchdown position, acceleration and yaw, the impact velocities, the attitude-window box at its
samples, the thrust on a dense grid, the FoV rows of the kept points (their gradient recovered
from the QP rows, evaluated on the trajectory) and the dynamic limits (finite differences of
the rotation). Every residual is relative, ``excess / (1 + |bound|)``, and must not exceed
:data:`TOL`. Every other outcome must be a typed :class:`~avp_opt.errors.AvpError` with a
message; anything else (an untyped exception, a NaN, a failed check, an empty message, weak
motors not rejected) is a ``BUG`` row, with the scenario as a Python reproducer.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..errors import AvpError, InfeasibleError, ScenarioError, SolverError
from ..metrics import fov_margins
from ..planner import ROW_TOL, PlanResult, plan
from ..scenario import (
    DEFAULT_FALLBACK,
    DEFAULT_SOLVER,
    G,
    Perch,
    PlannerSettings,
    Scenario,
    Start,
    Vehicle,
    scenario_from_flags,
)
from ..trajectory import Trajectory
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .executor import task_seeds
from .stats import mean_ci

__all__ = [
    "CHECKS",
    "EXPERIMENT",
    "TOL",
    "Case",
    "dense_check",
    "draw",
    "run",
    "run_case",
]

TOL = ROW_TOL
"""Largest relative residual ``excess / (1 + |bound|)`` accepted by every dense check (the
planner's own row tolerance)."""

FULL, QUICK = 1000, 25
"""Scenarios of the full and the quick campaign (quick: 25, the tests' share of the suite)."""

THRUST_SAMPLES = 2000
"""Thrust samples per segment (end points included)."""

DYN_SAMPLES = 400
"""Samples per segment of the dynamic limits (finite differences around each)."""

FD_STEP = 1e-3
"""Step of the fourth-order central differences of the rotation, s."""

CHECKS = (
    "start",
    "continuity",
    "touchdown_position",
    "touchdown_acceleration",
    "touchdown_yaw",
    "impact_velocity",
    "attitude_window",
    "thrust",
    "fov_rows",
    "fov_report",
    "dynamics",
)
"""The dense checks, in the order of the table's ``res_*`` columns."""

_DYN_NAMES = ("thrust_rate_max", "body_rate_max", "angular_accel_max", "moment_max")


@dataclass(frozen=True)
class Case:
    """One task: its index in the campaign, its seed and whether weak motors are forced."""

    index: int
    seed: int
    weak: bool = False


# -- drawing ----------------------------------------------------------------------------------
def draw(case: Case) -> dict[str, Any]:
    """The scenario parameters of ``case`` (SI units, angles in deg), from its seed only."""
    rng = np.random.default_rng(case.seed)
    p: dict[str, Any] = {
        "distance_m": float(rng.uniform(1.0, 8.0)),
        "incline_deg": float(rng.uniform(0.0, 90.0)),
        "lateral_m": float(rng.uniform(-4.0, 4.0)),
        "height_m": float(rng.uniform(-1.0, 1.0)),
        "v_in_mps": float(rng.uniform(0.0, 1.0)),
    }
    slope = float(rng.uniform(-3.0, 1.0))
    p["v_slope_mps"] = None if rng.random() < 0.25 else slope
    mass = float(rng.uniform(0.15, 0.6))
    weak = case.weak or rng.random() < 0.06
    ratio = float(rng.uniform(0.5, 1.0) if weak else rng.uniform(1.3, 4.5))
    p["mass_kg"] = mass
    p["thrust_max_N"] = ratio * mass * G
    p["thrust_min_N"] = float(rng.uniform(0.0, 4.4)) * mass
    p["weak_motors"] = bool(ratio * mass * G <= mass * G)
    for name, lo, hi, share in (
        ("thrust_rate_max", 20.0, 200.0, 0.1),
        ("body_rate_max", 2.0, 20.0, 0.1),
        ("angular_accel_max", 30.0, 600.0, 0.1),
        ("moment_max", 0.03, 0.5, 0.1),
    ):
        value = float(rng.uniform(lo, hi))
        p[name] = value if rng.random() < share else None
    p["fov"] = bool(rng.random() < 0.75)
    # drawn last, so that the fields above keep the values of the campaigns without them
    p["azimuth_deg"] = float(rng.uniform(-180.0, 180.0))
    p["start_yaw_deg"] = float(rng.uniform(-180.0, 180.0))
    p["start_vx_mps"] = float(rng.uniform(-2.0, 2.0))
    p["start_vy_mps"] = float(rng.uniform(-2.0, 2.0))
    p["start_vz_mps"] = float(rng.uniform(-1.0, 1.0))
    return p


def scenario_of(p: dict[str, Any]) -> Scenario:
    """The :class:`Scenario` of drawn parameters (may raise :class:`ScenarioError`)."""
    sc = scenario_from_flags(**_flag_kwargs(p))
    return sc.replace(start=_start(p, sc.start.position))


def _start(p: dict[str, Any], position: tuple[float, float, float]) -> Start:
    velocity = (p["start_vx_mps"], p["start_vy_mps"], p["start_vz_mps"])
    return Start(position=position, velocity=velocity, yaw_deg=p["start_yaw_deg"])


def _flag_kwargs(p: dict[str, Any]) -> dict[str, Any]:
    return {
        "distance": p["distance_m"],
        "incline_deg": p["incline_deg"],
        "lateral": p["lateral_m"],
        "height": p["height_m"],
        "azimuth_deg": p["azimuth_deg"],
        "perch": Perch(v_in=p["v_in_mps"], v_slope=p["v_slope_mps"]),
        "vehicle": Vehicle(
            mass=p["mass_kg"],
            thrust_min=p["thrust_min_N"],
            thrust_max=p["thrust_max_N"],
            **{k: p[k] for k in _DYN_NAMES},
        ),
        "planner": PlannerSettings(fov=p["fov"]),
    }


def reproducer(p: dict[str, Any]) -> str:
    """Python source that rebuilds the scenario (``from avp_opt.scenario import *``)."""
    dyn = "".join(f", {k}={p[k]!r}" for k in _DYN_NAMES if p[k] is not None)
    start = _start(p, Start().position)
    return (
        f"scenario_from_flags(distance={p['distance_m']!r}, incline_deg={p['incline_deg']!r}, "
        f"lateral={p['lateral_m']!r}, height={p['height_m']!r}, "
        f"azimuth_deg={p['azimuth_deg']!r}, "
        f"perch=Perch(v_in={p['v_in_mps']!r}, v_slope={p['v_slope_mps']!r}), "
        f"vehicle=Vehicle(mass={p['mass_kg']!r}, thrust_min={p['thrust_min_N']!r}, "
        f"thrust_max={p['thrust_max_N']!r}{dyn}), planner=PlannerSettings(fov={p['fov']!r}))"
        f".replace(start=Start(position={start.position!r}, velocity={start.velocity!r}, "
        f"yaw_deg={start.yaw_deg!r}))"
    )


# -- the independent dense check --------------------------------------------------------------
def _rel(excess: np.ndarray | float, bound: np.ndarray | float) -> float:
    """Largest ``max(excess, 0) / (1 + |bound|)`` (0 for no samples); NaN propagates."""
    e = np.maximum(np.asarray(excess, float), 0.0) / (1.0 + np.abs(np.asarray(bound, float)))
    if e.size == 0:
        return 0.0
    return float(np.nan) if np.isnan(e).any() else float(e.max())


def _eq(value: np.ndarray | float, target: np.ndarray | float) -> float:
    """Relative residual of an equality ``value = target``."""
    return _rel(np.abs(np.asarray(value, float) - target), target)


def _rotation(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """``R = [b1 b2 b3]`` (K, 3, 3) of the Z-Y-X construction from the flat outputs:
    ``b3 = (a + g e3)/|.|``, ``b1 = b2_des x b3 / |.|`` with ``b2_des = (-sin psi, cos psi, 0)``,
    ``b2 = b3 x b1``."""
    acc = traj.evaluate(t, 2)[:, :3] + np.array([0.0, 0.0, G])
    psi = traj.evaluate(t, 0)[:, 3]
    b3 = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    b2d = np.column_stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)])
    b1 = np.cross(b2d, b3)
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    return np.stack([b1, np.cross(b3, b1), b3], axis=2)


def _d4(f: Any, t: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central difference ``df/dt`` of an array-valued ``f`` at ``t``."""
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


def _omega(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """Body rates ``Omega`` (K, 3), rad/s: ``vee(R^T dR/dt)``, dR/dt by finite differences."""
    R = _rotation(traj, t)
    W = np.einsum("kji,kjl->kil", R, _d4(lambda s: _rotation(traj, s), t, FD_STEP))
    return 0.5 * np.column_stack(
        [W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]]
    )


def _dynamics(traj: Trajectory, sc: Scenario) -> float:
    """Worst relative excess of the set dynamic limits on a dense grid (0 when none is set).

    Each segment is sampled on its closed interval as a one-segment trajectory, so that the
    finite-difference stencils at its ends extrapolate its own polynomial instead of crossing
    the break (where the fifth derivative may jump)."""
    v = sc.vehicle
    limits = {k: getattr(v, k) for k in _DYN_NAMES if getattr(v, k) is not None}
    if not limits:
        return 0.0
    worst = 0.0
    for i, (a, b) in enumerate(zip(traj.breaks[:-1], traj.breaks[1:], strict=True)):
        seg = Trajectory(durations=traj.durations[i : i + 1], coeffs=traj.coeffs[i : i + 1], t0=a)
        worst = max(worst, _dyn_segment(seg, np.linspace(a, b, DYN_SAMPLES), sc, limits))
    return worst


def _dyn_segment(traj: Trajectory, t: np.ndarray, sc: Scenario, limits: dict[str, float]) -> float:
    """:func:`_dynamics` on one segment's samples ``t`` (s)."""
    v = sc.vehicle
    worst = 0.0
    if "thrust_rate_max" in limits:
        f = traj.evaluate(t, 2)[:, :3] + np.array([0.0, 0.0, G])
        jerk = traj.evaluate(t, 3)[:, :3]
        rate = v.mass * np.sum(f * jerk, axis=1) / np.linalg.norm(f, axis=1)
        lim = limits["thrust_rate_max"]
        worst = max(worst, _rel(np.abs(rate) - lim, lim))
    if limits.keys() - {"thrust_rate_max"}:
        om = _omega(traj, t)
        if "body_rate_max" in limits:
            lim = limits["body_rate_max"]
            worst = max(worst, _rel(np.linalg.norm(om, axis=1) - lim, lim))
        if limits.keys() & {"angular_accel_max", "moment_max"}:
            dom = _d4(lambda s: _omega(traj, s), t, FD_STEP)
            if "angular_accel_max" in limits:
                lim = limits["angular_accel_max"]
                worst = max(worst, _rel(np.linalg.norm(dom, axis=1) - lim, lim))
            if "moment_max" in limits:
                J = np.asarray(v.inertia, float)
                moment = dom * J + np.cross(om, om * J)
                lim = limits["moment_max"]
                worst = max(worst, _rel(np.linalg.norm(moment, axis=1) - lim, lim))
    return worst


def _window(sc: Scenario, t_f: float, t0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times (absolute, s) and the box ``lo <= a <= hi`` (m/s^2) of the pre-impact window
    as documented: ``t_f - t_k + j dt`` for ``0 <= j < t_k/dt``; the box between ``c`` and
    ``(1 + q) c`` for ``c = alpha n - g e3``, every side widened to at least ``q alpha``."""
    p = sc.perch
    count = math.ceil(p.t_k / p.dt - 1e-9)
    t = t_f - p.t_k + p.dt * np.arange(count)
    t = t[t >= t0]
    c = sc.touchdown_acceleration
    lo, hi = np.minimum(c, (1 + p.q) * c), np.maximum(c, (1 + p.q) * c)
    mid, narrow = 0.5 * (lo + hi), hi - lo < p.q * p.alpha
    lo = np.where(narrow, mid - 0.5 * p.q * p.alpha, lo)
    hi = np.where(narrow, mid + 0.5 * p.q * p.alpha, hi)
    return t, lo, hi


def _fov(result: PlanResult, traj: Trajectory, sc: Scenario) -> tuple[float, float]:
    """(rows, report) residuals of the FoV points the plan claims kept.

    The cone row of point ``k`` is ``g . xi(t_k) >= l_k`` with ``xi = (x, y, z, psi, a)``; its
    gradient ``g`` is recovered from the QP (the cone row is ``g`` times the point's seven
    trust-region rows) and ``xi(t_k)`` evaluated on the trajectory at ``t_k = k' T / (n_p + 1)``
    (``k' = k + 1``); the trust-region box ``|xi - xi0| <= half`` is checked too. The report's
    figure ``linear_margin - target`` must equal ``g . xi - l_k`` (the same quantity).

    An elastic SCP plan (``report.method == "scp"``) claims no cone row, only the exact margins
    it reports at its penalty points: the report residual is their distance to the exact cone
    margin recomputed on the trajectory (:func:`avp_opt.metrics.fov_margins`), m."""
    report = result.fov
    if report.method in ("scp", "look-at"):
        if not report.times.size:
            return 0.0, 0.0
        front, inside = fov_margins(traj, sc, traj.t0 + report.times)
        return 0.0, float(np.max(np.abs(report.exact_margin - np.minimum(front, inside))))
    if not report.kept:
        return 0.0, 0.0
    data = result.qp.data
    by_point: dict[tuple[str, int | None], list[int]] = {}
    for i, spec in enumerate(data.rows):  # rows in build order: the trust box as TRUST_STATES
        by_point.setdefault((spec.group, spec.index), []).append(i)
    A = data.A.tocsr()
    n_p = sc.planner.fov_points
    rows, rep = 0.0, 0.0
    for k in report.kept:
        t_k = traj.t0 + traj.duration * (k + 1) / (n_p + 1)
        xi = np.concatenate([traj.evaluate(t_k, 0)[:4], traj.evaluate(t_k, 2)[:3]])
        (cone,) = by_point[("fov", k)]
        box = by_point[("trust_region", k)]
        S = A[box].toarray()
        a = A[cone].toarray().ravel()
        g, *_ = np.linalg.lstsq(S.T, a, rcond=None)
        fit = float(np.abs(S.T @ g - a).max() / (1.0 + np.abs(a).max()))
        lower = float(data.l[cone])
        slack = float(g @ xi) - lower
        rows = max(rows, fit, _rel(-slack, lower))
        lo, hi = data.l[box], data.u[box]
        rows = max(rows, _rel(np.maximum(lo - xi, xi - hi), np.maximum(np.abs(lo), np.abs(hi))))
        claimed = float(report.linear_margin[k] - report.targets[k])
        rep = max(rep, _rel(-claimed, report.targets[k]), _eq(claimed, slack))
        rep = max(rep, _eq(float(report.times[k]), t_k - traj.t0))
    return rows, rep


def dense_check(result: PlanResult, sc: Scenario) -> dict[str, float]:
    """Worst relative residual of every claimed constraint of ``result`` for ``sc``, by name
    (:data:`CHECKS`), recomputed from the returned trajectory (NaN when it holds a NaN); also
    ``thrust_margin_rel``, the smallest sampled ``(bound - tau) / (1 + |bound|)`` of the two
    thrust limits (how close the plan comes to them; negative = violated)."""
    traj = result.trajectory
    out = dict.fromkeys(CHECKS, 0.0)
    t0, tf = traj.t0, traj.t_final
    st = sc.start
    want = np.array([st.position, st.velocity, st.acceleration, st.jerk, st.snap], float)
    yaw0 = np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0, 0.0])
    start = [traj.evaluate(t0, k) for k in range(5)]
    out["start"] = max(
        max(_eq(start[k][:3], want[k]) for k in range(5)),
        max(_eq(start[k][3], yaw0[k]) for k in range(5)),
    )
    cont = 0.0
    for i in range(len(traj.durations) - 1):
        T = traj.durations[i]
        for axis in range(4):
            for k in range(5):
                left = float(npoly.polyval(T, npoly.polyder(traj.coeffs[i, axis], k)))
                right = float(npoly.polyval(0.0, npoly.polyder(traj.coeffs[i + 1, axis], k)))
                cont = max(cont, _eq(left, right))
    out["continuity"] = cont
    end = [traj.evaluate(tf, k) for k in range(3)]
    out["touchdown_position"] = _eq(end[0][:3], sc.touchdown_position)
    out["touchdown_acceleration"] = _eq(end[2][:3], sc.touchdown_acceleration)
    out["touchdown_yaw"] = _eq(end[0][3], sc.touchdown_yaw)
    vel = end[1][:3]
    iv = 0.0
    if sc.perch.v_in is not None:
        iv = max(iv, _eq(-vel @ sc.pad.normal, sc.perch.v_in))
    if sc.perch.v_slope is not None:
        iv = max(iv, _eq(vel @ sc.pad.upslope, sc.perch.v_slope))
    out["impact_velocity"] = iv
    tw, lo, hi = _window(sc, tf, t0)
    acc = traj.evaluate(tw, 2)[:, :3]
    out["attitude_window"] = max(_rel(lo - acc, lo), _rel(acc - hi, hi))
    t = np.concatenate(
        [
            np.linspace(a, b, THRUST_SAMPLES)
            for a, b in zip(traj.breaks[:-1], traj.breaks[1:], strict=True)
        ]
    )
    f = traj.evaluate(t, 2)[:, :3] + np.array([0.0, 0.0, G])
    tau = sc.vehicle.mass * np.linalg.norm(f, axis=1)
    v = sc.vehicle
    out["thrust"] = max(
        _rel(tau - v.thrust_max, v.thrust_max), _rel(v.thrust_min - tau, v.thrust_min)
    )
    out["fov_rows"], out["fov_report"] = _fov(result, traj, sc)
    out["thrust_margin_rel"] = min(
        float(np.min((v.thrust_max - tau) / (1.0 + v.thrust_max))),
        float(np.min((tau - v.thrust_min) / (1.0 + v.thrust_min))),
    )
    out["dynamics"] = _dynamics(traj, sc)
    finite = bool(np.all(np.isfinite(traj.coeffs)) and np.all(np.isfinite(traj.durations)))
    if not finite or not np.all(np.isfinite(tau)):
        out = dict.fromkeys([*CHECKS, "thrust_margin_rel"], float("nan"))
    return out


def failed_checks(residuals: dict[str, float]) -> list[str]:
    """Names of the checks (:data:`CHECKS`) whose residual exceeds :data:`TOL` or is NaN."""
    return [k for k in CHECKS if not residuals[k] <= TOL]


# -- one task ---------------------------------------------------------------------------------
def _reason(e: AvpError) -> str:
    """A short reason parsed from a typed error's message."""
    msg = str(e)
    if isinstance(e, InfeasibleError):
        for key, reason in (
            ("motors too weak", "motors too weak"),
            ("touchdown thrust", "touchdown thrust outside the limits"),
            ("bounds still violated", "bounds violated after extensions"),
            ("perching QP is infeasible", "QP infeasible"),
        ):
            if key in msg:
                return reason
        return "other: " + msg[:40]
    if isinstance(e, ScenarioError):
        if "pad plane" in msg:
            return "pad behind the start"
        if "thrust_max" in msg and "must exceed" in msg:
            return "thrust_max <= thrust_min"
        return msg.split(" ")[0]
    if isinstance(e, SolverError):
        if "did not solve" in msg:
            return "backends failed"
        if "passes the re-checks" in msg:
            return "answers rejected by the re-checks"
        return msg[:40]
    return type(e).__name__


def run_case(case: Case) -> dict[str, Any]:
    """Draw, plan and check one scenario; the table row (``outcome`` "ok", an error type or
    "BUG", ``reason``, the drawn parameters, residuals, ``time_s`` of the plan; ``None`` where
    a field does not apply, e.g. the residuals of a refused scenario)."""
    p = draw(case)
    row: dict[str, Any] = {"index": case.index, "seed": case.seed, **p}
    row["v_slope_mps"] = "free" if p["v_slope_mps"] is None else p["v_slope_mps"]
    row.update(outcome="", reason="", message="", time_s=None)
    row.update(duration_s=None, extensions=None, solver="", fov_kept=None)
    row.update({f"res_{k}": None for k in CHECKS})  # None (empty in the csv): not planned
    row["thrust_margin_rel"] = None
    row["reproducer"] = reproducer(p)
    try:
        sc = scenario_of(p)
    except ScenarioError as e:
        row.update(outcome="ScenarioError", reason=_reason(e), message=str(e)[:300])
        return _judge(row, p)
    tic = time.perf_counter()
    try:
        result = plan(sc)
    except AvpError as e:
        row["time_s"] = time.perf_counter() - tic
        row.update(outcome=type(e).__name__, reason=_reason(e), message=str(e)[:300])
        if isinstance(e, ScenarioError):  # from plan, after the scenario validated
            row["reason"] = "raised by plan: " + row["reason"]
            if "finite" in str(e):
                row.update(outcome="BUG", reason="non-finite trajectory (ScenarioError)")
        return _judge(row, p)
    except Exception as e:  # an untyped exception is what this campaign looks for
        row["time_s"] = time.perf_counter() - tic
        row.update(outcome="BUG", reason=f"untyped {type(e).__name__}", message=str(e)[:300])
        return row
    row["time_s"] = time.perf_counter() - tic
    res = dense_check(result, sc)
    row.update({f"res_{k}": res[k] for k in CHECKS})
    row["thrust_margin_rel"] = res["thrust_margin_rel"]
    row.update(
        duration_s=result.trajectory.duration,
        extensions=result.extensions,
        solver=result.solution.solver,
        fov_kept=len(result.fov.kept),
    )
    bad = failed_checks(res)
    if bad:
        row.update(outcome="BUG", reason="dense check failed: " + ", ".join(bad))
    else:
        row.update(outcome="ok", reason="")
    return _judge(row, p)


def _judge(row: dict[str, Any], p: dict[str, Any]) -> dict[str, Any]:
    """Turn into a BUG row what no typed outcome may be: an empty message, or weak motors
    (``thrust_max <= m g``) that were not rejected."""
    if row["outcome"] not in ("ok", "BUG") and not row["message"].strip():
        row.update(outcome="BUG", reason=f"{row['outcome']} with an empty message")
    if p["weak_motors"] and row["outcome"] == "ok":
        row.update(outcome="BUG", reason="weak motors not rejected")
    return row


# -- the campaign -----------------------------------------------------------------------------
def outcome_key(row: dict[str, Any]) -> str:
    """``outcome`` or ``outcome (reason)`` for the typed failures."""
    if row["outcome"] == "ok" or not row["reason"]:
        return str(row["outcome"])
    return f"{row['outcome']} ({row['reason']})"


def run(config: RunConfig) -> ExperimentOutput:
    """Run :data:`FULL` (quick: :data:`QUICK`; or ``config.trials``) random scenarios."""
    count = config.trials_or(FULL, QUICK)
    seeds = task_seeds(config.seed, count)
    cases = [Case(i, s, weak=i % 20 == 7) for i, s in enumerate(seeds)]
    rows = config.executor.map(run_case, cases, desc="robustness")
    counts = Counter(outcome_key(r) for r in rows)
    ok = [r for r in rows if r["outcome"] == "ok"]
    bugs = [r for r in rows if r["outcome"] == "BUG"]
    comparisons = [Comparison("scenarios", count, None, trials=count)]
    for key in sorted(counts, key=lambda k: (k != "ok", k.startswith("BUG"), k)):
        comparisons.append(
            Comparison(
                f"outcome: {key}",
                counts[key],
                None,
                trials=count,
                note=f"{100 * counts[key] / count:.1f} %",
            )
        )
    if not bugs:
        comparisons.append(Comparison("outcome: BUG", 0, None, trials=count))
    worst: dict[str, tuple[float, int]] = {}
    for k in CHECKS:
        vals = [(float(r[f"res_{k}"]), int(r["index"])) for r in ok]
        worst[k] = max(vals) if vals else (float("nan"), -1)
        comparisons.append(
            Comparison(
                f"worst relative residual: {k}",
                worst[k][0],
                None,
                trials=len(ok),
                note=f"tolerance {TOL:g}" + (f", task {worst[k][1]}" if worst[k][0] > 0 else ""),
            )
        )
    closest = min(ok, key=lambda r: float(r["thrust_margin_rel"]), default=None)
    if closest is not None:
        comparisons.append(
            Comparison(
                "closest thrust margin (relative)",
                float(closest["thrust_margin_rel"]),
                None,
                trials=len(ok),
                note="min over samples of (bound - tau) / (1 + abs(bound)), "
                f"task {closest['index']}",
            )
        )
    for solver, n in sorted(Counter(str(r["solver"]) for r in ok).items()):
        comparisons.append(Comparison(f"ok plans solved by {solver}", n, None, trials=len(ok)))
    times = [float(r["time_s"]) for r in rows if r["time_s"] is not None]
    m, lo, hi = mean_ci(times)
    comparisons.append(
        Comparison(
            "time per plan (mean)",
            m,
            None,
            "s",
            ci=(lo, hi) if math.isfinite(lo) else None,
            trials=len(times),
            note=(
                f"median {np.median(times):.3g} s, max {max(times):.3g} s"
                if times
                else "no plan ran"
            ),
        )
    )
    return ExperimentOutput(
        name="robustness",
        title="Randomised robustness campaign of the one-shot planner",
        paper_ref="none (the paper has no such table; ours only)",
        rows=rows,
        comparisons=comparisons,
        summary=_summary(rows, counts, worst, bugs),
        figure=_figure(rows),
        settings={
            "scenarios": count,
            "seed": config.seed,
            "quick": config.quick,
            "tolerance": TOL,
            "thrust_samples_per_segment": THRUST_SAMPLES,
            "backends": ", ".join((DEFAULT_SOLVER, *DEFAULT_FALLBACK)) + " (default chain)",
            "executor": getattr(config.executor, "name", ""),
        },
    )


def _summary(
    rows: list[dict[str, Any]],
    counts: Counter,
    worst: dict[str, tuple[float, int]],
    bugs: list[dict[str, Any]],
) -> str:
    n = len(rows)
    ok = counts.get("ok", 0)
    typed = n - ok - len(bugs)
    worst_check = max(CHECKS, key=lambda k: worst[k][0] if math.isfinite(worst[k][0]) else -1.0)
    text = (
        f"{n} random scenarios: {ok} planned, {typed} refused with a typed, explained error, "
        f"{len(bugs)} bug(s). Every planned trajectory was re-checked on the returned spline "
        "alone against the scenario (start state, continuity to snap, touchdown position, "
        "acceleration, yaw and velocities, the attitude window, the thrust on "
        f"{THRUST_SAMPLES} samples per segment, the kept FoV rows, the dynamic limits); the "
        f"largest relative residual is {worst[worst_check][0]:.3g} ({worst_check}) against "
        f"the tolerance {TOL:g}. "
    )
    if bugs:
        text += (
            "Bugs (rebuild with the reproducer column): "
            + "; ".join(f"task {b['index']}: {b['reason']}" for b in bugs[:10])
            + (" ..." if len(bugs) > 10 else "")
            + ". "
        )
    return text + (
        "The paper reports no such campaign; the counts are ours only and depend on the "
        "drawing ranges (module docstring), not on a property of the paper's method."
    )


def _figure(rows: list[dict[str, Any]]) -> Any:
    """Scatter of distance x inclination coloured by outcome, and the counts."""
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8))
    kinds = sorted({outcome_key(r) for r in rows}, key=lambda k: (k != "ok", k))
    cmap = plt.get_cmap("tab10")
    for i, kind in enumerate(kinds):
        sel = [r for r in rows if outcome_key(r) == kind]
        colour = "red" if kind.startswith("BUG") else cmap(i % 10)
        ax.scatter(
            [r["distance_m"] for r in sel],
            [r["incline_deg"] for r in sel],
            s=40 if kind.startswith("BUG") else 10,
            marker="x" if kind.startswith("BUG") else "o",
            color=colour,
            label=f"{kind} ({len(sel)})",
        )
        bx.barh(i, len(sel), color=colour)
    ax.set_xlabel("distance, m")
    ax.set_ylabel("inclination, deg")
    ax.set_title("outcome per scenario")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.15), ncol=2)
    bx.set_yticks(range(len(kinds)), kinds, fontsize=7)
    bx.invert_yaxis()
    bx.set_xlabel("scenarios")
    bx.set_title("outcome counts")
    fig.tight_layout()
    return fig


EXPERIMENT = Experiment(
    name="robustness",
    title="Randomised robustness campaign of the one-shot planner",
    paper_ref="none (ours only)",
    run=run,
)
