"""SCvx on the exact-penalty FoV problem (:mod:`avp_opt.formulations.scp`, issue 17)."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest

from avp_opt.formulations.scp import (
    ScpResult,
    ScpSettings,
    flat_state_map,
    penalty_points,
    solve_scp,
)
from avp_opt.metrics import compute_metrics
from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import PlannerSettings, Scenario, scenario_from_flags
from avp_opt.thrust_bounds import check_thrust

CASES: dict[str, dict[str, Any]] = {
    "wall_3.5m": dict(distance=3.5, incline_deg=90.0),
    "wall_lateral_2m": dict(distance=3.5, incline_deg=90.0, lateral=2.0),
}

# Measured with the defaults (w = 20 per m s, 15 ms points): visibility_time of the FoV-free plan
# -> the SCP plan, 0.585 -> 0.735 on the 3.5 m wall and 0.150 -> 0.816 from the 2 m lateral
# start. The bounds asserted are about half of those gains.
MIN_GAIN = {"wall_3.5m": 0.07, "wall_lateral_2m": 0.35}

ROW_TOL = 1e-7
TOUCHDOWN_TOL = 1e-6


@functools.cache
def _case(name: str) -> tuple[Scenario, PlanResult, ScpResult]:
    sc = scenario_from_flags(**CASES[name], planner=PlannerSettings(fov=False, fallback=()))
    free = plan(sc)
    return sc, free, solve_scp(sc, free.qp.durations)


def test_without_the_first_order_finish_criticality_is_still_first_order() -> None:
    """A stop of the second-order model is confirmed by a separate first-order subproblem at
    radius 1, not by the second-order model's own predicted decrease."""
    sc, free, _ = _case("wall_3.5m")
    st = ScpSettings(first_order_finish=False)
    res = solve_scp(sc, free.qp.durations, st)
    assert res.status in ("converged", "stalled"), res.status
    assert np.isfinite(res.criticality)
    assert res.criticality != res.predicted_decrease  # computed by its own subproblem
    assert (res.criticality <= st.tol) == (res.status == "converged")


def test_penalty_points_exclude_both_ends_and_respect_the_spacing() -> None:
    t, dt = penalty_points(1.8, 0.015)
    assert t[0] > 0.0 and t[-1] < 1.8
    assert dt <= 0.015 + 1e-12
    np.testing.assert_allclose(np.diff(t), dt)
    np.testing.assert_allclose(t[-1] + dt, 1.8)


def test_flat_state_map_matches_the_trajectory() -> None:
    sc, free, res = _case("wall_3.5m")
    M = flat_state_map(res.qp, res.times)
    xi = np.einsum("kin,n->ki", M, res.z)
    traj = res.trajectory
    pos = traj.evaluate(res.times, 0)
    acc = traj.evaluate(res.times, 2)
    np.testing.assert_allclose(xi, np.column_stack([pos[:, :4], acc[:, :3]]), atol=1e-8)


@pytest.mark.parametrize("name", sorted(CASES))
def test_scp_converges_to_a_stationary_point_with_a_monotone_cost(name: str) -> None:
    _, _, res = _case(name)
    tol = ScpSettings().tol
    # a stop on the predicted decrease; "converged" only when the first-order model at the
    # paper's trust radius confirms it (the criticality measure), "stalled" otherwise
    assert res.status in ("converged", "stalled"), res.status
    assert res.predicted_decrease <= tol
    assert np.isfinite(res.criticality)
    assert (res.criticality <= tol) == (res.status == "converged")
    assert res.accepted >= 1
    assert np.all(np.diff(res.J_history) <= 0.0)
    assert res.J_history[-1] < res.J_history[0]


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_linear_row_and_the_touchdown_hold(name: str) -> None:
    sc, _, res = _case(name)
    qp = res.qp.data
    Az = qp.A @ res.z
    excess = np.maximum(qp.l - Az, 0.0) + np.maximum(Az - qp.u, 0.0)
    rel = excess / (1.0 + np.minimum(np.abs(qp.l), np.abs(qp.u)))
    assert float(rel.max()) <= ROW_TOL, qp.labels[int(np.argmax(rel))]
    groups = {lab.split(":", 1)[0] for lab in qp.labels}
    assert {"start", "continuity", "touchdown", "impact_velocity", "attitude_window"} <= groups

    traj = res.trajectory
    tf = traj.t_final
    pad = sc.pad
    flat = traj.evaluate(tf, 0)
    v = traj.evaluate(tf, 1)[:3]
    a = traj.evaluate(tf, 2)[:3]
    checks = [
        (flat[:3], sc.touchdown_position),
        (a, sc.touchdown_acceleration),
        (flat[3:4], np.array([sc.touchdown_yaw])),
        (np.array([-v @ pad.normal]), np.array([sc.perch.v_in])),
        (np.array([v @ pad.upslope]), np.array([sc.perch.v_slope])),
    ]
    for got, want in checks:
        assert np.max(np.abs(got - want)) <= TOUCHDOWN_TOL * (1.0 + np.max(np.abs(want)))


@pytest.mark.parametrize("name", sorted(CASES))
def test_exact_thrust_check_passes(name: str) -> None:
    sc, _, res = _case(name)
    checks = check_thrust(res.trajectory, sc.vehicle)
    assert all(c.satisfied for c in checks), [c.segment for c in checks if not c.satisfied]


@pytest.mark.parametrize("name", sorted(CASES))
def test_visibility_improves_over_the_fov_free_plan(name: str) -> None:
    sc, free, res = _case(name)
    before = free.metrics.visibility_time
    after = compute_metrics(res.trajectory, sc).visibility_time
    assert after >= before + MIN_GAIN[name], (before, after)
    # the reported share of the penalty points in view agrees with the exact cone
    assert res.share_in_view == pytest.approx(np.mean(res.margin >= 0.0))


def test_yaw_turns_the_camera_towards_an_offset_pad() -> None:
    """Yaw is a flat output: from the 2 m lateral start the camera turns towards the pad (to the
    left, positive yaw) during the approach, beyond what the FoV-free plan does."""
    _, free, res = _case("wall_lateral_2m")
    t = res.times
    yaw_scp = res.trajectory.evaluate(t, 0)[:, 3]
    yaw_free = free.trajectory.evaluate(free.trajectory.t0 + t, 0)[:, 3]
    assert float(np.max(yaw_scp - yaw_free)) > 0.1  # rad
