"""Active Visual Perching: anticipation (eq. "anti"), pad estimate, estimator, and closed-loop
episodes with every exit status."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from avp_opt.avp import (
    AvpSettings,
    ExitStatus,
    anticipate,
    initial_state,
    run_episode,
    target_from_observation,
)
from avp_opt.errors import ScenarioError
from avp_opt.planner import plan
from avp_opt.scenario import PadFrame, Scenario, Start, Target, Vehicle, scenario_from_flags
from avp_opt.sim import Gains, make_detector
from avp_opt.sim.dynamics import QuadState
from avp_opt.sim.estimator import EstimatorNoise, StateEstimator

FAST = AvpSettings(detection="analytic", keep_frames=0)


@pytest.fixture(scope="module")
def wall_plan():
    return plan(scenario_from_flags(distance=1.5, incline_deg=90.0)).trajectory


def test_anticipation_with_a_perfect_estimate_is_the_plan_itself(wall_plan) -> None:
    t_rp, t_ex = 0.3, 0.34
    x = wall_plan.evaluate(t_rp)[:3]
    v = wall_plan.evaluate(t_rp, 1)[:3]
    ant = anticipate(wall_plan, t_rp, t_ex, x, v)
    for j in range(5):
        np.testing.assert_allclose(ant.flat[j], wall_plan.evaluate(t_ex, j)[:3], atol=1e-12)
    np.testing.assert_allclose(ant.yaw, [wall_plan.evaluate(t_ex, j)[3] for j in range(3)])


def test_anticipation_carries_the_estimate_offset_eq_anti(wall_plan) -> None:
    t_rp, t_ex = 0.5, 0.55
    dx, dv = np.array([0.02, -0.01, 0.03]), np.array([0.1, 0.0, -0.2])
    x = wall_plan.evaluate(t_rp)[:3] + dx
    v = wall_plan.evaluate(t_rp, 1)[:3] + dv
    ant = anticipate(wall_plan, t_rp, t_ex, x, v)
    # x_0 = x_n + P(t_ex) - P(t_rp), and the same for the velocity
    np.testing.assert_allclose(ant.flat[0], wall_plan.evaluate(t_ex)[:3] + dx, atol=1e-12)
    np.testing.assert_allclose(ant.flat[1], wall_plan.evaluate(t_ex, 1)[:3] + dv, atol=1e-12)
    np.testing.assert_allclose(ant.flat[2], wall_plan.evaluate(t_ex, 2)[:3], atol=1e-12)
    st = ant.start()
    assert st.position == pytest.approx(tuple(ant.flat[0]))
    assert st.snap == pytest.approx(tuple(ant.flat[4]))
    with pytest.raises(ValueError):
        anticipate(wall_plan, 0.5, 0.4, x, v)


@pytest.mark.parametrize("incl", [0.0, 12.0, 45.0, 60.0, 89.0, 90.0])
@pytest.mark.parametrize("az", [-120.0, 0.0, 30.0, 170.0])
def test_pad_estimate_recovers_the_angles_of_a_normal(incl: float, az: float) -> None:
    n = PadFrame.from_angles(math.radians(incl), math.radians(az)).normal
    t = target_from_observation(np.array([1.0, 2.0, 3.0]), n, Target(azimuth_deg=az))
    back = PadFrame.from_angles(math.radians(t.inclination_deg), math.radians(t.azimuth_deg))
    np.testing.assert_allclose(back.normal, n, atol=1e-9)
    assert t.position == (1.0, 2.0, 3.0)
    if incl > 0.5:
        assert t.azimuth_deg == pytest.approx(az)


def test_pad_estimate_clips_a_wall_normal_pointing_down() -> None:
    n = np.array([-1.0, 0.0, -0.05])  # a noisy wall normal: inclination 92.9 deg
    t = target_from_observation(np.zeros(3), n, Target())
    assert t.inclination_deg == 90.0 and t.azimuth_deg == pytest.approx(0.0)


def test_estimator_noise_statistics_and_hold() -> None:
    noise = EstimatorNoise(position_std=0.05, velocity_std=0.2, rate_hz=100.0)
    est = StateEstimator(noise, np.random.default_rng(3))
    errs = []
    for k in range(4000):
        truth = QuadState(np.zeros(3), np.zeros(3), t=k * 1e-3)
        e = est.estimate(truth)
        errs.append(e.x)
    errs_a = np.array(errs)
    # held for 10 steps at 100 Hz
    assert np.all(errs_a[1:10] == errs_a[0]) and not np.all(errs_a[10] == errs_a[0])
    fresh = errs_a[::10]
    assert np.std(fresh, axis=0) == pytest.approx([0.05] * 3, rel=0.15)
    assert np.abs(np.mean(fresh, axis=0)).max() < 0.015


def test_estimator_drift_is_linear_in_time() -> None:
    est = StateEstimator(EstimatorNoise(drift_rate=0.1), np.random.default_rng(0))
    e = est.estimate(QuadState(np.zeros(3), np.zeros(3), t=2.0))
    assert np.linalg.norm(e.x) == pytest.approx(0.2)
    np.testing.assert_allclose(e.v, 0.1 * est.drift_direction)


def test_estimator_rejects_bad_noise() -> None:
    with pytest.raises(ScenarioError):
        EstimatorNoise(position_std=-1.0)
    with pytest.raises(ScenarioError):
        EstimatorNoise(rate_hz=0.0)


@pytest.fixture(scope="module")
def avp_15():
    return run_episode(scenario_from_flags(distance=1.5, incline_deg=90.0), FAST, seed=4)


def test_avp_episode_perches_and_replans(avp_15) -> None:
    r = avp_15
    assert r.exit_status is ExitStatus.CONTACT and r.success, r.table()
    assert r.replans >= 20  # 30 Hz over about 0.9 s
    # few failed replans, each explained: rejected by the body-rate sanity check, or a typed
    # solver failure (ProxSuite very rarely reports a feasible replan infeasible: its round-off
    # depends on memory alignment, docs/guide/closed-loop.md on determinism); the loop keeps the
    # current plan
    errors = [p.error for p in r.plans if not p.ok]
    explained = ("replan rejected", "SolverError:", "InfeasibleError:")
    assert all(e.startswith(explained) for e in errors) and len(errors) <= 3, errors
    # the switches happen at the replanning ticks: one per 33 steps
    sw = np.diff(r.log.switch_times)
    assert np.allclose(sw, 0.033, atol=1e-9)
    # centimetre-level anticipation error (paper table "anti error": 0.3-3 cm)
    assert max(r.anticipation_rmse.values()) < 0.03
    assert math.hypot(r.interception_error["lateral"], r.interception_error["upslope"]) < 0.15
    # the contact point (the patch under the vehicle) lies on the true pad plane; at the step
    # before it was in front of it
    assert abs(r.interception_error["normal"]) < 1e-9
    patch = np.asarray(r.log.x[-1]) - 0.03 * np.asarray(r.log.R[-1])[:, 2]
    assert (patch - np.array([1.5, 0.0, 1.5])) @ np.array([-1.0, 0.0, 0.0]) > 0.0
    # the planned speed into the pad is at most touchdown_speed_max (1 m/s); a contact before
    # the planned touchdown (the margin, at most 5 cm) comes faster by the overshoot's a_n
    v_cap = math.sqrt(FAST.touchdown_speed_max**2 + 2.0 * 4.0 * FAST.touchdown_depth_max)
    assert 0.0 < r.v_in < v_cap + 0.1 and r.b3_angle_deg <= 20.0


def test_anticipation_rmse_is_recomputed_from_the_records(avp_15) -> None:
    """The reported anticipation RMSE against an independent recomputation from the log."""
    t = np.asarray(avp_15.log.t)
    x = np.asarray(avp_15.log.x)
    d = []
    for p in avp_15.plans[1:]:
        if not p.switched:
            continue
        k = int(np.argmin(np.abs(t - p.t_ex)))
        assert abs(t[k] - p.t_ex) < 1e-9
        d.append(p.x_anticipated - x[k])
    rmse = np.sqrt(np.mean(np.square(d), axis=0))
    assert [avp_15.anticipation_rmse[a] for a in "xyz"] == pytest.approx(list(rmse), rel=1e-9)


def test_tracking_rmse_and_visibility_against_the_log(avp_15) -> None:
    lg = avp_15.log
    err = np.asarray(lg.x) - np.asarray(lg.x_ref)
    assert avp_15.tracking_rmse["x"] == pytest.approx(float(np.sqrt(np.mean(err[:, 0] ** 2))))
    seen = [d for _, d in lg.detections]
    assert 0.0 < avp_15.visibility["time"] <= 1.0
    # time share: detection ticks every 0.1 s, the last interval ends at contact
    ticks = [tk for tk, _ in lg.detections] + [avp_15.contact_time_s]
    dur = np.diff(ticks)
    assert avp_15.visibility["time"] == pytest.approx(np.sum(dur[seen]) / np.sum(dur))


def test_episode_is_deterministic_for_a_seed() -> None:
    s = scenario_from_flags(distance=1.5, incline_deg=90.0)
    settings = dataclasses.replace(FAST, noise=EstimatorNoise.scaled(0.01), mode="oneshot")
    a = run_episode(s, settings, seed=11).as_dict()
    b = run_episode(s, settings, seed=11).as_dict()
    c = run_episode(s, settings, seed=12).as_dict()
    for d in (a, b, c):
        d.pop("plan_latency_ms")
    # equal up to the solvers' round-off (ProxSuite and BLAS sums depend on memory alignment)
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            assert a[key].keys() == b[key].keys(), key
            for k, v in a[key].items():
                w = b[key][k]
                if isinstance(v, float) and isinstance(w, float):
                    assert v == pytest.approx(w, rel=1e-6, abs=1e-9), (key, k)
                else:
                    assert v == w, (key, k)
        elif isinstance(a[key], float):
            assert a[key] == pytest.approx(b[key], rel=1e-6, abs=1e-9), key
        else:
            assert a[key] == b[key], key
    ie_a, ie_c = a["interception_error"], c["interception_error"]
    assert abs(ie_a["upslope"] - ie_c["upslope"]) > 1e-4  # another seed, another episode


def test_oneshot_plans_once_and_without_noise_hits_the_centre() -> None:
    r = run_episode(
        scenario_from_flags(distance=1.5, incline_deg=90.0),
        dataclasses.replace(FAST, mode="oneshot", noise=EstimatorNoise()),
        seed=1,
    )
    assert len(r.plans) == 1 and r.replans == 0 and r.log.switch_times == []
    assert r.exit_status is ExitStatus.CONTACT and r.success
    # only the analytic detection error at 1.5 m (about 2 mm) and the tracking error remain
    assert math.hypot(r.interception_error["lateral"], r.interception_error["upslope"]) < 0.03


def test_no_detection_when_facing_away() -> None:
    s = scenario_from_flags(distance=1.5, incline_deg=90.0).replace(start=Start(yaw_deg=180.0))
    r = run_episode(s, FAST, seed=0)
    assert r.exit_status is ExitStatus.NO_DETECTION and not r.success
    assert r.plans == ()


def test_planning_failure_is_a_status_not_an_exception() -> None:
    weak = Vehicle(thrust_max=2.0)  # below the weight 0.25 kg * 9.81
    s = scenario_from_flags(distance=1.5, incline_deg=90.0).replace(vehicle=weak)
    r = run_episode(s, FAST, seed=0)
    assert r.exit_status is ExitStatus.PLANNING_FAILED
    assert "InfeasibleError" in r.message and "too weak" in r.message


def test_unstable_controller_ends_as_diverged() -> None:
    # attitude damping far beyond what a 1 ms RK4 step can integrate: the loop blows up (with
    # the moment unsaturated: the flight limits' saturation would bound the oscillation)
    gains = Gains(kOmega=(10.0, 10.0, 10.0))
    unlimited = dataclasses.replace(FAST, flight_limits=False)
    sc = scenario_from_flags(distance=1.5, incline_deg=90.0)
    r = run_episode(sc, unlimited, seed=0, gains=gains)
    assert r.exit_status is ExitStatus.DIVERGED and not r.success
    assert "diverged" in r.message or "numerical" in r.message


class _BiasedDetector:
    """The analytic detector with the pad estimate moved ``bias`` metres out of the wall."""

    mode = "biased"

    def __init__(self, scenario: Scenario, bias: float) -> None:
        self.inner = make_detector(scenario, "analytic", 0)
        self.offset = bias * scenario.pad.normal

    def observe(self, t, x_true, R_true, Omega_true, x_est=None, R_est=None):  # noqa: ANN001
        o = self.inner.observe(t, x_true, R_true, Omega_true, x_est, R_est)
        if o is None:
            return None
        return dataclasses.replace(o, position=o.position + self.offset)


def test_perching_short_of_the_wall_times_out() -> None:
    """A pad estimate 0.5 m in front of the wall: the vehicle perches in the air, the
    continuation's touchdown acceleration pulls it away, and the episode times out."""
    s = scenario_from_flags(distance=1.5, incline_deg=90.0)
    settings = dataclasses.replace(FAST, mode="oneshot", timeout_after_s=0.3)
    r = run_episode(s, settings, seed=0, detector=_BiasedDetector(s, 0.5))
    assert r.exit_status is ExitStatus.TIMEOUT and not r.success
    assert r.detection == "biased"
    assert r.log.t[-1] == pytest.approx(r.plans[0].duration_s + 0.3, abs=2e-3)


