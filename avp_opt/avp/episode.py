"""One closed-loop Active Visual Perching episode (paper section "Active Visual Perching").

The loop, at the physics step ``dt`` (1 ms by default):

1. the estimator turns the true state into the estimate (:mod:`avp_opt.sim.estimator`), which the
   controller, the camera's mapping to the world and the planner use (``noise_in =
   "control"``: the controller alone, the paper's protocol for its noise study);
2. at ``detection_hz`` the camera sees the tag from the *true* pose and turns it into a pad
   detection through the *estimated* pose (:mod:`avp_opt.sim.detection`), fused with the
   earlier ones into the pad estimate (:mod:`avp_opt.avp.pad_filter`: bias removed, each
   weighted by its error; ``pad_estimate = "latest"`` keeps the latest alone);
3. in ``"avp"`` mode, at ``replan_hz``, while the planner is idle and the planned touchdown is
   more than ``stop_before_s`` away: anticipate the flat state at ``t_ex = t_rp + latency``
   (eq. "anti"), plan from there towards the pad estimate (the touchdown planned a margin behind
   its plane: :func:`~avp_opt.avp.pad_filter.touchdown_aim`) with the FoV step continued from
   the current plan, and switch
   to the new plan at ``t_ex`` (later when ``measured_latency`` and the planner was slower);
   a failed replan keeps the current plan, and so does a replan whose sampled body rate exceeds
   ``max_body_rate`` (a cheap sanity check: the default vehicle has no body-rate limit for the
   exact checks, and a plan from a noisy state close to touchdown can ask for hundreds of rad/s);
4. the geometric controller (eq. "control") tracks the current plan with the flatness
   feedforward, from the estimate; the dynamics (eq. "model") advance the truth by RK4.

Contact is the first time the hook-and-loop patch, ``contact_offset`` below the centre of mass
along ``-b3``, reaches the true pad plane. The loop plans with ``perch.standoff =
contact_offset``, so the centre of mass is aimed ``contact_offset`` in front of the pad estimate
and the patch at its centre (then moved behind the estimated plane by the margin, and along it
so that the path crosses the plane at the centre). The first plan is made at ``t = 0`` from the
first detection while the vehicle hovers (its latency is measured but costs no flight time).
After the planned touchdown the reference continues with the final velocity and acceleration (a
vehicle slightly short of the pad still reaches it; one that perched in the air is pulled away
by the touchdown acceleration and times out: what the margin behind the plane prevents). The
episode ends at contact with the true pad plane, at a time-out, or on divergence
(:class:`~avp_opt.avp.status.ExitStatus`); no outcome raises.

Guards (each ends the episode with a status, or is absorbed, instead of raising or hanging):

* a replan whose request is invalid (e.g. an anticipated start behind the estimated pad plane
  under large estimate noise), or whose planner raises a typed error, or which returns a
  non-finite trajectory, is a failed attempt: the loop keeps the plan it flies; the first plan
  failing so is ``PLANNING_FAILED``;
* a detection with a non-finite or zero pad position or normal is ignored (counted as a missed
  detection; at ``t = 0``: ``NO_DETECTION``);
* a non-finite estimate, reference or control, a non-finite or out-of-range state after the
  step, and an ``ArithmeticError`` / ``ValueError`` / ``LinAlgError`` from the controller or
  the dynamics end the episode as ``DIVERGED``;
* besides the ``timeout_after_s`` past the planned touchdown, a hard limit: the episode ends as
  ``TIMEOUT`` at the latest at ``MAX_DURATION_FACTOR`` times the first plan's duration plus
  ``timeout_after_s`` (replans that keep moving the touchdown cannot run it forever); a switch
  due at the replanning step itself is made in that step, which is never run twice.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import AvpError, ScenarioError
from ..models import rotation_function
from ..planner import PlanResult, at_static_duration
from ..scenario import Scenario
from ..sim.controller import (
    FlatReference,
    Gains,
    GeometricController,
    flatness_feedforward,
    reference_at,
)
from ..sim.detection import DEFAULT_ERROR_MODEL, PadDetector, PadObservation, make_detector
from ..sim.dynamics import QuadrotorDynamics, QuadState
from ..sim.estimator import StateEstimator
from ..sim.flight_limits import flight_scenario
from ..trajectory import Trajectory
from .anticipation import AnticipatedState
from .pad_filter import PadEstimate, PadFilter, TouchdownAim
from .result import EpisodeLog, EpisodeResult, PlanRecord, summarise
from .settings import AvpSettings
from .status import ExitStatus
from .step import PlanAttempt, ReplanStep, aim, loop_request, plan_attempt, replan_step

__all__ = ["MAX_DURATION_FACTOR", "run_episode", "initial_state"]

log = logging.getLogger(__name__)


MAX_DURATION_FACTOR = 5.0
"""Hard bound of an episode: it ends as ``TIMEOUT`` at the latest at this many times the first
plan's duration plus ``timeout_after_s`` (module docstring)."""


