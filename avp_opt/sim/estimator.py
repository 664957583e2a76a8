"""The state estimate seen by the controller and the planner: the true state corrupted by a
VIO-like error (time-correlated, drifting), white noise, and an optional steady drift (the
paper's noise study, Fig. "Sensor noise", and the VIO drift of its real-world section).

The estimate is refreshed at ``rate_hz`` (default 300 Hz, the paper's IMU-upsampled VIO rate) and
held in between. At each refresh::

    x_hat     = x + p_c(t) + d(t) + n_x,        n_x ~ N(0, position_std^2 I),
    v_hat     = v + u(t) + d_dot + n_v,         n_v ~ N(0, velocity_std^2 I),
    R_hat     = R expm(hat(r(t) + n_R)),        n_R ~ N(0, attitude_std^2 I)  (body frame),
    Omega_hat = Omega + n_O,                    n_O ~ N(0, rate_std^2 I),

with the drift ``d(t) = drift_rate * t * e_d`` along a direction ``e_d`` drawn once per episode
(uniform on the sphere), and the correlated part of a visual-inertial filter's error: a velocity
error ``u`` that is a first-order Gauss-Markov (Ornstein-Uhlenbeck) process of stationary std
``velocity_walk_std`` and correlation time ``correlation_time``, integrated into the position
error ``p_c`` (zero at ``t = 0``: the episode's frame is the estimate's at the start), so the
position error is smooth and grows like ``velocity_walk_std sqrt(2 tau t)`` for ``t >> tau``;
and an attitude error ``r``, Gauss-Markov of std ``attitude_walk_std`` with the same
correlation time. Discretised exactly: ``u_{k+1} = phi u_k + sigma sqrt(1 - phi^2) xi``,
``phi = exp(-dt / tau)``, the stationary law at ``t = 0``. Every random number comes from one
``numpy.random.Generator`` seeded by the caller, so an episode is deterministic for its seed.
The paper's noise study quotes a "variance from 0 to 1" without units or the quantities it
applies to; :meth:`EstimatorNoise.scaled` maps one number onto white noise (m on position and
velocity, a tenth of it in rad on attitude and rate), and :meth:`EstimatorNoise.times` scales a
whole model (``avp-opt simulate --noise S``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ScenarioError
from .dynamics import QuadState, orthonormalize

__all__ = ["EstimatorNoise", "StateEstimator"]


@dataclass(frozen=True)
class EstimatorNoise:
    """Standard deviations of the estimate's white noise, its drift, and its refresh rate."""

    position_std: float = 0.0
    """Position noise, m."""
    velocity_std: float = 0.0
    """Velocity noise, m/s."""
    attitude_std: float = 0.0
    """Attitude noise (rotation vector in the body frame), rad."""
    rate_std: float = 0.0
    """Body-rate noise, rad/s."""
    drift_rate: float = 0.0
    """Position drift speed, m/s, along a direction drawn once per episode."""
    rate_hz: float = 300.0
    """Refresh rate of the estimate, Hz (held constant in between)."""
    velocity_walk_std: float = 0.0
    """Stationary std of the correlated velocity error, m/s (integrated into position)."""
    attitude_walk_std: float = 0.0
    """Stationary std of the correlated attitude error, rad."""
    correlation_time: float = 1.0
    """Correlation time of the correlated errors, s."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.correlation_time) and self.correlation_time > 0.0):
            raise ScenarioError(
                f"estimator correlation_time must be positive, got {self.correlation_time!r}"
            )
        for name in (
            "position_std",
            "velocity_std",
            "attitude_std",
            "rate_std",
            "drift_rate",
            "velocity_walk_std",
            "attitude_walk_std",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ScenarioError(f"estimator {name} must be a finite number >= 0, got {value!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ScenarioError(f"estimator rate_hz must be positive, got {self.rate_hz!r}")

    @classmethod
    def scaled(cls, std: float, drift_rate: float = 0.0, rate_hz: float = 300.0) -> EstimatorNoise:
        """One number for the noise study: ``std`` m on position, ``std`` m/s on velocity,
        ``0.1 std`` rad on attitude and ``0.1 std`` rad/s on body rate."""
        return cls(std, std, 0.1 * std, 0.1 * std, drift_rate, rate_hz)

    def times(self, factor: float) -> EstimatorNoise:
        """Every standard deviation and the drift multiplied by ``factor`` (>= 0); the rate and
        the correlation time kept: ``avp-opt simulate --noise S`` is ``model.times(S)``."""
        if not (np.isfinite(factor) and factor >= 0.0):
            raise ScenarioError(f"a noise scale must be a finite number >= 0, got {factor!r}")
        f = float(factor)
        return replace(
            self,
            position_std=f * self.position_std,
            velocity_std=f * self.velocity_std,
            attitude_std=f * self.attitude_std,
            rate_std=f * self.rate_std,
            drift_rate=f * self.drift_rate,
            velocity_walk_std=f * self.velocity_walk_std,
            attitude_walk_std=f * self.attitude_walk_std,
        )

    def drift_variance(self, h: float) -> float:
        """Variance of the position error's change over ``h`` seconds, m^2 per axis: the
        integrated Gauss-Markov velocity error's ``2 s^2 tau^2 (h / tau - 1 + exp(-h / tau))``
        (``s h`` for ``h << tau``, ``s sqrt(2 tau h)`` for ``h >> tau``), plus the steady
        drift's ``(drift_rate h)^2 / 3`` (its direction uniform on the sphere). What a pad
        estimate made ``h`` before loses against the vehicle's own estimate."""
        h = max(float(h), 0.0)
        tau = self.correlation_time
        ou = 2.0 * self.velocity_walk_std**2 * tau**2 * (h / tau - 1.0 + np.exp(-h / tau))
        return float(max(ou, 0.0) + (self.drift_rate * h) ** 2 / 3.0)

    @property
    def is_zero(self) -> bool:
        """No noise and no drift: the estimate is the truth."""
        return not any(
            (
                self.position_std,
                self.velocity_std,
                self.attitude_std,
                self.rate_std,
                self.drift_rate,
                self.velocity_walk_std,
                self.attitude_walk_std,
            )
        )


