"""The state estimate seen by the controller and the planner: the true state corrupted by
zero-mean Gaussian noise and an optional slow drift (the paper's noise study, Fig. "Sensor
noise", and the VIO drift of its real-world section).

The estimate is refreshed at ``rate_hz`` (default 300 Hz, the paper's IMU-upsampled VIO rate) and
held in between. At each refresh::

    x_hat     = x + d(t) + n_x,          n_x ~ N(0, position_std^2 I),
    v_hat     = v + d_dot + n_v,         n_v ~ N(0, velocity_std^2 I),
    R_hat     = R expm(hat(n_R)),        n_R ~ N(0, attitude_std^2 I)   (body-frame error),
    Omega_hat = Omega + n_O,             n_O ~ N(0, rate_std^2 I),

with the drift ``d(t) = drift_rate * t * e_d`` along a direction ``e_d`` drawn once per episode
(uniform on the sphere). Every random number comes from one ``numpy.random.Generator`` seeded by
the caller, so an episode is deterministic for its seed. The paper's noise study quotes a
"variance from 0 to 1" without units or the quantities it applies to; here ``noise_scale`` scales
position (m), velocity (m/s) together with a tenth of it on attitude (rad) and body rate
(rad/s), and ``EstimatorNoise.scaled`` documents the mapping.
"""

from __future__ import annotations

from dataclasses import dataclass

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

    def __post_init__(self) -> None:
        for name in ("position_std", "velocity_std", "attitude_std", "rate_std", "drift_rate"):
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
        x = truth.x + self.drift(truth.t) + nz.position_std * r.normal(size=3)
        v = truth.v + nz.drift_rate * self.drift_direction + nz.velocity_std * r.normal(size=3)
        R = truth.R
        if nz.attitude_std > 0.0:
            R = orthonormalize(
                R @ Rotation.from_rotvec(nz.attitude_std * r.normal(size=3)).as_matrix()
            )
        Om = truth.Omega + nz.rate_std * r.normal(size=3)
        self._held = QuadState(x, v, R, Om, truth.t)
        return self._held
