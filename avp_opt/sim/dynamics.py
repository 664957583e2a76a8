"""Rigid-body quadrotor model of the paper (eq. "model"), integrated with fixed-step RK4.

State: position ``x`` (m), velocity ``v`` (m/s), both in the inertial frame; rotation ``R``
(body to inertial, columns ``b1 b2 b3``); body rate ``Omega`` (rad/s, body frame). Inputs: total
thrust ``tau`` (N) along ``b3`` and body moment ``M`` (N m)::

    dx/dt = v,   m dv/dt = tau R e3 - m g e3,
    dR/dt = R hat(Omega),   J dOmega/dt + Omega x J Omega = M,

with the diagonal inertia ``J`` of :class:`avp_opt.scenario.Vehicle`. The inputs are held
constant over a step (zero-order hold) and saturated first: ``tau`` is clipped to
``[thrust_min, thrust_max]``; ``M`` is scaled down to the norm ``moment_max`` when that is set
(default: ``Vehicle.moment_max``, which is ``None`` -- unsaturated -- unless configured), then
its yaw component clipped to ``Vehicle.yaw_moment_max`` when that is set (the closed loop's
vehicle sets both: :mod:`avp_opt.sim.flight_limits`). After
each step ``R`` is projected back onto SO(3) (polar decomposition through the SVD). Everything
is deterministic numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..scenario import G, Vehicle

__all__ = ["hat", "vee", "orthonormalize", "QuadState", "QuadrotorDynamics", "DEFAULT_DT"]

DEFAULT_DT = 1e-3
"""Default integration step, s."""

_E3 = np.array([0.0, 0.0, 1.0])


def hat(w: np.ndarray) -> np.ndarray:
    """The skew matrix with ``hat(a) b = a x b``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(W: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` (reads the skew part's entries)."""
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """The rotation closest to ``R`` in the Frobenius norm (polar factor via the SVD)."""
    U, _, Vt = np.linalg.svd(R)
    Q = U @ Vt
    if np.linalg.det(Q) < 0.0:  # a reflection: flip the weakest direction
        U = U.copy()
        U[:, -1] *= -1.0
        Q = U @ Vt
    return Q


def _vec(a: np.ndarray | tuple[float, ...] | list[float]) -> np.ndarray:
    return np.array(a, dtype=float).reshape(3)


@dataclass(frozen=True)
class QuadState:
    """Quadrotor state at time ``t`` (s): ``x`` (m), ``v`` (m/s), ``R`` (3x3), ``Omega`` (rad/s)."""

    x: np.ndarray
    v: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    Omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _vec(self.x))
        object.__setattr__(self, "v", _vec(self.v))
        object.__setattr__(self, "R", np.array(self.R, dtype=float).reshape(3, 3))
        object.__setattr__(self, "Omega", _vec(self.Omega))
        object.__setattr__(self, "t", float(self.t))

    def is_finite(self) -> bool:
        """No NaN or infinity anywhere in the state."""
        return bool(
            np.isfinite(self.t)
            and all(np.all(np.isfinite(a)) for a in (self.x, self.v, self.R, self.Omega))
        )

    def diverged(
        self, max_position: float = 1e4, max_speed: float = 1e3, max_rate: float = 1e4
    ) -> bool:
        """True when the state is not finite or leaves sane bounds (m, m/s, rad/s) or ``R`` is
        no longer a rotation (orthonormality error above 1e-6)."""
        if not self.is_finite():
            return True
        if np.linalg.norm(self.x) > max_position or np.linalg.norm(self.v) > max_speed:
            return True
        if np.linalg.norm(self.Omega) > max_rate:
            return True
        return bool(np.linalg.norm(self.R.T @ self.R - np.eye(3)) > 1e-6)

    @property
    def b3(self) -> np.ndarray:
        """Thrust axis ``R e3``."""
        return self.R[:, 2].copy()


class QuadrotorDynamics:
    """Eq. "model" for one vehicle, with input saturation and an RK4 step of length ``dt``."""

    def __init__(
        self,
        vehicle: Vehicle | None = None,
        dt: float = DEFAULT_DT,
        moment_max: float | None | str = "vehicle",
    ) -> None:
        self.vehicle = vehicle if vehicle is not None else Vehicle()
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.dt = float(dt)
        self.mass = float(self.vehicle.mass)
        self.J = _vec(self.vehicle.inertia)
        if moment_max == "vehicle":
            self.moment_max = self.vehicle.moment_max
        elif moment_max is None or isinstance(moment_max, (int, float)):
            self.moment_max = None if moment_max is None else float(moment_max)
        else:
            raise ValueError(f"moment_max must be a number, None or 'vehicle', got {moment_max!r}")

    # -- inputs ---------------------------------------------------------------------------
    def saturate(self, tau: float, M: np.ndarray) -> tuple[float, np.ndarray]:
        """Clip the thrust to ``[thrust_min, thrust_max]``; scale ``M`` to ``|M| <= moment_max``,
        then clip ``M_3`` to ``|M_3| <= vehicle.yaw_moment_max`` (each when set)."""
        tau_s = float(np.clip(tau, self.vehicle.thrust_min, self.vehicle.thrust_max))
        M_s = _vec(M)
        if self.moment_max is not None:
            n = float(np.linalg.norm(M_s))
            if n > self.moment_max:
                M_s = M_s * (self.moment_max / n)
        yaw_max = self.vehicle.yaw_moment_max
        if yaw_max is not None and abs(M_s[2]) > yaw_max:
            M_s[2] = math.copysign(yaw_max, M_s[2])
        return tau_s, M_s

    # -- vector field ---------------------------------------------------------------------
    def derivative(
        self,
        x: np.ndarray,
        v: np.ndarray,
        R: np.ndarray,
        Omega: np.ndarray,
        tau: float,
        M: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(dx, dv, dR, dOmega)`` of eq. "model" for already saturated inputs."""
        dv = tau / self.mass * R[:, 2] - G * _E3
        dR = R @ hat(Omega)
        JO = self.J * Omega
        dO = (M - np.cross(Omega, JO)) / self.J
        return v, dv, dR, dO

    @staticmethod
    def _pack(x: np.ndarray, v: np.ndarray, R: np.ndarray, Omega: np.ndarray) -> np.ndarray:
        return np.concatenate((x, v, R.reshape(9), Omega))

    def _rhs(self, y: np.ndarray, tau: float, M: np.ndarray) -> np.ndarray:
        d = self.derivative(y[0:3], y[3:6], y[6:15].reshape(3, 3), y[15:18], tau, M)
        return self._pack(*d)

    def step(
        self,
        state: QuadState,
        tau: float,
        M: np.ndarray,
        dt: float | None = None,
        saturate: bool = True,
    ) -> QuadState:
        """One RK4 step with the inputs held constant; ``R`` is re-orthonormalised afterwards."""
        h = self.dt if dt is None else float(dt)
        if saturate:
            tau, M = self.saturate(tau, M)
        M = _vec(M)
        y = self._pack(state.x, state.v, state.R, state.Omega)
        k1 = self._rhs(y, tau, M)
        k2 = self._rhs(y + 0.5 * h * k1, tau, M)
        k3 = self._rhs(y + 0.5 * h * k2, tau, M)
        k4 = self._rhs(y + h * k3, tau, M)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        new = (y[0:3], y[3:6], y[6:15].reshape(3, 3), y[15:18])
        return QuadState(new[0], new[1], orthonormalize(new[2]), new[3], state.t + h)

    def simulate(
        self,
        state: QuadState,
        tau: float,
        M: np.ndarray,
        duration: float,
        dt: float | None = None,
    ) -> QuadState:
        """Hold constant inputs for ``duration`` s (a whole number of steps of about ``dt``)."""
        h = self.dt if dt is None else float(dt)
        n = max(1, int(round(duration / h)))
        h = duration / n
        for _ in range(n):
            state = self.step(state, tau, M, dt=h)
        return state
