"""The DAQP (dual active set) and PIQP (proximal interior point) backends against ProxSuite and
against the QP data: coefficients, KKT residuals, multiplier signs, statuses."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import scipy.sparse as sp
from test_elastic import CASES as INFEASIBLE

from avp_opt.errors import SolverError, SolverNotFound
from avp_opt.formulations.kkt import check_farkas, kkt_residuals
from avp_opt.formulations.problem import QPData, RowSpec
from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import PlannerSettings, Scenario, scenario_from_flags
from avp_opt.solvers import (
    BACKENDS,
    SolverOptions,
    SolveStatus,
    available_backends,
    get_backend,
    solve_qp,
)

NEW = ("daqp", "piqp")
INF = np.inf

# 90-degree pads at 1.5, 3.5 and 7.5 m, and a 45-degree pad at 3.5 m.
PADS = {
    "wall_1.5m": dict(distance=1.5, incline_deg=90.0),
    "wall_3.5m": dict(distance=3.5, incline_deg=90.0),
    "wall_7.5m": dict(distance=7.5, incline_deg=90.0),
    "incline_45": dict(distance=3.5, incline_deg=45.0),
}


@functools.cache
def scenario(pad: str, fov: bool) -> Scenario:
    """No fallback backend: each plan is the named backend's answer."""
    return scenario_from_flags(**PADS[pad], planner=PlannerSettings(fov=fov, fallback=()))


@functools.cache
def planned(pad: str, backend: str, fov: bool) -> PlanResult:
    return plan(scenario(pad, fov), backend)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_registry_entries() -> None:
    assert set(NEW) <= set(available_backends())
    for name in NEW:
        entry, solve = get_backend(name)
        assert entry is BACKENDS[name] and entry.name == name and entry.package == name
        assert callable(solve) and solve.__module__ == f"avp_opt.solvers.{name}_backend"
    # both get the reduced problem (DAQP on the full one stalls at degree 11 and above)
    assert BACKENDS["daqp"].eliminate_equalities
    assert BACKENDS["piqp"].eliminate_equalities
    with pytest.raises(SolverNotFound, match="daqp"):
        get_backend("daqp2")


def _agree(x: np.ndarray, ref: np.ndarray) -> None:
    """Coefficients equal to 1e-6, in norm and one by one relative to the largest."""
    assert _rel(x, ref) < 1e-6
    assert np.max(np.abs(x - ref)) < 1e-6 * float(np.abs(ref).max())


@pytest.mark.parametrize("pad", sorted(PADS))
@pytest.mark.parametrize("backend", NEW)
def test_fov_free_plans_agree_with_proxsuite(backend: str, pad: str) -> None:
    """Without the FoV the plan is one strictly convex QP per duration: its minimum is unique,
    so every backend's plan is the same."""
    r, ref = planned(pad, backend, False), planned(pad, "proxsuite", False)
    assert r.solution.solver == backend and r.solution.status is SolveStatus.SOLVED
    assert not r.fov.imposed and not ref.fov.imposed
    assert np.array_equal(r.qp.durations, ref.qp.durations)
    assert r.qp.data.m == ref.qp.data.m
    _agree(r.solution.x, ref.solution.x)
    assert r.solution.objective == pytest.approx(ref.solution.objective, rel=1e-6)


@pytest.mark.parametrize("pad", sorted(PADS))
@pytest.mark.parametrize("backend", NEW)
def test_fov_qp_minimum_agrees_with_proxsuite(backend: str, pad: str) -> None:
    """With the FoV the plan comes from a sequence of convex subproblems (the SCP of
    :mod:`avp_opt.formulations.scp`) whose path moves with each backend's round-off, so plans
    are not compared; the backend's own SCP ends without a failed subproblem, and on one and the
    same subproblem, ProxSuite's final FoV QP, the strictly convex minimum is the same."""
    r, ref = planned(pad, backend, True), planned(pad, "proxsuite", True)
    assert r.fov.imposed and ref.fov.imposed
    assert r.fov.scp.get("status") != "solver_failed", r.fov.scp
    sol = solve_qp(ref.qp.data, backend)
    assert sol.status is SolveStatus.SOLVED, sol.native_status
    _agree(sol.x, ref.solution.x)
    assert sol.objective == pytest.approx(ref.solution.objective, rel=1e-6)


