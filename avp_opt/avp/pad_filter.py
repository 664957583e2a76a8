"""The pad estimate of the closed loop: every detection fused, each weighted by its error.

A single detection of the tag at distance ``d`` has a range error of ``axial_std(d)`` (the
calibrated :class:`~avp_opt.sim.detection.ErrorModel`, about 1 mm at 1 m and 4 cm at 7.5 m) and a
bias: the detector's range is short by ``axial_bias(d, psi)`` (about -6 cm at 7.5 m facing a
wall, a fronto-parallel effect that fades within 10 to 20 deg of the normal),
and weighting cannot remove a bias, so each detection is first corrected for it. The corrected
positions are then fused by a Kalman filter whose state is the pad centre in the (estimated)
world frame:

* measurement ``z = p_obs - b(d) l`` (``l`` the line of sight from the estimated camera, ``d``
  the range with ``d + b(d) = |p_obs - x_est|``: the true range is not known to the loop), with
  covariance ``R = sa^2 l l' + (sl^2 + (sr d)^2) (I - l l') + sp^2 I``: the detector's axial and
  lateral spreads, the attitude estimate's error ``sr`` (rad) swung over the range, and the
  position estimate's error ``sp`` (m) through which the detection is mapped to the world;
* prediction: between detections ``h`` apart, ``Q = (D(h) + q^2 h) I`` with ``D`` the state
  estimate's drift variance (:meth:`~avp_opt.sim.estimator.EstimatorNoise.drift_variance`: the
  vehicle flies by an estimate that wanders, so an old detection says less about where the pad
  is *in the frame the vehicle flies in now*) and ``q`` (m/sqrt(s)) a small random walk of ours,
  so that old detections lose weight;
* gating: after three detections, a detection whose normalised innovation exceeds the 1e-4 tail
  of the chi-squared law (3 degrees of freedom) is ignored (a pose-ambiguity flip, a mis-decode),
  but never more than three in a row: the fourth is fused (an isolated outlier is gated, an
  estimate that the detections have all left is pulled back).

A moving pad (issue 21): with ``speed_prior > 0`` the state is the centre and its velocity
``[p, v]`` (m, m/s), a constant-velocity model: ``p <- p + v h``, the white-noise acceleration
``qv`` (m/s^1.5) adding ``qv^2 [h^3/3, h^2/2; h^2/2, h] (x) I`` to the covariance, the first
detection's velocity ``0`` with standard deviation ``speed_prior`` (m/s) per axis, the
measurement the centre alone (``H = [I 0]``). The velocity also takes in the apparent motion of
the pad that the vehicle's drifting estimate causes (the pad's velocity in the frame the vehicle
flies in, which is what the planner needs). Without it (``speed_prior = 0``) the state is the
centre alone, as above. The pad's attitude is not tracked in time: a translating pad keeps its
axes.

The normal is the weighted mean of the observed normals (weights ``1 / angle_std(d)^2``),
normalised; after three detections a normal more than 30 deg from the mean (the detector's
pose-ambiguity flip) is left out of the mean. :attr:`PadEstimate.covariance` is the filter's
covariance; predicted to the planned touchdown (:meth:`PadEstimate.normal_std_at`) it sizes the
planner's touchdown margin (:func:`touchdown_aim`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..scenario import G, PadFrame, Perch, Target
from ..sim.detection import DEFAULT_ERROR_MODEL, ErrorModel, PadObservation
from ..sim.estimator import EstimatorNoise
from .pad_estimate import target_from_observation

__all__ = ["GATE_CHI2", "FLIP_DEG", "PadEstimate", "PadFilter", "TouchdownAim", "touchdown_aim"]

GATE_CHI2 = 21.1
"""Innovation gate: the 1 - 1e-4 quantile of the chi-squared law with 3 degrees of freedom."""
FLIP_DEG = 30.0
"""A normal this far from the running mean is a pose-ambiguity flip, deg."""
_GATE_AFTER = 3
_REJECT_RUN = 3
"""After this many detections rejected in a row the next one is fused ungated: the estimate,
not the detections, is then wrong (a velocity estimated from the first few detections that
carries the predicted centre away; a static estimate that a moving pad has left)."""
_E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class PadEstimate:
    """The fused pad estimate after some detections (world frame).

    ``position`` (m) and ``covariance`` (m^2, 3x3) of the pad centre, the unit outward
    ``normal``, the number of detections ``used`` (and ``rejected`` by the gates), and ``t``
    (s), the time of the last detection fused."""

    position: np.ndarray
    normal: np.ndarray
    covariance: np.ndarray
    used: int
    rejected: int
    t: float
    drift: EstimatorNoise = field(default_factory=EstimatorNoise)
    """The state estimate's error model (its drift variance)."""
    walk: float = 0.0
    """The filter's own random walk ``q``, m/sqrt(s)."""
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """The pad's estimated velocity, m/s (zero for a static model)."""
    velocity_covariance: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    """Its covariance, (m/s)^2."""
    cross_covariance: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    """The covariance of the centre with the velocity, m^2/s."""

    def position_at(self, t: float) -> np.ndarray:
        """The centre predicted to time ``t`` (s): ``position + velocity (t - self.t)``, m."""
        return self.position + (float(t) - self.t) * self.velocity

    @property
    def normal_std(self) -> float:
        """Standard deviation of the pad centre along the normal at :attr:`t`, m."""
        n = self.normal
        return float(math.sqrt(max(float(n @ self.covariance @ n), 0.0)))

    def normal_std_at(self, t: float) -> float:
        """The same predicted to time ``t`` (s), e.g. the planned touchdown: the drift of the
        vehicle's estimate since the last detection added. What decides whether the planned
        touchdown reaches the true plane."""
        h = max(float(t) - self.t, 0.0)
        n = self.normal
        extra = self.drift.drift_variance(h) + self.walk**2 * h
        # the velocity's share: n' (h (Ppv + Pvp) + h^2 Pvv) n
        extra += float(n @ (2.0 * h * self.cross_covariance + h * h * self.velocity_covariance) @ n)
        return float(math.sqrt(max(self.normal_std**2 + extra, 0.0)))

    def target(self, prior: Target, t: float | None = None) -> Target:
        """The planner's :class:`~avp_opt.scenario.Target` at this estimate: the centre
        predicted to ``t`` (s; default :attr:`t`), the estimated velocity (the prior's is the
        truth and is not used) and no rotation."""
        when = self.t if t is None else float(t)
        target = target_from_observation(self.position_at(when), self.normal, prior)
        v = tuple(float(x) for x in self.velocity)
        return dataclasses.replace(target, velocity=v, yaw_rate_deg=0.0)  # type: ignore[arg-type]


