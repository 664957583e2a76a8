"""The elastic and phase-one LPs solved by HiGHS through scipy, checked against independent
computations: the primal elastic LP modelled in CVXPY and solved by Clarabel (here, not in the
library), finite differences of the LP value, and :func:`check_farkas` on every certificate."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import scipy.sparse as sp
from test_elastic import CASES

import avp_opt.formulations.kkt as kkt
import avp_opt.formulations.lp as lp_module
from avp_opt.errors import SolverError
from avp_opt.formulations.elastic import conflicting_groups
from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.kkt import check_farkas, infeasibility_certificate
from avp_opt.formulations.lp import LinearProgram, solve_lp
from avp_opt.formulations.problem import QPData
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, scenario_from_flags


@functools.cache
def fov_conflict(distance: float) -> QPData:
    """The FoV QP of plan_with_fov facing away from the pad (yaw 180 deg, the paper's strict
    rows, all eight points): infeasible, as in test_fov_planning."""
    s = scenario_from_flags(distance=distance, incline_deg=90.0)
    s = s.replace(
        start=dataclasses.replace(s.start, yaw_deg=180.0),
        planner=PlannerSettings(fov_policy="strict", fallback=()),
    )
    base = plan(s.replace(planner=PlannerSettings(fov=False, fallback=())), "proxsuite")
    times = fov_times(base.trajectory.duration, 8)
    lin = linearize_fov(s, base.trajectory, times, policy="strict")
    return build_perching_qp(s, base.qp.durations, lin).data


def fov_hard(qp: QPData) -> list[str]:
    """What plan_with_fov makes hard: every group but the FoV rows and their trust regions."""
    return [g for g in qp.groups() if not g.startswith(("fov[", "trust_region["))]


QPS = {
    **{name: (case[0], ("continuity",)) for name, case in CASES.items()},
    "fov_wall_3.5m": (lambda: fov_conflict(3.5), None),
    "fov_wall_7.5m": (lambda: fov_conflict(7.5), None),
}


def case_qp(case: str) -> tuple[QPData, list[str]]:
    """The QP of ``QPS[case]`` and its hard groups."""
    make, hard = QPS[case]
    qp = make()
    return qp, list(hard) if hard is not None else fov_hard(qp)


def primal_elastic(qp: QPData, hard: list[str], solver: str) -> tuple[float, np.ndarray]:
    """The primal elastic LP ``min sum_soft (s+ + s-)`` over ``l - s- <= A z <= u + s+`` with
    the hard rows enforced, modelled directly in CVXPY (not the library's dual model) on rows
    and columns scaled to unit norm (Clarabel fails on the raw ones), solved by ``solver``.
    Returns the objective in the rows' units and the optimal z."""
    import cvxpy as cp

    A = qp.A.toarray()
    norms = np.linalg.norm(A, axis=1)
    norms[norms == 0.0] = 1.0
    As = A / norms[:, None]
    cols = np.linalg.norm(As, axis=0)
    cols[cols == 0.0] = 1.0
    As = As / cols[None, :]
    lo, hi = qp.l / norms, qp.u / norms
    groups = qp.groups()
    is_hard = np.zeros(qp.m, dtype=bool)
    for g in hard:
        is_hard[groups[g]] = True
    z = cp.Variable(qp.n)
    cons = []
    cost = 0
    for side, bound in ((1.0, hi), (-1.0, lo)):
        finite = np.isfinite(bound)
        h = np.flatnonzero(is_hard & finite)
        s = np.flatnonzero(~is_hard & finite)
        if h.size:
            cons.append(side * (As[h] @ z) <= side * bound[h])
        if s.size:
            slack = cp.Variable(s.size, nonneg=True)
            cons.append(side * (As[s] @ z) - slack <= side * bound[s])
            cost = cost + norms[s] @ slack  # slack of a scaled row times |row|: the row's units
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=solver)
    assert problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), problem.status
    return float(problem.value), np.asarray(z.value) / cols


