"""Reliability: a backend's bad answer never becomes a trajectory, and an episode always ends
with an :class:`~avp_opt.avp.status.ExitStatus`.

Fault injection for the planner: a fake backend is registered in
:data:`avp_opt.solvers.BACKENDS` (its module put in ``sys.modules`` under
``avp_opt.solvers.<module>``, where :func:`avp_opt.solvers.get_backend` imports it) that answers
with ProxSuite's solution, then corrupts it: NaN ``x`` marked solved, a slightly wrong ``x``
marked solved (every row holds, stationarity does not), a plausible ``x`` marked
``MAX_ITER`` or ``SOLVED_INACCURATE``. For the simulator: huge estimate noise, NaN from the
dynamics, the controller, the estimator and the detector, and a vehicle that never arrives.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
from collections.abc import Callable

import numpy as np
import pytest
from scipy.linalg import null_space

import avp_opt.avp.episode as episode
import avp_opt.planner as planner
from avp_opt.avp import run_episode
from avp_opt.avp.pad_filter import PadFilter
from avp_opt.avp.settings import AvpSettings
from avp_opt.avp.status import ExitStatus
from avp_opt.avp.step import replan_step
from avp_opt.errors import SolverError
from avp_opt.formulations.kkt import kkt_residuals
from avp_opt.formulations.problem import QPData
from avp_opt.formulations.qp import PerchingQP, build_perching_qp
from avp_opt.formulations.reduce import EqualityCache
from avp_opt.planner import KKT_TOL, ROW_TOL, initial_duration, plan
from avp_opt.scenario import G, PlannerSettings, Scenario, scenario_from_flags
from avp_opt.sim.controller import ControlOutput, GeometricController
from avp_opt.sim.detection import make_detector
from avp_opt.sim.dynamics import QuadrotorDynamics, QuadState
from avp_opt.sim.estimator import EstimatorNoise, StateEstimator
from avp_opt.solvers import BACKENDS, Backend, Solution, SolverOptions, SolveStatus, solve_qp

FAST = AvpSettings(detection="analytic", keep_frames=0)


# -- fault injection in the planner ---------------------------------------------------------


def _nan(qp: QPData, sol: Solution) -> Solution:
    return dataclasses.replace(sol, x=np.full_like(sol.x, np.nan))


def _off_stationary(qp: QPData, sol: Solution) -> Solution:
    """The optimum moved along the null space of the equalities and of the active inequality
    rows: every row still holds within ROW_TOL, the cost gradient no longer balances."""
    x, y = sol.x, sol.y
    A = qp.A.toarray()
    Az = A @ x
    active = qp.equality_mask | (np.abs(y) > 0.0)
    active |= np.minimum(np.abs(Az - qp.l), np.abs(Az - qp.u)) <= 1e-7 * (1.0 + np.abs(qp.u))
    basis = null_space(A[active])
    d = basis @ (basis.T @ (qp.P @ x + qp.q))  # a descent direction is not stationary
    ref = 1.0 + max(np.abs(qp.P @ x).max(), np.abs(qp.q).max(), np.abs(qp.A.T @ y).max())
    step = 100.0 * KKT_TOL * ref / float(np.abs(qp.P @ d).max())
    return dataclasses.replace(sol, x=x - step * d)


def _max_iter(qp: QPData, sol: Solution) -> Solution:
    return dataclasses.replace(sol, status=SolveStatus.MAX_ITER, native_status="max iter")


def _inaccurate(qp: QPData, sol: Solution) -> Solution:
    return dataclasses.replace(sol, status=SolveStatus.SOLVED_INACCURATE, native_status="inacc.")


FAULTS: dict[str, Callable[[QPData, Solution], Solution]] = {
    "nan_x": _nan,
    "off_stationary": _off_stationary,
    "max_iter": _max_iter,
    "inaccurate": _inaccurate,
}


def _register(monkeypatch: pytest.MonkeyPatch, fault: str) -> str:
    """Register backend ``fake_<fault>``: ProxSuite's answer to the full QP, corrupted by the
    fault when ProxSuite solved it (any other answer is passed on as it is)."""
    name = f"fake_{fault}"
    corrupt = FAULTS[fault]

    def solve(qp: QPData, options: SolverOptions) -> Solution:
        real = solve_qp(qp, "proxsuite")
        if real.status is not SolveStatus.SOLVED:
            return real
        return dataclasses.replace(corrupt(qp, real), solver=name)

    module = types.ModuleType(f"avp_opt.solvers.{name}")
    module.solve = solve  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    entry = Backend(name, name, "numpy", False, "test fault", SolverOptions())
    monkeypatch.setitem(BACKENDS, name, entry)
    return name


def _scenario(solver: str, fallback: tuple[str, ...], fov: bool = True) -> Scenario:
    pl = PlannerSettings(solver=solver, fallback=fallback, fov=fov)
    return scenario_from_flags(distance=1.5, incline_deg=90.0, planner=pl)


@pytest.fixture(scope="module")
def proxsuite_plan():
    return plan(_scenario("proxsuite", ()))


def test_the_off_stationary_fault_keeps_every_row_and_breaks_stationarity() -> None:
    """The fault (b) answer is one only the KKT re-check can catch."""
    s = _scenario("proxsuite", (), fov=False)
    segments = s.planner.segments
    pqp = build_perching_qp(s, np.full(segments, initial_duration(s) / segments))
    qp = pqp.data
    sol = solve_qp(qp, "proxsuite")
    bad = _off_stationary(qp, sol)
    Az = qp.A @ bad.x
    excess = np.maximum(qp.l - Az, 0.0) + np.maximum(Az - qp.u, 0.0)
    assert float((excess / (1.0 + np.minimum(np.abs(qp.l), np.abs(qp.u)))).max()) <= ROW_TOL
    k = kkt_residuals(qp, bad.x, bad.y)
    ref = 1.0 + max(np.abs(qp.P @ bad.x).max(), np.abs(qp.q).max(), np.abs(qp.A.T @ bad.y).max())
    assert k.stationarity > 10 * KKT_TOL * ref
    assert planner._defect(qp, sol) is None
    assert "stationarity" in str(planner._defect(qp, bad))


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_bad_answer_goes_to_the_fallback(
    monkeypatch: pytest.MonkeyPatch, fault: str, proxsuite_plan
) -> None:
    name = _register(monkeypatch, fault)
    r = plan(_scenario(name, ("proxsuite",)))
    assert r.solution.solver == "proxsuite"
    assert r.solution.status is SolveStatus.SOLVED
    np.testing.assert_array_equal(r.trajectory.coeffs, proxsuite_plan.trajectory.coeffs)
    np.testing.assert_array_equal(r.trajectory.durations, proxsuite_plan.trajectory.durations)
    assert r.fov.kept == proxsuite_plan.fov.kept


@pytest.mark.parametrize(
    "fault,message",
    [
        ("nan_x", "non-finite or misshapen primal"),
        ("off_stationary", "KKT stationarity residual"),
        ("max_iter", "did not solve the perching QP: max iter"),
        ("inaccurate", "did not solve the perching QP: inacc."),
    ],
)
def test_a_bad_answer_alone_is_a_solver_error(
    monkeypatch: pytest.MonkeyPatch, fault: str, message: str
) -> None:
    name = _register(monkeypatch, fault)
    for fov in (False, True):
        with pytest.raises(SolverError, match=message):
            plan(_scenario(name, (), fov=fov))


def _spy(monkeypatch: pytest.MonkeyPatch, failing: tuple[str, ...] = ()) -> list[str]:
    """Record the backend of every solve of the planner; those in ``failing`` stop at their
    iteration limit."""
    calls: list[str] = []
    real = planner.solve_qp

    def spy(
        qp: QPData,
        solver: str = "osqp",
        options: SolverOptions | None = None,
        cache: EqualityCache | None = None,
    ) -> Solution:
        calls.append(solver)
        sol = real(qp, solver, options, cache)
        return _max_iter(qp, sol) if solver in failing else sol

    monkeypatch.setattr(planner, "solve_qp", spy)
    return calls


@pytest.mark.parametrize(
    "fallback,failing,expected",
    [
        (("osqp", "proxsuite"), (), ["fake_nan_x", "osqp"]),
        (("proxsuite", "osqp"), (), ["fake_nan_x", "proxsuite"]),
        (("osqp", "proxsuite"), ("osqp",), ["fake_nan_x", "osqp", "proxsuite"]),
        (("osqp", "proxsuite"), ("osqp", "proxsuite"), ["fake_nan_x", "osqp", "proxsuite"]),
    ],
)
def test_the_fallback_chain_is_tried_in_its_order(
    monkeypatch: pytest.MonkeyPatch,
    fallback: tuple[str, ...],
    failing: tuple[str, ...],
    expected: list[str],
) -> None:
    name = _register(monkeypatch, "nan_x")
    calls = _spy(monkeypatch, failing)
    s = _scenario(name, fallback, fov=False)
    if len(failing) == 2:
        with pytest.raises(SolverError, match="fake_nan_x returned a non-finite"):
            plan(s)
        assert calls == expected
        return
    r = plan(s)
    assert calls == expected  # one QP (no FoV, no extension): one pass down the chain
    assert r.solution.solver == expected[-1]
    direct = plan(_scenario(expected[-1], (), fov=False))
    np.testing.assert_array_equal(r.trajectory.coeffs, direct.trajectory.coeffs)


def test_the_default_chain_and_a_clean_answer_take_one_solve(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = _spy(monkeypatch)
    r = plan(
        scenario_from_flags(distance=1.5, incline_deg=90.0, planner=PlannerSettings(fov=False))
    )
    assert calls == [PlannerSettings().solver]
    assert r.solution.solver == PlannerSettings().solver


def test_a_trajectory_missing_the_touchdown_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """The map back to the trajectory is checked too: a touchdown 1 mm off is a SolverError."""
    real = PerchingQP.trajectory

    def shifted(self: PerchingQP, z: np.ndarray, meta: dict | None = None):
        traj = real(self, z, meta)
        coeffs = traj.coeffs.copy()
        coeffs[-1, 0, 0] += 1e-3  # x of the last segment
        return dataclasses.replace(traj, coeffs=coeffs)

    monkeypatch.setattr(PerchingQP, "trajectory", shifted)
    with pytest.raises(SolverError, match="touchdown condition: position"):
        plan(_scenario("proxsuite", (), fov=False))


def test_touchdown_conditions_hold_on_a_plan_with_free_and_fixed_velocities() -> None:
    from avp_opt.scenario import Perch

    for perch in (Perch(), Perch(v_in=None, v_slope=None), Perch(v_in=0.8, v_slope=-0.5)):
        s = _scenario("proxsuite", (), fov=False).replace(perch=perch)
        r = plan(s)
        assert planner._touchdown_defect(r.qp, r.trajectory) is None
        tf = r.trajectory.t_final
        v = r.trajectory.evaluate(tf, 1)[:3]
        if perch.v_in is not None:
            assert -s.pad.normal @ v == pytest.approx(perch.v_in, abs=1e-6)


# -- the simulator ---------------------------------------------------------------------------


def _wall(fov: bool = False) -> Scenario:
    return scenario_from_flags(distance=1.5, incline_deg=90.0, planner=PlannerSettings(fov=fov))


def test_a_replan_from_behind_the_pad_is_a_failed_attempt() -> None:
    """The known case: under large noise the anticipated start lies behind the estimated pad
    plane; the request is invalid and the step reports it instead of raising ScenarioError."""
    s = _wall()
    current = plan(s).trajectory
    det = make_detector(s, "analytic", np.random.default_rng(0))
    obs = det.observe(0.0, np.asarray(s.start.position, float), np.eye(3), np.zeros(3))
    assert obs is not None
    behind = np.asarray(s.target.position, float) - 0.3 * s.pad.normal
    pad = PadFilter().update(obs, np.asarray(s.start.position, float))
    step = replan_step(s, FAST, current, 0.2, 0.2 + 1 / 30, behind, np.zeros(3), pad)
    assert step.attempt.result is None
    assert step.attempt.error.startswith("invalid replanning request: ScenarioError")
    assert "pad plane" in step.attempt.error
    assert step.request is s and step.attempt.latency_s >= 0.0


@pytest.mark.parametrize("seed", [0, 5])
def test_huge_estimate_noise_ends_with_a_status(seed: int) -> None:
    """Scaled noise 0.3 (0.3 m, 0.3 m/s, 0.03 rad): seed 0 raised ScenarioError before."""
    # the vehicle and the replans of before the flight limits (seed 0's invalid request)
    settings = dataclasses.replace(
        FAST,
        replan_hz=10.0,
        noise=EstimatorNoise.scaled(0.3),
        flight_limits=False,
        replan_extensions=10,
    )
    r = run_episode(_wall(), settings, seed=seed)
    assert isinstance(r.exit_status, ExitStatus)
    failed = [p for p in r.plans[1:] if not p.ok]
    assert r.replan_failures == len(failed) > 0
    assert all(p.error for p in failed)
    # (an invalid replanning request, which seed 0 raised as ScenarioError before, is a failed
    # attempt: test_a_replan_from_behind_the_pad_is_a_failed_attempt checks it directly)


def _after(n: int, real: Callable, poisoned: Callable) -> Callable:
    """``real`` for the first ``n`` calls, then ``poisoned``."""
    count = [0]

    def wrapped(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        count[0] += 1
        out = real(*args, **kwargs)
        return out if count[0] <= n else poisoned(out)

    return wrapped


ONESHOT = dataclasses.replace(FAST, mode="oneshot")


def test_nan_from_the_dynamics_ends_as_diverged(monkeypatch: pytest.MonkeyPatch) -> None:
    def nan_state(st: QuadState) -> QuadState:
        return dataclasses.replace(st, x=np.full(3, np.nan))

    step = _after(200, QuadrotorDynamics.step, nan_state)
    monkeypatch.setattr(QuadrotorDynamics, "step", step)
    r = run_episode(_wall(), ONESHOT, seed=0)
    assert r.exit_status is ExitStatus.DIVERGED and not r.success
    assert "diverged at t = 0.201" in r.message


def test_nan_from_the_controller_ends_as_diverged(monkeypatch: pytest.MonkeyPatch) -> None:
    def nan_command(out: ControlOutput) -> ControlOutput:
        return dataclasses.replace(out, tau=float("nan"))

    monkeypatch.setattr(
        GeometricController, "command", _after(100, GeometricController.command, nan_command)
    )
    r = run_episode(_wall(), ONESHOT, seed=0)
    assert r.exit_status is ExitStatus.DIVERGED
    assert "non-finite control" in r.message and "t = 0.100" in r.message


def test_nan_estimate_ends_as_diverged(monkeypatch: pytest.MonkeyPatch) -> None:
    def nan_estimate(st: QuadState) -> QuadState:
        return dataclasses.replace(st, v=np.full(3, np.nan))

    estimate = _after(300, StateEstimator.estimate, nan_estimate)
    monkeypatch.setattr(StateEstimator, "estimate", estimate)
    r = run_episode(_wall(), FAST, seed=0)
    assert r.exit_status is ExitStatus.DIVERGED
    assert r.message == "non-finite state estimate at t = 0.299 s"


class _NanDetector:
    """The analytic detector, its pad estimates NaN at the times ``bad`` says."""

    mode = "nan"

    def __init__(self, scenario: Scenario, bad: Callable[[float], bool]) -> None:
        self.inner = make_detector(scenario, "analytic", 0)
        self.bad = bad
        self.poisoned: list[float] = []

    def observe(self, t, x_true, R_true, Omega_true, x_est=None, R_est=None):  # noqa: ANN001
        o = self.inner.observe(t, x_true, R_true, Omega_true, x_est, R_est)
        if o is None or not self.bad(t):
            return o
        self.poisoned.append(t)
        return dataclasses.replace(o, position=np.full(3, np.nan), normal=np.full(3, np.nan))


def test_nan_detections_are_ignored() -> None:
    s = _wall()
    # a perfect estimate: the plans aim at the first detection alone, and under the VIO-like
    # drift a vehicle that never sees the pad again can miss it (not what this test is about)
    settings = dataclasses.replace(FAST, replan_hz=10.0, noise=EstimatorNoise())
    det = _NanDetector(s, lambda t: t > 0.0)  # every detection after the first
    r = run_episode(s, settings, seed=0, detector=det)
    assert r.exit_status is ExitStatus.CONTACT
    missed = {t for t, seen in r.log.detections if not seen}
    assert det.poisoned and set(det.poisoned) <= missed
    assert len(r.log.observations) == 1 and r.replans > 0
    assert all(np.all(np.isfinite(o.position)) for o in r.log.observations)
    assert all(p.ok for p in r.plans)


def test_a_nan_first_detection_is_no_detection() -> None:
    s = _wall()
    r = run_episode(s, FAST, seed=0, detector=_NanDetector(s, lambda t: True))
    assert r.exit_status is ExitStatus.NO_DETECTION
    assert r.plans == ()


def _hover(self: GeometricController, state, ref, Omega_c=None, dOmega_c=None):  # noqa: ANN001
    z = np.zeros(3)
    return ControlOutput(self.m * G, z, z, state.R, z, z, z, z)


def test_a_vehicle_that_never_arrives_times_out(monkeypatch: pytest.MonkeyPatch) -> None:
    """A hovering vehicle: every replan moves the touchdown later (time extensions), so the
    planned-touchdown time-out never comes; the hard limit ends the episode (the default
    factor 5 ends it at 6.4 s, after 31 replans at 5 Hz: 1.5 is enough to show it)."""
    monkeypatch.setattr(GeometricController, "command", _hover)
    monkeypatch.setattr(episode, "MAX_DURATION_FACTOR", 1.5)
    # replans that may extend the time (the loop's default, replan_extensions = 0, keeps the
    # plan instead and ends in the planned-touchdown time-out)
    settings = dataclasses.replace(FAST, replan_hz=5.0, replan_extensions=10)
    r = run_episode(_wall(), settings, seed=0)
    assert r.exit_status is ExitStatus.TIMEOUT and math.isnan(r.contact_time_s)
    assert r.message.startswith("hard time limit")
    bound = 1.5 * r.plans[0].duration_s + settings.timeout_after_s
    assert len(r.log.t) <= math.ceil(bound / settings.dt) + 1
    assert r.log.trajectories[-1].t_final + settings.timeout_after_s > bound  # pushed out
    assert r.replans >= 5


def test_the_hard_time_limit_ends_an_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(GeometricController, "command", _hover)
    monkeypatch.setattr(episode, "MAX_DURATION_FACTOR", 0.25)
    r = run_episode(_wall(), ONESHOT, seed=0)
    assert r.exit_status is ExitStatus.TIMEOUT
    assert r.message.startswith("hard time limit")
    assert r.log.t[-1] == pytest.approx(
        0.25 * r.plans[0].duration_s + FAST.timeout_after_s, abs=2e-3
    )


def test_a_zero_latency_floor_switches_one_step_later_and_ends() -> None:
    """latency_floor_s = 0: the latency is rounded up to one physics step, each replan is flown
    from the next step, never twice at the same time, and the episode ends."""
    times: list[float] = []

    def on_replan(step) -> None:  # noqa: ANN001
        assert step.inputs.t_rp not in times, "replanned twice at the same time"
        assert step.inputs.t_ex == pytest.approx(step.inputs.t_rp + FAST.dt, abs=1e-12)
        times.append(step.inputs.t_rp)

    settings = dataclasses.replace(FAST, replan_hz=10.0, latency_floor_s=0.0)
    r = run_episode(_wall(), settings, seed=0, on_replan=on_replan)
    assert isinstance(r.exit_status, ExitStatus)
    assert times and r.log.switch_times
    later = {round(t + FAST.dt, 9) for t in times}
    assert {round(t, 9) for t in r.log.switch_times} <= later


def _claim_infeasible(qp: QPData, sol: Solution) -> Solution:
    """An infeasibility claim without a certificate (what ProxSuite and OSQP say on a FoV pass
    at the edge of feasibility that DAQP "solves" slightly off its rows)."""
    return dataclasses.replace(
        sol, status=SolveStatus.PRIMAL_INFEASIBLE, native_status="claimed", certificate=None
    )


def test_a_rejected_answer_then_an_infeasibility_claim_goes_to_the_elastic_lp(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A first backend's "solved" answer fails the re-checks, the fallback claims the QP
    infeasible without a certificate: the claim is returned to the caller, whose elastic LP
    decides. On the feasible FoV-free QP that is a SolverError naming the rejection and saying
    the QP is feasible; in a FoV pass, the FoV step records a solver failure (not a conflict)
    and plans without the FoV rows, a plan that meets every row."""
    bad = _register(monkeypatch, "nan_x")
    claimed = "fake_claim"
    module = types.ModuleType(f"avp_opt.solvers.{claimed}")

    def solve(qp: QPData, options: SolverOptions) -> Solution:
        real = solve_qp(qp, "proxsuite")
        return dataclasses.replace(_claim_infeasible(qp, real), solver=claimed)

    module.solve = solve  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(
        BACKENDS, claimed, Backend(claimed, claimed, "numpy", False, "test", SolverOptions())
    )
    sc = _scenario(bad, (claimed,), fov=False)
    pqp = build_perching_qp(sc, [initial_duration(sc) / 2] * 2)
    sol = planner.solve_checked(pqp, (bad, claimed), None)
    assert sol.status is SolveStatus.PRIMAL_INFEASIBLE and sol.solver == claimed
    with pytest.raises(SolverError, match="although it is feasible"):
        plan(sc)
    # In a FoV pass: the FoV-free QP gets a clean answer, the passes go through the pair.
    real = planner.solve_qp
    first = {"done": False}

    def chain(
        qp: QPData,
        solver: str = "osqp",
        options: SolverOptions | None = None,
        cache: EqualityCache | None = None,
    ) -> Solution:
        if not first["done"]:  # the FoV-free QP: a clean answer
            first["done"] = True
            return real(qp, "proxsuite", None, cache)
        return real(qp, solver, options, cache)

    monkeypatch.setattr(planner, "solve_qp", chain)
    r = plan(
        _scenario(bad, (claimed,), fov=True).replace(
            planner=dataclasses.replace(_scenario(bad, (claimed,)).planner, fov_method="passes")
        )
    )
    assert r.fov is not None and r.fov.dropped_all and "solver failure" in r.fov.conflict
    assert r.solution.status is SolveStatus.SOLVED