class PadFilter:
    """Fuses detections into a :class:`PadEstimate` (module docstring).

    Parameters
    ----------
    error_model : the detector's calibrated error model, with its range bias.
    position_std : the estimate's position error, m (``sp``).
    attitude_std : the estimate's attitude error, rad (``sr``).
    walk : a random walk of the pad between detections, m/sqrt(s) (``q``).
    noise : the state estimate's error model: its drift variance ``D``.
    speed_prior : the standard deviation of the pad's velocity per axis before any detection,
        m/s; ``0`` (default): a static pad, the centre alone is estimated.
    velocity_walk : the white-noise acceleration of a moving pad, m/s^1.5 (``qv``).
    """

    def __init__(
        self,
        error_model: ErrorModel = DEFAULT_ERROR_MODEL,
        position_std: float = 0.0,
        attitude_std: float = 0.0,
        walk: float = 0.0,
        noise: EstimatorNoise | None = None,
        speed_prior: float = 0.0,
        velocity_walk: float = 0.0,
    ) -> None:
        self.model = error_model
        self.sp = float(position_std)
        self.sr = float(attitude_std)
        self.q = float(walk)
        self.noise = noise if noise is not None else EstimatorNoise()
        self.speed_prior = float(speed_prior)
        self.qv = float(velocity_walk)
        self._m = 6 if self.speed_prior > 0.0 else 3  # the state: [p] or [p, v]
        self._x: np.ndarray | None = None
        self._P = np.zeros((self._m, self._m))
        self._nsum = np.zeros(3)
        self._t = 0.0
        self.used = 0
        self.rejected = 0
        self._run = 0  # detections rejected in a row

    def _normal_weight(self, d: float) -> float:
        """Weight of a normal observed at range ``d`` (m) in the mean: ``1 / angle_std(d)^2``."""
        return 1.0 / max(float(self.model.angle_std(d)), 1e-4) ** 2

    def measurement(
        self, obs: PadObservation, x_est: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The bias-corrected position, its covariance and the estimated range (m) of ``obs``
        seen from the estimated camera position ``x_est`` (the bias at the angle between the
        line of sight and the mean normal so far, this detection's included: a single
        fronto-parallel normal is off by several degrees beyond 3.5 m)."""
        p = np.asarray(obs.position, float)
        r = p - np.asarray(x_est, float)
        d_obs = float(np.linalg.norm(r))
        los = r / d_obs if d_obs > 0.0 else np.array([1.0, 0.0, 0.0])
        m = self.model
        n = np.asarray(obs.normal, float)
        n = self._nsum + self._normal_weight(d_obs) * n / np.linalg.norm(n)
        psi = math.degrees(math.acos(min(1.0, abs(float(los @ n)) / float(np.linalg.norm(n)))))
        d = d_obs
        for _ in range(4):  # the range d with d + b(d) = d_obs (|b'| << 1: a contraction)
            d = d_obs - float(m.axial_bias(d, psi))
        z = p - float(m.axial_bias(d, psi)) * los
        L = np.outer(los, los)
        lat2 = float(m.lateral_std(d)) ** 2 + (self.sr * d) ** 2
        R = float(m.axial_std(d)) ** 2 * L + lat2 * (np.eye(3) - L) + self.sp**2 * np.eye(3)
        return z, R, d

    def update(self, obs: PadObservation, x_est: np.ndarray) -> PadEstimate:
        """Fuse ``obs`` (taken while the estimated position was ``x_est``, m) and return the
        estimate."""
        z, R, d = self.measurement(obs, x_est)
        n_obs = np.asarray(obs.normal, float)
        n_obs = n_obs / np.linalg.norm(n_obs)
        w_n = self._normal_weight(d)
        m = self._m
        if self._x is None:
            if m == 3:
                self._x, self._P = z, R
            else:  # the velocity unknown: zero, with the prior's spread
                self._x = np.concatenate([z, np.zeros(3)])
                self._P = np.zeros((6, 6))
                self._P[:3, :3] = R
                self._P[3:, 3:] = self.speed_prior**2 * np.eye(3)
            self._nsum = w_n * n_obs
            self.used = 1
        else:
            h = max(obs.t - self._t, 0.0)
            x, P = self._predict(h)
            S = P[:3, :3] + R
            nu = z - x[:3]
            gate = self.used >= _GATE_AFTER and self._run < _REJECT_RUN
            if gate and float(nu @ np.linalg.solve(S, nu)) > GATE_CHI2:
                self.rejected += 1
                self._run += 1
                self._x, self._P = x, P
                self._t = float(obs.t)
                return self.estimate()
            self._run = 0
            K = P[:, :3] @ np.linalg.inv(S)  # P H' S^-1, H = [I 0]
            self._x = x + K @ nu
            IK = np.eye(m)
            IK[:, :3] -= K
            self._P = IK @ P @ IK.T + K @ R @ K.T  # Joseph form: stays symmetric positive
            mean = self._nsum / np.linalg.norm(self._nsum)
            flip = math.degrees(math.acos(float(np.clip(mean @ n_obs, -1.0, 1.0)))) > FLIP_DEG
            if not (flip and self.used >= _GATE_AFTER):
                self._nsum = self._nsum + w_n * n_obs
            self.used += 1
        self._t = float(obs.t)
        return self.estimate()

    def _predict(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """The state and covariance predicted ``h`` s past the last detection."""
        assert self._x is not None
        i3 = np.eye(3)
        pos = (self.noise.drift_variance(h) + self.q**2 * h) * i3
        if self._m == 3:
            return self._x, self._P + pos
        F = np.eye(6)
        F[:3, 3:] = h * i3
        q2 = self.qv**2
        Q = np.block(
            [
                [pos + q2 * h**3 / 3.0 * i3, q2 * h**2 / 2.0 * i3],
                [q2 * h**2 / 2.0 * i3, q2 * h * i3],
            ]
        )
        return F @ self._x, F @ self._P @ F.T + Q

    def estimate(self) -> PadEstimate:
        """The current estimate (after at least one :meth:`update`)."""
        if self._x is None:
            raise RuntimeError("PadFilter.estimate() before any detection")
        n = self._nsum / np.linalg.norm(self._nsum)
        x, P = self._x, self._P
        if self._m == 3:
            return PadEstimate(
                x.copy(), n, P.copy(), self.used, self.rejected, self._t, self.noise, self.q
            )
        return PadEstimate(
            x[:3].copy(),
            n,
            P[:3, :3].copy(),
            self.used,
            self.rejected,
            self._t,
            self.noise,
            self.q,
            velocity=x[3:].copy(),
            velocity_covariance=P[3:, 3:].copy(),
            cross_covariance=P[:3, 3:].copy(),
        )


@dataclass(frozen=True)
class TouchdownAim:
    """Where the loop aims a plan: the :class:`~avp_opt.scenario.Target` at the estimate (what
    the FoV constraint looks at), the touchdown ``offset`` from it (world, m:
    ``perch.aim``), the ``depth`` (m) of the planned touchdown behind the estimated pad plane,
    and ``early`` (s), how long before the planned touchdown the path crosses that plane;
    ``v_in`` (m/s) the speed into the pad the plan asks for (``perch.v_in``, raised on pads
    where no margin can be taken), ``None`` to keep the perch condition's."""

    target: Target
    offset: tuple[float, float, float]
    depth: float
    early: float
    v_in: float | None = None

    def perch(self, perch: Perch) -> Perch:
        """``perch`` aimed here: its ``aim`` the offset, its ``v_in`` this one when set."""
        v_in = perch.v_in if self.v_in is None else self.v_in
        return dataclasses.replace(perch, aim=self.offset, v_in=v_in)


def touchdown_aim(
    estimate: PadEstimate,
    prior: Target,
    perch: Perch,
    sigmas: float,
    depth_min: float,
    depth_max: float,
    velocity: np.ndarray | None = None,
    acceleration: np.ndarray | None = None,
    t_touchdown: float | None = None,
    crossing: float = 0.0,
    v_in_max: float = 1.0,
    t_plan: float | None = None,
) -> TouchdownAim:
    """The planner's target for ``estimate`` and the touchdown offset from it: the touchdown
    planned ``depth`` behind the estimated pad plane, shifted along it so that the path crosses
    the plane at the pad centre. The target stays at the estimate: the FoV constraint looks at
    the tag, not at the aim point (measured, 3.5 m wall, rendered, seeds 0-2: with the target
    moved to the aim point instead, the tag was detected in 44 to 50 % of the frames, as with
    the FoV constraint off).

    Why. The planned impact closes on the pad at ``v_in`` while the touchdown acceleration
    ``a_n = alpha - g n_z`` (its component along the outward normal ``n``) points away from it
    on steep pads: a vehicle aimed exactly at an estimated plane that is ``e`` too near travels
    only ``v_in^2 / (2 a_n)`` (1.1 cm on a wall) past the planned touchdown and is pulled away
    without touching. So the touchdown is planned ``depth = clip(sigmas * s_n, depth_min,
    depth_max)`` behind the plane, ``s_n`` the estimate's standard deviation along ``n`` at the
    planned touchdown ``t_touchdown`` (s; default the last detection's time: no drift added): a
    pad up to ``depth + v_in^2 / (2 a_n)`` farther than estimated is still touched.

    Where. Near touchdown the path is ``p(t_f - tau) = p_f - v tau + a tau^2 / 2``; it crosses
    the plane ``depth`` above ``p_f`` at ``tau* = 2 depth / (v_in + sqrt(v_in^2 + 2 a_n depth))``,
    displaced along the plane by ``-v_t tau* + a_t tau*^2 / 2`` (``v_t``, ``a_t`` the in-plane
    parts of the touchdown velocity and acceleration). The aim point is moved by the opposite so
    that the crossing is at the estimated centre. ``velocity`` and ``acceleration`` (m/s, m/s^2,
    world) are the touchdown's of the plan being flown; without them the perch condition's
    (``perch.v_in``, ``perch.v_slope``, ``perch.alpha``), and without those (a free impact
    velocity) no shift.

    Limits. The depth is at most ``depth_max`` (m) and at most the distance the path closes in
    the first half of the attitude window ``perch.t_k`` (``v_in t_k / 2 + a_n t_k^2 / 8``, 3.4
    cm on a wall), so that the vehicle crosses the plane with its attitude already inside the
    window, with room left for a pad estimated too far. Where ``a_n <= 0`` (a pad inclined
    below about 66 degrees at ``alpha`` = 4 m/s^2: gravity keeps the vehicle closing after the
    planned touchdown, as the reference does) no margin is needed and none is taken: a margin
    there only moves the contact earlier, before the attitude window (measured on a 60-degree
    pad at 3.5 m, analytic detection, 10 seeds: 3 contacts with ``b3`` more than 20 deg off
    the normal with a 4 cm margin).

    Crossing speed. An estimate ``e`` off along the normal also moves the contact along the
    pad, by about ``e |v_slope| / v_in``: 6.7 e at the paper's 0.3 and -2 m/s. Measured with the
    flight limits on: on a 60-degree pad at 3.5 m (analytic detection, seeds 200-209), where
    ``a_n <= 0`` and no margin is taken, the up-slope error was -7.3 times the normal error of
    the last estimate and 3 of 10 contacts fell outside the pad (normal errors of 2.3 to 3.5
    cm: the drift of the vehicle's own estimate after the last detection); on a wall at 7.5 m
    (rendered, ``fov-closed-loop``'s seeds) estimates 3.6 to 4.5 cm too near beat the 3.4 cm
    margin the window cap allows at 0.3 m/s (2 of 20 seeds, in every FoV mode: contact 18 to
    28 cm down the pad, or none). So the speed into the pad is raised to ``v_in = max(perch.v_in,
    sigmas s_n |v_slope| / crossing, (depth - a_n t_k^2 / 8) / (t_k / 2))`` (``crossing``, m:
    the along-pad error a ``sigmas``-sigma estimate may cause; the last term, where a margin is
    taken, lets the path close the wanted depth in the first half of the window), at most
    ``v_in_max`` (m/s); ``crossing = 0`` keeps ``perch.v_in``. A faster impact is also a
    longer overshoot on a wall, ``v_in^2 / (2 a_n)``: 11 cm at 0.95 m/s. With it, the 60-degree
    seeds all perched (up-slope error -3 times the normal error) and so did the two 7.5 m
    seeds (at 0.93 and 0.95 m/s into the wall).

    A moving pad. The target is the estimate predicted to ``t_plan`` (s: the start of the plan
    it is for, where the planner takes a moving target's position; default the last
    detection's time) with the estimated velocity (:meth:`PadEstimate.target`). Everything
    above is relative to the pad: ``velocity`` is taken relative to the estimated pad velocity,
    and the offset, fixed to the pad, moves with it.
    """
    target = estimate.target(prior, t_plan)
    # the planner's pad axes (the inclination clipped to 0..90 deg), not the raw normal
    frame = PadFrame.from_angles(
        math.radians(target.inclination_deg), math.radians(target.azimuth_deg)
    )
    n = frame.normal
    t_td = estimate.t if t_touchdown is None else t_touchdown
    # relative to the (estimated) pad: a Galilean change of frame keeps the acceleration
    v = None if velocity is None else np.asarray(velocity, float) - estimate.velocity
    a = acceleration
    if v is None and perch.v_in is not None and perch.v_slope is not None:
        # the planner's touchdown conditions on the estimated pad: v = -v_in n + v_slope u,
        # a = alpha n - g e3 (eq. "acceleration constraint")
        v = -perch.v_in * n + perch.v_slope * frame.upslope
    if a is None:
        a = perch.alpha * n - G * _E3
    a_n = float(n @ a)
    s_n = estimate.normal_std_at(t_td)
    half = 0.5 * perch.t_k
    want = float(np.clip(sigmas * s_n, depth_min, depth_max)) if a_n > 0.0 else 0.0
    v_in_plan = None
    if crossing > 0.0 and perch.v_in is not None and perch.v_slope is not None:
        # "Crossing speed": the along-pad shift of a sigmas-sigma error within `crossing`, and
        # on steep pads the wanted margin closed in the first half of the attitude window
        need = sigmas * s_n * abs(perch.v_slope) / crossing
        if a_n > 0.0:
            need = max(need, (want - 0.5 * a_n * half**2) / half)
        v_in_plan = float(min(max(perch.v_in, need), max(v_in_max, perch.v_in)))
        if v is not None:  # the plan's touchdown velocity with that speed into the pad
            v = np.asarray(v, float) - (float(n @ v) + v_in_plan) * n
    depth = 0.0
    if a_n > 0.0:  # the touchdown acceleration pulls away: a margin is needed
        depth = want
        if v is not None:  # the crossing in the first half of the attitude window
            v_close = max(-float(n @ v), 0.0)
            depth = min(depth, v_close * half + 0.5 * a_n * half**2)
    early = 0.0
    shift = np.zeros(3)
    if v is not None and depth > 0.0:
        v_in = max(-float(n @ v), 1e-3)  # closing speed
        disc = v_in**2 + 2.0 * a_n * depth
        early = 2.0 * depth / (v_in + math.sqrt(disc)) if disc > 0.0 else depth / v_in
        P = np.eye(3) - np.outer(n, n)
        shift = P @ (np.asarray(v, float) * early - 0.5 * np.asarray(a, float) * early**2)
    off = -depth * n + shift
    return TouchdownAim(
        target, (float(off[0]), float(off[1]), float(off[2])), depth, early, v_in_plan
    )