def _usable(obs: PadObservation | None) -> bool:
    """A detection the loop can aim at: a finite pad centre and a finite, nonzero normal."""
    if obs is None:
        return False
    p = np.asarray(obs.position, float)
    n = np.asarray(obs.normal, float)
    if p.shape != (3,) or n.shape != (3,):
        return False
    return bool(np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.linalg.norm(n) > 0.0)


def _finite(*arrays: object) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, float)))) for a in arrays)


def initial_state(scenario: Scenario) -> QuadState:
    """The true state at ``t = 0``: the scenario's start position and velocity, attitude from its
    acceleration and yaw by the Z-Y-X construction (hover: level), zero body rate."""
    st = scenario.start
    acc = np.asarray(st.acceleration, float)
    R = np.asarray(rotation_function()(acc, math.radians(st.yaw_deg)), float)  # eq. "R_des"
    return QuadState(np.asarray(st.position, float), np.asarray(st.velocity, float), R)


def _reference(traj: Trajectory, t: float) -> FlatReference:
    """The flat reference at ``t``; past ``t_f`` a constant-acceleration continuation."""
    tf = traj.t_final
    if t <= tf:
        return reference_at(traj, t)
    d = [np.asarray(traj.evaluate(tf, order=k), float) for k in range(3)]
    h = t - tf
    x = d[0][:3] + d[1][:3] * h + 0.5 * d[2][:3] * h * h
    v = d[1][:3] + d[2][:3] * h
    z = np.zeros(3)
    return FlatReference(x, v, d[2][:3], z, z, float(d[0][3]), 0.0, 0.0, t)


@dataclass
class _Pending:
    result: PlanResult
    record: PlanRecord
    t_switch: float
    anticipated: AnticipatedState


@dataclass
class _Loop:
    """Mutable state of one episode (kept out of the public API)."""

    scenario: Scenario
    settings: AvpSettings
    current: Trajectory | None = None
    latest: PadEstimate | None = None
    pending: _Pending | None = None
    last_latency: float = 0.0
    plans: list[PlanRecord] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def record(
        self, attempt: PlanAttempt, t_rp: float, t_ex: float, depth: float = math.nan
    ) -> PlanRecord:
        """Log ``attempt`` (made at ``t_rp`` for a switch at ``t_ex``, s, its touchdown
        ``depth`` m behind the estimated pad plane) and its failure."""
        result, err = attempt.result, attempt.error
        self.last_latency = attempt.latency_s
        fov = result.fov if result is not None else None
        record = PlanRecord(
            t_rp=t_rp,
            t_ex=t_ex,
            latency_s=attempt.latency_s,
            ok=result is not None,
            error=err,
            fov_requested=bool(fov and fov.requested),
            fov_points=len(fov.times) if fov is not None else 0,
            fov_kept=len(fov.kept) if fov is not None else 0,
            extensions=result.extensions if result is not None else 0,
            duration_s=float(result.trajectory.duration) if result is not None else float("nan"),
            aim_depth=float(depth),
            pad_estimate=self.latest,
        )
        self.plans.append(record)
        if err:
            self.failures.append(f"t = {t_rp:.3f} s: {err}")
            log.info("replan at t = %.3f s failed: %s", t_rp, err)
        return record


