"""CasADi models against plain-numpy references and finite differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from avp_opt.models import evaluate_many, fov_function, rotation_function, thrust_function

G = 9.81


def _euler_zyx(psi: float, theta: float, phi: float) -> np.ndarray:
    cz, sz, cy, sy, cx, sx = (f(v) for v in (psi, theta, phi) for f in (math.cos, math.sin))
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def _rotation_numpy(a: np.ndarray, psi: float) -> np.ndarray:
    """Independent reference: the Z-Y-X Euler rotation with yaw ``psi`` whose third column is
    ``b3``, found by solving for pitch and roll (conventions.md: Z-Y-X construction)."""
    b3 = (a + [0, 0, G]) / np.linalg.norm(a + [0, 0, G])
    # Rz(psi)^T b3 = Ry(theta) Rx(phi) e3 = (sin th cos ph, -sin ph, cos th cos ph)
    w = _euler_zyx(psi, 0.0, 0.0).T @ b3
    phi = math.asin(-w[1])
    theta = math.atan2(w[0], w[2])
    return _euler_zyx(psi, theta, phi)


def test_rotation_matches_euler_zyx_and_is_a_rotation() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(scale=4.0, size=(200, 3))
    psi = rng.uniform(-math.pi, math.pi, 200)
    (R,) = evaluate_many(rotation_function(), a, psi)
    for k in range(200):
        assert np.allclose(R[k].T @ R[k], np.eye(3), atol=1e-12)
        assert np.linalg.det(R[k]) == pytest.approx(1.0)
        b2_des = np.array([-math.sin(psi[k]), math.cos(psi[k]), 0.0])
        assert abs(R[k][:, 0] @ b2_des) < 1e-12  # b1 is orthogonal to b2_des (eq. "R_des")
        assert np.allclose(R[k], _rotation_numpy(a[k], psi[k]), atol=1e-10)


def test_rotation_jacobian_matches_finite_differences() -> None:
    a = ca.SX.sym("a", 3)
    psi = ca.SX.sym("psi")
    R = rotation_function()(a, psi)
    J = ca.Function("J", [a, psi], [ca.jacobian(ca.vec(R), ca.vertcat(a, psi))])
    x0 = np.array([1.0, -2.0, 0.5, 0.3])
    jac = np.array(J(x0[:3], x0[3]))
    h = 1e-6
    f = lambda x: np.array(rotation_function()(x[:3], x[3])).ravel(order="F")  # noqa: E731
    fd = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(4)])
    assert np.allclose(jac, fd, atol=1e-7)


def test_thrust_is_mass_times_specific_force() -> None:
    a = np.array([[0.0, 0.0, 0.0], [-4.0, 0.0, -9.81], [1.0, 2.0, 3.0]])
    (tau,) = evaluate_many(thrust_function(), a, 0.25)
    assert np.allclose(tau, 0.25 * np.linalg.norm(a + [0, 0, G], axis=1))


def test_fov_cone_against_angle_test() -> None:
    """Visible iff the angle between the camera axis and the line of sight is within fov/2."""
    rng = np.random.default_rng(1)
    n = 500
    x = rng.uniform(-1, 1, (n, 3))
    psi = rng.uniform(-math.pi, math.pi, n)
    a = rng.normal(scale=2.0, size=(n, 3))
    s = np.array([3.0, 0.5, 1.0])
    offset = np.array([0.05, 0.0, -0.02])
    tilt, half = math.radians(20.0), math.radians(35.0)
    front, cone = evaluate_many(fov_function(), x, psi, a, s, offset, tilt, math.tan(half))
    agree = 0
    for k in range(n):
        R = _rotation_numpy(a[k], psi[k])
        e_c = R @ [math.cos(tilt), 0.0, -math.sin(tilt)]
        los = s - (x[k] + R @ offset)
        angle = math.acos(np.clip(los @ e_c / np.linalg.norm(los), -1, 1))
        visible = angle <= half
        assert (front[k] > 0 and cone[k] >= 0) == visible or abs(angle - half) < 1e-9
        agree += visible
    assert 0 < agree < n  # the sample exercises both outcomes