def violations(qp: QPData, z: np.ndarray) -> np.ndarray:
    """How far each row of ``l <= A z <= u`` is from holding at ``z``, in the row's units."""
    Az = qp.A @ z
    return np.maximum(Az - qp.u, 0.0) + np.maximum(qp.l - Az, 0.0)


@pytest.mark.parametrize("case", sorted(QPS))
def test_elastic_objective_matches_independent_primal(case: str) -> None:
    """Against CVXPY's HiGHS on the primal model to 1e-6. Clarabel, the interior-point
    reference, is no match on these rows (equilibrated snap rows of the Bernstein-basis program):
    it stops 2-3e-5 above the optimum on the FoV QPs, 0.5-2 % above it on two of the hand-made
    conflicts and fails on the third, with hard rows violated more than at HiGHS's point, so it
    only bounds the optimum from above where it answers."""
    import cvxpy as cp

    qp, hard = case_qp(case)
    r = conflicting_groups(qp, hard=hard, minimal=False)
    assert r.solver == "HIGHS" and r.lp_solves == 1 and not r.feasible
    value, _ = primal_elastic(qp, hard, "HIGHS")
    assert r.objective == pytest.approx(value, rel=1e-6)
    try:
        clarabel, zc = primal_elastic(qp, hard, "CLARABEL")
    except cp.error.SolverError:
        zc = None
    else:
        assert r.objective <= clarabel * (1.0 + 1e-6)
    # r.z holds the hard rows and its violations of the soft ones are the reported slacks.
    groups = qp.groups()
    viol = violations(qp, r.z)
    hard_rows = np.concatenate([groups[g] for g in hard])
    scale = 1.0 + np.abs(np.where(np.isfinite(qp.l), qp.l, np.where(np.isfinite(qp.u), qp.u, 0.0)))
    # (HiGHS holds its 1e-7 feasibility tolerance on the equilibrated rows; mapped back, a snap
    # row with entries near 1e6 keeps up to 2e-7: the analysis' own row tolerance is 1e-6)
    assert np.all(viol[hard_rows] <= 1e-6 * scale[hard_rows])
    # a violation within the analysis' row tolerance (1e-6 (1 + |bound|)) is not a slack
    bound = np.maximum(*(np.where(np.isfinite(b), np.abs(b), 0.0) for b in (qp.l, qp.u)))
    viol[viol <= 1e-6 * (1.0 + bound)] = 0.0
    assert float(np.delete(viol, hard_rows).sum()) == pytest.approx(r.total, rel=1e-9)
    assert r.total == pytest.approx(r.objective, rel=1e-12)  # unit weights
    for g, v in r.slack_by_group.items():
        assert v == pytest.approx(float(viol[groups[g]].sum()), rel=1e-9)
    # at Clarabel's point the hard rows hold less well: it is no better a point
    if zc is not None:
        assert viol[hard_rows].max() <= max(violations(qp, zc)[hard_rows].max(), 1e-9)


@pytest.mark.parametrize("case", sorted(QPS))
def test_conflict_and_certificates_check(case: str) -> None:
    """The irreducible conflict as plan_with_fov asks for it, and the phase-one certificate of
    the whole QP and of the conflict with the hard rows: each passes check_farkas."""
    qp, hard = case_qp(case)
    r = conflicting_groups(qp, hard=hard, minimal=True)
    assert r.irreducible and r.conflict and r.solver == "HIGHS"
    y = infeasibility_certificate(qp)
    assert y is not None
    c = check_farkas(qp, y)
    assert c.valid, c.message
    keep = set(hard) | set(r.conflict)
    sub = qp.select(np.flatnonzero([r.key in keep for r in qp.rows]))
    ys = infeasibility_certificate(sub)
    assert ys is not None and check_farkas(sub, ys).valid
    assert set(r.conflict) <= set(check_farkas(sub, ys).groups)