class StateEstimator:
    """Turns the true state into the estimate (module docstring); call :meth:`estimate` at every
    control step with the true state."""

    def __init__(self, noise: EstimatorNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self.rng = rng
        d = rng.normal(size=3)
        self.drift_direction = d / np.linalg.norm(d)
        self._period = 1.0 / noise.rate_hz
        self._next = -np.inf
        self._held: QuadState | None = None
        # the correlated errors (module docstring): stationary at t = 0, position error zero
        self._u = np.zeros(3)
        self._r = np.zeros(3)
        if noise.velocity_walk_std > 0.0:  # no draw otherwise: the white model's stream is kept
            self._u = noise.velocity_walk_std * rng.normal(size=3)
        if noise.attitude_walk_std > 0.0:
            self._r = noise.attitude_walk_std * rng.normal(size=3)
        self._p = np.zeros(3)
        self._t_last: float | None = None

    def drift(self, t: float) -> np.ndarray:
        """The position drift ``d(t)`` at time ``t``, m."""
        return self.noise.drift_rate * t * self.drift_direction

    def estimate(self, truth: QuadState) -> QuadState:
        """The estimate at ``truth.t``: refreshed when a period has passed, else the held one."""
        if self._held is not None and truth.t < self._next - 1e-12:
            return self._held
        self._next = truth.t + self._period
        nz = self.noise
        if nz.is_zero:
            self._held = truth
            return truth
        r = self.rng
        self._advance(truth.t)
        x = truth.x + self._p + self.drift(truth.t) + nz.position_std * r.normal(size=3)
        v = (
            truth.v
            + self._u
            + nz.drift_rate * self.drift_direction
            + nz.velocity_std * r.normal(size=3)
        )
        R = truth.R
        if nz.attitude_std > 0.0 or nz.attitude_walk_std > 0.0:
            rot = self._r + nz.attitude_std * r.normal(size=3)
            R = orthonormalize(R @ Rotation.from_rotvec(rot).as_matrix())
        Om = truth.Omega + nz.rate_std * r.normal(size=3)
        self._held = QuadState(x, v, R, Om, truth.t)
        return self._held

    def _advance(self, t: float) -> None:
        """Step the correlated errors to ``t`` (exact Gauss-Markov transition; the position
        error integrates the velocity error by the trapezoidal rule)."""
        if self._t_last is None:
            self._t_last = t
            return
        h = t - self._t_last
        if h <= 0.0:
            return
        nz = self.noise
        phi = float(np.exp(-h / nz.correlation_time))
        k = float(np.sqrt(max(1.0 - phi * phi, 0.0)))
        u0 = self._u
        if nz.velocity_walk_std > 0.0:
            self._u = phi * u0 + nz.velocity_walk_std * k * self.rng.normal(size=3)
            self._p = self._p + 0.5 * h * (u0 + self._u)
        if nz.attitude_walk_std > 0.0:
            self._r = phi * self._r + nz.attitude_walk_std * k * self.rng.normal(size=3)
        self._t_last = t
