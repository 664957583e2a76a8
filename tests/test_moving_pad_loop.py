"""The closed loop on a moving pad (issue 21, point 3): the detectors see the tag where it is,
the pad filter's constant-velocity model estimates the centre and its velocity, replans aim at
the pad predicted to their start, contact and the success criteria are those of the moving pad,
and the hovering one-shot plans once from 0.5 s of detections. Each checked against an
independent computation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from avp_opt.avp import AvpSettings, run_episode
from avp_opt.avp.pad_filter import PadFilter
from avp_opt.errors import ScenarioError
from avp_opt.experiments.base import RunConfig
from avp_opt.experiments.closed_loop import EpisodeTask, pad_velocity, scenario_for
from avp_opt.scenario import scenario_from_flags
from avp_opt.sim.detection import AnalyticDetector, ErrorModel, PadObservation

MODEL = ErrorModel(
    axial0=1e-3,
    axial2=8e-4,
    lateral0=1e-4,
    lateral2=2e-5,
    angle0=4e-3,
    angle2=1.3e-3,
    bias_table=((1.0, -1e-3), (3.0, -6e-3), (5.0, -25e-3)),
)
S0 = np.array([3.5, 0.0, 1.5])
V = np.array([0.2, -1.0, 0.1])
NORMAL = np.array([-1.0, 0.0, 0.0])


def _cam(t: float) -> np.ndarray:
    return np.array([1.5 * t, 0.1 * t, 1.5])


def _obs(t: float, err: np.ndarray) -> PadObservation:
    """A detection at ``t`` of the pad at ``S0 + V t``: the model's bias along the line of
    sight, plus ``err``."""
    p_true = S0 + V * t
    cam = _cam(t)
    los = (p_true - cam) / np.linalg.norm(p_true - cam)
    d = float(np.linalg.norm(p_true - cam))
    psi = math.degrees(math.acos(abs(float(los @ NORMAL))))
    p = p_true + float(MODEL.axial_bias(d, psi)) * los + err
    return PadObservation(t, p, NORMAL.copy(), d, None, math.nan, "analytic")


def test_without_process_noise_the_velocity_filter_is_the_weighted_line_fit() -> None:
    """No random walk and no drift: the Kalman filter's centre and velocity are the batch
    weighted least-squares fit of ``z_i = p + v (t_i - t_n)`` with the prior ``v ~ N(0, sv^2
    I)``, and its covariance that fit's ``(A' W A + prior)^-1``."""
    rng = np.random.default_rng(5)
    sv = 10.0
    f = PadFilter(MODEL, speed_prior=sv)
    times = 0.1 * np.arange(9)
    zs, Rs = [], []
    for t in times:
        obs = _obs(float(t), rng.normal(0.0, 3e-4, 3))  # within the model's spreads
        z, R, _ = f.measurement(obs, _cam(float(t)))
        zs.append(z)
        Rs.append(R)
        est = f.update(obs, _cam(float(t)))
    t_n = times[-1]
    info, vec = np.zeros((6, 6)), np.zeros(6)
    info[3:, 3:] = np.eye(3) / sv**2
    for t, z, R in zip(times, zs, Rs, strict=True):
        A = np.hstack([np.eye(3), (t - t_n) * np.eye(3)])
        W = np.linalg.inv(R)
        info += A.T @ W @ A
        vec += A.T @ W @ z
    cov = np.linalg.inv(info)
    x = cov @ vec
    np.testing.assert_allclose(est.position, x[:3], atol=1e-7)
    np.testing.assert_allclose(est.velocity, x[3:], atol=1e-6)
    np.testing.assert_allclose(est.covariance, cov[:3, :3], rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(est.velocity_covariance, cov[3:, 3:], rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(est.cross_covariance, cov[:3, 3:], rtol=1e-6, atol=1e-14)
    assert est.used == len(times) and est.rejected == 0
    # and the fit finds the truth within its own spread
    sd = np.sqrt(np.diag(cov))
    assert np.all(np.abs(x[3:] - V) < 5.0 * sd[3:])


def test_the_prediction_to_the_touchdown_adds_the_velocity_spread() -> None:
    """``normal_std_at(t)`` is ``n' (F P F') n`` over the centre's block, F the constant-velocity
    transition over ``h = t - t_last`` (with no drift and no walk), and ``position_at`` the
    centre moved by ``v h``."""
    rng = np.random.default_rng(2)
    f = PadFilter(MODEL, speed_prior=2.0)
    for t in 0.1 * np.arange(5):
        est = f.update(_obs(float(t), rng.normal(0.0, 3e-4, 3)), _cam(float(t)))
    P = np.block(
        [
            [est.covariance, est.cross_covariance],
            [est.cross_covariance.T, est.velocity_covariance],
        ]
    )
    for h in (0.0, 0.4, 1.3):
        F = np.eye(6)
        F[:3, 3:] = h * np.eye(3)
        Pp = (F @ P @ F.T)[:3, :3]
        n = est.normal
        assert est.normal_std_at(est.t + h) == pytest.approx(math.sqrt(n @ Pp @ n), rel=1e-9)
        np.testing.assert_allclose(est.position_at(est.t + h), est.position + h * est.velocity)
    # the planner's target: the centre predicted to the plan's start, the estimated velocity
    from avp_opt.scenario import Target

    prior = Target(position=tuple(S0), velocity=tuple(V))  # type: ignore[arg-type]
    tgt = est.target(prior, est.t + 0.5)
    np.testing.assert_allclose(tgt.position, est.position + 0.5 * est.velocity)
    np.testing.assert_allclose(tgt.velocity, est.velocity)  # not the prior's (the truth)


def test_a_static_model_keeps_no_velocity() -> None:
    f = PadFilter(MODEL)
    for t in 0.1 * np.arange(4):
        est = f.update(_obs(float(t), np.zeros(3)), _cam(float(t)))
    assert np.all(est.velocity == 0.0) and np.all(est.velocity_covariance == 0.0)
    assert est.target(scenario_from_flags(distance=3.5).target).velocity == (0.0, 0.0, 0.0)


def test_the_analytic_detector_sees_the_tag_where_it_is() -> None:
    sc = scenario_from_flags(distance=3.5, pad_velocity=(0.0, 1.0, 0.0))
    det = AnalyticDetector(sc, rng=0, error_model=MODEL)
    x, R = np.array([0.0, 0.0, 1.5]), np.eye(3)
    for t in (0.0, 0.3, 0.6):
        obs = det.observe(t, x, R, np.zeros(3))
        assert obs is not None
        want = sc.pad_centre_at(t)
        np.testing.assert_allclose(want, np.asarray(sc.target.position) + [0.0, t, 0.0])
        assert float(np.linalg.norm(obs.position - want)) < 0.05  # mm-level model errors
        assert obs.distance == pytest.approx(float(np.linalg.norm(want - x)), abs=0.05)


def test_the_rendered_detector_sees_the_tag_where_it_is() -> None:
    pytest.importorskip("pupil_apriltags")
    from avp_opt.sim.detection import make_detector

    sc = scenario_from_flags(distance=2.0, pad_velocity=(0.0, 0.5, 0.0))
    det = make_detector(sc, "rendered", 0, blur=False)
    x, R = np.array([0.0, 0.0, 1.5]), np.eye(3)
    seen = []
    for t in (0.0, 0.4):
        obs = det.observe(t, x, R, np.zeros(3))
        assert obs is not None
        seen.append(obs.position)
        assert float(np.linalg.norm(obs.position - sc.pad_centre_at(t))) < 0.03
    # it moved by v t along the lateral direction (the AprilTag pose, centimetre-accurate)
    assert float(seen[1][1] - seen[0][1]) == pytest.approx(0.2, abs=0.02)


@pytest.fixture(scope="module")
def lateral_episode():
    task = EpisodeTask(3.5, "avp", "analytic", 0, pad_speed=1.0, pad_direction="lateral")
    sc = scenario_for(task)
    steps = []
    res = run_episode(
        sc, AvpSettings(detection="analytic", keep_frames=0), 0, None, None, None, steps.append
    )
    return sc, res, steps


def test_avp_meets_the_moving_pad(lateral_episode) -> None:
    """Contact with the pad plane where the pad is at contact, the errors recomputed from the
    contact state against ``s0 + v t_c``, the speeds relative to the pad."""
    sc, res, _ = lateral_episode
    assert res.exit_status.value == "contact", res.message
    t_c, p_c, v_c, R_c = res.log.contact
    s_c = np.asarray(sc.target.position) + t_c * np.asarray(sc.target.velocity)
    pad = sc.pad
    assert float(pad.normal @ (p_c - s_c)) == pytest.approx(0.0, abs=1e-3)  # on the plane
    e = p_c - s_c
    assert res.interception_error["lateral"] == pytest.approx(float(e @ pad.lateral), abs=1e-12)
    assert res.interception_error["upslope"] == pytest.approx(float(e @ pad.upslope), abs=1e-12)
    assert math.hypot(float(e @ pad.lateral), float(e @ pad.upslope)) < 0.15  # on the pad
    rel = v_c - np.asarray(sc.target.velocity)
    assert res.v_in == pytest.approx(float(-(rel @ pad.normal)), abs=1e-12)
    assert res.speed == pytest.approx(float(np.linalg.norm(rel)), abs=1e-12)
    # the pad moved: the contact is nowhere near the pad's start position
    moved = p_c - np.asarray(sc.target.position)
    assert float(moved @ pad.lateral) > t_c - 0.15
    assert res.success, res.failed_criteria


def test_the_replans_aim_at_the_pad_predicted_to_their_start(lateral_episode) -> None:
    sc, res, steps = lateral_episode
    planned = [s for s in steps if s.aim is not None]
    assert len(planned) >= 10
    for step in planned:
        pad, t_ex = step.inputs.pad, step.inputs.t_ex
        tgt = step.request.target
        np.testing.assert_allclose(tgt.position, pad.position_at(t_ex), atol=1e-12)
        np.testing.assert_allclose(tgt.velocity, pad.velocity, atol=1e-12)
    # the estimated velocity converges to the pad's (within its spread and the drift of the
    # vehicle's own estimate, which it also takes in)
    last = planned[-1].inputs.pad
    err = last.velocity - np.asarray(sc.target.velocity)
    sd = math.sqrt(float(np.trace(last.velocity_covariance)))
    assert float(np.linalg.norm(err)) < 5.0 * sd + 0.1


def test_the_hovering_one_shot_plans_once_from_its_estimate() -> None:
    task = EpisodeTask(3.5, "oneshot", "analytic", 1, pad_speed=1.0, pad_direction="toward")
    sc = scenario_for(task)
    np.testing.assert_allclose(
        pad_velocity(sc, 1.0, "toward"),
        (np.asarray(sc.start.position) - sc.target.position)
        / np.linalg.norm(np.asarray(sc.start.position) - sc.target.position),
    )
    s = AvpSettings(mode="oneshot", detection="analytic", keep_frames=0, oneshot_hover_s=0.5)
    res = run_episode(sc, s, seed=1)
    assert len(res.plans) == 1 and res.replans == 0
    plan = res.plans[0]
    assert plan.t_rp == pytest.approx(0.5, abs=1e-9) and plan.ok
    # it held its position while it hovered
    t = np.asarray(res.log.t)
    x = np.asarray(res.log.x)[t < 0.5]
    assert float(np.max(np.linalg.norm(x - x[0], axis=1))) < 0.05
    est = plan.pad_estimate
    assert est is not None and est.used >= 5
    sd = math.sqrt(float(np.trace(est.velocity_covariance)))
    assert float(np.linalg.norm(est.velocity - np.asarray(sc.target.velocity))) < 5 * sd + 0.1
    # the plan flown starts at the hover's end
    assert res.log.trajectories[-1].t0 == pytest.approx(0.5, abs=1e-9)


def test_bad_motion_settings_are_typed_errors() -> None:
    with pytest.raises(ScenarioError, match="pad_motion"):
        AvpSettings(pad_motion="spline")
    with pytest.raises(ScenarioError, match="oneshot_hover_s"):
        AvpSettings(oneshot_hover_s=-1.0)
    with pytest.raises(ScenarioError, match="pad_speed_prior"):
        AvpSettings(pad_speed_prior=0.0)


def test_the_quick_experiment_compares_the_modes() -> None:
    from avp_opt.experiments import run_experiment

    out = run_experiment("moving-pad", RunConfig(quick=True))
    assert len(out.rows) == 4
    assert {(r["mode"], r["pad_direction"]) for r in out.rows} == {
        (m, d) for m in ("oneshot", "avp") for d in ("lateral", "toward")
    }
    assert all("_latencies_ms" not in r for r in out.rows)
    rates = [c for c in out.comparisons if c.quantity.startswith("success rate")]
    assert len(rates) == 4 and all(0.0 <= float(c.ours) <= 100.0 for c in rates)
    for r in out.rows:  # the row's success agrees with its own criteria
        inplane = math.hypot(r["err_lateral_m"], r["err_upslope_m"])
        if r["success"]:
            assert inplane <= 0.15 and r["exit_status"] == "contact"
    lat = out.settings["replan latency p99 ms"]
    assert math.isfinite(lat) and lat > 0.0
    assert out.figure is not None


def test_a_moving_scenario_keeps_its_other_fields() -> None:
    sc = scenario_for(EpisodeTask(7.5, "avp", "analytic", 0, pad_speed=2.0))
    static = scenario_for(EpisodeTask(7.5, "avp", "analytic", 0))
    assert sc.replace(target=dataclasses.replace(sc.target, velocity=(0.0, 0.0, 0.0))) == static
    np.testing.assert_allclose(np.linalg.norm(sc.target.velocity), 2.0)
    np.testing.assert_allclose(np.asarray(sc.target.velocity) @ sc.pad.normal, 0.0, atol=1e-12)


def _cli(*args: str):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "avp_opt.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_cli_simulates_a_moving_pad(tmp_path) -> None:
    out = tmp_path / "episode.json"
    proc = _cli(
        "simulate", "--distance", "3.5", "--pad-velocity", "0,1,0", "--detection", "analytic",
        "--json", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    import json

    doc = json.loads(out.read_text())
    assert doc["exit_status"] == "contact", doc


@pytest.mark.parametrize(
    ("flags", "match"),
    [(("--mode", "oneshot", "--hover", "-1"), "oneshot_hover_s"), (("--hover", "x"), "--hover")],
)
def test_cli_bad_loop_flags_fail_in_one_line(flags, match) -> None:
    proc = _cli("simulate", "--distance", "3.5", "--detection", "analytic", *flags)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert match in proc.stderr, proc.stderr
    if flags[0] == "--mode":  # a typed error: one readable line (argparse's own: its usage)
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