def random_lp(seed: int) -> LinearProgram:
    """A feasible, bounded LP with equality and inequality rows and mixed bounds."""
    rng = np.random.default_rng(seed)
    n, me, mi = 8, 3, 6
    x0 = rng.uniform(0.1, 0.9, n)
    A_eq, A_ub = rng.normal(size=(me, n)), rng.normal(size=(mi, n))
    lb = np.where(rng.random(n) < 0.3, -np.inf, 0.0)
    return LinearProgram(
        c=rng.normal(size=n),
        A_eq=sp.csr_matrix(A_eq),
        b_eq=A_eq @ x0,
        A_ub=A_ub,
        b_ub=A_ub @ x0 + rng.uniform(0.0, 0.5, mi),
        lb=lb,
        ub=np.full(n, 2.0),
    )


@pytest.mark.parametrize("seed", range(4))
def test_solve_lp_marginals_against_clarabel_and_finite_differences(seed: int) -> None:
    lp = random_lp(seed)
    assert solve_lp(lp) == "optimal" and lp.solver == "HIGHS"
    ref = random_lp(seed)
    assert solve_lp(ref, "CLARABEL") == "optimal"
    assert lp.value == pytest.approx(ref.value, rel=1e-6, abs=1e-7)
    assert lp.eq_marginals is not None and ref.eq_marginals is not None
    assert lp.ub_marginals is not None and ref.ub_marginals is not None
    assert np.allclose(lp.eq_marginals, ref.eq_marginals, atol=1e-5)
    assert np.allclose(lp.ub_marginals, ref.ub_marginals, atol=1e-5)
    assert np.all(lp.ub_marginals <= 1e-12)
    # d value / d b by central differences (the active set does not change for a small step)
    h = 1e-6
    for name, marg in (("b_eq", lp.eq_marginals), ("b_ub", lp.ub_marginals)):
        for i in range(marg.size):
            vals = []
            for step in (h, -h):
                p = random_lp(seed)
                b = np.array(getattr(p, name), dtype=float)
                b[i] += step
                setattr(p, name, b)
                assert solve_lp(p) == "optimal"
                vals.append(p.value)
            assert (vals[0] - vals[1]) / (2 * h) == pytest.approx(marg[i], abs=1e-4)


def test_solve_lp_statuses() -> None:
    infeasible = LinearProgram(c=np.ones(1), A_ub=np.array([[1.0]]), b_ub=np.array([-1.0]))
    assert solve_lp(infeasible) == "infeasible" and infeasible.x is None
    unbounded = LinearProgram(c=-np.ones(1))
    assert solve_lp(unbounded) == "unbounded"
    assert solve_lp(unbounded, "CLARABEL") == "unbounded"


def test_fallbacks_give_the_same_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    """Dual simplex failing (with and without presolve): HiGHS's interior point answers; all of
    HiGHS failing: Clarabel; nothing answering: SolverError. Same objective, same conflict."""
    qp = fov_conflict(3.5)
    hard = fov_hard(qp)
    ref = conflicting_groups(qp, hard=hard)
    real = lp_module._solve_highs

    def no_simplex(lp: LinearProgram, method: str = "highs-ds", **options: object) -> None:
        if method == "highs-ds":
            lp.status = lp_module.LP_SOLVER_ERROR
            return
        real(lp, method, **options)

    monkeypatch.setattr(lp_module, "_solve_highs", no_simplex)
    r = conflicting_groups(qp, hard=hard)
    # (on one LP of the filters the interior point fails too and Clarabel answers)
    assert r.solver.split("+")[0] == "HIGHS-IPM" and "HIGHS" not in r.solver.split("+")
    assert r.lp_solves > ref.lp_solves
    assert r.objective == pytest.approx(ref.objective, rel=1e-6)
    assert set(r.conflict) == set(ref.conflict)
    y = infeasibility_certificate(qp)
    assert y is not None and check_farkas(qp, y).valid

    def no_highs(lp: LinearProgram, *args: object, **options: object) -> None:
        lp.status = lp_module.LP_SOLVER_ERROR

    monkeypatch.setattr(lp_module, "_solve_highs", no_highs)
    r = conflicting_groups(qp, hard=hard, minimal=False)
    assert r.solver == "CLARABEL"  # 3e-5 above the optimum here, see the test above
    assert ref.objective <= r.objective * (1.0 + 1e-6)
    assert r.objective == pytest.approx(ref.objective, rel=1e-4)

    def nothing(lp: LinearProgram, *args: object, **options: object) -> None:
        lp.status = lp_module.LP_SOLVER_ERROR

    monkeypatch.setattr(lp_module, "_solve_cvxpy", nothing)
    with pytest.raises(SolverError, match="elastic LP did not solve"):
        conflicting_groups(qp, hard=hard)
    with pytest.raises(SolverError, match="phase-one LP"):
        infeasibility_certificate(qp)


