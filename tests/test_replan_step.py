"""The replanning step: what the AVP loop runs at 30 Hz, on its own, and the shortcuts that make
it fast (no diagnostics, the FoV-free QP only as a fallback, no second backend on a pass the
elastic LP decides) give the same plans."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import avp_opt.fov_planning as fov_planning
from avp_opt.avp import AvpSettings, ReplanStep, run_episode
from avp_opt.codegen.binding import replan_request
from avp_opt.metrics import compute_metrics
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, scenario_from_flags

FAST = AvpSettings(detection="analytic", keep_frames=0)


PASSES = PlannerSettings(fov_method="passes")
"""The shortcuts tested here are the paper's passes' (the SCP's: tests/test_fov_elastic.py)."""


@pytest.fixture(scope="module")
def wall():
    sc = scenario_from_flags(distance=3.5, incline_deg=90, planner=PASSES)
    sc = sc.replace(planner=dataclasses.replace(sc.planner, solver="proxsuite"))
    first = plan(sc)
    return sc, first, replan_request(sc, first.trajectory, 0.3)


def test_without_diagnostics_the_plan_and_its_checks_are_the_same(wall) -> None:
    sc, first, req = wall
    for kw in ({}, {"previous": first.trajectory, "t0": 0.3}):
        full = plan(req if kw else sc, **kw)
        lean = plan(req if kw else sc, diagnostics=False, **kw)
        np.testing.assert_array_equal(lean.trajectory.coeffs, full.trajectory.coeffs)
        assert lean.trajectory.t0 == full.trajectory.t0
        assert lean.extensions == full.extensions and lean.fov.kept == full.fov.kept
        assert [c.satisfied for c in lean.thrust_checks] == [
            c.satisfied for c in full.thrust_checks
        ]
        np.testing.assert_array_equal(lean.fov.linear_margin, full.fov.linear_margin)
        # the reports that decide nothing are left out, and say so
        assert "metrics" in full.trajectory.meta and "metrics" not in lean.trajectory.meta
        assert np.all(np.isnan(lean.fov.exact_margin)) and math.isnan(lean.fov.dense_min_margin)
        d = lean.fov.as_dict()
        assert d["points_in_view"] is None and d["dense_share_in_view"] is None
        json.dumps(d)  # JSON-safe
        # ... and the metrics are computed on first use, equal to the eager ones
        want = full.metrics.as_dict()
        for key, value in lean.metrics.as_dict().items():
            assert value == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
        assert lean.metrics is lean.metrics  # computed once
        again = compute_metrics(lean.trajectory, lean.qp.scenario).as_dict()
        assert again == pytest.approx(lean.metrics.as_dict())


def _count_solves(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    calls: list[str] = []
    real = fov_planning.build_perching_qp

    def spy(scenario, durations, fov=None):  # noqa: ANN001, ANN202
        calls.append("free" if fov is None else f"fov{len(fov.times)}")
        return real(scenario, durations, fov)

    monkeypatch.setattr(fov_planning, "build_perching_qp", spy)
    return calls


def test_a_replan_builds_the_fov_free_qp_only_as_a_fallback(wall, monkeypatch) -> None:
    sc, first, req = wall
    want = plan(req, previous=first.trajectory, t0=0.3)
    calls = _count_solves(monkeypatch)
    got = plan(req, previous=first.trajectory, t0=0.3)
    assert calls == ["fov8"]  # the pass solved: no FoV-free QP
    np.testing.assert_array_equal(got.trajectory.coeffs, want.trajectory.coeffs)
    calls.clear()
    plan(sc)  # a first plan linearises around the FoV-free optimum
    assert calls == ["free", "fov8"]


def _conflict_request():
    """A replan around a plan that flies the other way: its FoV points cannot all be kept."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90, planner=PASSES)
    around = plan(
        scenario_from_flags(distance=3.5, incline_deg=90, lateral=2.0, planner=PASSES)
    ).trajectory
    return sc, around


def test_a_conflicting_pass_is_decided_by_the_elastic_lp_not_a_second_backend(
    monkeypatch,
) -> None:
    sc, around = _conflict_request()
    pl = dataclasses.replace(sc.planner, solver="daqp", fallback=("proxsuite",))
    req = sc.replace(planner=pl)
    alone = plan(req.replace(planner=dataclasses.replace(pl, fallback=())), previous=around)
    assert alone.fov.requested and len(alone.fov.kept) < len(alone.fov.times)
    import avp_opt.planner as planner_mod

    used: list[str] = []
    real = planner_mod.solve_qp

    def spy(qp, solver, options=None, cache=None):  # noqa: ANN001, ANN202
        used.append(solver)
        return real(qp, solver, options, cache)

    monkeypatch.setattr(planner_mod, "solve_qp", spy)
    calls = _count_solves(monkeypatch)
    chained = plan(req, previous=around)
    assert "proxsuite" not in used  # every infeasible pass went to the elastic LP
    # ... and the FoV-free fallback was not needed: some points were kept
    assert "free" not in calls and calls[0] == "fov8" and len(calls) >= 2
    np.testing.assert_array_equal(chained.trajectory.coeffs, alone.trajectory.coeffs)
    assert chained.fov.kept == alone.fov.kept


def test_replaying_a_loop_step_gives_the_plan_the_loop_got() -> None:
    steps: list[ReplanStep] = []
    sc = scenario_from_flags(distance=1.5, incline_deg=90)
    res = run_episode(sc, FAST, seed=3, on_replan=steps.append)
    assert len(steps) == res.replans + res.replan_failures and len(steps) > 5
    switched = {id(t) for t in res.log.trajectories}
    assert any(id(s.attempt.result.trajectory) in switched for s in steps if s.attempt.result)
    for st in steps[:: max(1, len(steps) // 6)]:
        again = st.inputs.run(FAST)
        assert (again.attempt.result is None) == (st.attempt.result is None)
        assert again.request == st.request
        np.testing.assert_array_equal(again.anticipated.flat, st.anticipated.flat)
        if st.attempt.result is not None:
            a, b = again.attempt.result.trajectory, st.attempt.result.trajectory
            scale = np.max(np.abs(b.coeffs))
            # equal up to the solvers' alignment-dependent round-off
            np.testing.assert_allclose(a.coeffs, b.coeffs, rtol=0, atol=1e-9 * scale)
            assert a.t0 == b.t0 == st.inputs.t_ex


def test_the_episode_runs_with_one_blas_thread_and_restores_the_count() -> None:
    from threadpoolctl import threadpool_info

    def blas_threads() -> list[int]:
        return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

    before = blas_threads()
    inside: list[list[int]] = []
    sc = scenario_from_flags(distance=1.5, incline_deg=90)
    run_episode(sc, FAST, seed=1, on_replan=lambda st: inside.append(blas_threads()))
    assert inside and all(all(n == 1 for n in t) for t in inside)
    assert blas_threads() == before
