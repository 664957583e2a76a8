"""Nonlinear geometric tracking controller (paper eq. "control", Lee/Loianno style) and the
closed-loop tracking of a planned :class:`avp_opt.trajectory.Trajectory`.

Given the reference flat outputs at time ``t`` (position, velocity, acceleration ``a``, jerk
``j``, snap ``s``, yaw ``psi`` and its two rates), with ``e_x = x - x_ref``, ``e_v = v - v_ref``::

    f   = -K_x e_x - K_v e_v + m g e3 + m a,        tau = f . R e3,
    R_C : b3c = f/|f|, b2_des = (-sin psi, cos psi, 0), b1c = b2_des x b3c/|.|, b2c = b3c x b1c
          (the Z-Y-X construction of avp_opt.models.flatness.rotation_sx),
    e_R = 1/2 vee(R_C^T R - R^T R_C),   e_Omega = Omega - R^T R_C Omega_C,
    M   = -K_R e_R - K_Omega e_Omega + Omega x J Omega
          - J (hat(Omega) R^T R_C Omega_C - R^T R_C dOmega_C).

The feedforward ``Omega_C``, ``dOmega_C`` comes from the CasADi flatness map
:func:`avp_opt.models.flatness_function` evaluated at the reference ``(a, j, s, psi, psi_dot,
psi_ddot)``, as in the paper; ``feedforward=False`` sets both to zero (gains only).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..models import flatness_function
from ..models.evaluate import evaluate_many
from ..scenario import G, Vehicle
from ..trajectory import Trajectory
from .dynamics import DEFAULT_DT, QuadrotorDynamics, QuadState, hat, vee

__all__ = [
    "Gains",
    "FlatReference",
    "ControlOutput",
    "GeometricController",
    "TrackingResult",
    "reference_at",
    "reference_samples",
    "flatness_feedforward",
    "simulate_tracking",
]

_E3 = np.array([0.0, 0.0, 1.0])


def _diag3(k: float | tuple[float, float, float]) -> np.ndarray:
    return np.broadcast_to(np.asarray(k, dtype=float), (3,)).copy()


@dataclass(frozen=True)
class Gains:
    """Diagonal gains of eq. "control" in physical units.

    The defaults are tuned for the default vehicle (0.25 kg, J = diag(6e-4, 6e-4, 1.1e-3)):
    ``K_x = m * 16`` N/m and ``K_v = m * 8`` N s/m (translational natural frequency 4 rad/s,
    damping 1); ``K_R = 0.3`` N m/rad and ``K_Omega = 0.03`` N m s/rad on roll/pitch (attitude
    natural frequency about 22 rad/s, damping about 1.1), ``0.4`` / ``0.05`` on yaw. Use
    :meth:`scaled` for another vehicle.
    """

    kx: tuple[float, float, float] = (4.0, 4.0, 4.0)
    """``K_x`` diagonal, N/m."""
    kv: tuple[float, float, float] = (2.0, 2.0, 2.0)
    """``K_v`` diagonal, N s/m."""
    kR: tuple[float, float, float] = (0.3, 0.3, 0.4)
    """``K_R`` diagonal, N m/rad."""
    kOmega: tuple[float, float, float] = (0.03, 0.03, 0.05)
    """``K_Omega`` diagonal, N m s/rad."""

    @classmethod
    def scaled(
        cls,
        vehicle: Vehicle,
        kx: float = 16.0,
        kv: float = 8.0,
        kR: float = 500.0,
        kOmega: float = 50.0,
    ) -> Gains:
        """Gains normalised by mass (``kx`` 1/s^2, ``kv`` 1/s) and inertia (``kR`` 1/s^2,
        ``kOmega`` 1/s per axis): ``K_x = m kx``, ``K_R = J kR``, etc."""
        m, J = float(vehicle.mass), _diag3(tuple(vehicle.inertia))  # type: ignore[arg-type]
        return cls(
            kx=(m * kx,) * 3,
            kv=(m * kv,) * 3,
            kR=tuple(float(v) for v in J * kR),  # type: ignore[arg-type]
            kOmega=tuple(float(v) for v in J * kOmega),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class FlatReference:
    """Reference flat outputs at one time: ``x, v, a, j, s`` (3 each, SI) and yaw with rates."""

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    psi: float = 0.0
    psi_dot: float = 0.0
    psi_ddot: float = 0.0
    t: float = 0.0


def reference_at(traj: Trajectory, t: float) -> FlatReference:
    """The flat outputs and their derivatives (up to snap) of ``traj`` at time ``t``."""
    d = [np.asarray(traj.evaluate(float(t), order=k), dtype=float) for k in range(5)]
    return FlatReference(
        x=d[0][:3],
        v=d[1][:3],
        a=d[2][:3],
        j=d[3][:3],
        s=d[4][:3],
        psi=float(d[0][3]),
        psi_dot=float(d[1][3]),
        psi_ddot=float(d[2][3]),
        t=float(t),
    )


def flatness_feedforward(
    ref: FlatReference, vehicle: Vehicle
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R, Omega, dOmega/dt)`` of the reference from the CasADi flatness map."""
    out = flatness_function()(
        ref.a,
        ref.j,
        ref.s,
        ref.psi,
        ref.psi_dot,
        ref.psi_ddot,
        vehicle.mass,
        np.asarray(vehicle.inertia, dtype=float),
    )
    R = np.asarray(out[0], dtype=float).reshape(3, 3)
    Om = np.asarray(out[3], dtype=float).reshape(3)
    dOm = np.asarray(out[4], dtype=float).reshape(3)
    return R, Om, dOm


