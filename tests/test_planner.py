"""The one-shot planner on the paper's cases: every claimed constraint, checked independently."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import avp_opt.planner as planner_module
from avp_opt import InfeasibleError
from avp_opt.dynamic_bounds import DynamicLimits, sample_dynamics
from avp_opt.errors import ScenarioError
from avp_opt.formulations.qp import attitude_window, build_perching_qp, window_times
from avp_opt.metrics import b3_along
from avp_opt.planner import initial_duration, plan
from avp_opt.scenario import G, Perch, PlannerSettings, Scenario, Vehicle, scenario_from_flags
from avp_opt.solvers import SolverOptions, SolveStatus, solve_qp

from conftest import BACKENDS, TOL, case_scenario, planned

# CVXPY is the reference of the FoV-free QP; the FoV QPs are checked with OSQP, ProxSuite, DAQP
# and PIQP.
VARIANTS = [
    ("osqp", False),
    ("proxsuite", False),
    ("daqp", False),
    ("piqp", False),
    ("cvxpy", False),
    ("osqp", True),
    ("proxsuite", True),
    ("daqp", True),
    ("piqp", True),
]


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return bool(np.all(np.abs(np.asarray(a) - np.asarray(b)) <= tol * (1.0 + np.abs(b))))


@pytest.mark.parametrize("backend,fov", VARIANTS)
def test_start_state_continuity_and_touchdown(case: str, backend: str, fov: bool) -> None:
    r = planned(case, backend, fov)
    s = case_scenario(case, fov)
    traj = r.trajectory
    tol = TOL[backend]["equality"]
    start = np.array(
        [s.start.position, s.start.velocity, s.start.acceleration, s.start.jerk, s.start.snap]
    )
    for order in range(5):
        assert _close(traj.evaluate(traj.t0, order)[:3], start[order], tol), order
    assert traj.evaluate(traj.t0, 0)[3] == pytest.approx(math.radians(s.start.yaw_deg), abs=tol)
    # Continuity up to snap: evaluate each side's own polynomial at the break.
    for i in range(len(traj.durations) - 1):
        for order in range(5):
            left = [
                np.polynomial.polynomial.polyval(
                    traj.durations[i], traj.segment_coeffs(i, a, order)
                )
                for a in range(4)
            ]
            right = [traj.segment_coeffs(i + 1, a, order)[0] for a in range(4)]
            assert _close(np.array(left), np.array(right), 10 * tol), (i, order)
    tf = traj.t_final
    assert _close(traj.evaluate(tf, 0)[:3], np.array(s.target.position), tol)
    pad = s.pad
    v = traj.evaluate(tf, 1)[:3]
    assert -v @ pad.normal == pytest.approx(s.perch.v_in, abs=1e-6)
    assert v @ pad.upslope == pytest.approx(s.perch.v_slope, abs=1e-6)
    b3 = traj.evaluate(tf, 2)[:3] + np.array([0.0, 0.0, G])
    angle = math.degrees(math.acos(np.clip(b3 @ pad.normal / np.linalg.norm(b3), -1, 1)))
    assert angle < 0.5
    assert r.metrics.touchdown_b3_error_deg < 0.5
    b2_des = np.array([-math.sin(traj.evaluate(tf, 0)[3]), math.cos(traj.evaluate(tf, 0)[3]), 0.0])
    assert np.allclose(b2_des, pad.lateral, atol=1e-6)


@pytest.mark.parametrize("backend,fov", VARIANTS)
def test_attitude_window_holds_at_its_samples(case: str, backend: str, fov: bool) -> None:
    r = planned(case, backend, fov)
    s = case_scenario(case, fov)
    lo, hi = attitude_window(s)
    t = window_times(s, r.trajectory.duration)
    assert t.size == 15
    acc = r.trajectory.evaluate(t, 2)[:, :3]
    tol = TOL[backend]["window"]
    assert np.all(acc >= lo - tol) and np.all(acc <= hi + tol)
    # b3 at the samples is within the largest angle the box admits (its corners; the box of
    # eq. "acceleration discrete ineq constraint" also scales gravity, up to 13.8 deg on a wall)
    import itertools

    n = s.pad.normal
    corners = [np.array(c) + [0, 0, G] for c in itertools.product(*zip(lo, hi, strict=True))]
    box_max = max(math.degrees(math.acos(c @ n / np.linalg.norm(c))) for c in corners)
    f = acc + [0, 0, G]
    sample_angles = np.degrees(np.arccos(np.clip(f @ n / np.linalg.norm(f, axis=1), -1, 1)))
    assert sample_angles.max() <= box_max + 1e-6
    # the reported figure is the dense maximum over the window: at least the samples' maximum
    assert r.metrics.window_b3_max_deg >= sample_angles.max() - 1e-9


@pytest.mark.parametrize("backend,fov", VARIANTS)
def test_thrust_limits_hold_on_a_dense_grid(case: str, backend: str, fov: bool) -> None:
    r = planned(case, backend, fov)
    s = case_scenario(case, fov)
    t = r.trajectory.sample(20001)
    acc = r.trajectory.evaluate(t, 2)[:, :3]
    thrust = s.vehicle.mass * np.linalg.norm(acc + np.array([0.0, 0.0, G]), axis=1)
    assert thrust.max() < s.vehicle.thrust_max
    assert thrust.min() > s.vehicle.thrust_min
    assert all(c.satisfied for c in r.thrust_checks)


def test_backends_agree(case: str) -> None:
    ref = planned(case, "cvxpy")
    for backend in ("osqp", "proxsuite", "daqp", "piqp"):
        r = planned(case, backend)
        assert np.array_equal(r.qp.durations, ref.qp.durations)
        rel = np.linalg.norm(r.solution.x - ref.solution.x) / np.linalg.norm(ref.solution.x)
        assert rel < 1e-4, (backend, rel)
        assert r.solution.objective == pytest.approx(ref.solution.objective, rel=1e-5)


@pytest.mark.parametrize("backend", ["osqp", "proxsuite"])
def test_first_order_backends_reach_their_default_tolerances(case: str, backend: str) -> None:
    s = case_scenario(case)
    pqp = build_perching_qp(s, np.full(2, initial_duration(s) / 2))
    sol = solve_qp(pqp.data, backend, SolverOptions())
    # Solved (not "inaccurate") before the backend's own default iteration limit, read from the
    # library: the verdict of its default stopping test. A bound tighter than the limit would
    # assert an iteration count, which moves with CPU- and BLAS-dependent round-off.
    assert sol.status is SolveStatus.SOLVED, sol.native_status
    assert 0 < sol.iterations < _default_max_iter(backend)


def _default_max_iter(backend: str) -> int:
    if backend == "osqp":
        import osqp.ext_builtin as osqp_ext

        settings = osqp_ext.OSQPSettings()
        osqp_ext.osqp_set_default_settings(settings)
        return int(settings.max_iter)
    from proxsuite import proxqp

    return int(proxqp.Settings().max_iter)


def test_kkt_residuals_small_for_every_backend(case: str, backend: str) -> None:
    r = planned(case, backend)
    k = r.solution.kkt_residuals(r.qp.data)
    scale = float(np.abs(r.qp.data.P @ r.solution.x).max())
    assert k.primal < 1e-6
    assert k.stationarity < 1e-6 * scale
    assert k.complementarity < 1e-6 * scale


def test_time_extension_repairs_a_short_guess() -> None:
    # 7.5 m wall with a 1.5 s guess: the peak thrust (about 7.6 N) exceeds thrust_max = 7 N.
    s = case_scenario("wall_7.5m").replace(
        planner=PlannerSettings(duration=1.5, fov_method="passes")
    )
    short = plan(s.replace(vehicle=Vehicle(thrust_max=50.0)))
    assert short.metrics.thrust_max_N > 7.0 and short.extensions == 0
    r = plan(s)
    assert r.extensions >= 1
    assert r.trajectory.duration == pytest.approx(1.5 + 2 * 0.1 * r.extensions)
    t = r.trajectory.sample(20001)
    thrust = s.vehicle.mass * np.linalg.norm(r.trajectory.evaluate(t, 2)[:, :3] + [0, 0, G], axis=1)
    assert thrust.max() < s.vehicle.thrust_max


def test_longer_is_not_always_gentler() -> None:
    # With v_slope = -2 m/s imposed, the 3.5 m wall needs MORE peak thrust when given more time
    # (the path climbs higher to come down at 2 m/s); time extension then cannot help, and the
    # planner must say so instead of returning a violating trajectory.
    s = case_scenario("wall_3.5m")
    base = plan(s)
    tight = base.metrics.thrust_max_N * 0.95
    with pytest.raises(InfeasibleError, match="still violated after 10 time extensions"):
        plan(s.replace(vehicle=Vehicle(thrust_max=tight)))


def test_bound_still_violated_raises_with_figures() -> None:
    s = case_scenario("wall_3.5m")
    s2 = s.replace(
        vehicle=Vehicle(thrust_max=3.0),
        planner=PlannerSettings(max_extensions=0),
    )
    with pytest.raises(InfeasibleError, match="thrust_max 3 N") as e:
        plan(s2)
    assert e.value.details["thrust_max_N"] > 3.0


def test_motors_too_weak_to_hover() -> None:
    s = case_scenario("wall_3.5m").replace(vehicle=Vehicle(thrust_max=2.0))
    with pytest.raises(InfeasibleError, match="too weak to hover"):
        plan(s)


def test_free_impact_velocities_and_jerk_cost() -> None:
    from avp_opt.scenario import Perch

    s = case_scenario("wall_3.5m")
    free = s.replace(perch=Perch(v_in=None, v_slope=None))
    r_free, r_fixed = plan(free), planned("wall_3.5m", "osqp")
    # Removing equality constraints can only lower the optimal cost on the same time allocation.
    assert np.array_equal(r_free.qp.durations, r_fixed.qp.durations)
    assert r_free.solution.objective <= r_fixed.solution.objective * (1 + 1e-9)
    jerk = s.replace(planner=PlannerSettings(cost_derivative=3))
    assert plan(jerk).metrics.touchdown_b3_error_deg < 0.5


@pytest.mark.parametrize("segments,degree", [(1, 9), (3, 9), (2, 7), (4, 11)])
def test_other_spline_shapes(segments: int, degree: int) -> None:
    s = case_scenario("wall_3.5m").replace(
        planner=PlannerSettings(segments=segments, degree=degree)
    )
    r = plan(s)
    assert len(r.trajectory.durations) == segments
    assert r.trajectory.coeffs.shape[2] == degree + 1
    assert r.metrics.touchdown_position_error_m < 1e-6


def test_backend_list_is_complete() -> None:
    from avp_opt.solvers import available_backends

    assert set(BACKENDS) <= set(available_backends())


def test_planner_refuses_a_backend_answer_that_violates_a_row(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import dataclasses

    import avp_opt.planner as planner
    from avp_opt import SolverError

    real = planner.solve_qp

    from scipy.linalg import null_space

    def sloppy(qp, solver, options, cache):  # noqa: ANN001, ANN202
        """A "solved" answer moved off an attitude-window bound, every equality still exact."""
        sol = real(qp, solver, options, cache)
        row = qp.labels.index("attitude_window:0.x")
        a = qp.A.getrow(row).toarray().ravel()
        N = null_space(qp.A.toarray()[qp.equality_mask])
        d = N @ (N.T @ a)
        x = sol.x + (qp.u[row] + 1e-3 - a @ sol.x) / (a @ d) * d
        return dataclasses.replace(sol, x=x)

    monkeypatch.setattr(planner, "solve_qp", sloppy)
    with pytest.raises(SolverError, match="attitude_window"):
        plan(case_scenario("wall_3.5m"))


def test_dynamic_limits_join_the_time_extension_loop() -> None:
    from avp_opt.dynamic_bounds import dynamic_quantities

    s = case_scenario("wall_3.5m")
    free = plan(s)
    t = free.trajectory.sample(4001)
    rate = dynamic_quantities(free.trajectory, s.vehicle, t)["thrust_rate"]
    peak = float(np.max(np.abs(rate)))
    # a generous limit is proved on every segment
    ok = plan(s.replace(vehicle=Vehicle(thrust_rate_max=10 * peak)))
    assert ok.dynamic_checks and all(c.satisfied for c in ok.dynamic_checks)
    assert ok.extensions == 0
    # a limit below the true peak is never reported as met: time is added or the plan fails
    tight = s.replace(vehicle=Vehicle(thrust_rate_max=0.8 * peak))
    try:
        r = plan(tight)
    except InfeasibleError as e:
        assert "thrust_rate" in str(e)
    else:
        assert r.extensions >= 1
        rate2 = dynamic_quantities(r.trajectory, tight.vehicle, r.trajectory.sample(4001))
        assert np.max(np.abs(rate2["thrust_rate"])) < 0.8 * peak


@pytest.mark.parametrize("backend", ["osqp", "proxsuite", "daqp", "piqp", "cvxpy"])
def test_infeasible_qp_names_the_conflicting_groups(backend: str) -> None:
    # one segment of degree 7: the equalities leave x and z no freedom, and the attitude window
    # cannot hold together with the start and touchdown rows
    s = scenario_from_flags(
        distance=3.5, planner=PlannerSettings(segments=1, degree=7, fov=False, fallback=())
    )
    with pytest.raises(InfeasibleError, match="conflict with each other") as e:
        plan(s, backend)
    assert set(e.value.details["groups"]) == {"start", "touchdown", "attitude_window"}
    cert = e.value.details["certificate"]
    if cert is not None:  # OSQP, PIQP and CVXPY give one; it was verified independently
        from avp_opt.formulations.kkt import check_farkas
        from avp_opt.formulations.qp import build_perching_qp

        qp = build_perching_qp(s, [initial_duration(s)]).data
        assert check_farkas(qp, np.array(cert)).valid


def test_standoff_puts_the_centre_of_mass_in_front_of_the_pad() -> None:
    """``perch.standoff``: the centre of mass touches down ``standoff`` along the normal, so the
    patch ``standoff`` below it along ``-b3 = -n`` meets the pad centre."""
    base = Scenario(planner=PlannerSettings(fov=False, fallback=()))
    s = base.replace(perch=Perch(standoff=0.05))
    r = plan(s, "proxsuite")
    tf = r.trajectory.t_final
    end = r.trajectory.evaluate(tf)[:3]
    np.testing.assert_allclose(end, np.array(s.target.position) + 0.05 * s.pad.normal, atol=1e-8)
    b3 = b3_along(r.trajectory, np.array([tf]))[0]
    np.testing.assert_allclose(end - 0.05 * b3, s.target.position, atol=1e-6)
    assert r.metrics.touchdown_position_error_m < 1e-8
    assert r.trajectory.meta["target"]["standoff"] == 0.05
    with pytest.raises(ScenarioError, match="standoff"):
        Scenario(perch=Perch(standoff=-0.01))


def test_sampled_checks_sample_each_trajectory_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The planner's per-call memo of the sampled dynamic checks gives what sampling gives,
    and samples a trajectory with the same numbers only once (another one afresh)."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    traj = plan(sc).trajectory
    limits = DynamicLimits(body_rate_max=20.0, yaw_moment_max=0.5)
    calls: list[int] = []

    def counted(*args, **kwargs):
        calls.append(1)
        return sample_dynamics(*args, **kwargs)

    monkeypatch.setattr(planner_module, "sample_dynamics", counted)
    memo = planner_module._SampledChecks()
    first = memo(traj, sc.vehicle, limits)
    again = memo(dataclasses.replace(traj, meta={}), sc.vehicle, limits)  # same numbers
    assert first == again == sample_dynamics(traj, sc.vehicle, limits) and len(calls) == 1
    moved = dataclasses.replace(traj, coeffs=traj.coeffs * (1.0 + 1e-9))
    assert memo(moved, sc.vehicle, limits) == sample_dynamics(moved, sc.vehicle, limits)
    assert len(calls) == 2
