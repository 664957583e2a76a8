"""The exchange format round-trips for every producer (issue 16): the planner with and without
diagnostics, the coefficient and discretised NLPs, the C library through its binding and the plans
an AVP episode flies. Each file written by ``save()`` loads back with ``load_trajectory()`` with
the same coefficients, durations and ``t0``, and a ``metrics`` block equal to an independent
:func:`~avp_opt.metrics.compute_metrics` of the same spline on the scenario it was planned for.

Every hypothesis test is derandomised and has no example database.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from avp_opt.avp import run_episode
from avp_opt.avp.result import EpisodeResult
from avp_opt.avp.settings import AvpSettings
from avp_opt.codegen.binding import CReplanner, replan_request
from avp_opt.codegen.export import build_c, export_c
from avp_opt.errors import InfeasibleError, ScenarioError
from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.nlp import build_coefficient_nlp, build_discrete_nlp, solve_nlp
from avp_opt.metrics import compute_metrics
from avp_opt.planner import initial_duration, plan
from avp_opt.scenario import Scenario, scenario_from_flags
from avp_opt.solvers import SolveStatus
from avp_opt.trajectory import Trajectory, load_trajectory

HAS_CC = shutil.which("cc") is not None and shutil.which("make") is not None

CONTRACT_METRICS = ("duration_s", "thrust_max_N", "visibility_time", "visibility_space")
"""The ``metrics`` keys conventions.md lists (the diagnostics path writes more)."""

WALL = scenario_from_flags(distance=3.5, incline_deg=90.0)


def _round_trip(traj: Trajectory, scenario: Scenario, path: Path) -> Trajectory:
    """Save ``traj``, load it back and check the spline and the metrics; the loaded trajectory."""
    traj.save(path)
    back = load_trajectory(path)
    assert np.array_equal(back.coeffs, traj.coeffs)
    assert np.array_equal(back.durations, traj.durations)
    assert back.t0 == traj.t0
    for key in ("vehicle", "target", "solver", "metrics"):
        assert isinstance(back.meta[key], dict), key
    # independent: a fresh spline from the same arrays (no cache), on the planning scenario
    fresh = Trajectory(traj.durations.copy(), traj.coeffs.copy(), t0=traj.t0)
    expected = compute_metrics(fresh, scenario).as_dict()
    assert set(CONTRACT_METRICS) <= set(back.meta["metrics"])
    assert back.meta["metrics"] == expected
    return back


# -- the planner ------------------------------------------------------------------------------
@settings(
    derandomize=True,
    database=None,
    max_examples=6,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    distance=st.floats(1.5, 6.0),
    incline=st.floats(20.0, 90.0),  # flatter pads at the start's height are invalid requests
    lateral=st.floats(-1.0, 1.0),
    t0=st.sampled_from([0.0, 0.37]),
)
def test_planner_files_round_trip_with_and_without_diagnostics(
    tmp_path: Path, distance: float, incline: float, lateral: float, t0: float
) -> None:
    sc = scenario_from_flags(distance=distance, incline_deg=incline, lateral=lateral)
    for diagnostics in (True, False):
        try:
            result = plan(sc, t0=t0, diagnostics=diagnostics)
        except InfeasibleError:
            assume(False)
        traj = result.trajectory
        # the fast path computes no metrics; writing the file computes them, meta stays lean
        assert ("metrics" in traj.meta) is diagnostics
        back = _round_trip(traj, sc, tmp_path / f"plan_{diagnostics}.json")
        assert ("metrics" in traj.meta) is diagnostics
        assert back.meta["solver"]["status"] == "solved"
        assert back.meta["metrics"]["duration_s"] == pytest.approx(traj.duration, rel=1e-12)


def test_a_trajectory_without_metrics_or_scenario_is_never_written(tmp_path: Path) -> None:
    bare = Trajectory(np.array([1.0]), np.zeros((1, 4, 3)), meta={"solver": {"name": "x"}})
    f = tmp_path / "bare.json"
    with pytest.raises(ScenarioError, match="metrics"):
        bare.save(f)
    assert not f.exists()


# -- the NLPs ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["coefficients", "discrete"])
def test_nlp_files_round_trip(tmp_path: Path, kind: str) -> None:
    sc = WALL
    T = initial_duration(sc)
    S = sc.planner.segments
    D = np.full(S, T / S)
    qp_traj = plan(sc, diagnostics=False).trajectory
    assert np.allclose(qp_traj.durations, D)  # no time extension on this case
    times = fov_times(T, sc.planner.fov_points)
    targets = linearize_fov(sc, qp_traj, times).targets
    if kind == "coefficients":
        # FoV-free, from the FoV-free plan: the solver starts at the optimum
        free = sc.replace(planner=dataclasses.replace(sc.planner, fov=False))
        nlp = build_coefficient_nlp(sc, D, fov=False)
        x0 = nlp.x_from_trajectory(plan(free, diagnostics=False).trajectory)
    else:
        nlp = build_discrete_nlp(sc, T, 0.05, fov_points=times / T, fov_targets=targets)
        x0 = nlp.x_from_trajectory(qp_traj)
    res = solve_nlp(nlp, "sqp-qrqp", x0)
    assert res.status is SolveStatus.SOLVED, res.native_status
    assert res.trajectory is not None
    back = _round_trip(res.trajectory, sc, tmp_path / f"nlp_{kind}.json")
    assert back.meta["solver"]["problem"] == kind


# -- the C library ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> CReplanner:
    if not HAS_CC:
        pytest.skip("no C compiler or make")
    out = tmp_path_factory.mktemp("cexport_roundtrip")
    export_c(WALL, out)
    build_c(out)
    return CReplanner(out)


@pytest.mark.parametrize("replan", [False, True], ids=["first", "replan"])
def test_c_library_files_round_trip(tmp_path: Path, lib: CReplanner, replan: bool) -> None:
    first = lib.replan(WALL)
    assert first.status == 0 and first.trajectory is not None, first.reason_text
    res, request = first, WALL
    if replan:
        t = 0.4
        request = replan_request(WALL, first.trajectory, t)
        res = lib.replan(request, first.trajectory, t, t0=t)
    assert res.status == 0 and res.trajectory is not None, res.reason_text
    back = _round_trip(res.trajectory, request, tmp_path / "c.json")
    assert back.meta["solver"]["name"] == "c-library"
    assert back.t0 == (0.4 if replan else 0.0)


# -- an episode's plans -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def episode() -> EpisodeResult:
    return run_episode(
        scenario_from_flags(distance=1.5, incline_deg=90.0),
        AvpSettings(detection="analytic", keep_frames=0),
        seed=4,
    )


@pytest.mark.parametrize("which", ["first", "middle", "last"])
def test_episode_plans_round_trip(tmp_path: Path, episode: EpisodeResult, which: str) -> None:
    plans = episode.log.trajectories
    assert len(plans) >= 3  # the first plan and at least two switches
    traj = plans[{"first": 0, "middle": len(plans) // 2, "last": -1}[which]]
    assert "metrics" not in traj.meta  # planned on the fast path
    assert traj.scenario is not None  # the request it was planned for (the estimated pad)
    _round_trip(traj, traj.scenario, tmp_path / f"episode_{which}.json")
