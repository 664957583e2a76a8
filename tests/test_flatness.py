"""The CasADi flatness chain against independent computations: the paper's closed forms, RK4
integration of the rigid-body model (eq. "model"), and finite differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from avp_opt.models import evaluate_many, flatness_function

from conftest import planned

M_KG = 0.25
J_DIAG = np.array([6.0e-4, 6.0e-4, 1.1e-3])


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _flat_inputs(traj, t):
    d = [traj.evaluate(t, k) for k in range(5)]
    return (d[2][:, :3], d[3][:, :3], d[4][:, :3], d[0][:, 3], d[1][:, 3], d[2][:, 3])


def _model(traj, t):
    a, j, s, psi, dpsi, ddpsi = _flat_inputs(traj, np.atleast_1d(t))
    return evaluate_many(flatness_function(), a, j, s, psi, dpsi, ddpsi, M_KG, J_DIAG)


def test_paper_closed_forms_of_body_rates_and_thrust_rate() -> None:
    traj = planned("wall_3.5m", "osqp").trajectory
    t = traj.sample(300)
    R, tau, tau_dot, Omega, _, _ = _model(traj, t)
    a, j, _, _, dpsi, _ = _flat_inputs(traj, t)
    b1, b2, b3 = R[:, :, 0], R[:, :, 1], R[:, :, 2]
    # eq. "w12b12 def": omega_1 = -m b2.j / tau, omega_2 = m b1.j / tau; tau_dot = m b3.j
    assert np.allclose(Omega[:, 0], -M_KG * np.sum(b2 * j, axis=1) / tau, atol=1e-9)
    assert np.allclose(Omega[:, 1], M_KG * np.sum(b1 * j, axis=1) / tau, atol=1e-9)
    assert np.allclose(tau_dot, M_KG * np.sum(b3 * j, axis=1), atol=1e-9)
    # eq. "omega_3orig def": omega_3 = cos(theta)/cos(phi) psi_dot - omega_2 tan(phi), Z-Y-X angles
    theta = -np.arcsin(R[:, 2, 0])
    phi = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    expected = np.cos(theta) / np.cos(phi) * dpsi - Omega[:, 1] * np.tan(phi)
    assert np.allclose(Omega[:, 2], expected, atol=1e-9)
    assert np.abs(Omega).max() > 1.0  # the maneuver really rotates


def _rk4(f, y0: np.ndarray, h: float, inputs: np.ndarray) -> np.ndarray:
    """Classical RK4 with the driving input tabulated on the half-step grid:
    ``inputs[2i]`` at ``t_i``, ``inputs[2i+1]`` at ``t_i + h/2``."""
    y = y0.copy()
    for i in range((len(inputs) - 1) // 2):
        u0, um, u1 = inputs[2 * i], inputs[2 * i + 1], inputs[2 * i + 2]
        k1 = f(u0, y)
        k2 = f(um, y + h / 2 * k1)
        k3 = f(um, y + h / 2 * k2)
        k4 = f(u1, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize("case", ["wall_3.5m", "incline_30", "wall_lateral_2m"])
def test_integrating_the_rigid_body_reproduces_rotation_and_rates(case: str) -> None:
    traj = planned(case, "osqp").trajectory
    steps = 1800
    t = np.linspace(traj.t0, traj.t_final, 2 * steps + 1)
    h = (traj.t_final - traj.t0) / steps
    R, _, _, Omega, _, M = _model(traj, t)
    # dR/dt = R hat(Omega), integrated as a 9-vector
    R_end = _rk4(lambda w, y: (y.reshape(3, 3) @ _hat(w)).ravel(), R[0].ravel(), h, Omega)
    assert np.abs(R_end.reshape(3, 3) - R[-1]).max() < 1e-6
    # J dOmega/dt + Omega x J Omega = M, driven by the feedforward moment
    W_end = _rk4(lambda m, w: (m - np.cross(w, J_DIAG * w)) / J_DIAG, Omega[0], h, M)
    assert np.abs(W_end - Omega[-1]).max() < 1e-5


def test_flatness_jacobian_matches_finite_differences() -> None:
    syms = [
        ca.SX.sym(n, k) for n, k in (("a", 3), ("j", 3), ("s", 3), ("p", 1), ("dp", 1), ("ddp", 1))
    ]
    outs = flatness_function()(*syms, M_KG, J_DIAG)
    v = ca.vertcat(*syms)
    Fn = ca.Function("F", [v], [ca.vertcat(*[ca.vec(o) for o in outs])])
    Jn = ca.Function("J", [v], [ca.jacobian(Fn(v), v)])
    x0 = np.array([1.0, -0.5, 2.0, 3.0, 0.5, -1.0, 10.0, -4.0, 2.0, 0.3, 0.4, -0.2])
    h = 1e-6
    fd = np.column_stack(
        [
            (np.array(Fn(x0 + h * e)) - np.array(Fn(x0 - h * e))).ravel() / (2 * h)
            for e in np.eye(12)
        ]
    )
    assert np.allclose(np.array(Jn(x0)), fd, rtol=1e-5, atol=1e-5)


def test_hover_is_level_and_still() -> None:
    R, tau, tau_dot, Omega, Omega_dot, M = evaluate_many(
        flatness_function(),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
        np.array([0.7]),
        np.array([0.0]),
        np.array([0.0]),
        M_KG,
        J_DIAG,
    )
    c, s = math.cos(0.7), math.sin(0.7)
    assert np.allclose(R[0], [[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert tau[0] == pytest.approx(M_KG * 9.81)
    assert np.allclose(np.concatenate([tau_dot, Omega[0], Omega_dot[0], M[0]]), 0.0)
