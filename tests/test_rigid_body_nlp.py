"""The rigid-body NLP (formulations/nlp/rigid_body.py): every check is recomputed here
independently of the module (a rotation-matrix integrator, the flatness models, the pad axes)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from avp_opt.errors import ScenarioError
from avp_opt.formulations.nlp import FEAS_TOL, NLPResult, solve_nlp
from avp_opt.formulations.nlp.problem import NLPProblem
from avp_opt.formulations.nlp.rigid_body import (
    build_rigid_body_nlp,
    quaternion_from_rotation,
    rigid_body_grid,
)
from avp_opt.formulations.nlp.rigid_body_measures import compare_with_plan
from avp_opt.metrics import compute_metrics
from avp_opt.models import evaluate_many, fov_function, rotation_function
from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import G, Scenario, scenario_from_flags
from avp_opt.sim.flight_limits import flight_scenario
from avp_opt.solvers import SolveStatus

NODES = 31


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation of the unit quaternion (w, x, y, z), from scipy (scalar-last)."""
    q = np.asarray(q, float)
    return Rotation.from_quat(np.r_[q[1:], q[0]] / np.linalg.norm(q)).as_matrix()


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@functools.cache
def scenario(case: str) -> Scenario:
    """The paper's vehicle on the 3.5 m wall; the closed loop's limited vehicle (moment,
    yaw moment, body rate) on the 60-degree pad 3.5 m ahead."""
    if case == "wall":
        return scenario_from_flags(distance=3.5, incline_deg=90.0)
    return flight_scenario(scenario_from_flags(distance=3.5, incline_deg=60.0))


@functools.cache
def qp_plan(case: str) -> PlanResult:
    """The QP plan of the paper's vehicle (no moment limits): the NLPs' initial guess."""
    sc = scenario(case)
    return plan(sc.replace(vehicle=scenario_from_flags().vehicle))


@functools.cache
def solved(case: str) -> tuple[NLPProblem, NLPResult]:
    """The NLP of each case, from the QP plan."""
    traj = qp_plan(case).trajectory
    problem = build_rigid_body_nlp(scenario(case), traj.duration, nodes=NODES)
    return problem, solve_nlp(problem, "ipopt", x0=problem.x_from_trajectory(traj), max_iter=500)


CASES = ("wall", "pad60")


@pytest.mark.parametrize("case", CASES)
def test_solved_to_a_kkt_point(case: str) -> None:
    problem, res = solved(case)
    assert res.status is SolveStatus.SOLVED, res.native_status
    assert res.max_violation <= FEAS_TOL
    assert res.kkt.stationarity <= 1e-6 and res.kkt.primal <= FEAS_TOL and res.kkt.dual <= 1e-9
    assert res.kkt.complementarity <= 1e-5
    assert problem.kind == "rigid_body" and problem.stages == NODES - 1


def _flow(t: float, y: np.ndarray, f: float, M: np.ndarray, m: float, J: np.ndarray):
    v, R, w = y[3:6], y[6:15].reshape(3, 3), y[15:18]
    dv = f / m * R[:, 2] - np.array([0.0, 0.0, G])
    dR = R @ hat(w)
    dw = (M - np.cross(w, J * w)) / J
    return np.concatenate([v, dv, dR.ravel(), dw])


@pytest.mark.parametrize("case", CASES)
def test_nodes_follow_the_rigid_body(case: str) -> None:
    """A rotation-matrix integrator (DOP853, tight tolerances) from every node with the step's
    held input lands on the next node to RK4's error (two RK4 steps per step, measured at most
    6e-7 m, 4e-6 m/s, 4e-6 in R and 3e-5 rad/s; a sign or frame error is orders larger)."""
    problem, res = solved(case)
    grid = rigid_body_grid(problem)
    S, U = grid.split(res.x)
    veh = problem.scenario.vehicle
    J = np.asarray(veh.inertia, float)
    h = np.diff(grid.times)
    worst = np.zeros(4)
    for k in range(grid.steps):
        y0 = np.concatenate([S[0:6, k], quat_matrix(S[6:10, k]).ravel(), S[10:13, k]])
        sol = solve_ivp(_flow, (0.0, h[k]), y0, "DOP853", rtol=1e-11, atol=1e-12,
                        args=(U[0, k], U[1:, k], veh.mass, J))  # fmt: skip
        y1 = sol.y[:, -1]
        R1 = quat_matrix(S[6:10, k + 1])
        errs = [
            np.abs(y1[0:3] - S[0:3, k + 1]).max(),
            np.abs(y1[3:6] - S[3:6, k + 1]).max(),
            np.abs(y1[6:15].reshape(3, 3) - R1).max(),
            np.abs(y1[15:18] - S[10:13, k + 1]).max(),
        ]
        worst = np.maximum(worst, errs)
        assert S[13, k + 1] == pytest.approx(U[0, k], abs=1e-9)  # the held-thrust memory
    assert worst[0] < 1e-5 and worst[1] < 1e-4 and worst[2] < 1e-4 and worst[3] < 5e-4, worst
    assert np.abs(np.linalg.norm(S[6:10], axis=0) - 1.0).max() < 1e-5  # measured 2e-7


