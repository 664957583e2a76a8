"""The simulated vehicle's flight limits (moment, yaw moment, body rate): the sampled check,
the saturation in the simulator, the SCP's acceptance filter and the loop that respects them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from avp_opt.avp import AvpSettings, run_episode
from avp_opt.dynamic_bounds import (
    DynamicLimits,
    check_dynamics,
    check_limits,
    dynamic_quantities,
    sample_dynamics,
)
from avp_opt.errors import ScenarioError
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, Vehicle, scenario_from_flags, scenario_from_mapping
from avp_opt.sim import GeometricController, QuadrotorDynamics, QuadState
from avp_opt.sim.controller import FlatReference
from avp_opt.sim.flight_limits import FLIGHT_LIMITS, flight_scenario, with_flight_limits
from avp_opt.trajectory import Trajectory


def _yaw_spin(T: float, k: float) -> Trajectory:
    """Hover at the origin while the yaw follows ``psi = k t^2 / 2``: ``Omega = (0, 0, k t)``
    and ``M = (0, 0, J_z k)`` exactly (no translation, ``b3 = e3``)."""
    c = np.zeros((1, 4, 10))
    c[0, 3, 2] = 0.5 * k
    return Trajectory(np.array([T]), c)


def test_sampled_yaw_moment_and_body_rate_match_the_analytic_spin() -> None:
    veh = Vehicle()
    traj = _yaw_spin(1.0, 4.0)
    jz = veh.inertia[2]
    limits = DynamicLimits(body_rate_max=4.5, yaw_moment_max=jz * 4.0 * 1.01)
    checks = {c.quantity: c for c in sample_dynamics(traj, veh, limits)}
    assert checks["body_rate"].sampled_max == pytest.approx(4.0, rel=1e-9)  # k T at t = T
    assert checks["yaw_moment"].sampled_max == pytest.approx(jz * 4.0, rel=1e-9)
    assert all(c.satisfied and c.detail == "sampled" for c in checks.values())
    tight = DynamicLimits(body_rate_max=3.9, yaw_moment_max=jz * 4.0 * 0.99)
    assert not any(c.satisfied for c in sample_dynamics(traj, veh, tight))


def test_sampled_check_finds_the_peak_of_a_planned_perch() -> None:
    sc = scenario_from_flags(3.5, planner=PlannerSettings(fov=False))
    traj = plan(sc).trajectory
    t = np.linspace(traj.breaks[0], traj.breaks[-1], 20001)
    fine = dynamic_quantities(traj, sc.vehicle, t)
    peak_rate = float(np.max(fine["body_rate"]))
    peak_yaw = float(np.max(np.abs(fine["moment_vector"][:, 2])))
    lim = DynamicLimits(body_rate_max=1e3, yaw_moment_max=1e3)
    got = sample_dynamics(traj, sc.vehicle, lim)
    rate = max(c.sampled_max for c in got if c.quantity == "body_rate")
    yaw = max(c.sampled_max for c in got if c.quantity == "yaw_moment")
    assert peak_rate * (1 - 1e-3) <= rate <= peak_rate
    assert yaw <= peak_yaw * (1 + 1e-12) and yaw >= peak_yaw * (1 - 1e-2)


def test_check_limits_exact_mode_proves_the_norms_and_samples_the_yaw() -> None:
    sc = scenario_from_flags(3.5, planner=PlannerSettings(fov=False))
    traj = plan(sc).trajectory
    lim = DynamicLimits(body_rate_max=20.0, yaw_moment_max=0.5)
    exact = check_limits(traj, sc.vehicle, lim, "exact")
    assert [c.detail for c in exact if c.quantity == "body_rate"] == [
        c.detail for c in check_dynamics(traj, sc.vehicle, lim)
    ]
    assert {c.detail for c in exact if c.quantity == "yaw_moment"} == {"sampled"}
    assert {c.detail for c in check_limits(traj, sc.vehicle, lim, "sampled")} == {"sampled"}
    only_yaw = check_limits(traj, sc.vehicle, DynamicLimits(yaw_moment_max=0.5), "exact")
    assert {c.quantity for c in only_yaw} == {"yaw_moment"}
    with pytest.raises(ValueError, match="mode"):
        check_limits(traj, sc.vehicle, lim, "fast")


def test_scenario_validates_the_new_fields() -> None:
    with pytest.raises(ScenarioError, match="yaw_moment_max"):
        scenario_from_mapping({"vehicle": {"yaw_moment_max": -0.1}})
    with pytest.raises(ScenarioError, match="dynamic_check"):
        scenario_from_mapping({"planner": {"dynamic_check": "fast"}})
    sc = scenario_from_mapping(
        {"vehicle": {"yaw_moment_max": 0.05}, "planner": {"dynamic_check": "sampled"}}
    )
    assert sc.vehicle.yaw_moment_max == 0.05 and sc.planner.dynamic_check == "sampled"


def test_with_flight_limits_fills_only_what_the_vehicle_leaves_unset() -> None:
    filled = with_flight_limits(Vehicle())
    assert filled.moment_max == FLIGHT_LIMITS.moment_max
    assert filled.yaw_moment_max == FLIGHT_LIMITS.yaw_moment_max
    assert filled.body_rate_max == FLIGHT_LIMITS.body_rate_max
    own = with_flight_limits(Vehicle(moment_max=0.5))
    assert own.moment_max == 0.5 and own.body_rate_max == FLIGHT_LIMITS.body_rate_max
    sc = flight_scenario(scenario_from_flags(3.5))
    assert sc.vehicle == filled


def test_dynamics_clip_the_yaw_moment_after_the_norm() -> None:
    veh = Vehicle(moment_max=0.2, yaw_moment_max=0.03)
    dyn = QuadrotorDynamics(veh)
    _, M = dyn.saturate(2.0, np.array([0.3, 0.0, 0.4]))  # norm 0.5 -> 0.2: (0.12, 0, 0.16)
    np.testing.assert_allclose(M, [0.12, 0.0, 0.03], rtol=1e-12)
    _, M = dyn.saturate(2.0, np.array([0.0, 0.01, -0.05]))
    np.testing.assert_allclose(M, [0.0, 0.01, -0.03], rtol=1e-12)


def test_controller_scales_the_rate_command_to_the_body_rate_limit() -> None:
    ref = FlatReference(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    state = QuadState(np.zeros(3), np.zeros(3))
    om_c = np.array([0.0, 30.0, 40.0])  # 50 rad/s
    limited = GeometricController(Vehicle(body_rate_max=5.0))
    free = GeometricController(Vehicle())
    a = limited.command(state, ref, om_c, np.zeros(3))
    b = free.command(state, ref, om_c * 0.1, np.zeros(3))  # the command scaled to 5 rad/s
    np.testing.assert_allclose(a.M, b.M, rtol=1e-12, atol=1e-15)
    c = free.command(state, ref, om_c, np.zeros(3))
    assert not np.allclose(a.M, c.M)


@pytest.mark.parametrize("incline", [90.0, 60.0])
def test_scp_plans_respect_the_flight_limits(incline: float) -> None:
    sc = flight_scenario(scenario_from_flags(3.5, incline))
    sc = sc.replace(planner=dataclasses.replace(sc.planner, dynamic_check="sampled"))
    res = plan(sc)
    traj = res.trajectory
    t = np.linspace(traj.breaks[0], traj.breaks[-1], 8001)
    q = dynamic_quantities(traj, sc.vehicle, t)
    v = sc.vehicle
    assert v.body_rate_max is not None and v.moment_max is not None
    assert v.yaw_moment_max is not None
    assert np.max(q["body_rate"]) < v.body_rate_max * (1 + 1e-3)
    assert np.max(q["moment"]) < v.moment_max * (1 + 1e-3)
    assert np.max(np.abs(q["moment_vector"][:, 2])) < v.yaw_moment_max * (1 + 1e-3)
    assert res.dynamic_checks and all(c.satisfied for c in res.dynamic_checks)
    # the unlimited plan of the same request breaks at least one of them: the limits bind
    free = plan(scenario_from_flags(3.5, incline)).trajectory
    qf = dynamic_quantities(free, v, np.linspace(free.breaks[0], free.breaks[-1], 8001))
    assert (
        np.max(qf["body_rate"]) > v.body_rate_max
        or np.max(qf["moment"]) > v.moment_max
        or np.max(np.abs(qf["moment_vector"][:, 2])) > v.yaw_moment_max
    )


def test_episode_flies_and_plans_within_the_flight_limits() -> None:
    sc = scenario_from_flags(3.5)
    settings = AvpSettings(detection="analytic")
    res = run_episode(sc, settings, seed=3)
    assert res.success, res.message
    limited = with_flight_limits(sc.vehicle)
    assert limited.moment_max is not None and limited.yaw_moment_max is not None
    M = np.asarray(res.log.M)  # the applied (saturated) moments
    assert np.max(np.linalg.norm(M, axis=1)) <= limited.moment_max * (1 + 1e-12)
    assert np.max(np.abs(M[:, 2])) <= limited.yaw_moment_max * (1 + 1e-12)
    assert len(res.log.trajectories) > 5
    assert all(p.extensions == 0 for p in res.plans[1:])  # replan_extensions = 0
    for traj in res.log.trajectories:  # every plan the vehicle flew
        q = sample_dynamics(traj, limited, DynamicLimits.of(limited))
        assert all(c.satisfied for c in q)
    # the same episode without the limits asks for more than they allow
    free = run_episode(sc, dataclasses.replace(settings, flight_limits=False), seed=3)
    Mf = np.asarray(free.log.M)
    assert np.max(np.abs(Mf[:, 2])) > limited.yaw_moment_max


def test_loop_settings_validate_the_new_fields() -> None:
    with pytest.raises(ScenarioError, match="replan_extensions"):
        AvpSettings(replan_extensions=-1)
    with pytest.raises(ScenarioError, match="dynamic_check"):
        AvpSettings(dynamic_check="fast")
    with pytest.raises(ScenarioError, match="flight_limits"):
        AvpSettings(flight_limits="yes")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="touchdown_crossing"):
        AvpSettings(touchdown_crossing=-0.1)
