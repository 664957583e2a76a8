"""The touchdown time on a moving pad (issue 21, point 2): the total duration chosen by a 1-D
search minimising the free-final-time objective ``J(T) = S(T) + w_T T`` over full plans
(:mod:`avp_opt.duration_search`). Each property is checked against independent computations:
plans made separately at the neighbouring durations, the snap cost integrated exactly from the
trajectory's polynomials, the touchdown conditions read off the world-frame trajectory."""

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
INTERIOR_WEIGHT = 2.0e4
"""A ``w_T`` (snap cost units per second) at which ``J`` has its minimum inside the bounds on
these cases (at the default weight it lies on the upper bound)."""


def _wall(velocity, fov: bool = False, **planner) -> Scenario:
    """The wall case; FoV off by default (a smooth ``J`` and a fast plan; the default SCP has
    :func:`test_the_default_fov_step_is_searched_too`)."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0, pad_velocity=velocity)
    return sc.replace(planner=dataclasses.replace(sc.planner, fov=fov, **planner))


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


def _assert_local_minimum(sc: Scenario, record: dict, weight: float) -> None:
    """The chosen duration is a local minimum of ``J`` over the bounds: plans made separately
    at ``T -+ 2 tolerance`` (those inside the bounds) cost no less. For a smooth ``J`` whose
    minimiser lies within the tolerance of ``T``, both neighbours lie beyond it."""
    T = record["chosen_s"]
    lo, hi = record["bounds_s"]
    delta = 2.0 * record["tolerance_s"]
    rel = sc.in_pad_frame()
    J_T = _J(plan(_at(rel, T)).trajectory, rel, weight)
    checked = 0
    for other in (T - delta, T + delta):
        if lo <= other <= hi:
            J_other = _J(plan(_at(rel, other)).trajectory, rel, weight)
            assert J_other >= J_T * (1.0 - 1e-9), (other, J_other, T, J_T)
            checked += 1
    assert checked >= 1


@pytest.mark.parametrize("velocity", MOVING.values(), ids=MOVING.keys())
def test_plan_chooses_a_local_minimum_of_the_free_time_objective(velocity):
    """``plan()`` on a moving pad with the planner's duration: the chosen duration minimises
    ``J`` with the NLPs' weight over their bounds, J no worse than at the static guess, and the
    plan meets the moving pad."""
    sc = _wall(velocity)
    res = plan(sc)
    traj = res.trajectory
    record = traj.meta["planner"]["duration_search"]
    rel = sc.in_pad_frame()
    guess = initial_duration(rel)
    assert record["time_weight"] == TIME_WEIGHT
    assert record["guess_s"] == guess
    assert record["bounds_s"] == list(free_time_bounds(sc.perch.t_k, guess))
    # the record's J is the plan's: the exact snap integral plus w_T times its duration
    J = _J(traj, sc, TIME_WEIGHT)
    chosen = [e for e in record["evaluations"] if e["requested_s"] == record["chosen_s"]]
    assert len(chosen) == 1 and chosen[0]["objective"] == pytest.approx(J, rel=1e-7)
    assert chosen[0]["duration_s"] == pytest.approx(traj.duration, abs=1e-12)
    assert all(
        e["objective"] is None or e["objective"] >= chosen[0]["objective"]
        for e in record["evaluations"]
    )
    # no worse than the static planner's plan (the guess and its extensions)
    static_guess = plan(rel).trajectory
    assert J <= _J(static_guess, rel, TIME_WEIGHT) * (1.0 + 1e-9)
    _assert_local_minimum(sc, record, TIME_WEIGHT)
    _assert_touchdown_on_the_moving_pad(traj, sc)
    assert all(c.satisfied for c in res.thrust_checks)
    json.dumps(traj.to_dict(), allow_nan=False)  # the record goes into the file as JSON


@pytest.mark.parametrize("velocity", MOVING.values(), ids=MOVING.keys())
def test_an_interior_minimum_is_found_within_the_tolerance(velocity):
    """With a weight that puts the minimum inside the bounds, both neighbours at
    ``T -+ 2 tolerance``, planned separately, cost more: golden-section search converged."""
    sc = _wall(velocity)
    rel = sc.in_pad_frame()
    found = search_duration(rel, plan, initial_duration(rel), time_weight=INTERIOR_WEIGHT)
    record = found.as_dict()
    lo, hi = found.bounds_s
    T = found.chosen.requested_s
    assert lo + 2 * DEFAULT_TOLERANCE <= T <= hi - 2 * DEFAULT_TOLERANCE
    assert found.at_bound is None
    assert found.chosen.objective <= found.guess.objective
    assert found.chosen.objective == pytest.approx(
        _J(found.result.trajectory, rel, INTERIOR_WEIGHT), rel=1e-7
    )
    _assert_local_minimum(sc, record, INTERIOR_WEIGHT)


def test_the_default_fov_step_is_searched_too():
    """The default settings (FoV by the elastic SCP): the answer is the evaluated plan of least
    J, no worse than the static guess's plan made separately, and meets the moving pad."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0, pad_velocity=MOVING["toward_1"])
    res = plan(sc, diagnostics=False)
    record = res.trajectory.meta["planner"]["duration_search"]
    J = _J(res.trajectory, sc, TIME_WEIGHT)
    finite = [e["objective"] for e in record["evaluations"] if e["objective"] is not None]
    assert J == pytest.approx(min(finite), rel=1e-7)
    rel = sc.in_pad_frame()
    assert J <= _J(plan(rel, diagnostics=False).trajectory, rel, TIME_WEIGHT) * (1.0 + 1e-9)
    _assert_touchdown_on_the_moving_pad(res.trajectory, sc)
    assert all(c.satisfied for c in res.thrust_checks)


def test_infeasible_durations_count_as_infinite():
    """Without time extensions the short durations break the thrust limits (InfeasibleError);
    with a large weight the minimum sits at the edge of the feasible ones: the search records
    the failures, and the plan it returns passes the thrust check. A duration one tolerance
    shorter, planned separately, fails or costs more."""
    sc = _wall(MOVING["toward_1"], max_extensions=0)
    rel = sc.in_pad_frame()
    weight = 1.0e6
    found = search_duration(rel, plan, initial_duration(rel), time_weight=weight)
    failed = [e for e in found.evaluations if not e.feasible]
    assert failed and all(math.isinf(e.objective) and e.error for e in failed)
    assert found.result.extensions == 0
    assert all(c.satisfied for c in found.result.thrust_checks)
    T = found.chosen.requested_s
    assert all(e.requested_s < T for e in failed)  # the failures are the shorter durations
    shorter = T - found.tolerance_s
    try:
        J_shorter = _J(plan(_at(rel, shorter)).trajectory, rel, weight)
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
    sc = _at(_wall(MOVING["toward_2"]), 2.2)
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