def test_stop_before_must_cover_the_attitude_window() -> None:
    with pytest.raises(ScenarioError, match="attitude window"):
        run_episode(Scenario(), dataclasses.replace(FAST, stop_before_s=0.1))


def test_settings_reject_bad_values() -> None:
    with pytest.raises(ScenarioError, match="mode"):
        AvpSettings(mode="twice")
    with pytest.raises(ScenarioError, match="detection"):
        AvpSettings(detection="oracle")
    with pytest.raises(ScenarioError):
        AvpSettings(dt=0.01)


def test_initial_state_attitude_follows_the_start_acceleration() -> None:
    np.testing.assert_allclose(initial_state(Scenario()).R, np.eye(3), atol=1e-12)
    st = initial_state(Scenario(start=Start(acceleration=(2.0, 0.0, 0.0), yaw_deg=30.0)))
    b3 = np.array([2.0, 0.0, 9.81]) / np.hypot(2.0, 9.81)
    np.testing.assert_allclose(st.R[:, 2], b3, atol=1e-12)
    np.testing.assert_allclose(st.R.T @ st.R, np.eye(3), atol=1e-12)
    # the Z-Y-X yaw: b1 is orthogonal to b2_des = (-sin psi, cos psi, 0)
    assert st.R[:, 0] @ np.array([-0.5, math.sqrt(3) / 2, 0.0]) == pytest.approx(0.0, abs=1e-12)