@pytest.mark.parametrize("case", CASES)
def test_start_and_touchdown_on_the_state(case: str) -> None:
    problem, res = solved(case)
    sc = problem.scenario
    S, U = rigid_body_grid(problem).split(res.x)
    pad = sc.pad
    np.testing.assert_allclose(S[0:3, 0], sc.start.position, atol=1e-12)
    np.testing.assert_allclose(S[3:6, 0], sc.start.velocity, atol=1e-12)
    np.testing.assert_allclose(quat_matrix(S[6:10, 0]), np.eye(3), atol=1e-12)  # hover, yaw 0
    np.testing.assert_allclose(S[10:13, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(S[0:3, -1], sc.touchdown_position, atol=1e-9)
    R = quat_matrix(S[6:10, -1])
    # b3 on the pad normal, b1 up the slope, b2 along the lateral axis: the QP's touchdown
    np.testing.assert_allclose(
        R, np.column_stack([pad.upslope, pad.lateral, pad.normal]), atol=1e-6
    )
    v = S[3:6, -1]
    assert -v @ pad.normal == pytest.approx(sc.perch.v_in, abs=1e-7)
    assert v @ pad.upslope == pytest.approx(sc.perch.v_slope, abs=1e-7)
    assert U[0, -1] == pytest.approx(sc.vehicle.mass * sc.perch.alpha, abs=1e-9)
    # the flown acceleration at touchdown is the QP's alpha n - g e3
    a_f = U[0, -1] / sc.vehicle.mass * R[:, 2] - np.array([0.0, 0.0, G])
    np.testing.assert_allclose(a_f, sc.touchdown_acceleration, atol=1e-5)


@pytest.mark.parametrize("case", CASES)
def test_input_limits_hold(case: str) -> None:
    problem, res = solved(case)
    veh = problem.scenario.vehicle
    S, U = rigid_body_grid(problem).split(res.x)
    tol = 1e-7
    assert U[0].min() >= veh.thrust_min - tol and U[0].max() <= veh.thrust_max + tol
    if case == "pad60":  # the limited vehicle
        assert veh.moment_max is not None and veh.yaw_moment_max is not None
        assert veh.body_rate_max is not None
        assert np.linalg.norm(U[1:], axis=0).max() <= veh.moment_max + tol
        assert np.abs(U[3]).max() <= veh.yaw_moment_max + tol
        assert np.linalg.norm(S[10:13], axis=0).max() <= veh.body_rate_max + tol


@pytest.mark.parametrize("case", CASES)
def test_cone_holds_at_the_constrained_nodes(case: str) -> None:
    """Eq. "fov nonlinear" by the flatness models: the node's flown acceleration and the yaw
    of its b1 rebuild its attitude (eq. "R_des"), and the exact cone test passes there."""
    problem, res = solved(case)
    sc = problem.scenario
    grid = rigid_body_grid(problem)
    S, U = grid.split(res.x)
    t_fov = problem.fov_times * grid.duration
    idx = np.array([int(np.argmin(np.abs(grid.times - t))) for t in t_fov])
    np.testing.assert_allclose(grid.times[idx], t_fov, atol=1e-9)
    assert idx.size >= 0.6 * grid.steps
    R = np.stack([quat_matrix(S[6:10, k]) for k in idx])
    acc = U[0, idx, None] / sc.vehicle.mass * R[:, :, 2] - np.array([0.0, 0.0, G])
    psi = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    (R_flat,) = evaluate_many(rotation_function(), acc, psi)
    np.testing.assert_allclose(R_flat, R, atol=1e-9)
    cam = sc.camera
    front, cone = evaluate_many(
        fov_function(), S[0:3, idx].T, psi, acc, np.asarray(sc.target.position, float),
        np.asarray(cam.offset, float), math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )  # fmt: skip
    assert front.min() > 0.0 and cone.min() >= -1e-7


def test_guess_defects_shrink_with_the_step() -> None:
    """The QP plan mapped through the flatness map satisfies every condition it meets as a
    flat path exactly, and the rigid-body dynamics with defects of order h^3 per step (the held
    input is the midpoint value): halving the step divides them by about 8 (at least 5)."""
    traj = qp_plan("wall").trajectory
    worst = []
    for nodes in (41, 81, 161):
        problem = build_rigid_body_nlp(scenario("wall"), traj.duration, nodes=nodes, fov=False)
        x0 = problem.x_from_trajectory(traj)
        g = problem.constraints(x0)
        groups = problem.groups()
        worst.append(np.abs(g[groups["dynamics"]]).max())
        td = groups["touchdown"]
        assert np.abs(g[td]).max() < 1e-9
        iv = groups["impact_velocity"]
        assert np.abs(g[iv] - problem.lbg[iv]).max() < 1e-9
        lb = problem.lbx == problem.ubx
        assert np.abs(x0[lb] - problem.lbx[lb])[:14].max() < 1e-12  # the start state
    assert worst[0] / worst[1] > 5.0 and worst[1] / worst[2] > 5.0, worst


def test_trajectory_and_comparison() -> None:
    problem, res = solved("wall")
    sc = problem.scenario
    traj = res.trajectory
    assert traj is not None
    grid = rigid_body_grid(problem)
    S, _ = grid.split(res.x)
    np.testing.assert_allclose(traj.evaluate(grid.times, 0)[:, :3], S[0:3].T, atol=1e-9)
    np.testing.assert_allclose(traj.evaluate(grid.times, 1)[:, :3], S[3:6].T, atol=1e-9)
    m = compute_metrics(traj, sc)
    assert m.touchdown_position_error_m < 1e-9 and m.touchdown_b3_error_deg < 1e-3
    assert m.v_in == pytest.approx(sc.perch.v_in, abs=1e-7)
    cmp = compare_with_plan(problem, res, qp_plan("wall").trajectory)
    # the effort is the cost, recomputed from the inputs and the held-thrust memory
    _, U = grid.split(res.x)
    h = np.diff(grid.times)
    prev = np.append(S[13, 0], U[0, :-1])
    effort = np.sum(h * np.sum(U[1:] ** 2, axis=0)) + grid.weight**2 * np.sum(
        (U[0] - prev) ** 2 / h
    )
    assert cmp.nlp.effort == pytest.approx(effort, rel=1e-9)
    assert cmp.nlp.effort == pytest.approx(res.objective, rel=1e-9)
    assert cmp.qp.visibility_time == pytest.approx(qp_plan("wall").metrics.visibility_time)
    assert 0.0 < cmp.nlp.visibility_time <= 1.0 and cmp.status == "solved"


def test_quaternion_round_trip() -> None:
    R = Rotation.random(50, random_state=3).as_matrix()
    q = quaternion_from_rotation(R)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.stack([quat_matrix(v) for v in q]), R, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(duration=0.0),
        dict(duration=-1.0),
        dict(duration=float("nan")),
        dict(duration=0.1),  # inside the 0.15 s window
        dict(duration=1.8, nodes=3),
        dict(duration=1.8, nodes=4.5),
        dict(duration=1.8, substeps=0),
    ],
)
def test_bad_input_is_a_scenario_error(kwargs: dict) -> None:
    with pytest.raises(ScenarioError):
        build_rigid_body_nlp(scenario("wall"), **kwargs)