def recorded_lps(qp: QPData, hard: list[str]) -> list[tuple[LinearProgram, dict[str, object]]]:
    """Every LP that conflicting_groups(minimal=True) and infeasibility_certificate solve on
    ``qp``, with the options each was solved with (copies, unsolved)."""
    import avp_opt.formulations.elastic as elastic

    out: list[tuple[LinearProgram, dict[str, object]]] = []
    real = elastic.solve_lp

    def record(lp: LinearProgram, solver: str | None = None, **options: object) -> str:
        if solver in (None, "HIGHS"):
            out.append((dataclasses.replace(lp), dict(options)))
        return real(lp, solver, **options)

    elastic.solve_lp = record
    try:
        conflicting_groups(qp, hard=hard, minimal=True)
    finally:
        elastic.solve_lp = real
    kkt_real = kkt.solve_lp

    def record_kkt(lp: LinearProgram, solver: str | None = None, **options: object) -> str:
        if solver in (None, "HIGHS"):
            out.append((dataclasses.replace(lp), dict(options)))
        return kkt_real(lp, solver, **options)

    kkt.solve_lp = record_kkt  # infeasibility_certificate calls it through the module
    try:
        infeasibility_certificate(qp)
    finally:
        kkt.solve_lp = kkt_real
    return out


def both_paths(lp: LinearProgram, **options: object) -> tuple[LinearProgram, LinearProgram]:
    """``lp`` solved through highspy (asserting that it answered, not its linprog fallback) and
    through scipy's linprog, as two copies."""
    direct, ref = dataclasses.replace(lp), dataclasses.replace(lp)
    method = str(options.pop("method", "highs-ds"))
    presolve = bool(options.pop("presolve", False))
    assert lp_module._solve_highspy(direct, method, presolve, dict(options)), (
        "highspy did not answer"
    )
    lp_module._solve_linprog(ref, method, presolve, **options)
    return direct, ref


def assert_same_answer(direct: LinearProgram, ref: LinearProgram, tol: float) -> None:
    assert direct.status == ref.status and direct.solver == ref.solver
    if ref.status != "optimal":
        assert direct.x is None
        return
    assert direct.x is not None and ref.x is not None
    scale = 1.0 + float(np.max(np.abs(ref.x)))
    assert np.max(np.abs(direct.x - ref.x)) <= tol * scale
    assert direct.value == pytest.approx(ref.value, rel=tol, abs=tol)
    for name in ("eq_marginals", "ub_marginals"):
        a, b = getattr(direct, name), getattr(ref, name)
        assert (a is None) == (b is None), name
        if b is not None:
            assert a.shape == b.shape
            assert np.max(np.abs(a - b), initial=0.0) <= tol * (1.0 + np.max(np.abs(b), initial=0))


