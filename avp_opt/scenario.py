"""Scenarios: the perching request as frozen dataclasses, loaded from TOML or built from flags.

The file format and the frames are the contract of ``shared/conventions.md``: SI units inside the
code, degrees only in user-facing fields suffixed ``_deg``. Every field has a default; a file gives
only what differs; unknown keys are an error.

One rule is specific to the two impact-velocity fields: in a scenario *file*, an omitted ``v_in`` or
``v_slope`` key means "free" (conventions.md, "each free when omitted"); the string ``"free"`` is
accepted too. The dataclass defaults (used by the CLI flags and by ``Scenario()``) are the paper's
values, 0.3 m/s into the pad and -2.0 m/s along it (paper, Results/Setup).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError, UnknownSolverError, finite_number
from .solvers import BACKENDS, DEFAULT_FALLBACK, DEFAULT_SOLVER

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "G",
    "Target",
    "Start",
    "Perch",
    "Vehicle",
    "Camera",
    "PlannerSettings",
    "Scenario",
    "PadFrame",
    "load_scenario",
    "scenario_from_flags",
]

G = 9.81
"""Gravitational acceleration, m/s^2 (conventions.md: gravity is ``-g e3``)."""

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Target:
    """The landing pad."""

    position: Vec3 = (3.5, 0.0, 1.5)
    """Pad centre ``s`` in the world frame, m."""
    inclination_deg: float = 90.0
    """Angle between the floor and the pad, deg: 0 = floor, 90 = wall. Supported range 0..90."""
    azimuth_deg: float = 0.0
    """Approach azimuth ``phi``, deg: ``d = (cos phi, sin phi, 0)`` points from vehicle to pad."""
    size: float = 0.3
    """Side of the tag's black square, m (vision only)."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """Pad velocity, m/s, world frame, constant: a moving pad (zero: static). ``position`` and
    the axes are those at the start of the plan (conventions.md)."""
    yaw_rate_deg: float = 0.0
    """Rotation rate of the pad about its normal ``n`` (right-handed), deg/s; zero: the axes
    keep their directions."""


@dataclass(frozen=True)
class Start:
    """The vehicle's initial flat state; omitted derivatives are zero."""

    position: Vec3 = (0.0, 0.0, 1.5)
    """Initial position, m."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """Initial velocity, m/s."""
    acceleration: Vec3 = (0.0, 0.0, 0.0)
    """Initial acceleration, m/s^2 (thrust direction follows from it, eq. "b3")."""
    jerk: Vec3 = (0.0, 0.0, 0.0)
    """Initial jerk, m/s^3 (set by replanning; zero for a start from hover)."""
    snap: Vec3 = (0.0, 0.0, 0.0)
    """Initial snap, m/s^4 (set by replanning; zero for a start from hover)."""
    yaw_deg: float = 0.0
    """Initial yaw, deg."""
    yaw_rate_deg: float = 0.0
    """Initial yaw rate, deg/s (set by replanning; zero for a start from hover)."""
    yaw_accel_deg: float = 0.0
    """Initial yaw acceleration, deg/s^2 (set by replanning); yaw jerk and snap start at zero."""


@dataclass(frozen=True)
class Perch:
    """Touchdown conditions (paper eqs. "acceleration constraint" and
    "acceleration discrete ineq constraint")."""

    alpha: float = 4.0
    """Thrust acceleration at touchdown, m/s^2: ``a(t_f) = alpha n - g e3``."""
    v_in: float | None = 0.3
    """Speed into the surface ``-v(t_f) . n``, m/s; ``None`` leaves it free (paper's v_S1 in the
    FoV-velocity section)."""
    v_slope: float | None = -2.0
    """Velocity along the up-slope axis ``v(t_f) . u``, m/s; ``None`` leaves it free (paper's
    v_S3 in the FoV-velocity section; negative slides down the wall)."""
    t_k: float = 0.15
    """Length of the pre-impact attitude window, s."""
    dt: float = 0.01
    """Sampling step of that window, s."""
    q: float = 0.1
    """Relative tolerance of that window (dimensionless)."""
    standoff: float = 0.0
    """Distance from the centre of mass to the contact patch under the vehicle along ``-b3``, m.
    The centre of mass touches down at ``s + standoff n`` so that the patch meets the pad
    centre; 0 is the paper's convention (centre of mass on the pad centre)."""
    aim: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Offset of the planned touchdown from ``s + standoff n``, world frame, m: the closed loop's
    margin behind the estimated pad plane and its shift along it
    (:func:`avp_opt.avp.pad_filter.touchdown_aim`); the FoV constraint keeps looking at the tag
    at ``s``. 0 (the default) elsewhere."""


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body and actuator parameters (paper eq. "model", "global constraint")."""

    mass: float = 0.25
    """Mass ``m``, kg."""
    inertia: Vec3 = (6.0e-4, 6.0e-4, 1.1e-3)
    """Diagonal of the inertia matrix ``J``, kg m^2."""
    thrust_min: float = 0.3
    """Smallest total thrust ``tau_min``, N."""
    thrust_max: float = 7.0
    """Largest total thrust ``tau_max``, N."""
    thrust_rate_max: float | None = None
    """Largest ``|d tau/dt|``, N/s; checked exactly when set (appendix "Thrust Rate")."""
    body_rate_max: float | None = None
    """Largest ``|Omega|``, rad/s; checked exactly when set (eq. "omega bound", corrected)."""
    angular_accel_max: float | None = None
    """Largest ``|dOmega/dt|``, rad/s^2; checked exactly when set (appendix "Angular
    acceleration", corrected)."""
    moment_max: float | None = None
    """Largest ``|M|``, N m; checked exactly when set (appendix "Moments", corrected)."""
    yaw_moment_max: float | None = None
    """Largest ``|M . e3|`` (the yaw moment about the body axis ``b3``), N m; checked on a dense
    sample grid when set (:func:`avp_opt.dynamic_bounds.sample_dynamics`: the appendix bounds
    the norm only, so no exact bound of one component exists here). A quadrotor's yaw authority
    (rotor drag torque) is several times weaker than its roll and pitch authority
    (:mod:`avp_opt.sim.flight_limits`)."""


