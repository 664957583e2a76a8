"""Settings of a closed-loop episode: the AVP loop, the sensors and the success criteria."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ScenarioError, UnknownSolverError
from ..scenario import DYNAMIC_CHECKS
from ..sim.detection import MODES as DETECTION_MODES
from ..sim.estimator import EstimatorNoise
from ..solvers import BACKENDS, DEFAULT_SOLVER

__all__ = [
    "AvpSettings",
    "SuccessCriteria",
    "MODES",
    "DETECTION_MODES",
    "PAD_ESTIMATES",
    "PAD_MOTIONS",
    "VIO_NOISE",
]

VIO_NOISE = EstimatorNoise(
    position_std=0.001,
    velocity_std=0.005,
    attitude_std=0.001,
    rate_std=0.01,
    rate_hz=300.0,
    velocity_walk_std=0.025,
    attitude_walk_std=0.003,
    correlation_time=1.0,
)
"""The default estimate error: a visual-inertial odometry's, smooth, correlated in time and
drifting (:mod:`avp_opt.sim.estimator`). A Gauss-Markov velocity error of 2.5 cm/s with a 1 s
correlation time, integrated into position
(:meth:`~avp_opt.sim.estimator.EstimatorNoise.drift_variance`), gives a position error per axis
with an RMS over a 1.8 s (3.5 m) approach of 2.1 cm and over 2.6 s (7.5 m) of 2.9 cm, within
the paper's own VIO estimation RMSE of 2 to 12 cm per axis over its 1.5 to 4.5 m flights (table
"tracking error", ``tab:tracking_error``), and a standard deviation at the end of the approach
of 3.5 and 4.6 cm, 1.0 and 0.6 % of the distance: the drift of VIO pipelines on the EuRoC MAV
sequences is of that order (J. Delmerico and D. Scaramuzza, "A benchmark comparison of
monocular visual-inertial odometry algorithms for flying robots", ICRA 2018). Attitude: a
Gauss-Markov error of 0.003 rad (0.17 deg; gravity keeps roll and pitch observable). White noise
on top: 1 mm, 5 mm/s, 0.001 rad, and 0.01 rad/s on the body rate (the gyro's) at 300 Hz."""
WHITE_NOISE = EstimatorNoise(
    position_std=0.005, velocity_std=0.02, attitude_std=0.002, rate_std=0.01, rate_hz=300.0
)
"""White noise of 5 mm, 2 cm/s, 0.11 deg and 0.6 deg/s at 300 Hz (the default before the VIO
model; ``avp-opt simulate --noise-model white``)."""
NOISE_MODELS = {"vio": VIO_NOISE, "white": WHITE_NOISE}
"""The named estimate-error models of ``avp-opt simulate --noise-model``."""
NOISE_IN = ("estimate", "control")
"""Where the estimate error acts (:attr:`AvpSettings.noise_in`)."""

MODES = ("avp", "oneshot")
"""Episode modes: Active Visual Perching or the one-shot baseline."""


@dataclass(frozen=True)
class SuccessCriteria:
    """When a contact counts as a perch.

    Contact is the first time the hook-and-loop patch under the vehicle (``contact_offset``
    below the centre of mass along ``-b3``) reaches the pad plane; the errors are those of that
    contact point. The defaults
    are ours (the paper does not state its criteria): the hook-and-loop pad is taken as a disc
    of ``radius`` 0.15 m, half the side of the default 0.3 m tag it carries; the hook-and-loop
    patch under the vehicle holds when ``b3`` is within 20 deg of the normal; the speed into
    the pad must be positive (it must press the patch, paper: "forward momentum") and at most
    1.5 m/s, five times the planned 0.3 m/s; the total speed at most 3.5 m/s (the planned
    impact is 2.02 m/s on a wall).
    """

    radius: float = 0.15
    """Largest in-plane distance of the contact point from the pad centre, m."""
    b3_angle_deg: float = 20.0
    """Largest angle between ``b3`` and the pad normal at contact, deg."""
    v_in_min: float = 0.0
    """Smallest speed into the pad at contact (exclusive), m/s."""
    v_in_max: float = 1.5
    """Largest speed into the pad at contact, m/s."""
    speed_max: float = 3.5
    """Largest total speed at contact, m/s."""

    def __post_init__(self) -> None:
        for name in ("radius", "b3_angle_deg", "v_in_max", "speed_max"):
            if not _number(self, name) > 0:
                raise ScenarioError(f"criteria.{name} must be > 0, got {getattr(self, name)!r}")
        if _number(self, "v_in_min") >= self.v_in_max:
            raise ScenarioError(
                f"criteria.v_in_min = {self.v_in_min!r} m/s must be below "
                f"criteria.v_in_max = {self.v_in_max!r} m/s"
            )
        if self.b3_angle_deg > 180.0:
            raise ScenarioError(
                f"criteria.b3_angle_deg = {self.b3_angle_deg!r} must be at most 180 deg"
            )


@dataclass(frozen=True)
class AvpSettings:
    """One closed-loop episode (paper section "Active Visual Perching", Setup)."""

    mode: str = "avp"
    """``"avp"``: replan at ``replan_hz`` until ``stop_before_s`` before touchdown;
    ``"oneshot"``: plan once from the first detection and fly it."""
    detection: str = "rendered"
    """``"rendered"``: OpenCV-rendered frames through the real AprilTag detector;
    ``"analytic"``: projection with the calibrated error model (fast, for sweeps)."""
    replan_hz: float = 30.0
    """Replanning rate, Hz (paper: 30 Hz)."""
    detection_hz: float = 10.0
    """Tag detection rate, Hz (paper: 10 Hz)."""
    latency_floor_s: float = 1.0 / 30.0
    """Smallest planning latency, s: the anticipation horizon ``t_ex - t_rp`` (eq. "anti")."""
    measured_latency: bool = False
    """When True, the latency is ``max(floor, measured wall-clock time of the planner)``: the
    previous call's for ``t_ex``, this call's for the switch. The episode then depends on the
    machine's speed; the default False keeps it deterministic for a seed (the measured figures
    are reported either way)."""
    stop_before_s: float = 0.3
    """No replanning starts later than this before the planned touchdown, s (it must exceed the
    attitude window ``perch.t_k``)."""
    max_body_rate: float = 25.0
    """A replan whose body rate, sampled at 120 times, exceeds this is rejected and the current
    plan kept, rad/s (ours: about twice the paper's 750 deg/s envelope)."""
    flight_limits: bool = True
    """Fly the vehicle with the moment, yaw-moment and body-rate limits of a 250 g quadrotor
    (:data:`avp_opt.sim.flight_limits.FLIGHT_LIMITS`) where the scenario's ``[vehicle]`` leaves
    them unset: the simulator saturates them and every plan of the loop is asked to respect
    them. False flies the scenario's vehicle as it is (unlimited where unset)."""
    dynamic_check: str = "sampled"
    """How the loop's plans check the vehicle's dynamic limits (``planner.dynamic_check``):
    ``"sampled"`` (default; about 1 ms) or ``"exact"`` (the proofs: 0.1-1 s a plan, beyond the
    33 ms replanning period)."""
    replan_extensions: int = 0
    """Time extensions a replan may add when a bound fails (Algorithm "GBC"; the first plan
    keeps ``planner.max_extensions``). Default 0: the plan being flown already meets every
    bound, so a replan that cannot meet them in the time left is a failed attempt and the loop
    keeps flying that plan; with extensions allowed, replans 0.4 s before touchdown from a
    state off the plan (a saturated moment) put the touchdown 1.4 s later."""
    timeout_after_s: float = 0.5
    """The episode ends as a time-out this long after the planned touchdown without contact, s."""
    noise: EstimatorNoise = field(default_factory=lambda: VIO_NOISE)
    """State-estimate noise and drift; default :data:`VIO_NOISE`."""
    noise_in: str = "estimate"
    """``"estimate"``: the noisy estimate is what the controller, the camera's mapping and the
    planner see; ``"control"``: the controller alone (the paper's protocol for figure "Sensor
    noise": the noise is injected in the control law)."""
    image_noise_std: float = 2.0
    """Sensor noise of the rendered frames, grey levels."""
    motion_blur: bool = True
    """Blur the rendered frames by the body rate over the exposure."""
    solver: str | None = DEFAULT_SOLVER
    """QP backend of the replanning; ``None`` takes the scenario's ``planner.solver``. Default
    :data:`avp_opt.solvers.DEFAULT_SOLVER`, the planner's (its docstring says why;
    ``benchmarks/replan.py`` times the step with every backend)."""
    fov_fallback: str = "drop-relaxed"
    """``planner.fov_fallback`` used inside the loop by ``planner.fov_method = "passes"`` (one
    elastic LP instead of several)."""
    fov_iterations: int = 1
    """``planner.fov_iterations`` of a replan with ``planner.fov_method = "scp"``: convex
    subproblems per replan, each replan continuing from the plan being flown (the first plan
    keeps the scenario's cap and runs to convergence)."""
    fov_spacing: float = 0.05
    """``planner.fov_spacing`` of a replan with ``"scp"``, s: coarser than a one-shot plan's so
    that a replan fits the 30 Hz period."""
    keep_frames: int = 6
    """Rendered frames kept for the camera strip (evenly spread over the episode); 0: none."""
    dt: float = 1e-3
    """Physics and control step, s."""
    contact_offset: float = 0.03
    """Distance from the centre of mass to the hook-and-loop patch under the vehicle, along
    ``-b3``, m (ours: the paper does not give it): contact is when the patch reaches the pad.
    The loop's plans aim the patch at the pad centre: every request gets ``perch.standoff =
    contact_offset`` (the scenario's own standoff is replaced)."""
    criteria: SuccessCriteria = field(default_factory=SuccessCriteria)
    """When a contact counts as a perch."""
    pad_estimate: str = "fused"
    """``"fused"``: every detection fused, bias-corrected and weighted by its error
    (:class:`~avp_opt.avp.pad_filter.PadFilter`); ``"latest"``: the latest detection alone
    (bias-corrected), the loop before the robust closed-loop work."""
    pad_random_walk: float = 0.002
    """Random walk of the estimated world frame between detections, m/sqrt(s) (the filter's
    process noise: older detections lose weight as the frame drifts; ours)."""
    pad_motion: str = "auto"
    """The pad filter's model (issue 21): ``"static"``, the centre alone; ``"constant-velocity"``,
    the centre and its velocity (:class:`~avp_opt.avp.pad_filter.PadFilter`), the replans aimed
    at the pad predicted to their start; ``"auto"`` (default), constant-velocity when the
    scenario's pad moves (what the loop is told is whether the pad may move, never its
    velocity: the estimate starts at zero)."""
    pad_speed_prior: float = 3.0
    """Standard deviation of the pad's velocity per axis before the first detection, m/s (the
    constant-velocity model's prior; ours: of the order of the 0.5 to 2 m/s platforms)."""
    pad_velocity_walk: float = 0.05
    """White-noise acceleration of a moving pad, m/s^1.5 (the constant-velocity model's process
    noise; ours: a platform that holds its velocity)."""
    oneshot_hover_s: float = 0.0
    """``"oneshot"`` mode: hover this long at the start collecting detections, then plan once
    from the fused estimate (issue 21's one-shot baseline on a moving pad: 0.5 s, its pose and
    velocity estimated from them), s; 0 (default): plan from the first detection at ``t = 0``."""
    touchdown_sigmas: float = 3.0
    """The touchdown is planned this many standard deviations of the pad estimate (along its
    normal) behind the estimated plane (:func:`~avp_opt.avp.pad_filter.touchdown_aim`)."""
    touchdown_depth_min: float = 0.01
    """Smallest depth of the planned touchdown behind the estimated plane, m: the tracking
    error's share (ours)."""
    touchdown_crossing: float = 0.075
    """The along-pad error, m, that a ``touchdown_sigmas`` error of the pad estimate along its
    normal may cause: the speed into the pad is raised until it does not, and, on steep pads,
    until the path closes the wanted margin inside the attitude window (half the 0.15 m pad
    radius; 0 keeps ``perch.v_in``; :func:`~avp_opt.avp.pad_filter.touchdown_aim`, "Crossing
    speed")."""
    touchdown_speed_max: float = 1.0
    """Largest speed into the pad that rule asks for, m/s (two thirds of the success
    criteria's 1.5 m/s)."""
    touchdown_depth_max: float = 0.05
    """Largest depth, m (besides the cap of :func:`~avp_opt.avp.pad_filter.touchdown_aim`: what
    the path closes in the first half of the attitude window, 3.4 cm on a wall at the default
    perch conditions)."""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ScenarioError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.detection not in DETECTION_MODES:
            raise ScenarioError(
                f"detection must be one of {', '.join(DETECTION_MODES)}, got {self.detection!r}"
            )
        for name in ("replan_hz", "detection_hz", "dt", "max_body_rate"):
            v = _number(self, name)
            if not v > 0:
                raise ScenarioError(f"{name} must be a positive number, got {v!r}")
        for name in (
            "latency_floor_s",
            "stop_before_s",
            "timeout_after_s",
            "image_noise_std",
            "contact_offset",
        ):
            v = _number(self, name)
            if not v >= 0:
                raise ScenarioError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.dt > 0.002:
            raise ScenarioError(f"dt = {self.dt:g} s: the physics step must be 2 ms or finer")
        if self.dynamic_check not in DYNAMIC_CHECKS:
            raise ScenarioError(
                f"dynamic_check must be one of {', '.join(DYNAMIC_CHECKS)}, "
                f"got {self.dynamic_check!r}"
            )
        for name in ("measured_latency", "motion_blur", "flight_limits"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ScenarioError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.solver is not None:
            if self.solver not in BACKENDS:
                raise UnknownSolverError(
                    f"solver = {self.solver!r} is not a known solver; choose one of: "
                    + ", ".join(sorted(BACKENDS))
                    + " (or None for the scenario's planner.solver)"
                )
        if self.fov_fallback not in FOV_FALLBACKS:
            raise ScenarioError(
                f"fov_fallback must be one of {', '.join(FOV_FALLBACKS)}, got {self.fov_fallback!r}"
            )
        if (
            isinstance(self.replan_extensions, bool)
            or not isinstance(self.replan_extensions, (int, np.integer))
            or not 0 <= self.replan_extensions <= 100
        ):
            raise ScenarioError(
                f"replan_extensions must be an integer in [0, 100], got {self.replan_extensions!r}"
            )
        if (
            isinstance(self.fov_iterations, bool)
            or not isinstance(self.fov_iterations, (int, np.integer))
            or not 1 <= self.fov_iterations <= 1000
        ):
            raise ScenarioError(
                f"fov_iterations must be an integer in [1, 1000], got {self.fov_iterations!r}"
            )
        if not 1e-3 <= _number(self, "fov_spacing") <= 0.2:
            raise ScenarioError(f"fov_spacing must lie in [0.001, 0.2] s, got {self.fov_spacing!r}")
        if (
            isinstance(self.keep_frames, bool)
            or not isinstance(self.keep_frames, (int, np.integer))
            or self.keep_frames < 0
        ):
            raise ScenarioError(f"keep_frames must be an integer >= 0, got {self.keep_frames!r}")
        if self.noise_in not in NOISE_IN:
            raise ScenarioError(
                f"noise_in must be one of {', '.join(NOISE_IN)}, got {self.noise_in!r}"
            )
        if self.pad_estimate not in PAD_ESTIMATES:
            raise ScenarioError(
                f"pad_estimate must be one of {', '.join(PAD_ESTIMATES)}, got {self.pad_estimate!r}"
            )
        if self.pad_motion not in PAD_MOTIONS:
            raise ScenarioError(
                f"pad_motion must be one of {', '.join(PAD_MOTIONS)}, got {self.pad_motion!r}"
            )
        if not 0.0 < _number(self, "pad_speed_prior") <= 100.0:
            raise ScenarioError(
                f"pad_speed_prior must lie in (0, 100] m/s, got {self.pad_speed_prior!r}"
            )
        if not 0.0 <= _number(self, "oneshot_hover_s") <= 10.0:
            raise ScenarioError(
                f"oneshot_hover_s must lie in [0, 10] s, got {self.oneshot_hover_s!r}"
            )
        for name in (
            "pad_random_walk",
            "pad_velocity_walk",
            "touchdown_sigmas",
            "touchdown_depth_min",
            "touchdown_crossing",
            "touchdown_speed_max",
        ):
            if not _number(self, name) >= 0:
                raise ScenarioError(
                    f"{name} must be a finite number >= 0, got {getattr(self, name)!r}"
                )
        if not self.touchdown_depth_min <= _number(self, "touchdown_depth_max") <= 0.2:
            raise ScenarioError(
                f"touchdown_depth_max = {self.touchdown_depth_max!r} m must lie between "
                f"touchdown_depth_min ({self.touchdown_depth_min!r} m) and 0.2 m"
            )
        if not isinstance(self.noise, EstimatorNoise):
            raise ScenarioError(f"noise must be an EstimatorNoise, got {type(self.noise).__name__}")
        if not isinstance(self.criteria, SuccessCriteria):
            raise ScenarioError(
                f"criteria must be a SuccessCriteria, got {type(self.criteria).__name__}"
            )


PAD_ESTIMATES = ("fused", "latest")
"""The values of :attr:`AvpSettings.pad_estimate`."""
PAD_MOTIONS = ("auto", "static", "constant-velocity")
"""The values of :attr:`AvpSettings.pad_motion`."""
FOV_FALLBACKS = ("drop-conflicting", "drop-relaxed", "drop-all")
"""The values of ``planner.fov_fallback`` (:class:`avp_opt.scenario.PlannerSettings`)."""


def _number(obj: object, name: str) -> float:
    """Field ``name`` of ``obj`` as a finite float, or a :class:`ScenarioError` naming it."""
    v = getattr(obj, name)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{name} must be a number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        x = float("inf")
    if not np.isfinite(x):
        raise ScenarioError(f"{name} must be a finite number, got {v!r}")
    return x