def reduced_costs_check(lp: LinearProgram) -> None:
    """The marginals' sign convention, independently of either solver: ``r = c - A_eq' mu -
    A_ub' lam`` (scipy's convention) is >= 0 on variables at a finite lower bound, <= 0 at a
    finite upper bound and 0 strictly between; ``lam <= 0`` and zero on slack rows; and the
    value is the Lagrangian's, ``b_eq' mu + b_ub' lam + bounds' r``."""
    assert lp.x is not None
    lb, ub = lp.bounds()

    def as_solved(M: object) -> sp.csr_matrix:
        """The rows as HiGHS solves them: it drops entries of size <= 1e-9 (its
        small_matrix_value; the perching LPs have a few, times multipliers up to 5e9)."""
        out = sp.csr_matrix(M, dtype=float, copy=True)
        out.data[np.abs(out.data) <= 1e-9] = 0.0
        out.eliminate_zeros()
        return out

    r = np.asarray(lp.c, dtype=float).copy()
    dual_value = 0.0
    if lp.A_eq is not None:
        assert lp.eq_marginals is not None
        r -= as_solved(lp.A_eq).T @ lp.eq_marginals
        dual_value += float(np.asarray(lp.b_eq) @ lp.eq_marginals)
    if lp.A_ub is not None:
        assert lp.ub_marginals is not None
        lam = lp.ub_marginals
        assert np.all(lam <= 1e-9)
        slack = np.asarray(lp.b_ub) - np.asarray(lp.A_ub @ lp.x).ravel()
        assert np.all(np.abs(lam) * slack <= 1e-7)
        r -= as_solved(lp.A_ub).T @ lam
        dual_value += float(np.asarray(lp.b_ub) @ lam)
    # relative to the terms that cancel in r (the perching LPs' multipliers reach 5e9)
    terms = np.abs(np.asarray(lp.c, dtype=float))
    if lp.A_eq is not None:
        terms += abs(as_solved(lp.A_eq)).T @ np.abs(lp.eq_marginals)
    if lp.A_ub is not None:
        terms += abs(as_solved(lp.A_ub)).T @ np.abs(lp.ub_marginals)
    tol = 1e-9 * (1.0 + terms)
    at_lb = np.isfinite(lb) & (np.abs(lp.x - lb) <= 1e-9 * (1.0 + np.abs(lb)))
    at_ub = np.isfinite(ub) & (np.abs(lp.x - ub) <= 1e-9 * (1.0 + np.abs(ub))) & ~at_lb
    inside = ~at_lb & ~at_ub
    assert np.all(r[at_lb] >= -tol[at_lb]) and np.all(r[at_ub] <= tol[at_ub])
    assert np.all(np.abs(r[inside]) <= tol[inside])
    dual_value += float(r[at_lb] @ lb[at_lb] + r[at_ub] @ ub[at_ub])
    assert dual_value == pytest.approx(lp.value, rel=1e-7, abs=1e-7 * (1.0 + float(terms.max())))


@pytest.mark.parametrize("case", sorted(QPS))
def test_highspy_and_linprog_agree_on_every_lp_of_the_filters(case: str) -> None:
    """Every LP of the deletion filter and of the phase-one certificate, solved by highspy
    (HiGHS 1.16) and by linprog (scipy's HiGHS 1.12) with the same options: the same status,
    primal, duals and objective (the same vertex: 1e-9 where the LP has a unique answer), and
    the duals satisfy the reduced-cost conditions computed here from the LP data."""
    qp, hard = case_qp(case)
    lps = recorded_lps(qp, hard)
    assert len(lps) >= 4
    for lp, options in lps:
        direct, ref = both_paths(lp, **options)
        assert_same_answer(direct, ref, 1e-9)
        if direct.status == "optimal":
            reduced_costs_check(direct)


@pytest.mark.parametrize("seed", range(4))
def test_highspy_and_linprog_agree_on_random_lps(seed: int) -> None:
    """Dense and sparse rows, equality and inequality rows, free and bounded columns, with
    each method: the same answer both ways (IPM answers after crossover may be other vertices
    of a degenerate face: there the objective and the reduced-cost conditions must agree)."""
    for sparse in (False, True):
        lp = random_lp(seed)
        if sparse:
            lp.A_ub = sp.csc_matrix(lp.A_ub)
        else:
            lp.A_eq = lp.A_eq.toarray()
        for method in ("highs-ds", "highs-ipm", "highs"):
            direct, ref = both_paths(lp, method=method, presolve=method != "highs-ds")
            assert direct.status == ref.status == "optimal"
            if method == "highs-ds":
                assert_same_answer(direct, ref, 1e-9)
            else:
                assert direct.value == pytest.approx(ref.value, rel=1e-7, abs=1e-8)
            reduced_costs_check(direct)
            reduced_costs_check(ref)