def _first_plan(
    scenario: Scenario,
    settings: AvpSettings,
    pad: PadEstimate,
    req: Scenario,
    where: TouchdownAim,
    t0: float = 0.0,
) -> tuple[PlanAttempt, float]:
    """The first plan of ``req`` (aimed by ``where``, starting at ``t0``, s) and its margin
    depth, m: planned, aimed again with the plan's own touchdown velocity (a sideways part
    moves the crossing) and planned once more while hovering when that moves the aim; the
    first answer is kept when the second fails."""
    attempt = plan_attempt(req, settings, t0, None)
    if attempt.result is None:
        return attempt, where.depth
    try:
        again = aim(scenario, settings, pad, attempt.result.trajectory, t0)
    except AvpError:
        return attempt, where.depth
    if (
        float(np.linalg.norm(np.subtract(again.offset, where.offset))) <= 1e-3
        and again.v_in == where.v_in
    ):
        return attempt, where.depth
    perch = again.perch(req.perch)
    second = plan_attempt(req.replace(perch=perch), settings, t0, None)
    if second.result is None:
        return attempt, where.depth
    latency = attempt.latency_s + second.latency_s
    return dataclasses.replace(second, latency_s=latency), again.depth


def _plan_here(
    scenario: Scenario,
    settings: AvpSettings,
    pad: PadEstimate,
    x: np.ndarray,
    v: np.ndarray,
    t: float,
) -> tuple[PlanAttempt, float]:
    """A plan made while hovering (the first one, at ``t = 0``, or the hovering one-shot's at
    ``t``, s) from the estimated position ``x`` (m) and velocity ``v`` (m/s) towards the pad
    estimate, and its margin depth, m (:func:`_first_plan`); an invalid request is a failed
    attempt. Towards a moving estimate its duration is the static rule's in the pad's frame
    (:func:`~avp_opt.planner.initial_duration` and the time extensions), not the planner's
    duration search: that takes several plans, and AVP's first plan, made before any velocity
    is estimated, has the static rule too; the replans keep the touchdown time."""
    depth = math.nan
    try:
        where = aim(scenario, settings, pad, None, t)
        depth = where.depth
        start = dataclasses.replace(scenario.start, position=tuple(x), velocity=tuple(v))
        perch = where.perch(scenario.perch)
        # the static rule, not the duration search (several plans): one rule for AVP's first
        # plan (its velocity estimate still zero) and one-shot's
        sc = at_static_duration(scenario.replace(target=where.target, start=start, perch=perch))
        req = loop_request(sc, settings)
    except AvpError as e:  # e.g. the estimated start behind the estimated pad plane
        error = f"invalid planning request: {type(e).__name__}: {e}"
        return PlanAttempt(None, error, 0.0), depth
    return _first_plan(scenario, settings, pad, req, where, t)


def _hover(scenario: Scenario, duration: float) -> Trajectory:
    """Holding the start position and yaw for ``duration`` s (the hovering one-shot's wait)."""
    c = np.zeros((1, 4, 2))
    c[0, :3, 0] = scenario.start.position
    c[0, 3, 0] = math.radians(scenario.start.yaw_deg)
    return Trajectory(durations=np.array([duration]), coeffs=c)


def _pad_filter(settings: AvpSettings, detector: PadDetector, moving: bool) -> PadFilter:
    """The pad filter of an episode: the detector's error model (the calibrated one for the
    rendered detector), the estimate's white noise and the frame's random walk; the velocity
    state when ``settings.pad_motion`` asks for it (``"auto"``: when the pad is ``moving``)."""
    model = getattr(detector, "error_model", DEFAULT_ERROR_MODEL)
    nz = settings.noise
    cv = settings.pad_motion == "constant-velocity" or (settings.pad_motion == "auto" and moving)
    prior = settings.pad_speed_prior if cv else 0.0
    qv = settings.pad_velocity_walk
    if settings.noise_in == "control":  # the camera maps its detections with the true pose
        return PadFilter(model, walk=settings.pad_random_walk, speed_prior=prior, velocity_walk=qv)
    sr = math.hypot(nz.attitude_std, nz.attitude_walk_std)
    return PadFilter(model, nz.position_std, sr, settings.pad_random_walk, nz, prior, qv)


def _steps(period: float, dt: float) -> int:
    """A period as a whole number of steps (at least one)."""
    return max(1, round(period / dt))


