"""The rigid-body simulator (eq. "model") and the geometric controller (eq. "control")."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.linalg import expm

from avp_opt.models import flatness_function
from avp_opt.planner import plan
from avp_opt.scenario import G, PlannerSettings, Vehicle, scenario_from_flags
from avp_opt.sim import (
    GeometricController,
    QuadrotorDynamics,
    QuadState,
    hat,
    orthonormalize,
    reference_at,
    simulate_tracking,
)

NO_MIN = Vehicle(thrust_min=0.0)
ASYM = Vehicle(inertia=(4.0e-4, 7.0e-4, 1.2e-3), thrust_min=0.0)


def _rot(axis: list[float], angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return np.asarray(expm(hat(a / np.linalg.norm(a) * angle)))


# -- dynamics ---------------------------------------------------------------------------------
def test_free_fall_is_exact_parabola() -> None:
    dyn = QuadrotorDynamics(NO_MIN, dt=1e-3)
    x0, v0 = np.array([0.1, -0.2, 1.5]), np.array([1.0, 0.5, 2.0])
    s = dyn.simulate(QuadState(x0, v0, _rot([1, 2, 3], 0.4)), 0.0, np.zeros(3), 1.5)
    expected = x0 + v0 * 1.5 - 0.5 * G * 1.5**2 * np.array([0, 0, 1])
    assert s.t == pytest.approx(1.5)
    np.testing.assert_allclose(s.x, expected, atol=1e-9, rtol=0)
    np.testing.assert_allclose(s.v, v0 - G * 1.5 * np.array([0, 0, 1]), atol=1e-9, rtol=0)


def test_hover_stays_still() -> None:
    veh = Vehicle()
    dyn = QuadrotorDynamics(veh)
    x0 = np.array([0.0, 0.0, 1.5])
    s = dyn.simulate(QuadState(x0, np.zeros(3)), veh.mass * G, np.zeros(3), 2.0)
    np.testing.assert_allclose(s.x, x0, atol=1e-12)
    np.testing.assert_allclose(s.v, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(s.Omega, 0.0, atol=1e-12)


def test_constant_body_rate_matches_matrix_exponential() -> None:
    # Symmetric rate about a principal axis stays constant; for a general rate use J = I scaled.
    veh = Vehicle(inertia=(1e-3, 1e-3, 1e-3))
    dyn = QuadrotorDynamics(veh, dt=1e-3)
    R0 = _rot([0.3, -1.0, 0.5], 0.7)
    Om = np.array([1.2, -0.7, 2.5])
    s = QuadState(np.zeros(3), np.zeros(3), R0, Om)
    for t_end in (0.5, 1.0, 2.0):
        s = dyn.simulate(s, veh.mass * G, np.zeros(3), t_end - s.t)
        np.testing.assert_allclose(s.R, R0 @ expm(t_end * hat(Om)), atol=1e-9, rtol=0)
        np.testing.assert_allclose(s.R.T @ s.R, np.eye(3), atol=1e-13)
        assert np.linalg.det(s.R) == pytest.approx(1.0, abs=1e-13)
        np.testing.assert_allclose(s.Omega, Om, atol=1e-12)


def test_torque_free_euler_conserves_energy_and_momentum() -> None:
    dyn = QuadrotorDynamics(ASYM, dt=1e-3)
    J = np.asarray(ASYM.inertia)
    Om0 = np.array([3.0, 0.5, -2.0])  # near the unstable intermediate axis: tumbles
    s = QuadState(np.zeros(3), np.zeros(3), np.eye(3), Om0)
    E0, H0 = 0.5 * Om0 @ (J * Om0), J * Om0
    Es, Hs = [], []
    for _ in range(20):
        s = dyn.simulate(s, 0.0, np.zeros(3), 0.1)
        Es.append(0.5 * s.Omega @ (J * s.Omega))
        Hs.append(s.R @ (J * s.Omega))  # inertial angular momentum
    assert s.t == pytest.approx(2.0)
    assert np.max(np.abs(np.array(Es) - E0)) / E0 < 1e-8
    norms = np.linalg.norm(np.array(Hs), axis=1)
    assert np.max(np.abs(norms - np.linalg.norm(H0))) / np.linalg.norm(H0) < 1e-8
    np.testing.assert_allclose(np.array(Hs), np.tile(H0, (20, 1)), rtol=0, atol=1e-8 * norms[0])
    assert np.ptp(np.abs(np.array([s.Omega, Om0])), axis=0).max() > 0.1  # it really moved


def test_rk4_is_fourth_order() -> None:
    def run(dt: float) -> np.ndarray:
        dyn = QuadrotorDynamics(ASYM, dt=dt)
        s = QuadState(np.zeros(3), np.zeros(3), _rot([1, 0, 1], 0.3), np.array([2.0, 1.0, -1.5]))
        s = dyn.simulate(s, 3.0, np.array([1e-4, -2e-4, 5e-5]), 1.0)
        return np.concatenate((s.x, s.v, s.R.ravel(), s.Omega))

    ref = run(1.25e-3)
    e1 = np.linalg.norm(run(0.04) - ref)
    e2 = np.linalg.norm(run(0.02) - ref)
    assert e1 > 1e-8  # coarse enough to see the truncation error
    assert 12.0 < e1 / e2 < 20.0, e1 / e2


def test_thrust_and_moment_saturation() -> None:
    veh = Vehicle()
    dyn = QuadrotorDynamics(veh, dt=1e-3, moment_max=0.01)
    tau, M = dyn.saturate(100.0, np.array([1.0, 0.0, 0.0]))
    assert tau == veh.thrust_max
    np.testing.assert_allclose(M, [0.01, 0.0, 0.0])
    assert dyn.saturate(0.0, np.zeros(3))[0] == veh.thrust_min
    s = dyn.step(QuadState(np.zeros(3), np.zeros(3)), 100.0, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(s.v[2], (veh.thrust_max / veh.mass - G) * 1e-3, rtol=1e-9)
    np.testing.assert_allclose(s.Omega[0], 0.01 / veh.inertia[0] * 1e-3, rtol=1e-9)
    # default: Vehicle.moment_max is None -> unsaturated
    assert QuadrotorDynamics(veh).saturate(1.0, np.array([5.0, 0, 0]))[1][0] == 5.0


def test_state_divergence_check() -> None:
    good = QuadState(np.zeros(3), np.zeros(3))
    assert good.is_finite() and not good.diverged()
    assert QuadState([np.nan, 0, 0], np.zeros(3)).diverged()
    assert QuadState(np.zeros(3), [1e6, 0, 0]).diverged()
    assert QuadState(np.zeros(3), np.zeros(3), 1.1 * np.eye(3)).diverged()
    np.testing.assert_allclose(orthonormalize(1.1 * np.eye(3)), np.eye(3), atol=1e-15)


# -- controller -------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _planned():  # type: ignore[no-untyped-def]
    sc = scenario_from_flags(distance=3.5, planner=PlannerSettings(fov=False))
    return sc.vehicle, plan(sc).trajectory


def test_controller_at_exact_state_reproduces_flatness_inputs() -> None:
    veh, traj = _planned()
    ctl = GeometricController(veh)
    fn = flatness_function()
    for t in np.linspace(traj.t0, traj.t_final, 7):
        r = reference_at(traj, t)
        R, tau, _, Om, _, M = (
            np.asarray(o, dtype=float)
            for o in fn(r.a, r.j, r.s, r.psi, r.psi_dot, r.psi_ddot, veh.mass, veh.inertia)
        )
        out = ctl.command(QuadState(r.x, r.v, R, Om.ravel()), r)
        np.testing.assert_allclose(out.R_c, R, atol=1e-12)
        assert out.tau == pytest.approx(tau.item(), rel=1e-12)
        np.testing.assert_allclose(out.M, M.ravel(), atol=1e-12)
        np.testing.assert_allclose(out.e_R, 0.0, atol=1e-12)
        np.testing.assert_allclose(out.e_Omega, 0.0, atol=1e-12)


def test_tracking_planned_perch_from_exact_state() -> None:
    veh, traj = _planned()
    res = simulate_tracking(traj, veh)
    assert not res.diverged
    assert res.t[-1] == pytest.approx(traj.t_final, abs=1e-12)
    assert res.position_error.max() < 3e-3
    assert res.final_b3_error_deg < 1.0
    assert np.all(res.tau >= veh.thrust_min) and np.all(res.tau <= veh.thrust_max)
    # the flight is really aggressive: b3 turns far from vertical
    assert np.degrees(np.arccos(res.R[-1, 2, 2])) > 60.0
    # without feedforward the same gains track clearly worse
    bare = simulate_tracking(traj, veh, feedforward=False)
    assert bare.position_error.max() > 10 * res.position_error.max()
    assert bare.final_b3_error_deg > 5.0


def test_tracking_recovers_from_initial_offset() -> None:
    veh, traj = _planned()
    exact = simulate_tracking(traj, veh)
    x0 = QuadState(exact.x[0] + np.array([0.05, 0.0, 0.0]), exact.v[0], exact.R[0], exact.Omega[0])
    res = simulate_tracking(traj, veh, x0=x0)
    assert res.position_error[0] == pytest.approx(0.05)
    assert res.final_position_error < 0.2 * res.position_error[0]
    assert res.final_b3_error_deg < 5.0