@dataclass(frozen=True)
class Camera:
    """Front camera used to see the tag."""

    fov_deg: float = 70.0
    """Full field of view, deg; the cone ratio is ``r/h = tan(fov/2)`` (eq. "fov nonlinear")."""
    tilt_deg: float = 0.0
    """Downward tilt ``beta`` of the optical axis, deg: ``c_B = (cos beta, 0, -sin beta)``."""
    offset: Vec3 = (0.0, 0.0, 0.0)
    """Camera centre in the body frame, m."""
    resolution: tuple[int, int] = (640, 480)
    """Image width and height, px."""


DYNAMIC_CHECKS = ("exact", "sampled")
"""The values of ``planner.dynamic_check`` (:class:`PlannerSettings`)."""

FOV_METHODS = ("passes", "scp", "look-at")
"""The values of ``planner.fov_method`` (:class:`PlannerSettings`)."""


@dataclass(frozen=True)
class PlannerSettings:
    """Spline parameterisation, cost and solver choice (eqs. "poly spline", "cost integral")."""

    degree: int = 9
    """Polynomial degree ``N`` of every segment (N + 1 coefficients per axis)."""
    segments: int = 2
    """Number of polynomial segments."""
    cost_derivative: int = 4
    """Order ``j`` of the minimised derivative: 4 = snap, 3 = jerk, 2 = acceleration."""
    fov: bool = True
    """Make the plan perception-aware (the field-of-view constraint, eq. "fov nonlinear")."""
    fov_method: str = "scp"
    """How: ``"scp"`` (default) keeps the cone as an exact L1 penalty at dense points and
    iterates convex subproblems to a stationary point (SCvx, :mod:`avp_opt.fov_elastic`,
    :mod:`avp_opt.formulations.scp`): the tag is kept in view where the perch allows, and out
    of view as little as it allows (measured on the 3.5 m wall: 58.5 % of the time in view
    without the FoV step, 75.9 % with it, for 2.9 times the snap cost, in about 0.3 s).
    ``"passes"`` is the paper's: ``fov_passes`` QPs with the cone linearised at ``fov_points``
    points inside the small trust region of eq. "FoV region", rows dropped on a conflict
    (:mod:`avp_opt.fov_planning`; the C export implements this one; it barely moves a plan:
    58.6 % there). ``"look-at"`` is a baseline: the FoV-free path with the yaw tracking the
    bearing to the pad (:mod:`avp_opt.fov_lookat`)."""
    fov_weight: float = 20.0
    """``"scp"``: weight ``w`` of the view deficit ``int max(0, -h) dt`` (m s) against the
    snap cost scaled by the FoV-free optimum, (m s)^-1. The default 20 = 1 / (0.05 m x 1 s):
    one second with the pad 5 cm outside the cone costs as much as the whole FoV-free plan
    (:data:`avp_opt.formulations.scp.DEFAULT_WEIGHT`). Larger keeps the tag in view longer for
    more snap."""
    fov_view: str = "image"
    """``"scp"``: what the penalty keeps in view (:func:`avp_opt.formulations.fov.view_cone`):
    ``"image"`` (default) the tag's bounding sphere inside the cone inscribed in the camera
    image, which the detector needs; ``"cone"`` the pad centre inside the paper's circular cone
    of the full horizontal field of view (eq. "fov nonlinear"), which reaches beyond a
    landscape image at its top and bottom."""
    fov_yaw_start: float = 2.0
    """``"scp"``: amplitude of the yaw turn of a first plan's start, rad, towards the side of the
    pad (:mod:`avp_opt.formulations.scp`, "Starts"); 0 starts from the FoV-free plan."""
    fov_spacing: float = 0.015
    """``"scp"``: largest spacing of the penalty points, s (the share of them in view then
    agrees with a 10 ms check of the exact cone to well under 1 pp)."""
    fov_iterations: int = 30
    """``"scp"``: most convex subproblems per time allocation (the replanning loop caps it:
    :attr:`avp_opt.avp.AvpSettings.fov_iterations`)."""
    fov_points: int = 8
    """``"passes"``: number ``n_p`` of points that carry the linearised FoV rows."""
    fov_passes: int = 1
    """``"passes"``: sequential re-linearisations ``K`` of the FoV rows (the paper: 1)."""
    fov_policy: str = "progressive"
    """"progressive" or "strict" (the paper's); see :mod:`avp_opt.formulations.fov`."""
    fov_fallback: str = "drop-conflicting"
    """When the FoV rows are infeasible: "drop-conflicting" drops the points of an irreducible
    conflict named by the elastic relaxation and re-solves (a deletion filter: several LPs);
    "drop-relaxed" drops every point the first elastic LP relaxes (one LP: the replanning loop's
    choice; it may drop more points than needed); "drop-all" (the paper's policy) drops every
    FoV row. ``benchmarks/replan.py`` times both."""
    solver: str = DEFAULT_SOLVER
    """QP backend: a name of :data:`avp_opt.solvers.BACKENDS`, "osqp", "proxsuite", "daqp",
    "piqp" or "cvxpy" (the reference); default :data:`DEFAULT_SOLVER`."""
    fallback: tuple[str, ...] = DEFAULT_FALLBACK
    """Backends tried in order when ``solver``'s answer cannot be used: an iteration or time
    limit, an inaccurate answer, an error, a "solved" answer that fails the planner's re-checks
    (rows, KKT residuals, finiteness), or an infeasibility claim on the FoV-free QP (it stands
    only when the fallback agrees; a FoV pass's goes to the elastic LP)."""
    duration: float | None = None
    """Initial total duration, s; ``None`` uses :func:`avp_opt.planner.initial_duration`."""
    yaw_weight: float = 1.0
    """Weight of the yaw term in the cost, (m/rad)^2."""
    max_extensions: int = 10
    """How many times time may be added when a global bound fails (Algorithm "GBC")."""
    dynamic_check: str = "exact"
    """How the vehicle's optional dynamic limits (``vehicle.*_max`` beyond the thrust) are
    checked: ``"exact"`` (default) proves them on every segment (appendix bounds,
    :func:`avp_opt.dynamic_bounds.check_dynamics`; 0.1-1 s per plan), ``"sampled"`` evaluates
    the true quantities every :data:`avp_opt.dynamic_bounds.SAMPLE_STEP_S` (about 1 ms per plan:
    what the 30 Hz replanning loop uses). The thrust check is always exact."""
    extension_s: float = 0.1
    """Time added to every segment per extension, s."""