def test_guess_of_another_duration_is_refused() -> None:
    problem = build_rigid_body_nlp(scenario("wall"), 2.0, nodes=11, fov=False)
    traj = qp_plan("wall").trajectory
    with pytest.raises(ScenarioError, match="duration"):
        problem.x_from_trajectory(traj)
    short = dataclasses.replace(scenario("wall").perch, t_k=0.5)
    with pytest.raises(ScenarioError, match="approach step"):
        build_rigid_body_nlp(scenario("wall").replace(perch=short), 0.6, nodes=5)


def test_quick_experiment_puts_the_nlp_beside_the_qp() -> None:
    """``avp-opt experiment rigid-body --quick``: the QP row and the flight-limited NLP row of
    the 3.5 m wall, the NLP solved within the limits it was given (checked on its own inputs
    and flown state), the QP's figures measured on its flat path."""
    from avp_opt.experiments import RunConfig, get_experiment

    out = get_experiment("rigid-body").run(RunConfig(quick=True))
    qp, nlp = out.rows
    assert qp["formulation"] == "flatness QP" and nlp["formulation"].endswith("flight limits")
    assert nlp["status"] == "solved" and nlp["within_flight_limits"] == "yes"
    limits = flight_scenario(scenario_from_flags(distance=3.5, incline_deg=90)).vehicle
    assert nlp["moment_max"] <= limits.moment_max * (1 + 1e-6)
    assert nlp["body_rate_max"] <= limits.body_rate_max * (1 + 1e-6)
    assert 0.0 < nlp["visibility_time"] <= 1.0 and 0.0 < qp["visibility_time"] <= 1.0
    assert out.figure is not None and "3.5 m" in out.summary
