"""The touchdown time on a moving pad (issue 21, point 2): the total duration chosen by a 1-D
search minimising ``J(T) = S_free(T) + w_T T_f`` over FoV-free plans, ``w_T`` calibrated as
``-dS_free/dT`` at the static guess on the request with the pad at rest, then one full plan at
the chosen duration (:mod:`avp_opt.duration_search`). Each property is checked against
independent computations: plans made separately at the neighbouring durations, the snap cost
integrated exactly from the trajectory's polynomials, the touchdown conditions read off the
world-frame trajectory."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import numpy.polynomial.polynomial as npoly
import pytest

from avp_opt.duration_search import (
    DEFAULT_TOLERANCE,
    minimise_duration,
    search_duration,
)
from avp_opt.errors import InfeasibleError, ScenarioError
from avp_opt.formulations.free_time import TIME_WEIGHT, free_time_bounds
from avp_opt.planner import initial_duration, plan
from avp_opt.scenario import G, Scenario, scenario_from_flags
from avp_opt.trajectory import Trajectory

# The 3.5 m 90-degree wall, its pad moving 1 m/s sideways, 1 and 2 m/s towards the start.
MOVING = {
    "lateral_1": (0.0, 1.0, 0.0),
    "toward_1": (-1.0, 0.0, 0.0),
    "toward_2": (-2.0, 0.0, 0.0),
}
SLACK_S = 0.01
"""Slack over the tolerance, s, for the static guess returned on a pad at rest (the calibrated
weight is a difference quotient, so ``J'(T0)`` is zero to ``O(delta^2)`` only)."""


def _wall(velocity, **planner) -> Scenario:
    """The wall case with the default settings (FoV by the elastic SCP) unless ``planner``
    overrides them."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0, pad_velocity=velocity)
    return sc.replace(planner=dataclasses.replace(sc.planner, **planner))


def _free(sc: Scenario) -> Scenario:
    return sc.replace(planner=dataclasses.replace(sc.planner, fov=False))


def _at_rest(sc: Scenario) -> Scenario:
    """The world-frame request with the pad at rest."""
    return sc.replace(target=dataclasses.replace(sc.target, velocity=(0.0, 0.0, 0.0)))


def _at(sc: Scenario, duration: float) -> Scenario:
    return sc.replace(planner=dataclasses.replace(sc.planner, duration=float(duration)))


def _snap_cost(traj: Trajectory, sc: Scenario) -> float:
    """Eq. "cost integral" integrated exactly from the monomial coefficients."""
    j, w = sc.planner.cost_derivative, sc.planner.yaw_weight
    total = 0.0
    for seg, T in enumerate(traj.durations):
        for axis in range(4):
            d = npoly.polyder(traj.coeffs[seg, axis], j)
            total += (w if axis == 3 else 1.0) * npoly.polyval(
                T, npoly.polyint(npoly.polymul(d, d))
            )
    return float(total)


def _J(traj: Trajectory, sc: Scenario, weight: float) -> float:
    return _snap_cost(traj, sc) + weight * float(traj.duration)


def _free_J(rel: Scenario, T: float, weight: float) -> float:
    """``J`` of the FoV-free plan of ``rel`` at the requested duration ``T``, made here."""
    return _J(plan(_free(_at(rel, T)), diagnostics=False).trajectory, rel, weight)


def _calibrated_weight(at_rest: Scenario, T0: float) -> float:
    """``-dS_free/dT`` at ``T0`` by the central difference with ``delta = 0.02 T0``, from
    FoV-free plans made here and their exact snap integrals."""
    d = 0.02 * T0
    lo, hi = (
        _snap_cost(plan(_free(_at(at_rest, T)), diagnostics=False).trajectory, at_rest)
        for T in (T0 - d, T0 + d)
    )
    return -(hi - lo) / (2.0 * d)


def _assert_touchdown_on_the_moving_pad(traj: Trajectory, sc: Scenario) -> None:
    """The world-frame trajectory starts at the start state and ends on the pad where it is
    at touchdown, with b3 on its normal, the yaw facing it and the impact velocity relative
    to it."""
    vp = np.asarray(sc.target.velocity, float)
    pad = sc.pad
    tf = traj.t_final
    np.testing.assert_allclose(traj.evaluate(traj.t0, 0)[:3], sc.start.position, atol=1e-6)
    np.testing.assert_allclose(traj.evaluate(traj.t0, 1)[:3], sc.start.velocity, atol=1e-6)
    np.testing.assert_allclose(traj.evaluate(tf, 0)[:3], sc.pad_centre_at(traj.duration), atol=1e-5)
    v_rel = traj.evaluate(tf, 1)[:3] - vp
    assert -v_rel @ pad.normal == pytest.approx(sc.perch.v_in, abs=1e-5)
    assert v_rel @ pad.upslope == pytest.approx(sc.perch.v_slope, abs=1e-5)
    a_f = traj.evaluate(tf, 2)[:3]
    np.testing.assert_allclose(a_f, sc.perch.alpha * pad.normal - [0.0, 0.0, G], atol=1e-5)
    b3 = (a_f + [0.0, 0.0, G]) / np.linalg.norm(a_f + [0.0, 0.0, G])
    assert float(b3 @ pad.normal) == pytest.approx(1.0, abs=1e-9)
    yaw = float(traj.evaluate(tf, 0)[3])
    assert math.cos(yaw - math.radians(sc.target.azimuth_deg)) == pytest.approx(1.0, abs=1e-9)


def _assert_local_minimum(rel: Scenario, record: dict) -> None:
    """The chosen duration is a local minimum of the record's ``J`` (FoV-free plans, the
    recorded ``w_T``): FoV-free plans of the pad frame made here at ``T -+ 2 tolerance``
    (those inside the bounds) cost no less. For a smooth ``J`` whose minimiser lies within the
    tolerance of ``T``, both neighbours lie beyond it."""
    T = record["chosen_s"]
    lo, hi = record["bounds_s"]
    delta = 2.0 * record["tolerance_s"]
    w = record["time_weight"]
    J_T = _free_J(rel, T, w)
    checked = 0
    for other in (T - delta, T + delta):
        if lo <= other <= hi:
            J_other = _free_J(rel, other, w)
            assert J_other >= J_T * (1.0 - 1e-9), (other, J_other, T, J_T)
            checked += 1
    assert checked >= 1


@pytest.mark.parametrize("velocity", MOVING.values(), ids=MOVING.keys())
def test_a_moving_pads_duration_minimises_J_inside_the_bounds(velocity):
    """``plan()`` on a moving pad with the planner's duration and the default settings (FoV
    by the elastic SCP): the weight is ``-dS_free/dT`` at ``T0`` of the request with the pad
    at rest; the chosen duration lies strictly inside the bounds and is a local minimum of
    ``J`` over FoV-free plans, no worse than ``T0``; the answer is the full plan at it, and
    it meets the moving pad."""
    sc = _wall(velocity)
    res = plan(sc, diagnostics=False)
    traj = res.trajectory
    record = traj.meta["planner"]["duration_search"]
    rel = sc.in_pad_frame()
    T0 = initial_duration(rel)
    lo, hi = free_time_bounds(sc.perch.t_k, T0)
    assert record["guess_s"] == T0 and record["bounds_s"] == [lo, hi]
    # the weight, recomputed from plans of the world request with the pad at rest
    w = record["time_weight"]
    cal = record["calibration"]
    assert record["time_weight_source"] == cal["source"] == "calibrated"
    assert cal["difference"] == "central" and cal["note"] is None
    assert cal["delta_s"] == pytest.approx(0.02 * T0, rel=1e-12)
    assert w == pytest.approx(_calibrated_weight(_at_rest(sc), T0), rel=1e-6)
    # strictly inside the bounds, and shorter than T0 when the pad comes towards the start
    T = record["chosen_s"]
    tol = record["tolerance_s"]
    assert lo + 2.0 * tol <= T <= hi - 2.0 * tol and record["at_bound"] is None
    if velocity[0] < 0.0:
        assert T < T0 - 2.0 * tol
    # the record's J is that of the FoV-free plan at T made here, the least evaluated
    chosen = [e for e in record["evaluations"] if e["requested_s"] == T]
    assert len(chosen) == 1 and chosen[0]["objective"] == pytest.approx(
        _free_J(rel, T, w), rel=1e-7
    )
    assert all(
        e["objective"] is None or e["objective"] >= chosen[0]["objective"]
        for e in record["evaluations"]
    )
    assert chosen[0]["objective"] <= _free_J(rel, T0, w) * (1.0 + 1e-9)
    _assert_local_minimum(rel, record)
    # the answer: the full plan at T with the request's own settings, moved to the world
    final = record["final"]
    assert final["fallback"] is None and final["requested_s"] == T
    assert final["duration_s"] == pytest.approx(traj.duration, abs=1e-12)
    assert final["extensions"] == res.extensions
    assert traj.meta["planner"]["fov_method"] == "scp"
    pinned = plan(_at(rel, T), diagnostics=False).trajectory
    v = np.asarray(sc.target.velocity)
    np.testing.assert_allclose(traj.coeffs, pinned.drifted(v, pinned.t0).coeffs, atol=1e-12)
    _assert_touchdown_on_the_moving_pad(traj, sc)
    assert all(c.satisfied for c in res.thrust_checks)
    json.dumps(traj.to_dict(), allow_nan=False)  # the record goes into the file as JSON


@pytest.mark.parametrize(
    "flags",
    [
        {"distance": 3.5, "incline_deg": 90.0},
        {"distance": 1.5, "incline_deg": 45.0},
        {"distance": 7.5, "incline_deg": 60.0},
    ],
    ids=["wall_3p5m", "1p5m_45deg", "7p5m_60deg"],
)
def test_a_pad_at_rest_keeps_the_static_guess(flags):
    """The calibrated search on a static request returns the static guess ``T0`` to the
    tolerance: the weight is the static rule's marginal price at ``T0``."""
    sc = _free(scenario_from_flags(**flags))
    T0 = initial_duration(sc)
    found = search_duration(sc, plan, T0)
    assert abs(found.chosen_s - T0) <= found.tolerance_s + SLACK_S
    assert found.time_weight == pytest.approx(_calibrated_weight(sc, T0), rel=1e-6)
    assert found.calibration.difference == "central"
    assert found.final_requested_s == found.chosen_s and found.fallback is None
    # a weight of the calibration's order matters: the NLPs' fixed one goes to the bound
    assert found.time_weight > 100.0 * TIME_WEIGHT