@pytest.mark.filterwarnings("ignore:Unrecognized options detected")  # linprog's, passed on
def test_highspy_statuses_match_linprog() -> None:
    """Infeasible, unbounded, no rows at all, and an iteration limit (a HiGHS option)."""
    cases = [
        LinearProgram(c=np.ones(1), A_ub=np.array([[1.0]]), b_ub=np.array([-1.0])),
        LinearProgram(c=-np.ones(1)),
        LinearProgram(c=np.ones(2), lb=np.array([1.0, -2.0]), ub=np.array([3.0, 4.0])),
        LinearProgram(c=-np.ones(2), A_eq=np.array([[1.0, -1.0]]), b_eq=np.zeros(1)),
    ]
    for lp in cases:
        direct, ref = both_paths(lp)
        assert direct.status == ref.status != ""
        assert_same_answer(direct, ref, 1e-12)
    assert cases[2].size == 2 and both_paths(cases[2])[0].x.tolist() == [1.0, -2.0]
    lp = random_lp(0)
    direct, ref = both_paths(lp, simplex_iteration_limit=1)
    assert direct.status == ref.status == "user_limit"


def test_linprog_answers_when_highspy_cannot(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without highspy, with a linprog-only option, and when HiGHS returns an error: linprog
    answers (the same answer); a HiGHS option stays on highspy; options do not leak from one
    LP to the next on the shared Highs object."""
    import highspy

    calls: list[str] = []
    real = lp_module._solve_linprog

    def spy(lp: LinearProgram, *args: object, **options: object) -> None:
        calls.append("linprog")
        real(lp, *args, **options)

    monkeypatch.setattr(lp_module, "_solve_linprog", spy)
    ref = random_lp(1)
    lp_module._solve_linprog(ref)
    calls.clear()

    def solved(**options: object) -> LinearProgram:
        lp = random_lp(1)
        assert solve_lp(lp, **options) == "optimal"
        assert_same_answer(lp, ref, 1e-9)
        return lp

    solved()
    solved(dual_feasibility_tolerance=1e-9, presolve=True)
    assert calls == []
    h = lp_module._highs_instance()
    assert h.getOptionValue("presolve")[1] == "on"
    solved()
    assert h.getOptionValue("presolve")[1] == "off" and calls == []
    solved(maxiter=1000)  # linprog's name for the iteration limits
    assert calls == ["linprog"]
    monkeypatch.setattr(highspy.Highs, "run", lambda self: highspy.HighsStatus.kError)
    solved()
    assert calls == ["linprog"] * 2
    monkeypatch.undo()
    monkeypatch.setattr(lp_module, "_solve_linprog", spy)
    monkeypatch.setattr(lp_module, "_highs_instance", lambda: None)
    solved()
    assert calls == ["linprog"] * 3


def test_one_highs_object_per_thread() -> None:
    """Two threads solving the perching conflict LPs at once, each on its own Highs object:
    the same answers as one after the other."""
    import threading

    qp = fov_conflict(3.5)
    lps = [lp for lp, options in recorded_lps(qp, fov_hard(qp)) if not options][:6]
    serial = []
    for lp in lps:
        serial.append(dataclasses.replace(lp))
        lp_module._solve_highs(serial[-1])
    start = threading.Barrier(2)
    found: dict[int, tuple[object, list[LinearProgram]]] = {}

    def work(k: int) -> None:
        start.wait()
        out = [dataclasses.replace(lp) for lp in lps]
        for lp in out:
            lp_module._solve_highs(lp)
        found[k] = (lp_module._highs_instance(), out)  # kept alive: no id reuse

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(found) == [0, 1] and found[0][0] is not found[1][0]
    for _, out in found.values():
        for got, want in zip(out, serial, strict=True):
            assert_same_answer(got, want, 0.0)


def test_highspy_prints_nothing() -> None:
    """HiGHS's banner (printed by the process's first Highs object) and its log stay off stdout,
    also for a rejected option."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from avp_opt.formulations.lp import LinearProgram, solve_lp\n"
        "lp = LinearProgram(c=np.ones(2), A_ub=np.array([[-1.0, -1.0]]), b_ub=np.array([-1.0]))\n"
        "assert solve_lp(lp) == 'optimal'\n"
        "assert solve_lp(lp, maxiter=50) == 'optimal'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == ""
