"""The nonlinear formulations (avp_opt.formulations.nlp) against the QP and independent maths."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from avp_opt.errors import ScenarioError, SolverNotFound
from avp_opt.formulations import eliminate_equalities
from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.nlp import (
    FEAS_TOL,
    build_coefficient_nlp,
    build_discrete_nlp,
    constraint_violation,
    linearised_qp,
    make_nlp_solver,
    solve_nlp,
    zoh_matrices,
)
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.models import evaluate_many, fov_margin_function, thrust_function
from avp_opt.planner import initial_duration
from avp_opt.scenario import G, Scenario, scenario_from_flags
from avp_opt.solvers import SolveStatus, solve_qp
from avp_opt.thrust_bounds import check_thrust
from avp_opt.trajectory import Trajectory


def _margin(sc: Scenario, traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """The smooth FoV margin h on ``traj`` at absolute times ``t``, evaluated directly."""
    pos = traj.evaluate(t, 0)
    acc = traj.evaluate(t, 2)[:, :3]
    cam = sc.camera
    (h,) = evaluate_many(
        fov_margin_function(),
        pos[:, :3],
        pos[:, 3],
        acc,
        np.asarray(sc.target.position, float),
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )
    return np.atleast_1d(h)


class Case:
    """The 3.5 m wall case: FoV-free QP, its first FoV linearisation, and the FoV QP."""

    def __init__(self, distance: float = 3.5) -> None:
        self.sc = scenario_from_flags(distance=distance, incline_deg=90.0)
        self.T = initial_duration(self.sc)
        self.D = np.full(self.sc.planner.segments, self.T / self.sc.planner.segments)
        self.base = build_perching_qp(self.sc, self.D)
        self.base_sol = solve_qp(self.base.data, "proxsuite")
        self.free_traj = self.base.trajectory(self.base_sol.x)
        self.times = fov_times(self.T, self.sc.planner.fov_points)
        self.lin = linearize_fov(self.sc, self.free_traj, self.times)
        self.qp = build_perching_qp(self.sc, self.D, self.lin)
        self.sol = solve_qp(self.qp.data, "proxsuite")
        assert self.sol.status is SolveStatus.SOLVED
        self.traj = self.qp.trajectory(self.sol.x)


@pytest.fixture(scope="module")
def case() -> Case:
    return Case()


@pytest.fixture(scope="module")
def short_case() -> Case:
    return Case(1.5)


# -- coefficient NLP -------------------------------------------------------------------------


def test_coefficient_nlp_round_trips_the_qp_solution(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    back = nlp.to_trajectory(nlp.x_from_trajectory(case.traj))
    np.testing.assert_allclose(back.durations, case.traj.durations)
    t = case.traj.sample(301)
    for order in range(5):
        np.testing.assert_allclose(
            back.evaluate(t, order), case.traj.evaluate(t, order), rtol=1e-8, atol=1e-7
        )


def test_coefficient_nlp_constraints_equal_the_qp_rows_at_the_qp_solution(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    g = nlp.constraints(nlp.x_from_trajectory(case.traj))
    rows = nlp.groups()
    data = case.qp.data
    az = data.A @ case.sol.x
    qp_index = {lab: i for i, lab in enumerate(data.labels)}
    window = [i for i, lab in enumerate(nlp.labels) if lab.startswith("attitude_window:")]
    assert len(window) == 45
    for i in window:
        assert g[i] == pytest.approx(az[qp_index[nlp.labels[i]]], abs=1e-8)
    # FoV rows: the exact margin, computed directly on the trajectory.
    fov_rows = [i for i, lab in enumerate(nlp.labels) if lab.startswith("fov[")]
    np.testing.assert_allclose(g[fov_rows], _margin(case.sc, case.traj, case.times), atol=1e-9)
    # Thrust rows: |a + g e3|^2 from the thrust model at the sample times.
    thrust = rows["thrust"]
    k = nlp.scenario.planner.segments
    assert thrust.size == 2 * 40 - (k - 1)
    tau = np.linspace(0.0, 1.0, 40)
    t = np.concatenate([tau * case.D[0], case.D[0] + tau[1:] * case.D[1]])
    (tau_n,) = evaluate_many(thrust_function(), case.traj.evaluate(t, 2)[:, :3], 1.0)
    np.testing.assert_allclose(g[thrust], tau_n**2, rtol=1e-10)


def test_coefficient_nlp_fov_jacobian_is_the_qp_row_at_the_linearisation_point(case: Case) -> None:
    """At the point the QP linearises around, the NLP's exact-cone gradient is the QP's row."""
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    x0 = nlp.x_from_trajectory(case.free_traj)
    J = np.asarray(nlp.function("jac_g")(x0))
    red = eliminate_equalities(case.base.data)
    data = case.qp.data
    rows = [i for i, lab in enumerate(nlp.labels) if lab.startswith("fov[")]
    for j, i in enumerate(rows):
        qp_row = data.A[data.labels.index(f"fov[{j}]:cone")].toarray().ravel()
        np.testing.assert_allclose(J[i], qp_row @ red.T, rtol=1e-7, atol=1e-9)
    # ... and its value there is h0 of the linearisation.
    g = nlp.constraints(x0)
    np.testing.assert_allclose(g[rows], case.lin.h0, atol=1e-10)


def test_linearised_qp_matches_finite_differences(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    rng = np.random.default_rng(3)
    x = nlp.x_from_trajectory(case.traj) + 1e-2 * rng.standard_normal(nlp.n)
    qp = linearised_qp(nlp, x, np.zeros(nlp.m))
    f = nlp.function("f")
    eps = 1e-3  # f is quadratic in x: central differences are exact up to round-off
    fd = np.array(
        [(float(f(x + eps * e)) - float(f(x - eps * e))) / (2 * eps) for e in np.eye(nlp.n)]
    )
    np.testing.assert_allclose(qp.q, fd, rtol=1e-5, atol=1e-7)
    d = rng.standard_normal(nlp.n)
    eps = 1e-5
    jd = (nlp.constraints(x + eps * d) - nlp.constraints(x - eps * d)) / (2 * eps)
    np.testing.assert_allclose(qp.A[: nlp.m] @ d, jd, rtol=1e-5, atol=1e-6)
    # The variable-bound rows are the identity with the bounds shifted to dx.
    assert qp.m == nlp.m + nlp.n


def test_sqp_from_the_qp_solution_converges_to_a_kkt_point(case: Case) -> None:
    """No iteration count is asserted (it moves with the round-off of the QP data and of the
    solvers, which is CPU- and BLAS-dependent); what any correct answer satisfies is."""
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    res = solve_nlp(nlp, "sqp-osqp", nlp.x_from_trajectory(case.traj))
    assert res.status is SolveStatus.SOLVED, res.native_status
    assert res.kkt.max() < 1e-6
    assert res.max_violation <= FEAS_TOL
    # Without the trust region the exact program does at least as well as the QP.
    assert res.snap_cost <= case.sol.objective * (1 + 1e-9)
    fov = [i for i, lab in enumerate(nlp.labels) if lab.startswith("fov[")]
    assert np.all(_margin(case.sc, res.trajectory, case.times) >= case.lin.targets - 1e-7)
    assert len(fov) == case.times.size
    assert all(c.satisfied for c in check_thrust(res.trajectory, case.sc.vehicle))


def test_ipopt_agrees_with_sqp_on_the_coefficient_nlp(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    x0 = nlp.x_from_trajectory(case.traj)
    a = solve_nlp(nlp, "ipopt", x0)
    b = solve_nlp(nlp, "sqp-osqp", x0)
    assert a.status is SolveStatus.SOLVED and b.status is SolveStatus.SOLVED
    assert a.snap_cost == pytest.approx(b.snap_cost, rel=1e-6)
    t = a.trajectory.sample(201)
    np.testing.assert_allclose(a.trajectory.evaluate(t), b.trajectory.evaluate(t), atol=1e-4)


def test_free_time_is_not_worse_than_fixed_time(case: Case) -> None:
    w_T = 100.0
    fixed = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    free = build_coefficient_nlp(case.sc, case.D, case.lin.targets, free_time=True, time_weight=w_T)
    a = solve_nlp(fixed, "ipopt", fixed.x_from_trajectory(case.traj))
    b = solve_nlp(free, "ipopt", free.x_from_trajectory(case.traj))
    assert a.status is SolveStatus.SOLVED and b.status is SolveStatus.SOLVED
    # The fixed-time optimum is a feasible point of the free-time program (scale 1).
    assert b.objective <= a.snap_cost + w_T * case.T + 1e-6 * a.snap_cost
    assert b.duration_s != pytest.approx(case.T, rel=1e-3)
    assert b.trajectory is not None
    assert b.trajectory.duration == pytest.approx(b.duration_s)
    # Round trip at a scale other than 1.
    back = free.to_trajectory(free.x_from_trajectory(b.trajectory))
    t = b.trajectory.sample(101)
    np.testing.assert_allclose(back.evaluate(t, 2), b.trajectory.evaluate(t, 2), atol=1e-7)
    # The touchdown rows hold at the new duration.
    tf = b.trajectory.t_final
    np.testing.assert_allclose(
        b.trajectory.evaluate(tf, 0)[:3], case.sc.touchdown_position, atol=1e-7
    )
    np.testing.assert_allclose(
        b.trajectory.evaluate(tf, 2)[:3], case.sc.touchdown_acceleration, atol=1e-6
    )
    v = b.trajectory.evaluate(tf, 1)[:3]
    assert -v @ case.sc.pad.normal == pytest.approx(case.sc.perch.v_in, abs=1e-7)


def test_unreachable_fov_target_is_never_reported_solved(short_case: Case) -> None:
    targets = np.full(short_case.times.size, -np.inf)
    targets[3] = 50.0  # a 50 m margin inside the cone: impossible
    nlp = build_coefficient_nlp(short_case.sc, short_case.D, targets)
    res = solve_nlp(nlp, "ipopt", nlp.x_from_trajectory(short_case.traj), max_iter=60)
    assert not res.status.ok
    assert res.violation["fov[3]"] > 1.0


def test_iteration_limit_is_reported(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, case.lin.targets)
    res = solve_nlp(nlp, "ipopt", nlp.x_from_trajectory(case.free_traj), max_iter=1)
    assert res.status is SolveStatus.MAX_ITER


def test_bad_inputs_raise_typed_errors(case: Case) -> None:
    nlp = build_coefficient_nlp(case.sc, case.D, fov=False)
    with pytest.raises(SolverNotFound, match="unknown NLP solver"):
        make_nlp_solver(nlp, "snopt")
    with pytest.raises(ScenarioError, match="fov_targets"):
        build_coefficient_nlp(case.sc, case.D, [0.0, 0.0])
    with pytest.raises(ScenarioError, match="duration_bounds"):
        build_coefficient_nlp(case.sc, case.D, free_time=True, duration_bounds=(5.0, 6.0))
    with pytest.raises(ScenarioError, match="must exceed"):
        build_discrete_nlp(case.sc, 0.1, 0.01)
    with pytest.raises(ScenarioError, match="positive"):
        build_discrete_nlp(case.sc, case.T, -0.01)
    other = Trajectory(durations=case.D * 1.5, coeffs=case.traj.coeffs)
    with pytest.raises(ScenarioError, match="same duration"):
        nlp.x_from_trajectory(other)


# -- discrete NLP ----------------------------------------------------------------------------


def test_zoh_matrices_are_the_matrix_exponential() -> None:
    h = 0.037
    Phi, Gamma = (np.asarray(m, float) for m in zoh_matrices(h))
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 2] = A[2, 3] = A[3, 4] = 1.0  # state (p, v, a, j) and the held snap
    E = sla.expm(A * h)
    np.testing.assert_allclose(Phi, E[:4, :4], atol=1e-15)
    np.testing.assert_allclose(Gamma.ravel(), E[:4, 4], atol=1e-15)


def test_discrete_trajectory_is_exact_between_nodes(case: Case) -> None:
    """Setpoints propagated by the dynamics give a trajectory that passes through every node."""
    nlp = build_discrete_nlp(case.sc, case.T, 0.05, fov=False)
    x = nlp.x_from_trajectory(case.traj)
    K = int(nlp.info["nodes"]) - 1
    # stage order: s_0, u_0, s_1, u_1, ..., s_K (20 numbers per stage)
    s_at = np.arange(K + 1)[:, None] * 20 + np.arange(16)[None, :]
    u_at = np.arange(K)[:, None] * 20 + 16 + np.arange(4)[None, :]
    states = x[s_at].copy()
    inputs = x[u_at]
    traj_nodes = nlp.to_trajectory(x)
    steps = traj_nodes.durations
    for k in range(K):  # re-propagate exactly from node 0 with the held snap
        Phi, Gamma = (np.asarray(m, float) for m in zoh_matrices(float(steps[k])))
        for axis in range(4):
            s = states[k, axis * 4 : axis * 4 + 4]
            states[k + 1, axis * 4 : axis * 4 + 4] = Phi @ s + Gamma.ravel() * inputs[k, axis]
    x_prop = x.copy()
    x_prop[s_at] = states
    g = nlp.constraints(x_prop)
    dyn = nlp.groups()["dynamics"]
    assert np.max(np.abs(g[dyn])) < 1e-9
    traj = nlp.to_trajectory(x_prop)
    t = traj.breaks
    for order in range(4):
        got = traj.evaluate(t, order)
        for axis in range(4):
            np.testing.assert_allclose(got[:, axis], states[:, axis * 4 + order], atol=1e-9)


def test_discrete_nlp_constraints_at_the_qp_solution(case: Case) -> None:
    coarse = build_discrete_nlp(case.sc, case.T, 0.05, fov_every=2)
    fine = build_discrete_nlp(case.sc, case.T, 0.025, fov_every=2)
    defects = []
    for nlp in (coarse, fine):
        x = nlp.x_from_trajectory(case.traj)
        g = nlp.constraints(x)
        groups = nlp.groups()
        t = case.traj.t0 + np.concatenate([[0.0], np.cumsum(nlp.to_trajectory(x).durations)])
        acc = case.traj.evaluate(t, 2)[:, :3]
        np.testing.assert_allclose(g[groups["thrust"]], np.sum((acc + [0, 0, G]) ** 2, axis=1))
        fov = [i for i, spec in enumerate(nlp.rows) if spec.group == "fov"]
        nodes = [int(nlp.rows[i].sample) for i in fov]
        np.testing.assert_allclose(g[fov], _margin(case.sc, case.traj, t[nodes]), atol=1e-9)
        v_in = g[groups["impact_velocity"]]
        np.testing.assert_allclose(v_in, [case.sc.perch.v_in, case.sc.perch.v_slope], atol=1e-9)
        nodes_n = int(nlp.info["nodes"])  # stage order: 16 states then 4 inputs per stage
        at = (np.arange(nodes_n)[:, None] * 20 + np.arange(16)[None, :]).ravel()
        states = x[at]  # start, touchdown and window bounds hold on the QP's solution
        assert np.all(states >= nlp.lbx[at] - 1e-7) and np.all(states <= nlp.ubx[at] + 1e-7)
        assert constraint_violation(nlp, x)["impact_velocity"] < 1e-9
        defects.append(float(np.max(np.abs(g[groups["dynamics"]]))))
    # Sampling the spline with the mid-step snap leaves defects that vanish at second order or
    # faster as the step halves (third order where the spline is smooth; the segment break,
    # where the crackle jumps, is what limits it: measured ratio 7.2).
    assert defects[0] / defects[1] > 4.0


def test_sqp_qrqp_and_ipopt_agree_on_a_small_discrete_case(case: Case) -> None:
    c = case
    nlp = build_discrete_nlp(c.sc, c.T, 0.05, fov_points=c.times / c.T, fov_targets=c.lin.targets)
    x0 = nlp.x_from_trajectory(c.traj)
    a = solve_nlp(nlp, "sqp-qrqp", x0)
    b = solve_nlp(nlp, "ipopt", x0)
    assert a.status is SolveStatus.SOLVED, a.native_status
    assert b.status is SolveStatus.SOLVED, b.native_status
    assert a.snap_cost == pytest.approx(b.snap_cost, rel=1e-6)
    np.testing.assert_allclose(a.x, b.x, atol=1e-4 * (1 + np.abs(a.x).max()))
    assert a.kkt.max() < 1e-6
    assert a.trajectory is not None
    assert all(ch.satisfied for ch in check_thrust(a.trajectory, c.sc.vehicle))


def test_warm_start_repeats_the_answer(case: Case) -> None:
    """Warm from a converged answer, both solvers return that answer (to their tolerance). No
    iteration counts are compared (they move with CPU- and BLAS-dependent round-off), except
    where one is implied: SQP warm-started at a KKT point with its multipliers passes its
    1e-8 stopping test before any step when the residuals there are orders of magnitude below it
    (its own multipliers ignored, the stationarity residual would be the gradient of f)."""
    c = case
    nlp = build_discrete_nlp(c.sc, c.T, 0.05, fov_points=c.times / c.T, fov_targets=c.lin.targets)
    for name in ("sqp-qrqp", "ipopt"):
        solver = make_nlp_solver(nlp, name)
        cold = solver(nlp.x_from_trajectory(c.free_traj))
        assert cold.status is SolveStatus.SOLVED, (name, cold.native_status)
        warm = solver(warm=cold)
        assert warm.status is SolveStatus.SOLVED, (name, warm.native_status)
        assert warm.kkt.max() < 1e-6 and warm.max_violation <= FEAS_TOL
        assert warm.snap_cost == pytest.approx(cold.snap_cost, rel=1e-7)
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-4 * (1 + np.abs(cold.x).max()))
        if name == "sqp-qrqp" and cold.kkt.max() < 1e-11:
            assert warm.iterations == 0, warm.iterations


def test_discrete_free_time_keeps_the_window_length(short_case: Case) -> None:
    c = short_case
    nlp = build_discrete_nlp(
        c.sc, c.T, 0.05, fov_points=c.times / c.T, fov_targets=c.lin.targets, free_time=True
    )
    res = solve_nlp(nlp, "ipopt", nlp.x_from_trajectory(c.traj))
    assert res.status is SolveStatus.SOLVED
    assert res.trajectory is not None
    steps = res.trajectory.durations
    window = steps[-int(round(c.sc.perch.t_k / 0.05)) :]
    assert window.sum() == pytest.approx(c.sc.perch.t_k, rel=1e-12)
    assert res.trajectory.duration == pytest.approx(res.duration_s)