def test_the_nlps_fixed_weight_puts_the_minimum_on_the_upper_bound():
    """With ``w_T = TIME_WEIGHT`` given (100 per second), the minimum of ``J`` over FoV-free
    plans lies on the upper bound ``3 T0``, as the free-time NLP's (docs/compare_3p5m): the
    reason the QP search calibrates its weight. The bound's inside neighbour costs more."""
    sc = _wall(MOVING["toward_1"], fov=False)
    rel = sc.in_pad_frame()
    T0 = initial_duration(rel)
    found = search_duration(rel, plan, T0, time_weight=TIME_WEIGHT)
    assert found.calibration.source == "given" and found.time_weight == TIME_WEIGHT
    assert found.at_bound == "upper" and found.chosen_s == 3.0 * T0
    inside = 3.0 * T0 - 2.0 * found.tolerance_s
    assert _free_J(rel, inside, TIME_WEIGHT) > found.chosen.objective


def test_a_one_sided_difference_when_the_lower_step_is_out_of_bounds():
    """``T0 - delta`` below the lower bound: the forward difference with the plan at ``T0``."""
    sc = _free(scenario_from_flags(distance=3.5, incline_deg=90.0))
    T0 = initial_duration(sc)
    found = search_duration(sc, plan, T0, bounds=(T0, 3.0 * T0))
    cal = found.calibration
    assert cal.difference == "forward" and cal.note is None
    assert sorted(e.requested_s for e in cal.evaluations) == [T0, T0 + 0.02 * T0]
    S0, S1 = (_snap_cost(plan(_at(sc, T)).trajectory, sc) for T in (T0, 1.02 * T0))
    assert cal.derivative == pytest.approx((S1 - S0) / (0.02 * T0), rel=1e-6)
    assert found.time_weight == pytest.approx(-cal.derivative, rel=1e-12)
    assert T0 <= found.chosen_s


