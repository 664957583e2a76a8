"""The elastic coefficient NLP (``ElasticFov``) at fixed and free final time: its slacks and its
objective agree with the exact-penalty cost computed independently from the trajectory."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from avp_opt.formulations.fov import flat_state, margin_and_gradient
from avp_opt.formulations.nlp.coefficients import ElasticFov, build_coefficient_nlp
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.formulations.scp import penalty_points
from avp_opt.planner import initial_duration
from avp_opt.scenario import PlannerSettings, scenario_from_flags
from avp_opt.solvers import solve_qp

TIME_WEIGHT = 100.0


@pytest.fixture(scope="module")
def case():
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0, planner=PlannerSettings(fov=False))
    T = initial_duration(sc)
    D = [T / sc.planner.segments] * sc.planner.segments
    pqp = build_perching_qp(sc, D)
    sol = solve_qp(pqp.data, "piqp")
    return sc, np.asarray(D), pqp.trajectory(np.asarray(sol.x[: pqp.data.n]))


@pytest.mark.parametrize("free_time", [False, True])
def test_slacks_and_objective_are_the_exact_penalty(case, free_time: bool) -> None:
    sc, D, traj = case
    el = ElasticFov()
    pb = build_coefficient_nlp(sc, D, elastic=el, free_time=free_time, time_weight=TIME_WEIGHT)
    x = pb.x_from_trajectory(traj)
    # independent: the view deficit from the numpy margin at the dense points
    times, dt = penalty_points(float(D.sum()), el.spacing)
    h, _ = margin_and_gradient(sc, flat_state(traj, traj.t0 + times), el.view)
    deficit = np.maximum(0.0, -h)
    assert deficit.max() > 0.01  # the FoV-free plan leaves the view: the test can fail
    n_slack = times.size
    slack = x[-n_slack - 1 : -1] if free_time else x[-n_slack:]
    np.testing.assert_allclose(slack, deficit, atol=1e-9)
    if free_time:
        assert x[-1] == pytest.approx(1.0)
    f = float(ca.Function("f", [pb.x], [pb.f])(x))
    expected = pb.snap_cost_of(x) / pb.cost_scale + el.weight * dt * deficit.sum()
    if free_time:
        expected += TIME_WEIGHT * float(D.sum()) / pb.cost_scale
    assert f == pytest.approx(expected, rel=1e-9)
    # the guess is feasible for the elastic rows: h - c + s >= 0
    g = np.asarray(ca.Function("g", [pb.x], [pb.g])(x), float).ravel()
    rows = [i for i, lab in enumerate(pb.labels) if lab.startswith("fov_elastic")]
    assert len(rows) == n_slack
    assert np.all(g[rows] >= pb.lbg[rows] - 1e-9)
    if free_time:
        # at lam = 1.5 each point stands for 1.5 dt of flight: the penalty is the integral
        x2 = x.copy()
        x2[-1] = 1.5
        f2 = float(ca.Function("f", [pb.x], [pb.f])(x2))
        penalty = f2 - (pb.snap_cost_of(x2) + TIME_WEIGHT * 1.5 * float(D.sum())) / pb.cost_scale
        assert penalty == pytest.approx(el.weight * 1.5 * dt * slack.sum(), rel=1e-9)