@dataclass(frozen=True)
class PadFrame:
    """Pad axes in the world frame (conventions.md): outward normal ``n``, up-slope ``u``,
    lateral ``l = n x u``, and the horizontal approach direction ``d``."""

    normal: np.ndarray
    upslope: np.ndarray
    lateral: np.ndarray
    approach: np.ndarray

    @classmethod
    def from_angles(cls, inclination: float, azimuth: float) -> PadFrame:
        """Axes for an inclination and azimuth in rad:
        ``n = cos(theta) e3 - sin(theta) d``, ``u = sin(theta) e3 + cos(theta) d``."""
        d = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
        e3 = np.array([0.0, 0.0, 1.0])
        n = math.cos(inclination) * e3 - math.sin(inclination) * d
        u = math.sin(inclination) * e3 + math.cos(inclination) * d
        return cls(normal=n, upslope=u, lateral=np.cross(n, u), approach=d)


@dataclass(frozen=True)
class Scenario:
    """A complete perching request. Build with :func:`load_scenario`, :func:`scenario_from_flags`
    or directly; :meth:`validate` is called on construction."""

    target: Target = field(default_factory=Target)
    start: Start = field(default_factory=Start)
    perch: Perch = field(default_factory=Perch)
    vehicle: Vehicle = field(default_factory=Vehicle)
    camera: Camera = field(default_factory=Camera)
    planner: PlannerSettings = field(default_factory=PlannerSettings)

    def __post_init__(self) -> None:
        self.validate()

    # -- derived quantities -------------------------------------------------------------------
    @functools.cached_property
    def pad(self) -> PadFrame:
        """Pad axes from the target's inclination and azimuth (computed once per scenario)."""
        return PadFrame.from_angles(
            math.radians(self.target.inclination_deg), math.radians(self.target.azimuth_deg)
        )

    @property
    def moving(self) -> bool:
        """The pad moves (a nonzero ``target.velocity`` or ``target.yaw_rate_deg``)."""
        t = self.target
        return any(float(v) != 0.0 for v in t.velocity) or float(t.yaw_rate_deg) != 0.0

    def in_pad_frame(self) -> Scenario:
        """The request seen from the frame of a translating pad (the world frame moving at
        ``target.velocity``, both coinciding at the start): the pad at rest where it is at the
        start, the start velocity relative to it, every other derivative unchanged. A Galilean
        change of frame leaves the accelerations, hence thrust, attitude, body rates and the
        camera's view of the tag, unchanged, and makes the impact velocity relative to the pad
        (issue 21). A static pad is returned as it is.

        Raises
        ------
        ScenarioError
            A rotating pad (``target.yaw_rate_deg`` nonzero): its frame is not inertial, and
            it is not planned yet.
        """
        if not self.moving:
            return self
        t = self.target
        self.require_translating_pad()
        vx, vy, vz = (float(x) for x in np.subtract(self.start.velocity, t.velocity))
        start = dataclasses.replace(self.start, velocity=(vx, vy, vz))
        return self.replace(target=dataclasses.replace(t, velocity=(0.0, 0.0, 0.0)), start=start)

    def require_translating_pad(self) -> None:
        """Raise :class:`ScenarioError` for a rotating pad (``target.yaw_rate_deg`` nonzero):
        the paths that meet a translating pad (the planner in the pad's frame, the simulator)
        do not meet a rotating one, whose frame is not inertial."""
        rate = float(self.target.yaw_rate_deg)
        if rate != 0.0:
            raise ScenarioError(
                f"target.yaw_rate_deg = {rate:g} deg/s: a rotating pad is not supported yet "
                "(a translating one is); set it to zero"
            )

    def pad_centre_at(self, t: float) -> np.ndarray:
        """The pad centre at time ``t`` (s, the scenario's clock: ``target.position`` is the
        centre at ``t = 0``), m: ``s + v t`` for a pad translating at ``target.velocity``."""
        s = np.asarray(self.target.position, float)
        return s + float(t) * np.asarray(self.target.velocity, float)

    def require_static_pad(self) -> None:
        """Raise :class:`ScenarioError` for a moving pad: where it is at touchdown depends on
        the touchdown time. :func:`avp_opt.planner.plan` plans a translating pad in its frame
        (:meth:`in_pad_frame`); every other path that reads the touchdown point (the NLPs, the
        C exports, the simulator) refuses it rather than aim at the pad's start pose."""
        if self.moving:
            t = self.target
            raise ScenarioError(
                f"the pad moves (target.velocity = {list(t.velocity)} m/s, target.yaw_rate_deg "
                f"= {t.yaw_rate_deg:g} deg/s): this path does not support a moving pad yet "
                "(avp_opt.planner.plan plans a translating one); set both to zero for a "
                "static pad"
            )

    @property
    def touchdown_position(self) -> np.ndarray:
        """Centre of mass at touchdown, m: ``s + standoff n + aim`` (the pad centre ``s`` when
        ``perch.standoff`` and ``perch.aim`` are 0, the paper's convention). A moving pad raises
        :class:`ScenarioError` (:meth:`require_static_pad`)."""
        self.require_static_pad()
        s = np.asarray(self.target.position, float)
        return s + self.perch.standoff * self.pad.normal + np.asarray(self.perch.aim, float)

    @property
    def touchdown_acceleration(self) -> np.ndarray:
        """``alpha n - g e3``, m/s^2 (eq. "acceleration constraint": b3 equals the pad normal)."""
        return self.perch.alpha * self.pad.normal - np.array([0.0, 0.0, G])

    @property
    def touchdown_yaw(self) -> float:
        """Yaw at touchdown, rad: ``b2_des = (-sin psi, cos psi, 0)`` parallel to ``l``.

        Since ``l = n x u = e3 x d = (-sin phi, cos phi, 0)``, the yaw equals the azimuth ``phi``;
        it is unwrapped to the branch nearest the start yaw so that the vehicle turns the short way.
        A moving pad raises :class:`ScenarioError` (:meth:`require_static_pad`).
        """
        self.require_static_pad()
        phi = math.radians(self.target.azimuth_deg)
        psi0 = math.radians(self.start.yaw_deg)
        return psi0 + math.remainder(phi - psi0, 2.0 * math.pi)

    def replace(self, **sections: Any) -> Scenario:
        """A copy with whole sections replaced, e.g. ``s.replace(planner=PlannerSettings(...))``."""
        return dataclasses.replace(self, **sections)

    # -- validation ---------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise :class:`ScenarioError` with a fix-it message for any bad field (an unknown
        ``planner.solver`` or ``planner.fallback`` name: :class:`UnknownSolverError`, which is
        both a ScenarioError and a SolverNotFound)."""
        for name, cls in _SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ScenarioError(
                    f"Scenario.{name} must be a {cls.__name__}, got {type(value).__name__}: "
                    f"build it with {cls.__name__}(...)"
                )
        t, s, p, v, c, pl = (
            self.target,
            self.start,
            self.perch,
            self.vehicle,
            self.camera,
            self.planner,
        )
        for name, vec in (
            ("target.position", t.position),
            ("target.velocity", t.velocity),
            ("start.position", s.position),
            ("start.velocity", s.velocity),
            ("start.acceleration", s.acceleration),
            ("start.jerk", s.jerk),
            ("start.snap", s.snap),
            ("camera.offset", c.offset),
            ("perch.aim", p.aim),
        ):
            _check_vector(name, vec, 3)
        if float(np.linalg.norm(np.asarray(p.aim, float))) > 1.0:
            raise ScenarioError(f"perch.aim = {p.aim} m is more than 1 m from the pad")
        _check_vector("vehicle.inertia", v.inertia, 3)
        for name, val in (
            ("target.inclination_deg", t.inclination_deg),
            ("target.azimuth_deg", t.azimuth_deg),
            ("target.size", t.size),
            ("target.yaw_rate_deg", t.yaw_rate_deg),
            ("start.yaw_deg", s.yaw_deg),
            ("start.yaw_rate_deg", s.yaw_rate_deg),
            ("start.yaw_accel_deg", s.yaw_accel_deg),
            ("perch.alpha", p.alpha),
            ("perch.t_k", p.t_k),
            ("perch.dt", p.dt),
            ("perch.q", p.q),
            ("perch.standoff", p.standoff),
            ("vehicle.mass", v.mass),
            ("vehicle.thrust_min", v.thrust_min),
            ("vehicle.thrust_max", v.thrust_max),
            ("camera.fov_deg", c.fov_deg),
            ("camera.tilt_deg", c.tilt_deg),
            ("planner.yaw_weight", pl.yaw_weight),
            ("planner.extension_s", pl.extension_s),
        ):
            _check_finite(name, val)
        for name, opt in (("perch.v_in", p.v_in), ("perch.v_slope", p.v_slope)):
            if opt is not None:
                if isinstance(opt, bool) or not isinstance(opt, (int, float)):
                    raise ScenarioError(
                        f'{name} must be a number in m/s or "free" (or omitted) to leave it '
                        f"free, got {opt!r}"
                    )
                _check_finite(name, opt)
        if not 0.0 <= t.inclination_deg <= 90.0:
            raise ScenarioError(
                f"target.inclination_deg = {t.inclination_deg:g} is outside the supported range "
                "0..90 deg (0 = floor, 90 = wall)"
            )
        _positive("target.size", t.size, "m")
        _positive("perch.alpha", p.alpha, "m/s^2")
        _positive("perch.t_k", p.t_k, "s")
        _positive("perch.dt", p.dt, "s")
        if p.dt > p.t_k:
            raise ScenarioError(f"perch.dt = {p.dt:g} s must not exceed perch.t_k = {p.t_k:g} s")
        if p.t_k / p.dt > WINDOW_SAMPLES_MAX:
            raise ScenarioError(
                f"perch.t_k / perch.dt = {p.t_k:g} s / {p.dt:g} s gives {p.t_k / p.dt:.3g} "
                f"attitude-window samples, more than {WINDOW_SAMPLES_MAX}: raise perch.dt"
            )
        if p.standoff < 0.0:
            raise ScenarioError(f"perch.standoff = {p.standoff:g} m must be >= 0")
        if p.q < 0.0:
            raise ScenarioError(f"perch.q = {p.q:g} must be >= 0 (a relative tolerance)")
        if p.v_in is not None and p.v_in < 0.0:
            raise ScenarioError(
                f"perch.v_in = {p.v_in:g} m/s must be >= 0: it is the speed INTO the pad "
                "(omit it to leave it free)"
            )
        _positive("vehicle.mass", v.mass, "kg")
        for k, j in enumerate(v.inertia):
            _positive(f"vehicle.inertia[{k}]", j, "kg m^2")
        if v.thrust_min < 0.0:
            raise ScenarioError(f"vehicle.thrust_min = {v.thrust_min:g} N must be >= 0")
        for name in (
            "thrust_rate_max",
            "body_rate_max",
            "angular_accel_max",
            "moment_max",
            "yaw_moment_max",
        ):
            limit = getattr(v, name)
            if limit is not None:
                _check_finite(f"vehicle.{name}", limit)
                _positive(f"vehicle.{name}", limit, "(SI units)")
        if v.thrust_max <= v.thrust_min:
            raise ScenarioError(
                f"vehicle.thrust_max = {v.thrust_max:g} N must exceed "
                f"vehicle.thrust_min = {v.thrust_min:g} N"
            )
        if not 0.0 < c.fov_deg < 180.0:
            raise ScenarioError(f"camera.fov_deg = {c.fov_deg:g} must lie in (0, 180) deg")
        if not -90.0 < c.tilt_deg < 90.0:
            raise ScenarioError(f"camera.tilt_deg = {c.tilt_deg:g} must lie in (-90, 90) deg")
        if (
            not isinstance(c.resolution, (tuple, list))
            or len(c.resolution) != 2
            or any(not isinstance(r, int) or isinstance(r, bool) or r <= 0 for r in c.resolution)
        ):
            raise ScenarioError(
                f"camera.resolution = {c.resolution!r} must be two positive integers [w, h] "
                "(px), e.g. [640, 480]"
            )
        _int_in("planner.degree", pl.degree, 5, 15)
        _int_in("planner.segments", pl.segments, 1, 8)
        _int_in("planner.cost_derivative", pl.cost_derivative, 2, 4)
        _int_in("planner.fov_points", pl.fov_points, 0, 64)
        _int_in("planner.max_extensions", pl.max_extensions, 0, 100)
        _int_in("planner.fov_passes", pl.fov_passes, 1, 100)
        _int_in("planner.fov_iterations", pl.fov_iterations, 1, 1000)
        if pl.fov_method not in FOV_METHODS:
            raise ScenarioError(
                f"planner.fov_method must be one of {', '.join(map(repr, FOV_METHODS))}, "
                f"got {pl.fov_method!r}"
            )
        if pl.dynamic_check not in DYNAMIC_CHECKS:
            raise ScenarioError(
                f"planner.dynamic_check must be one of {', '.join(map(repr, DYNAMIC_CHECKS))}, "
                f"got {pl.dynamic_check!r}"
            )
        if pl.fov_view not in ("image", "cone"):
            raise ScenarioError(f"planner.fov_view must be 'image' or 'cone', got {pl.fov_view!r}")
        _check_finite("planner.fov_weight", pl.fov_weight)
        _positive("planner.fov_weight", pl.fov_weight, "(m s)^-1", "the default is 20")
        _check_finite("planner.fov_yaw_start", pl.fov_yaw_start)
        if not 0.0 <= pl.fov_yaw_start <= math.pi:
            raise ScenarioError(
                f"planner.fov_yaw_start = {pl.fov_yaw_start:g} rad must lie in [0, pi] "
                "(the default is 2.0)"
            )
        _check_finite("planner.fov_spacing", pl.fov_spacing)
        if not 1e-3 <= pl.fov_spacing <= 0.2:
            raise ScenarioError(
                f"planner.fov_spacing = {pl.fov_spacing:g} s must lie in [0.001, 0.2] s "
                "(the default is 0.015)"
            )
        if pl.fov_policy not in ("progressive", "strict"):
            raise ScenarioError(
                f"planner.fov_policy must be 'progressive' or 'strict', got {pl.fov_policy!r}"
            )
        if pl.fov_fallback not in ("drop-conflicting", "drop-relaxed", "drop-all"):
            raise ScenarioError(
                "planner.fov_fallback must be 'drop-conflicting', 'drop-relaxed' or 'drop-all', "
                f"got {pl.fov_fallback!r}"
            )
        if pl.degree < 2 * pl.cost_derivative - 1:
            raise ScenarioError(
                f"planner.degree = {pl.degree} is too low for planner.cost_derivative = "
                f"{pl.cost_derivative}: use a degree of at least {2 * pl.cost_derivative - 1} "
                "or a lower cost_derivative"
            )
        known = ", ".join(sorted(BACKENDS))
        if not isinstance(pl.solver, str) or not pl.solver:
            raise ScenarioError(
                f"planner.solver must be a backend name, one of: {known}; got {pl.solver!r}"
            )
        if pl.solver not in BACKENDS:
            raise UnknownSolverError(
                f"planner.solver = {pl.solver!r} is not a known solver; choose one of: {known}"
            )
        if not isinstance(pl.fallback, tuple) or not all(
            isinstance(b, str) and b for b in pl.fallback
        ):
            raise ScenarioError(
                "planner.fallback must be a list of backend names, e.g. ['proxsuite'] "
                f"(one of: {known}); got {pl.fallback!r}"
            )
        for b in pl.fallback:
            if b not in BACKENDS:
                raise UnknownSolverError(
                    f"planner.fallback names {b!r}, which is not a known solver; choose from: "
                    f"{known}"
                )
        if not isinstance(pl.fov, bool):
            raise ScenarioError("planner.fov must be true or false")
        if pl.duration is not None:
            _check_finite("planner.duration", pl.duration)
            _positive("planner.duration", pl.duration, "s", "omit it to let the planner guess")
            if pl.duration < p.t_k:
                raise ScenarioError(
                    f"planner.duration = {pl.duration:g} s is shorter than the attitude window "
                    f"perch.t_k = {p.t_k:g} s: give a longer duration (or omit it)"
                )
        if pl.yaw_weight <= 0.0:
            raise ScenarioError(
                f"planner.yaw_weight = {pl.yaw_weight:g} must be > 0: with no yaw cost the yaw "
                "trajectory is under-determined (the default is 1.0)"
            )
        _positive(
            "planner.extension_s", pl.extension_s, "s", "the time added per extension (default 0.1)"
        )
        # The start must lie on the outward side of the pad plane, clear of the pad.
        clearance = float(np.dot(np.subtract(s.position, t.position), self.pad.normal))
        if not clearance > 0.05:
            raise ScenarioError(
                f"start.position = {list(s.position)} lies {clearance:.3f} m from the pad plane "
                "on its outward side (the plane through target.position, oriented by "
                "target.inclination_deg and target.azimuth_deg): the start must be more than "
                "0.05 m in front of the pad, on the camera side: move the start or the pad"
            )


# -- validation helpers -----------------------------------------------------------------------
LIMITS: dict[str, tuple[float, str]] = {
    "target.position": (1.0e4, "m"),
    "target.velocity": (100.0, "m/s"),
    "target.yaw_rate_deg": (3600.0, "deg/s"),
    "start.position": (1.0e4, "m"),
    "start.velocity": (100.0, "m/s"),
    "start.acceleration": (100.0, "m/s^2"),
    "start.jerk": (1.0e4, "m/s^3"),
    "start.snap": (1.0e6, "m/s^4"),
    "camera.offset": (1.0, "m"),
    "target.azimuth_deg": (360.0, "deg"),
    "start.yaw_deg": (3600.0, "deg"),
    "start.yaw_rate_deg": (1.0e4, "deg/s"),
    "start.yaw_accel_deg": (1.0e6, "deg/s^2"),
    "perch.v_in": (100.0, "m/s"),
    "perch.v_slope": (100.0, "m/s"),
    "perch.alpha": (1.0e3, "m/s^2"),
    "perch.standoff": (1.0, "m"),
    "perch.t_k": (10.0, "s"),
    "perch.q": (1.0e3, ""),
    "vehicle.mass": (1.0e3, "kg"),
    "vehicle.thrust_min": (1.0e6, "N"),
    "vehicle.thrust_max": (1.0e6, "N"),
    "vehicle.thrust_rate_max": (1.0e6, "N/s"),
    "vehicle.body_rate_max": (1.0e4, "rad/s"),
    "vehicle.angular_accel_max": (1.0e6, "rad/s^2"),
    "vehicle.moment_max": (1.0e4, "N m"),
    "vehicle.yaw_moment_max": (1.0e4, "N m"),
    "vehicle.inertia": (1.0e3, "kg m^2"),
    "target.size": (100.0, "m"),
    "planner.duration": (600.0, "s"),
    "planner.extension_s": (10.0, "s"),
    "planner.yaw_weight": (1.0e6, "(m/rad)^2"),
}
"""Largest magnitude accepted per field (SI, or deg for ``_deg`` fields): far beyond any
perching request, and small enough that the planner's arithmetic stays finite."""