def test_no_difference_gives_a_zero_weight_and_says_so():
    """Every plan of the request at rest fails (motors too weak to hover): ``w_T = 0``, the
    record says why, and the search minimises the snap cost alone (it falls with ``T`` here:
    the upper bound)."""
    sc = _wall(MOVING["toward_1"], fov=False)
    rel = sc.in_pad_frame()
    weak = _at_rest(sc).replace(vehicle=dataclasses.replace(sc.vehicle, thrust_max=2.0))
    found = search_duration(rel, plan, initial_duration(rel), at_rest=weak)
    cal = found.calibration
    assert found.time_weight == 0.0 and cal.difference is None and math.isnan(cal.derivative)
    assert cal.note is not None and "w_T = 0" in cal.note and "too weak to hover" in cal.note
    assert cal.evaluations and not any(e.feasible for e in cal.evaluations)
    assert found.at_bound == "upper"
    record = found.result.trajectory.meta["planner"]["duration_search"]
    assert record["calibration"]["note"] == cal.note and record["time_weight"] == 0.0
    json.dumps(record, allow_nan=False)


def test_a_final_plan_that_fails_falls_back_to_the_static_guess():
    """The full plan at the chosen duration fails (a stand-in for a FoV step that fails where
    the FoV-free QP does not): the answer is the full plan at ``T0``, and the record says so;
    when that fails too, its error is raised."""
    sc = _wall(MOVING["toward_2"], fov=False)
    rel = sc.in_pad_frame()
    T0 = initial_duration(rel)

    def fails_but_at_T0(s: Scenario, *, diagnostics: bool):
        if diagnostics and s.planner.duration != T0:  # the final plan, not an evaluation
            raise InfeasibleError("no full plan here (test)")
        return plan(s, diagnostics=diagnostics)

    found = search_duration(rel, fails_but_at_T0, T0, at_rest=_at_rest(sc))
    assert found.chosen_s < T0 and found.final_requested_s == T0
    assert found.fallback is not None and "no full plan here (test)" in found.fallback
    final = found.result.trajectory.meta["planner"]["duration_search"]["final"]
    assert final["requested_s"] == T0 and final["fallback"] == found.fallback
    np.testing.assert_array_equal(
        found.result.trajectory.coeffs, plan(_at(rel, T0)).trajectory.coeffs
    )

    def always_fails(s: Scenario, *, diagnostics: bool):
        if diagnostics:
            raise InfeasibleError(f"no full plan at {s.planner.duration!r} (test)")
        return plan(s, diagnostics=diagnostics)

    with pytest.raises(InfeasibleError, match=f"no full plan at {T0!r}"):
        search_duration(rel, always_fails, T0, at_rest=_at_rest(sc))