def run_episode(
    scenario: Scenario,
    settings: AvpSettings | None = None,
    seed: int = 0,
    gains: Gains | None = None,
    progress: Callable[[float], None] | None = None,
    detector: PadDetector | None = None,
    on_replan: Callable[[ReplanStep], None] | None = None,
) -> EpisodeResult:
    """Fly one episode of ``scenario`` (module docstring) and measure it.

    Parameters
    ----------
    scenario : the true pad, the start state, the vehicle, the camera and the planner settings.
        The planner never sees the true pad: only the detections.
    settings : the loop, sensors and success criteria; default :class:`AvpSettings`.
    seed : seeds every random number of the episode (estimate noise, drift, image noise,
        analytic detection errors); the same seed gives the same episode when
        ``settings.measured_latency`` is False.
    gains : controller gains; default :meth:`Gains.scaled` for the scenario's vehicle.
    progress : called with the simulated time (s) every 50 steps (a progress bar's hook).
    detector : a detector of one's own (any :class:`~avp_opt.sim.detection.PadDetector`);
        default the one ``settings.detection`` names, seeded from ``seed``.
    on_replan : called with every replanning step (:class:`~avp_opt.avp.step.ReplanStep`, its
        inputs included, so that it can be replayed: ``step.inputs.run(settings)``).

    Raises
    ------
    ScenarioError
        Settings inconsistent with the scenario (``stop_before_s`` shorter than the attitude
        window ``perch.t_k``), or a rotating pad
        (:meth:`~avp_opt.scenario.Scenario.require_translating_pad`; a translating pad is
        moved, rendered and perched on: module docstring).

    Notes
    -----
    The episode runs with BLAS limited to one thread (``threadpoolctl``): the loop's matrices are
    small, and a multi-threaded BLAS spends more on waking its threads than on the arithmetic
    (on the 3.5 m demo episode the replanning step is about twice as fast with one thread as
    with OpenBLAS's default threads). The limit is lifted when the episode ends.

    Examples
    --------
    One AVP episode onto the 3.5 m wall with the fast analytic detector (``detection=
    "rendered"``, the default, renders every frame and runs the AprilTag detector):

    >>> import avp_opt
    >>> scenario = avp_opt.scenario_from_flags(distance=3.5, incline_deg=90.0)
    >>> episode = avp_opt.run_episode(scenario, avp_opt.AvpSettings(detection="analytic"))
    >>> episode.exit_status.value
    'contact'
    >>> episode.replans > 10  # at 30 Hz, towards the latest detection
    True
    >>> doc = episode.as_dict()  # the avp_opt.episode/1 document of `avp-opt simulate --json`
    >>> sorted(doc["interception_error"])
    ['lateral', 'normal', 'upslope']
    """
    scenario.require_translating_pad()
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_episode(scenario, settings, seed, gains, progress, detector, on_replan)