WINDOW_SAMPLES_MAX = 1000
"""Largest number of attitude-window samples ``ceil(perch.t_k / perch.dt)``."""


def _check_finite(name: str, value: object) -> None:
    x = finite_number(value, name)
    limit = LIMITS.get(name.split("[", 1)[0])
    if limit is not None and abs(x) > limit[0]:
        bound, unit = limit
        raise ScenarioError(
            f"{name} = {x:g} {unit} is out of range: its magnitude must be at most "
            f"{bound:g} {unit}".replace("  ", " ")
        )


def _check_vector(name: str, vec: object, n: int) -> None:
    if not isinstance(vec, (tuple, list)) or len(vec) != n:
        raise ScenarioError(f"{name} must be a list of {n} numbers, got {vec!r}")
    for k, x in enumerate(vec):
        _check_finite(f"{name}[{k}]", x)


def _flag_vector(name: str, value: object) -> tuple:
    """A flag's 3-vector (a list, tuple or array; numpy scalars become floats), checked by
    :func:`_check_vector`."""
    if not isinstance(value, (tuple, list, np.ndarray)):
        raise ScenarioError(f"{name} must be a list of 3 numbers, got {value!r}")
    vec = tuple(float(x) if isinstance(x, np.floating) else x for x in value)
    _check_vector(name, vec, 3)
    return vec