@pytest.mark.parametrize("fov", [False, True], ids=["nofov", "fov"])
@pytest.mark.parametrize("pad", sorted(PADS))
@pytest.mark.parametrize("backend", NEW)
def test_kkt_residuals_from_the_data(backend: str, pad: str, fov: bool) -> None:
    r = planned(pad, backend, fov)
    d, x, y = r.qp.data, r.solution.x, r.solution.y
    P, A = d.P.toarray(), d.A.toarray()
    scale = float(np.abs(P @ x).max())
    # by hand, dense: stationarity, rows within their bounds, multipliers on the right side
    assert np.abs(P @ x + d.q + A.T @ y).max() < 1e-6 * scale
    Ax = A @ x
    assert np.all(Ax >= d.l - 1e-7 * (1 + np.abs(d.l)))
    assert np.all(Ax <= d.u + 1e-7 * (1 + np.abs(d.u)))
    assert not np.any((y > 0) & np.isinf(d.u)) and not np.any((y < 0) & np.isinf(d.l))
    k = kkt_residuals(d, x, y)
    assert k.primal < 1e-6 and k.dual == 0.0
    assert k.stationarity < 1e-6 * scale and k.complementarity < 1e-6 * scale


@pytest.mark.parametrize("pad", sorted(PADS))
@pytest.mark.parametrize("backend", NEW)
def test_multiplier_signs_agree_with_proxsuite_on_active_rows(backend: str, pad: str) -> None:
    """On the final FoV QP of ProxSuite's plan: every inequality row ProxSuite holds with a
    multiplier of at least 1e-3 of the largest has the same sign here; the rows with a clear
    slack carry none."""
    ref = planned(pad, "proxsuite", True)
    d = ref.qp.data
    sol = solve_qp(d, backend)
    assert sol.status.ok, sol.native_status
    ineq = ~d.equality_mask
    y_ref, y = ref.solution.y[ineq], sol.y[ineq]
    big = float(np.abs(y_ref).max())
    active = np.abs(y_ref) >= 1e-3 * big
    assert active.sum() >= 3  # the FoV QP has active rows (attitude window, FoV, trust region)
    assert np.array_equal(np.sign(y[active]), np.sign(y_ref[active]))
    # an upper-bound multiplier sits on a row at its upper bound, and vice versa
    Ax = (d.A @ sol.x)[ineq]
    lo, hi = d.l[ineq], d.u[ineq]
    tol = 1e-6 * (1 + np.abs(Ax))
    assert np.all(np.abs(Ax - hi)[active & (y > 0)] <= tol[active & (y > 0)])
    assert np.all(np.abs(Ax - lo)[active & (y < 0)] <= tol[active & (y < 0)])
    slack = np.minimum(Ax - lo, hi - Ax) > 1e-4 * (1 + np.abs(Ax))
    assert slack.any() and np.all(np.abs(y[slack]) <= 1e-6 * big)


def _one_variable(sign: float) -> QPData:
    """min 1/2 (x1^2 + x2^2) - 2 s x1 with x2 = 0.5 and s x1 <= 1 written as a lower bound
    (``s = -1``: x1 >= -1) or an upper bound (``s = 1``: x1 <= 1). By hand: x1 = s, and
    stationarity x1 - 2 s + y = 0 gives y = s on that row; x2 - 0.5 = 0 and x2 + y_eq = 0 give
    y_eq = -0.5."""
    upper = sign > 0
    return QPData(
        P=sp.csc_matrix(np.eye(2)),
        q=np.array([-2.0 * sign, 0.0]),
        A=sp.csc_matrix(np.array([[1.0, 0.0], [0.0, 1.0]])),
        l=np.array([-INF if upper else -1.0, 0.5]),
        u=np.array([1.0 if upper else INF, 0.5]),
        rows=(RowSpec("bound", "0"), RowSpec("link", "0", True)),
    )


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["upper", "lower"])
@pytest.mark.parametrize("backend", NEW)
def test_multiplier_convention_by_hand(backend: str, sign: float) -> None:
    qp = _one_variable(sign)
    sol = solve_qp(qp, backend)
    assert sol.status is SolveStatus.SOLVED, sol.native_status
    np.testing.assert_allclose(sol.x, [sign, 0.5], atol=1e-8)
    np.testing.assert_allclose(sol.y, [sign, -0.5], atol=1e-7)
    # the backend's own solve on the full problem (PIQP's equality block, DAQP's sense flags)
    entry, solve = get_backend(backend)
    direct = solve(qp, entry.accurate)
    np.testing.assert_allclose(direct.x, [sign, 0.5], atol=1e-8)
    np.testing.assert_allclose(direct.y, [sign, -0.5], atol=1e-7)