def _rotation_from_force(f: np.ndarray, psi: float) -> np.ndarray:
    b3 = f / np.linalg.norm(f)
    b2_des = np.array([-np.sin(psi), np.cos(psi), 0.0])
    b1 = np.cross(b2_des, b3)
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(b3, b1)
    return np.column_stack((b1, b2, b3))


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of eq. "control": commands (before saturation) and the errors."""

    tau: float
    M: np.ndarray
    f: np.ndarray
    R_c: np.ndarray
    e_x: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_Omega: np.ndarray


class GeometricController:
    """Eq. "control" for one vehicle; ``feedforward=False`` drops ``Omega_C`` and ``dOmega_C``."""

    def __init__(
        self, vehicle: Vehicle | None = None, gains: Gains | None = None, feedforward: bool = True
    ) -> None:
        self.vehicle = vehicle if vehicle is not None else Vehicle()
        self.gains = gains if gains is not None else Gains()
        self.feedforward = feedforward
        self.m = float(self.vehicle.mass)
        self.J = np.asarray(self.vehicle.inertia, dtype=float)
        self.kx, self.kv = _diag3(self.gains.kx), _diag3(self.gains.kv)
        self.kR, self.kO = _diag3(self.gains.kR), _diag3(self.gains.kOmega)

    def command(
        self,
        state: QuadState,
        ref: FlatReference,
        Omega_c: np.ndarray | None = None,
        dOmega_c: np.ndarray | None = None,
    ) -> ControlOutput:
        """Thrust and moment for ``state`` tracking ``ref``. ``Omega_c``/``dOmega_c`` may be
        given precomputed; otherwise they come from the flatness map at ``ref``. The rate
        command is scaled down to ``vehicle.body_rate_max`` when that is set."""
        if not self.feedforward:
            Om_c, dOm_c = np.zeros(3), np.zeros(3)
        elif Omega_c is None or dOmega_c is None:
            _, Om_c, dOm_c = flatness_feedforward(ref, self.vehicle)
        else:
            Om_c, dOm_c = np.asarray(Omega_c, dtype=float), np.asarray(dOmega_c, dtype=float)
        rate_max = self.vehicle.body_rate_max
        if rate_max is not None:  # the rate set point's limit, as in a flight controller
            n = float(np.linalg.norm(Om_c))
            if n > rate_max:
                Om_c = Om_c * (rate_max / n)
        R, Om = state.R, state.Omega
        e_x = state.x - ref.x
        e_v = state.v - ref.v
        f = -self.kx * e_x - self.kv * e_v + self.m * G * _E3 + self.m * np.asarray(ref.a)
        tau = float(f @ R[:, 2])
        R_c = _rotation_from_force(f, ref.psi)
        RtRc = R.T @ R_c
        e_R = 0.5 * vee(R_c.T @ R - R.T @ R_c)
        e_O = Om - RtRc @ Om_c
        M = (
            -self.kR * e_R
            - self.kO * e_O
            + np.cross(Om, self.J * Om)
            - self.J * (hat(Om) @ RtRc @ Om_c - RtRc @ dOm_c)
        )
        return ControlOutput(tau, M, f, R_c, e_x, e_v, e_R, e_O)


@dataclass(frozen=True)
class TrackingResult:
    """Closed-loop samples at the step times ``t`` (N+1): state, applied (saturated) inputs
    (``tau``, ``M`` of the step starting at each time; the last row repeats), reference."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    R: np.ndarray
    Omega: np.ndarray
    tau: np.ndarray
    M: np.ndarray
    x_ref: np.ndarray
    R_ref: np.ndarray
    position_error: np.ndarray
    """``|x - x_ref|``, m."""
    b3_error_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Angle between ``b3`` and the reference ``b3``, deg."""
    diverged: bool = False

    @property
    def final_position_error(self) -> float:
        return float(self.position_error[-1])

    @property
    def final_b3_error_deg(self) -> float:
        return float(self.b3_error_deg[-1])


def reference_samples(traj: Trajectory, t: np.ndarray, vehicle: Vehicle) -> dict[str, np.ndarray]:
    """Flat outputs up to snap (``x`` .. ``s``, ``psi`` and two rates) and the flatness map's
    ``R``, ``Omega``, ``dOmega`` of ``traj`` at the times ``t``, one row per time."""
    d = [np.asarray(traj.evaluate(t, order=k), dtype=float) for k in range(5)]
    R, _, _, Om, dOm, _ = evaluate_many(
        flatness_function(),
        d[2][:, :3],
        d[3][:, :3],
        d[4][:, :3],
        d[0][:, 3],
        d[1][:, 3],
        d[2][:, 3],
        float(vehicle.mass),
        np.asarray(vehicle.inertia, dtype=float),
    )
    return {
        "x": d[0][:, :3],
        "v": d[1][:, :3],
        "a": d[2][:, :3],
        "j": d[3][:, :3],
        "s": d[4][:, :3],
        "psi": d[0][:, 3],
        "psi_dot": d[1][:, 3],
        "psi_ddot": d[2][:, 3],
        "R": R,
        "Omega": Om,
        "dOmega": dOm,
    }


def simulate_tracking(
    traj: Trajectory,
    vehicle: Vehicle | None = None,
    gains: Gains | None = None,
    dt: float = DEFAULT_DT,
    x0: QuadState | None = None,
    feedforward: bool = True,
    moment_max: float | None | str = "vehicle",
) -> TrackingResult:
    """Fly ``traj`` from ``t0`` to ``t_f`` with eq. "control" held over each RK4 step.

    ``x0`` defaults to the exact reference state at ``t0`` (``R`` and ``Omega`` from the
    flatness map). The step is ``dt`` adjusted down so that a whole number of steps spans the
    trajectory. The run stops early (``diverged=True``, arrays truncated) if the state diverges.
    """
    veh = vehicle if vehicle is not None else Vehicle()
    T = float(traj.duration)
    n = max(1, int(np.ceil(T / dt - 1e-9)))
    h = T / n
    t = traj.t0 + h * np.arange(n + 1)
    ref = reference_samples(traj, t, veh)
    dyn = QuadrotorDynamics(veh, dt=h, moment_max=moment_max)
    ctl = GeometricController(veh, gains, feedforward=feedforward)
    if x0 is None:
        state = QuadState(ref["x"][0], ref["v"][0], ref["R"][0], ref["Omega"][0], t[0])
    else:
        state = QuadState(x0.x, x0.v, x0.R, x0.Omega, t[0])
    xs, vs, Rs, Os = [state.x], [state.v], [state.R], [state.Omega]
    taus, Ms = [], []
    diverged = False
    for k in range(n):
        r = FlatReference(
            ref["x"][k],
            ref["v"][k],
            ref["a"][k],
            ref["j"][k],
            ref["s"][k],
            float(ref["psi"][k]),
            float(ref["psi_dot"][k]),
            float(ref["psi_ddot"][k]),
            t[k],
        )
        out = ctl.command(state, r, ref["Omega"][k], ref["dOmega"][k])
        tau, M = dyn.saturate(out.tau, out.M)
        taus.append(tau)
        Ms.append(M)
        state = dyn.step(state, tau, M, dt=h, saturate=False)
        if state.diverged():
            diverged = True
            break
        xs.append(state.x)
        vs.append(state.v)
        Rs.append(state.R)
        Os.append(state.Omega)
    k_end = len(xs)
    taus.append(taus[-1])
    Ms.append(Ms[-1])
    x = np.array(xs)
    R = np.array(Rs)
    R_ref = ref["R"][:k_end]
    cosang = np.clip(np.einsum("ki,ki->k", R[:, :, 2], R_ref[:, :, 2]), -1.0, 1.0)
    return TrackingResult(
        t=t[:k_end],
        x=x,
        v=np.array(vs),
        R=R,
        Omega=np.array(Os),
        tau=np.array(taus[:k_end]),
        M=np.array(Ms[:k_end]),
        x_ref=ref["x"][:k_end],
        R_ref=R_ref,
        position_error=np.linalg.norm(x - ref["x"][:k_end], axis=1),
        b3_error_deg=np.degrees(np.arccos(cosang)),
        diverged=diverged,
    )