def _positive(name: str, value: float, unit: str, hint: str = "") -> None:
    if value <= 0.0:
        raise ScenarioError(
            f"{name} = {value:g} {unit} must be > 0" + (f": {hint}" if hint else "")
        )


def _int_in(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ScenarioError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")


# -- loading ----------------------------------------------------------------------------------
_SECTIONS: dict[str, type] = {
    "target": Target,
    "start": Start,
    "perch": Perch,
    "vehicle": Vehicle,
    "camera": Camera,
    "planner": PlannerSettings,
}
_FREE_WHEN_OMITTED = {"perch": ("v_in", "v_slope")}


def _section_from_table(section: str, table: object, source: str) -> Any:
    cls = _SECTIONS[section]
    if not isinstance(table, Mapping):
        raise ScenarioError(f"[{section}] in {source} must be a table")
    known = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise ScenarioError(
                f"unknown key '{section}.{key}' in {source}; known keys of [{section}]: "
                + ", ".join(known)
            )
        kwargs[key] = _coerce(f"{section}.{key}", value, known[key].default)
    for key in _FREE_WHEN_OMITTED.get(section, ()):
        if key not in table or table[key] == "free":
            kwargs[key] = None
    return cls(**kwargs)


def _coerce(name: str, value: object, default: object) -> object:
    """TOML arrays become tuples; ints are accepted where floats are expected."""
    if isinstance(value, list):
        return tuple(value)
    if value == "free" and name in ("perch.v_in", "perch.v_slope"):
        return None
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:  # an integer beyond the float range: rejected as not finite
            return value
    return value


def scenario_from_mapping(data: Mapping[str, object], source: str = "<mapping>") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (a mapping of tables).

    Raises
    ------
    ScenarioError
        Not a mapping of tables, unknown tables or keys, wrong types or out-of-range values
        (:class:`~avp_opt.errors.UnknownSolverError` for an unknown backend name).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"{source}: a scenario document must be a mapping of tables "
            f"({', '.join(_SECTIONS)}), got {type(data).__name__}"
        )
    sections: dict[str, Any] = {}
    for key, table in data.items():
        if key not in _SECTIONS:
            raise ScenarioError(
                f"unknown table [{key}] in {source}; known tables: " + ", ".join(_SECTIONS)
            )
        sections[key] = _section_from_table(key, table, source)
    if "perch" not in sections:
        sections["perch"] = _section_from_table("perch", {}, source)
    try:
        return Scenario(**sections)
    except TypeError as e:  # a value of the wrong type reached a dataclass
        raise ScenarioError(f"{source}: {e}") from e


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file (format of conventions.md).

    Raises
    ------
    ScenarioError
        Missing file, invalid TOML, unknown keys or out-of-range values.

    Examples
    --------
    >>> from pathlib import Path
    >>> import avp_opt
    >>> _ = Path("wall.toml").write_text(
    ...     "[target]\\nposition = [3.5, 0.0, 1.5]\\ninclination_deg = 90.0\\n"
    ...     "[start]\\nposition = [0.0, 0.0, 1.5]\\n")
    >>> scenario = avp_opt.load_scenario("wall.toml")
    >>> print(scenario.pad.normal.round(9) + 0.0)  # unit normal out of the pad, to the start
    [-1.  0.  0.]
    >>> avp_opt.load_scenario("missing.toml")
    Traceback (most recent call last):
    ...
    avp_opt.errors.ScenarioError: ...
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise ScenarioError(f"scenario file not found: {p}") from e
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"cannot read scenario file {p}: {e}") from e
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p} is not valid TOML: {e}") from e
    return scenario_from_mapping(data, source=str(p))