def _run_episode(
    scenario: Scenario,
    settings: AvpSettings | None,
    seed: int,
    gains: Gains | None,
    progress: Callable[[float], None] | None,
    detector: PadDetector | None,
    on_replan: Callable[[ReplanStep], None] | None,
) -> EpisodeResult:
    """:func:`run_episode`'s body."""
    s = settings if settings is not None else AvpSettings()
    if s.mode == "avp" and s.stop_before_s < scenario.perch.t_k:
        raise ScenarioError(
            f"stop_before_s = {s.stop_before_s:g} s is shorter than the attitude window "
            f"perch.t_k = {scenario.perch.t_k:g} s: replanning would cut into it"
        )
    if s.flight_limits:  # the simulator saturates these limits, and the plans respect them
        scenario = flight_scenario(scenario)
    rng = np.random.default_rng(seed)
    estimator = StateEstimator(s.noise, np.random.default_rng(rng.integers(2**63)))
    detector_kwargs: dict[str, object] = {}
    if s.detection == "rendered":
        detector_kwargs = {
            "noise_std": s.image_noise_std,
            "blur": s.motion_blur,
            "keep_frames": s.keep_frames > 0,
        }
    det_rng = np.random.default_rng(rng.integers(2**63))
    if detector is None:
        detector = make_detector(scenario, s.detection, det_rng, **detector_kwargs)
    veh = scenario.vehicle
    dyn = QuadrotorDynamics(veh, dt=s.dt)
    ctl = GeometricController(veh, gains if gains is not None else Gains.scaled(veh))
    pad = scenario.pad
    s_true = np.asarray(scenario.target.position, float)
    n_true = pad.normal
    loop = _Loop(scenario, s)
    lg = EpisodeLog()

    truth = initial_state(scenario)
    est = estimator.estimate(truth)
    if not _finite(est.x, est.v, est.R, est.Omega):
        lg.message = "non-finite state estimate at t = 0"
        lg.final = truth
        return summarise(scenario, s, seed, ExitStatus.DIVERGED, lg, loop.plans, detector)
    # what the camera mapping, the pad filter and the planner see: the estimate, or the truth
    # when the noise is in the control law only (the paper's protocol, noise_in = "control")
    nav = truth if s.noise_in == "control" else est
    first = detector.observe(0.0, truth.x, truth.R, truth.Omega, nav.x, nav.R)
    if first is not None and not _usable(first):
        log.info("detection at t = 0 ignored: non-finite pad estimate")
        first = None
    lg.detections.append((0.0, first is not None))
    if first is None:
        return summarise(scenario, s, seed, ExitStatus.NO_DETECTION, lg, loop.plans, detector)
    pad_filter = _pad_filter(s, detector, scenario.moving)
    loop.latest = pad_filter.update(first, nav.x)
    lg.observations.append(first)
    # the hovering one-shot waits oneshot_hover_s before its plan (a hover reference till then)
    hovering = s.mode == "oneshot" and s.oneshot_hover_s > 0.0
    if hovering:
        loop.current = _hover(scenario, s.oneshot_hover_s)
    else:
        attempt, depth = _plan_here(scenario, s, loop.latest, nav.x, nav.v, 0.0)
        loop.record(attempt, 0.0, 0.0, depth)
        result = attempt.result
        if result is None:
            lg.message = loop.failures[-1]
            return summarise(
                scenario, s, seed, ExitStatus.PLANNING_FAILED, lg, loop.plans, detector
            )
        loop.current = result.trajectory
    lg.trajectories.append(loop.current)

    dt = s.dt
    # rates and latencies in whole steps: replanning every 33 steps (30.3 Hz) with the default
    # latency floor of 33 steps switches to the new plan exactly at the next replanning tick
    replan_every = _steps(1.0 / s.replan_hz, dt)
    det_every = _steps(1.0 / s.detection_hz, dt)
    max_pos = float(np.linalg.norm(truth.x - s_true)) + 50.0
    t_hard = MAX_DURATION_FACTOR * loop.current.duration + s.timeout_after_s
    status = ExitStatus.TIMEOUT

    def switch(t: float) -> None:
        """Fly the pending plan from ``t`` on, when its switch time has come."""
        p = loop.pending
        if p is None:
            return
        if p.record.x_true_at_ex is None and t >= p.anticipated.t_ex - 1e-9:
            p.record.x_true_at_ex = truth.x.copy()
            p.record.x_anticipated = p.anticipated.position.copy()
        if t >= p.t_switch - 1e-9:
            loop.current = p.result.trajectory
            lg.trajectories.append(loop.current)
            lg.switch_times.append(t)
            p.record.switched = True
            loop.pending = None

    k = 0
    while True:
        t = k * dt
        cur = loop.current
        assert cur is not None
        if t > cur.t_final + s.timeout_after_s:
            status = ExitStatus.TIMEOUT
            break
        if t > t_hard:
            lg.message = (
                f"hard time limit: {t_hard:.3f} s ({MAX_DURATION_FACTOR:g} times the first "
                f"plan's duration plus timeout_after_s) without contact"
            )
            status = ExitStatus.TIMEOUT
            break
        est = estimator.estimate(truth)
        nav = truth if s.noise_in == "control" else est
        if not _finite(est.x, est.v, est.R, est.Omega):
            lg.message = f"non-finite state estimate at t = {t:.3f} s"
            status = ExitStatus.DIVERGED
            break
        # -- switch to a finished plan ---------------------------------------------------
        switch(t)
        # -- camera ----------------------------------------------------------------------
        if k % det_every == 0 and k > 0:
            obs = detector.observe(t, truth.x, truth.R, truth.Omega, nav.x, nav.R)
            if obs is not None and not _usable(obs):
                log.info("detection at t = %.3f s ignored: non-finite pad estimate", t)
                obs = None
            lg.detections.append((t, obs is not None))
            if obs is not None:
                if s.pad_estimate == "latest":  # the latest detection alone
                    pad_filter = _pad_filter(s, detector, scenario.moving)
                loop.latest = pad_filter.update(obs, nav.x)
                lg.observations.append(obs)
        # -- the hovering one-shot's plan ------------------------------------------------
        if hovering and k >= _steps(s.oneshot_hover_s, dt):
            hovering = False
            assert loop.latest is not None
            attempt, depth = _plan_here(scenario, s, loop.latest, nav.x, nav.v, t)
            loop.record(attempt, t, t, depth)
            if attempt.result is None:
                lg.message = loop.failures[-1]
                status = ExitStatus.PLANNING_FAILED
                break
            loop.current = attempt.result.trajectory  # made while hovering, flown from now
            lg.trajectories.append(loop.current)
            lg.switch_times.append(t)
            t_hard = t + MAX_DURATION_FACTOR * loop.current.duration + s.timeout_after_s
        # -- replanning ------------------------------------------------------------------
        if k % replan_every == 0 and k > 0:
            cur = loop.current
            if (
                s.mode == "avp"
                and loop.pending is None
                and t < cur.t_final - s.stop_before_s
                and loop.latest is not None
            ):
                lat = s.latency_floor_s
                if s.measured_latency:
                    lat = max(lat, loop.last_latency)
                t_ex = (k + _steps(lat, dt)) * dt
                assert loop.latest is not None
                step = replan_step(scenario, s, cur, t, t_ex, nav.x, nav.v, loop.latest)
                ant, result = step.anticipated, step.attempt.result
                depth = step.aim.depth if step.aim is not None else math.nan
                record = loop.record(step.attempt, t, t_ex, depth)
                if on_replan is not None:
                    on_replan(step)
                if result is not None:
                    t_switch = t_ex
                    if s.measured_latency:
                        late = math.ceil(max(s.latency_floor_s, record.latency_s) / dt - 1e-9)
                        t_switch = max(t_ex, (k + late) * dt)
                    loop.pending = _Pending(result, record, t_switch, ant)
                    if t_switch <= t + 1e-12:  # zero latency: switch now, in this step
                        switch(t)
        # -- control and physics ---------------------------------------------------------
        ref = _reference(loop.current, t)
        try:
            if t <= loop.current.t_final:
                _, Om_c, dOm_c = flatness_feedforward(ref, veh)
            else:
                Om_c, dOm_c = np.zeros(3), np.zeros(3)
            out = ctl.command(est, ref, Om_c, dOm_c)
            if not _finite(out.tau, out.M):
                raise ArithmeticError(f"non-finite control (tau = {out.tau}, M = {out.M})")
            tau, M = dyn.saturate(out.tau, out.M)
            nxt = dyn.step(truth, tau, M, dt=dt, saturate=False)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as e:
            lg.message = f"numerical failure at t = {t:.3f} s: {e}"
            status = ExitStatus.DIVERGED
            break
        lg.record(truth, est, ref, tau, M)
        if nxt.diverged(max_position=max_pos, max_speed=50.0, max_rate=200.0):
            lg.message = f"state diverged at t = {t + dt:.3f} s"
            status = ExitStatus.DIVERGED
            break
        # the hook-and-loop patch sits contact_offset below the centre of mass, along -b3
        p0 = truth.x - s.contact_offset * truth.R[:, 2]
        p1 = nxt.x - s.contact_offset * nxt.R[:, 2]
        # against the true pad plane, where a moving pad is at each end of the step
        g0 = float(n_true @ (p0 - scenario.pad_centre_at(t)))
        g1 = float(n_true @ (p1 - scenario.pad_centre_at(t + dt)))
        if g0 > 0.0 >= g1:
            a = g0 / (g0 - g1)
            lg.contact = (
                t + a * dt,
                p0 + a * (p1 - p0),
                truth.v + a * (nxt.v - truth.v),
                (nxt.R if a > 0.5 else truth.R).copy(),
            )
            truth = nxt
            status = ExitStatus.CONTACT
            break
        truth = nxt
        k += 1
        if progress is not None and k % 50 == 0:
            progress(t)
    lg.final = truth
    return summarise(scenario, s, seed, status, lg, loop.plans, detector)