def test_infeasible_durations_count_as_infinite():
    """Without time extensions the short durations break the thrust limits (InfeasibleError);
    with a large weight the minimum sits at the edge of the feasible ones: the search records
    the failures, and the plan it returns passes the thrust check. A duration one tolerance
    shorter, planned separately without the FoV step, fails or costs more."""
    sc = _wall(MOVING["toward_1"], fov=False, max_extensions=0)
    rel = sc.in_pad_frame()
    weight = 1.0e6
    found = search_duration(rel, plan, initial_duration(rel), time_weight=weight)
    failed = [e for e in found.evaluations if not e.feasible]
    assert failed and all(math.isinf(e.objective) and e.error for e in failed)
    assert found.result.extensions == 0
    assert all(c.satisfied for c in found.result.thrust_checks)
    T = found.chosen_s
    assert all(e.requested_s < T for e in failed)  # the failures are the shorter durations
    shorter = T - found.tolerance_s
    try:
        J_shorter = _free_J(rel, shorter, weight)
    except InfeasibleError:
        J_shorter = math.inf
    assert J_shorter >= found.chosen.objective * (1.0 - 1e-9)
    json.dumps(found.as_dict(), allow_nan=False)


def test_a_static_pad_keeps_the_papers_duration():
    """A static pad is not searched: its plan is the one at the static guess (with its time
    extensions), identical to the plan of the same request with that duration given."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0)
    res = plan(sc)
    assert "duration_search" not in res.trajectory.meta["planner"]
    guess = initial_duration(sc)
    ext = res.extensions * sc.planner.segments * sc.planner.extension_s
    assert res.trajectory.duration == pytest.approx(guess + ext, abs=1e-12)
    given = plan(_at(sc, guess)).trajectory
    np.testing.assert_array_equal(res.trajectory.durations, given.durations)
    np.testing.assert_array_equal(res.trajectory.coeffs, given.coeffs)


def test_a_duration_set_by_the_caller_is_kept():
    """The closed loop's replans set planner.duration: a moving pad's plan then keeps it (no
    search), the pad-frame plan at that duration moved back to the world frame."""
    sc = _at(_wall(MOVING["toward_2"], fov=False), 2.2)
    res = plan(sc)
    traj = res.trajectory
    assert "duration_search" not in traj.meta["planner"]
    assert traj.duration == pytest.approx(2.2, abs=1e-12) and res.extensions == 0
    rel = plan(sc.in_pad_frame()).trajectory
    v = np.asarray(sc.target.velocity)
    np.testing.assert_allclose(traj.coeffs, rel.drifted(v, rel.t0).coeffs, rtol=0, atol=1e-12)
    _assert_touchdown_on_the_moving_pad(traj, sc)
    with pytest.raises(ScenarioError, match="not searched"):
        search_duration(sc.in_pad_frame(), plan, 2.2)


def test_an_impossible_request_raises_the_static_planners_error():
    """Motors too weak to hover fail at every duration: the error of the static guess."""
    sc = _wall(MOVING["lateral_1"])
    sc = sc.replace(vehicle=dataclasses.replace(sc.vehicle, thrust_max=2.0))
    with pytest.raises(InfeasibleError, match="too weak to hover"):
        plan(sc)


@pytest.mark.parametrize(
    ("J", "bounds", "want"),
    [
        (lambda x: (x - 2.3) ** 2, (0.6, 5.4), 2.3),  # interior, above the guess
        (lambda x: (x - 0.9) ** 2, (0.6, 5.4), 0.9),  # interior, below it
        (lambda x: 1.0 / x, (0.6, 5.4), 5.4),  # on the upper bound
        (lambda x: x, (0.6, 5.4), 0.6),  # on the lower bound
        (lambda x: math.inf if x < 2.5 else (x - 3.0) ** 2, (0.6, 5.4), 3.0),  # inf region
        (lambda x: math.inf if x < 2.5 else x, (0.6, 5.4), 2.5),  # minimum at its edge
        (lambda x: (x - 1.0) ** 2, (0.6, 1.8), 1.0),  # the guess on a bound
    ],
)
def test_the_search_finds_the_minimum_of_a_unimodal_function(J, bounds, want):
    got = minimise_duration(J, 1.8, bounds, DEFAULT_TOLERANCE)
    assert abs(got - want) <= DEFAULT_TOLERANCE
    assert bounds[0] <= got <= bounds[1]


def test_nothing_finite_returns_the_guess():
    assert minimise_duration(lambda x: math.inf, 1.8, (0.6, 5.4)) == 1.8
