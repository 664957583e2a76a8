"""The planner's elastic FoV formulation (``planner.fov_method = "scp"``, issue 17): the image
view, the cone's curvature, one-shot plans and the replanning budget."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from avp_opt.avp import AvpSettings
from avp_opt.avp.step import loop_request
from avp_opt.errors import ScenarioError
from avp_opt.formulations.fov import margin_and_gradient, margin_curvature, view_cone
from avp_opt.fov_planning import exact_cone_margin
from avp_opt.models import evaluate_many, rotation_function
from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import PlannerSettings, Scenario, scenario_from_flags
from avp_opt.sim.camera import PinholeCamera
from avp_opt.sim.detection import visible_tag_corners

SCP = PlannerSettings(fov_method="scp")

# One-shot target of issue 17: FoV on keeps the tag in view at least 12 pp longer than FoV off
# (measured with the defaults: 58.5 -> 75.9 % on the 3.5 m wall).
MIN_GAIN = 0.12


@functools.cache
def _plans(incline: float = 90.0, distance: float = 3.5) -> tuple[Scenario, PlanResult, PlanResult]:
    sc = scenario_from_flags(distance=distance, incline_deg=incline, planner=SCP)
    off = plan(sc.replace(planner=dataclasses.replace(SCP, fov=False)))
    return sc, off, plan(sc)


def test_image_view_keeps_every_tag_corner_in_the_image() -> None:
    """Where the image view's margin is >= 0, the sim camera (an independent pinhole model)
    projects all four tag corners inside the image; the paper's cone lets some poses through
    whose corners leave it (the image is narrower than the cone vertically)."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0)
    cam = PinholeCamera.from_scenario(sc.camera)
    rng = np.random.default_rng(7)
    K = 4000
    s = np.asarray(sc.target.position, float)
    x = s + np.column_stack(
        [rng.uniform(-4.0, -0.3, K), rng.uniform(-2.0, 2.0, K), rng.uniform(-2.0, 2.0, K)]
    )
    psi = rng.uniform(-0.8, 0.8, K)
    acc = np.column_stack([rng.normal(0, 3.0, K), rng.normal(0, 3.0, K), rng.normal(0, 3.0, K)])
    xi = np.column_stack([x, psi, acc])
    h_img, _ = margin_and_gradient(sc, xi, "image")
    h_cone, _ = margin_and_gradient(sc, xi, "cone")
    (R,) = evaluate_many(rotation_function(), acc, psi)
    seen = np.array(
        [
            visible_tag_corners(cam, sc.target, sc.pad, x[k], R[k], min_side_px=0.0) is not None
            for k in range(K)
        ]
    )
    inside = h_img >= 0.0
    assert inside.sum() > 100  # the sample reaches the view
    assert np.all(seen[inside])
    assert np.any((h_cone >= 0.0) & ~seen)  # the paper's cone is not enough for the detector
    ratio, c = view_cone(sc, "image")
    assert ratio == pytest.approx(math.tan(math.radians(35.0)) * 480 / 640)
    assert c == pytest.approx(0.3 / math.sqrt(2.0) * math.sqrt(1.0 + ratio**2))


def test_margin_curvature_matches_finite_differences_of_the_gradient() -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=60.0)
    rng = np.random.default_rng(3)
    xi = np.column_stack(
        [rng.uniform(-1, 2, (5, 3)), rng.uniform(-1, 1, 5), rng.normal(0, 3, (5, 3))]
    )
    H = margin_curvature(sc, xi, "image")
    e = 1e-5
    num = np.zeros_like(H)
    for j in range(7):
        d = np.zeros(7)
        d[j] = e
        up = margin_and_gradient(sc, xi + d, "image")[1]
        down = margin_and_gradient(sc, xi - d, "image")[1]
        num[:, :, j] = (up - down) / (2 * e)
    np.testing.assert_allclose(H, num, atol=1e-5 * (1.0 + np.abs(H).max()))


@pytest.mark.parametrize("incline", [90.0, 60.0])
def test_one_shot_plan_keeps_the_tag_in_view_longer_for_a_reported_price(incline: float) -> None:
    """The default weight meets the issue's one-shot target on the 3.5 m wall and the 60-degree
    pad; the plan passed every check of :func:`plan` (rows, touchdown, exact thrust), and the
    snap-cost price is reported against the FoV-free plan's."""
    sc, off, on = _plans(incline)
    assert on.metrics.visibility_time >= off.metrics.visibility_time + MIN_GAIN
    s = on.fov.scp
    assert s["status"] in ("converged", "stalled", "max_iter")
    z = on.solution.x[: off.qp.data.n]
    cost_on = 0.5 * float(z @ (off.qp.data.P @ z))
    assert s["snap_cost"] == pytest.approx(cost_on, rel=1e-9)
    assert s["snap_cost_ratio"] >= 1.0 - 1e-9  # the FoV-free plan is the cheapest
    assert on.trajectory.meta["planner"]["cost"] == pytest.approx(cost_on, rel=1e-9)
    assert all(c.satisfied for c in on.thrust_checks)
    assert on.metrics.touchdown_position_error_m <= 1e-6


def test_penalty_points_speak_for_the_whole_trajectory() -> None:
    """The share of the penalty points in view agrees within 1 pp with the exact cone checked
    every 10 ms (issue 17, point 2)."""
    sc, _, on = _plans()
    traj = on.trajectory
    fine = np.arange(traj.t0, traj.t_final, 0.010)
    dense = float(np.mean(exact_cone_margin(sc, traj, fine) >= 0.0))
    points = float(np.mean(on.fov.exact_margin >= 0.0))
    assert abs(points - dense) <= 0.01, (points, dense)


