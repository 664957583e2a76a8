"""The discretised NLP in stage order, solved by the structure-exploiting solvers fatrop and
sqpmethod with HPIPM (issue 20)."""

from __future__ import annotations

import numpy as np
import pytest

from avp_opt.errors import SolverNotFound
from avp_opt.formulations.nlp import (
    FEAS_TOL,
    build_coefficient_nlp,
    build_discrete_nlp,
    solve_nlp,
)
from avp_opt.formulations.nlp.discrete import INPUTS, STATES
from avp_opt.planner import plan
from avp_opt.scenario import scenario_from_flags
from avp_opt.solvers import SolveStatus

STEP = 0.05


@pytest.fixture(scope="module")
def case():
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    traj = plan(sc).trajectory
    return sc, traj, build_discrete_nlp(sc, traj.duration, STEP)


def test_the_discrete_nlp_is_written_in_stages(case):
    """x is s_0, u_0, ..., s_K, and each row touches one stage's variables, or (the dynamics,
    first in their stage) a node and the next: the structure fatrop detects, checked on the
    Jacobian's sparsity."""
    import casadi as ca

    sc, traj, nlp = case
    K = nlp.stages
    assert K is not None and nlp.n == STATES * (K + 1) + INPUTS * K
    lay = nlp.stage_layout
    assert (lay.states, lay.inputs, len(lay.rows)) == (STATES, INPUTS, K + 1)
    stride = STATES + INPUTS
    stage_of = np.minimum(np.arange(nlp.n) // stride, K)
    J = ca.jacobian(nlp.g, nlp.x).sparsity()
    colind, row = J.get_ccs()
    cols_of_row: list[list[int]] = [[] for _ in range(nlp.m)]
    for c in range(nlp.n):
        for e in range(colind[c], colind[c + 1]):
            cols_of_row[row[e]].append(c)
    expected_order = []
    for k in range(K + 1):
        expected_order += ["dynamics"] * (STATES if k < K else 0) + ["node"] * lay.rows[k]
    got_order = ["dynamics" if s.group == "dynamics" else "node" for s in nlp.rows]
    assert got_order == expected_order
    for i, spec in enumerate(nlp.rows):
        stages = set(stage_of[cols_of_row[i]].tolist())
        if spec.group == "dynamics":
            assert stages == {spec.sample, spec.sample + 1}
        else:
            assert len(stages) == 1
    # the stage order maps back: the setpoints of a trajectory are its flat state at the nodes
    back = nlp.to_trajectory(nlp.x_from_trajectory(traj))
    nodes = np.concatenate(([0.0], np.cumsum(back.durations)[:-1]))
    for order in range(4):
        got, want = back.evaluate(back.t0 + nodes, order), traj.evaluate(traj.t0 + nodes, order)
        assert np.allclose(got, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("solver", ["fatrop", "sqp-hpipm"])
def test_structured_solvers_reach_a_kkt_point(case, solver):
    sc, traj, nlp = case
    res = solve_nlp(nlp, solver, x0=nlp.x_from_trajectory(traj), max_iter=200)
    assert res.status is SolveStatus.SOLVED, res.native_status
    assert res.max_violation <= FEAS_TOL
    assert res.kkt.stationarity <= 1e-6 and res.kkt.complementarity <= 1e-6
    assert res.trajectory is not None and res.trajectory.duration == pytest.approx(traj.duration)


def test_structured_solvers_refuse_a_program_without_stages(case):
    sc, traj, _ = case
    free = build_discrete_nlp(sc, traj.duration, STEP, free_time=True)
    coef = build_coefficient_nlp(sc, traj.durations.tolist(), fov=False)
    for problem, what in ((free, "free final time"), (coef, "coefficients NLP")):
        for solver in ("fatrop", "sqp-hpipm"):
            with pytest.raises(SolverNotFound, match="stage order"):
                solve_nlp(problem, solver)
        assert what


class _NoStatus:
    """A CasADi solver stand-in that answers ``x`` with multipliers but, like CasADi 3.8's
    sqpmethod after its QP solver failed, has no statistics."""

    def __init__(self, answer) -> None:
        self.answer = answer

    def __call__(self, **_kw):
        return self.answer

    def stats(self):
        raise RuntimeError("Error in Function::stats\nbasic_string: construction from null")


def test_an_answer_without_status_is_judged_by_its_kkt_residuals(case):
    """No status from CasADi: the recomputed KKT residuals decide (solved at a KKT point,
    an error elsewhere), whatever the solver would have said."""
    from avp_opt.formulations.nlp import make_nlp_solver

    sc, traj, nlp = case
    solver = make_nlp_solver(nlp, "fatrop")
    good = solver(nlp.x_from_trajectory(traj))
    assert good.status is SolveStatus.SOLVED
    out = {"x": good.x, "lam_g": good.lam_g, "lam_x": good.lam_x, "f": good.objective}
    solver._cold = _NoStatus(out)
    judged = solver(good.x)
    assert judged.status is SolveStatus.SOLVED and judged.native_status.startswith("no status")
    shifted = dict(out, x=good.x + 1e-3)
    solver._cold = _NoStatus(shifted)
    assert solver(good.x).status is SolveStatus.ERROR