@pytest.mark.parametrize("case", sorted(INFEASIBLE))
@pytest.mark.parametrize("backend", NEW)
def test_infeasible_perching_qp(backend: str, case: str) -> None:
    make, expected, _ = INFEASIBLE[case]
    qp = make()
    for options in (None, SolverOptions()):
        sol = solve_qp(qp, backend, options)
        assert sol.status is SolveStatus.PRIMAL_INFEASIBLE, sol.native_status
        assert np.all(np.isnan(sol.x)) and np.all(np.isnan(sol.y)) and np.isnan(sol.objective)
        if backend == "daqp":
            assert sol.certificate is None  # DAQP's interface gives none (module docstring)
            continue
        assert sol.certificate is not None  # PIQP's dual iterate, mapped, projected, verified
        c = check_farkas(qp, sol.certificate)
        assert c.valid, c.message
        assert expected <= set(c.groups) <= expected | {"continuity"}


@pytest.mark.parametrize("backend", NEW)
def test_unbounded_qp_is_dual_infeasible(backend: str) -> None:
    """min -x2 with x2 free in the x2 direction (P singular): no minimum. Given to the backend's
    solve directly (the reduction needs a strictly convex cost)."""
    qp = QPData(
        P=sp.csc_matrix(np.diag([1.0, 0.0])),
        q=np.array([0.0, -1.0]),
        A=sp.csc_matrix(np.array([[1.0, 1.0], [1.0, -1.0]])),
        l=np.array([-1.0, -INF]),
        u=np.array([INF, 1.0]),
        rows=(RowSpec("a", "0"), RowSpec("b", "0")),
    )
    entry, solve = get_backend(backend)
    sol = solve(qp, entry.accurate)
    assert sol.status is SolveStatus.DUAL_INFEASIBLE, sol.native_status
    assert np.all(np.isnan(sol.x)) and sol.certificate is None


@pytest.mark.parametrize("backend", NEW)
def test_iteration_limit_is_reported_not_answered(backend: str) -> None:
    d = planned("wall_3.5m", "proxsuite", True).qp.data
    sol = solve_qp(d, backend, SolverOptions(max_iter=1))
    assert sol.status is SolveStatus.MAX_ITER, sol.native_status
    # the limit itself, not a convergence count: no correct run under max_iter=1 exceeds it
    assert not sol.status.ok and sol.iterations <= 1
    with pytest.raises(SolverError, match="did not solve the perching QP"):
        plan(scenario("wall_3.5m", True), backend, SolverOptions(max_iter=1))


@pytest.mark.parametrize("backend", NEW)
def test_own_defaults_solve_the_fov_qp(backend: str) -> None:
    """``SolverOptions()`` keeps the backend's defaults: solved, close to the accurate answer."""
    ref = planned("wall_3.5m", "proxsuite", True)
    sol = solve_qp(ref.qp.data, backend, SolverOptions())
    assert sol.status is SolveStatus.SOLVED, sol.native_status
    assert _rel(sol.x, ref.solution.x) < 1e-3


@pytest.mark.parametrize("degree", [11, 12])
def test_daqp_solves_the_high_degree_layouts_itself(degree: int) -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    pl = dataclasses.replace(sc.planner, degree=degree, fallback=())
    ours = plan(sc.replace(planner=dataclasses.replace(pl, solver="daqp")))
    # Solved by DAQP itself (no fallback), and checked independently of its iteration count (an
    # active-set path can change with CPU- and BLAS-dependent round-off at a tie): the KKT
    # residuals of its answer, recomputed from the data, and the unique (strictly convex) minimum
    # of its final QP, solved again by ProxSuite (the FoV plan's SCP path is not compared).
    assert ours.solution.solver == "daqp" and ours.solution.status is SolveStatus.SOLVED
    k = ours.solution.kkt_residuals(ours.qp.data)
    p_scale = float(np.abs(ours.qp.data.P @ ours.solution.x).max())
    assert k.primal < 1e-6 and k.dual < 1e-6
    assert k.stationarity < 1e-6 * p_scale and k.complementarity < 1e-6 * p_scale
    ref = solve_qp(ours.qp.data, "proxsuite")
    assert ref.status is SolveStatus.SOLVED, ref.native_status
    np.testing.assert_allclose(ours.solution.x, ref.x, atol=1e-5 * float(np.abs(ref.x).max()))