def test_the_kkt_re_check_speaks_of_the_subproblem_solved() -> None:
    """The plan's QP is the SCP subproblem (coefficients, then one slack per penalty point),
    whose KKT residuals the planner re-checked."""
    _, off, on = _plans()
    n = off.qp.data.n
    K = on.fov.times.size
    assert on.qp.data.n == n + K or on.fov.scp["accepted"] == 0
    k = on.kkt
    assert k.stationarity <= 1e-5 * (1.0 + float(np.abs(on.qp.data.q).max()) + 1e3)
    assert k.primal <= 1e-6 * (1.0 + float(np.abs(on.qp.data.l[np.isfinite(on.qp.data.l)]).max()))


def test_replans_get_the_loop_budget_and_continue_from_the_plan_flown() -> None:
    sc, _, first = _plans()
    st = AvpSettings()
    req = loop_request(sc, st, replan=True)
    assert req.planner.fov_iterations == st.fov_iterations
    assert req.planner.fov_spacing == st.fov_spacing
    assert loop_request(sc, st).planner.fov_iterations == sc.planner.fov_iterations
    again = plan(req, previous=first.trajectory, t0=0.0, diagnostics=False)
    s = again.fov.scp
    assert s["subproblems"] <= st.fov_iterations
    assert s["warm_start"] == "previous"  # the plan flown is better than starting over
    assert again.metrics.visibility_time >= first.metrics.visibility_time - 0.05


@pytest.mark.parametrize(
    ("field", "value"),
    [("fov_method", "sqp"), ("fov_weight", 0.0), ("fov_view", "square"), ("fov_spacing", 1.0)],
)
def test_bad_settings_are_a_scenario_error(field: str, value: object) -> None:
    with pytest.raises(ScenarioError, match=field):
        scenario_from_flags(planner=dataclasses.replace(SCP, **{field: value}))


def test_loop_budget_is_validated() -> None:
    with pytest.raises(ScenarioError, match="fov_iterations"):
        AvpSettings(fov_iterations=0)
    with pytest.raises(ScenarioError, match="fov_spacing"):
        AvpSettings(fov_spacing=0.0)


def test_look_at_keeps_the_fov_free_path_and_turns_the_camera_towards_the_pad() -> None:
    """The look-at baseline changes yaw only: its x, y, z equal the FoV-free plan's (yaw is
    decoupled from the path in the cost and the rows), and its yaw follows the bearing."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0, lateral=2.0)
    off = plan(sc.replace(planner=PlannerSettings(fov=False)))
    look = plan(sc.replace(planner=PlannerSettings(fov_method="look-at")))
    t = np.linspace(0.0, off.trajectory.t_final, 50)
    a, b = off.trajectory.evaluate(t, 0), look.trajectory.evaluate(t, 0)
    np.testing.assert_allclose(b[:, :3], a[:, :3], atol=1e-6)
    s = np.asarray(sc.target.position)
    bearing = np.arctan2(s[1] - a[:, 1], s[0] - a[:, 0])
    early = t < 0.6 * t[-1]  # before the yaw returns to the touchdown yaw
    assert np.max(np.abs(b[early, 3] - bearing[early])) < np.max(
        np.abs(a[early, 3] - bearing[early])
    )
    assert look.metrics.visibility_time > off.metrics.visibility_time + 0.2  # from 15 %
    assert look.fov.method == "look-at" and not look.fov.imposed


def test_best_visibility_is_at_least_the_planners_and_meets_the_thrust_check() -> None:
    from avp_opt.fov_best import best_visibility
    from avp_opt.metrics import compute_metrics
    from avp_opt.thrust_bounds import check_thrust

    sc, _, on = _plans()
    found = best_visibility(sc, (200.0,))
    assert found.trajectory is not None
    assert found.share >= on.metrics.visibility_time - 1e-9
    assert found.share == pytest.approx(compute_metrics(found.trajectory, sc).visibility_time)
    assert all(c.satisfied for c in check_thrust(found.trajectory, sc.vehicle))
    assert {name for _, name, _ in found.candidates} >= {"planner", "fov-free"}


def test_without_diagnostics_the_scp_plan_is_the_same() -> None:
    """diagnostics=False leaves out the criticality check and the dense figures, never a step."""
    sc, _, full = _plans()
    lean = plan(sc, diagnostics=False)
    np.testing.assert_array_equal(lean.trajectory.coeffs, full.trajectory.coeffs)
    assert lean.fov.scp["subproblems"] == full.fov.scp["subproblems"]
    assert math.isnan(lean.fov.dense_share_in_view)
    assert "metrics" not in lean.trajectory.meta


def test_scp_plans_respect_the_thrust_limits_at_their_points() -> None:
    """The thrust rows hold at the penalty points: the specific force stays inside the limits
    moved THRUST_ROW_MARGIN inwards (the iterate's own value where it is already outside)."""
    from avp_opt.formulations.scp import THRUST_ROW_MARGIN

    sc, _, on = _plans(60.0)
    v = sc.vehicle
    t = on.trajectory.t0 + on.fov.times
    f = np.linalg.norm(on.trajectory.evaluate(t, 2)[:, :3] + [0.0, 0.0, 9.81], axis=1)
    lo, hi = v.thrust_min / v.mass, v.thrust_max / v.mass
    pad = THRUST_ROW_MARGIN * (hi - lo)
    assert np.all(f >= lo + pad - 1e-6) and np.all(f <= hi)