def test_peak_body_rate_against_finite_differences_of_the_rotation(wall_plan) -> None:
    from avp_opt.avp.step import peak_body_rate
    from avp_opt.sim.controller import flatness_feedforward, reference_at
    from avp_opt.sim.dynamics import vee

    s = scenario_from_flags(distance=1.5, incline_deg=90.0)
    peak = peak_body_rate(wall_plan, s)
    t = np.linspace(wall_plan.t0, wall_plan.t_final, 120)
    h = 1e-5
    rates = []
    for tk in t[1:-1]:
        Rp = flatness_feedforward(reference_at(wall_plan, tk + h), s.vehicle)[0]
        Rm = flatness_feedforward(reference_at(wall_plan, tk - h), s.vehicle)[0]
        R0 = flatness_feedforward(reference_at(wall_plan, tk), s.vehicle)[0]
        rates.append(np.linalg.norm(vee(R0.T @ (Rp - Rm) / (2 * h))))
    assert peak == pytest.approx(max(rates), rel=1e-3)
    assert peak > 5.0  # the pitch-up of a wall perch


def test_replans_above_the_body_rate_cap_are_rejected() -> None:
    s = scenario_from_flags(distance=1.5, incline_deg=90.0)
    # a perfect estimate: the first plan alone must reach the pad (under the VIO-like drift a
    # plan flown blind can miss it, which is not what this test is about)
    # (and no flight limits: a replan refused by the planner's own body-rate check, which the
    # loop passes them to, fails before the loop's cap is asked)
    settings = dataclasses.replace(
        FAST, max_body_rate=0.5, noise=EstimatorNoise(), flight_limits=False
    )
    r = run_episode(s, settings, seed=0)
    assert r.replans == 0 and r.replan_failures > 10
    assert all("rejected" in p.error for p in r.plans[1:])
    assert r.exit_status is ExitStatus.CONTACT  # the first plan is flown to the end