def scenario_from_flags(
    distance: float = 3.5,
    incline_deg: float = 90.0,
    lateral: float = 0.0,
    height: float = 0.0,
    azimuth_deg: float = 0.0,
    start: Sequence[float] = (0.0, 0.0, 1.5),
    pad_velocity: Sequence[float] = (0.0, 0.0, 0.0),
    pad_yaw_rate_deg: float = 0.0,
    **sections: Any,
) -> Scenario:
    """A scenario placed relative to the start, as the CLI flags describe it.

    The pad centre is ``s = x0 + distance d + lateral (e3 x d) + height e3``: ``distance`` (m) is
    the horizontal distance along the approach direction ``d``, ``lateral`` (m) the sideways offset
    (positive to the left), ``height`` (m) the pad's height above the start; ``pad_velocity``
    (m/s, world frame) and ``pad_yaw_rate_deg`` (deg/s about the pad normal) make it a moving
    pad, placed there at the start. ``sections`` passes
    ``perch``, ``vehicle``, ``camera`` or ``planner`` dataclasses through unchanged.

    Raises
    ------
    ScenarioError
        A non-finite or out-of-range number, a start that is not 3 numbers, an unknown section
        name, or any rule of :meth:`Scenario.validate` (e.g. the pad behind the start).

    Examples
    --------
    A 60-degree pad 3.5 m ahead of the start, 1 m to its left and 0.5 m below it:

    >>> import avp_opt
    >>> s = avp_opt.scenario_from_flags(distance=3.5, incline_deg=60.0, lateral=1.0, height=-0.5)
    >>> s.target.position
    (3.5, 1.0, 1.0)
    >>> avp_opt.scenario_from_flags(distance=-1.0)
    Traceback (most recent call last):
    ...
    avp_opt.errors.ScenarioError: ...
    """
    for name, val, bound, unit in (
        ("distance", distance, 1.0e4, "m"),
        ("incline", incline_deg, math.inf, "deg"),
        ("lateral", lateral, 1.0e4, "m"),
        ("height", height, 1.0e4, "m"),
        ("azimuth", azimuth_deg, 360.0, "deg"),
    ):
        _check_finite(name, val)
        if abs(float(val)) > bound:
            raise ScenarioError(
                f"{name} = {float(val):g} {unit} is out of range: its magnitude must be at most "
                f"{bound:g} {unit}"
            )
    start = _flag_vector("start", start)
    vel = _flag_vector("pad_velocity", pad_velocity)
    for key in sections:
        if key not in ("perch", "vehicle", "camera", "planner"):
            raise ScenarioError(
                f"unknown section {key!r}; scenario_from_flags passes perch, vehicle, camera "
                "and planner through (the target and start come from the flags)"
            )
    phi = math.radians(azimuth_deg)
    d = np.array([math.cos(phi), math.sin(phi), 0.0])
    side = np.array([-math.sin(phi), math.cos(phi), 0.0])
    s = np.asarray(start, float) + distance * d + lateral * side + np.array([0.0, 0.0, height])
    _check_finite("pad_yaw_rate", pad_yaw_rate_deg)
    target = Target(
        position=(float(s[0]), float(s[1]), float(s[2])),
        inclination_deg=float(incline_deg),
        azimuth_deg=float(azimuth_deg),
        velocity=(float(vel[0]), float(vel[1]), float(vel[2])),
        yaw_rate_deg=float(pad_yaw_rate_deg),
    )
    start_state = Start(position=(float(start[0]), float(start[1]), float(start[2])))
    return Scenario(target=target, start=start_state, **sections)
