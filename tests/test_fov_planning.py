"""The perception-aware planner (paper section "Field of View Constraint"): visibility gained,
incompatible requests explained and solved by the fallback, and the report checked independently."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from avp_opt.cli import main
from avp_opt.formulations.elastic import conflicting_groups
from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.models import evaluate_many, fov_function
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, Scenario, Start, scenario_from_flags

from conftest import planned


@pytest.mark.parametrize("backend", ["osqp", "proxsuite", "daqp", "piqp"])
@pytest.mark.parametrize("case", ["wall_3.5m", "wall_7.5m"])
def test_fov_plan_raises_the_view_margin(case: str, backend: str) -> None:
    """One pass raises the summed view deficit at its points by centimetres (3 cm at 3.5 m and
    at 7.5 m, all backends alike), evaluated independently of the report. The visibility time
    it buys from one pass is one to five samples of the metric's 0.5 ms grid, so that figure is
    only held not to drop by more than one sample (a backend's tolerance moves the FoV-free
    plan across a sample)."""
    with_fov, without = planned(case, backend, True), planned(case, backend, False)
    assert with_fov.fov.imposed and with_fov.fov.passes == 1
    times = with_fov.fov.times
    front, cone = _at_points(fov_function(), with_fov)
    free_front, free_cone = _at_points(fov_function(), without, times)
    deficit = np.minimum(np.minimum(front, cone), 0.0).sum()
    free_deficit = np.minimum(np.minimum(free_front, free_cone), 0.0).sum()
    assert deficit > free_deficit + 0.01
    assert with_fov.metrics.visibility_time >= without.metrics.visibility_time - 1e-3
    assert with_fov.solution.solver == backend


def _incompatible(fallback: str) -> Scenario:
    """Facing away from the pad at the start, with the paper's strict FoV rows."""
    return Scenario(
        start=Start(yaw_deg=180.0),
        planner=PlannerSettings(
            fov_method="passes", fov_policy="strict", fov_fallback=fallback, fallback=()
        ),
    )


@pytest.mark.parametrize("backend", ["osqp", "proxsuite", "daqp", "piqp"])
def test_incompatible_fov_is_reported_and_dropped(backend: str) -> None:
    s = _incompatible("drop-all")
    r = plan(s, backend)
    assert not r.fov.imposed and r.fov.dropped_all
    assert any(g.startswith("fov[") for g in r.fov.conflict_groups)
    assert "conflict" in (r.fov.conflict or "")
    # the fallback is the perching-only plan: it passes the perching checks
    assert r.metrics.touchdown_b3_error_deg < 0.5
    assert all(c.satisfied for c in r.thrust_checks)
    ref = plan(s.replace(planner=PlannerSettings(fov=False, fallback=())), backend)
    assert np.allclose(r.solution.x, ref.solution.x, rtol=1e-6, atol=1e-8)


def test_drop_conflicting_keeps_the_compatible_points() -> None:
    r = plan(_incompatible("drop-conflicting"), "proxsuite")
    dropped = set(range(8)) - set(r.fov.kept)
    assert dropped  # the points facing away were dropped ...
    named = {int(g[g.index("[") + 1 : g.index("]")]) for g in r.fov.conflict_groups}
    assert named <= dropped  # ... and only points the elastic relaxation named among them


def test_drop_relaxed_drops_what_the_first_elastic_lp_relaxes() -> None:
    s = _incompatible("drop-relaxed")
    r = plan(s, "proxsuite")
    dropped = set(range(8)) - set(r.fov.kept)
    # independently: the FoV QP with every point, relaxed once (no deletion filter)
    base = plan(s.replace(planner=PlannerSettings(fov=False, fallback=())), "proxsuite")
    lin = linearize_fov(s, base.trajectory, fov_times(base.trajectory.duration, 8), policy="strict")
    full = build_perching_qp(s, base.qp.durations, lin)
    hard = [g for g in full.data.groups() if not g.startswith(("fov[", "trust_region["))]
    first = conflicting_groups(full.data, hard=hard, minimal=False)
    named = {int(g[4:-1]) for g in first.slack_by_group if g.startswith("fov[")}
    assert named and named <= dropped
    assert r.fov.imposed == bool(r.fov.kept)
    assert r.metrics.touchdown_b3_error_deg < 0.5  # the perching rows hold whatever was dropped


def _at_points(fn, r, times=None) -> list[np.ndarray]:  # noqa: ANN001
    """Evaluate a CasADi FoV function at the report's points (or at ``times`` from the plan's
    start), independently of the report (default camera: no offset, no tilt, 70 deg)."""
    traj = r.trajectory
    t = traj.t0 + (r.fov.times if times is None else times)
    pos, acc = traj.evaluate(t, 0), traj.evaluate(t, 2)
    return evaluate_many(
        fn,
        pos[:, :3],
        pos[:, 3],
        acc[:, :3],
        np.asarray(r.qp.scenario.target.position),
        np.zeros(3),
        0.0,
        math.tan(math.radians(35.0)),
    )


def test_report_margins_match_an_independent_evaluation() -> None:
    r = planned("wall_7.5m", "osqp", True)
    front, cone = _at_points(fov_function(), r)
    assert np.allclose(r.fov.exact_margin, np.minimum(front, cone))
    assert 0.0 <= r.fov.dense_share_in_view <= 1.0
    assert r.fov.dense_min_margin <= r.fov.exact_margin.min() + 1e-12


def test_more_passes_raise_visibility_on_the_far_wall() -> None:
    s = scenario_from_flags(
        distance=7.5, planner=PlannerSettings(fov_method="passes", fov_passes=5, fallback=())
    )
    r5 = plan(s, "osqp")
    r1 = planned("wall_7.5m", "osqp", True)
    assert r5.fov.passes == 5
    assert r5.metrics.visibility_time > r1.metrics.visibility_time


def test_cli_prints_fov_state_and_kkt(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "t.json"
    assert main(["plan", "--distance", "7.5", "--fov-method", "passes", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "FoV constraint  imposed" in text and "KKT residuals" in text and "% of path" in text
    doc = json.loads(out.read_text())
    assert doc["fov"]["imposed"] is True and doc["planner"]["fov_constraint"] is True
    assert 0.0 < doc["metrics"]["visibility_time"] <= 1.0
    assert main(["plan", "--no-fov", "--out", str(out)]) == 0
    assert "FoV constraint  off" in capsys.readouterr().out
    f = tmp_path / "away.toml"
    f.write_text(
        '[start]\nyaw_deg = 180.0\n[planner]\nfov_method = "passes"\nfov_policy = "strict"\n'
        'fov_fallback = "drop-all"\n'
    )
    assert main(["plan", "--scenario", str(f), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "DROPPED" in text and "FoV conflict" in text and "fov[" in text
    # the default FoV step, the elastic SCP, says what it did
    assert main(["plan", "--distance", "3.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "elastic exact cone (SCP" in text and "snap cost x" in text
    doc = json.loads(out.read_text())
    assert doc["fov"]["method"] == "scp" and doc["planner"]["fov_method"] == "scp"
    assert doc["fov"]["scp"]["status"] in ("converged", "stalled", "max_iter")


def test_linearised_and_exact_cone_are_reported_side_by_side() -> None:
    from avp_opt.models import fov_margin_function

    r = planned("wall_7.5m", "proxsuite", True)
    (exact,) = _at_points(fov_margin_function(), r)  # the smooth margin h
    lin = r.fov.linear_margin
    assert np.allclose(r.fov.nonlinear_margin[np.array(r.fov.kept)], exact[np.array(r.fov.kept)])
    kept = np.array(r.fov.kept)
    assert np.all(np.isfinite(lin[kept]))
    dropped = np.setdiff1d(np.arange(lin.size), kept)
    assert np.all(np.isnan(lin[dropped]))
    # within the trust region the expansion is accurate to a few centimetres of margin
    err = np.abs(lin[kept] - exact[kept])
    assert err.max() < 0.05
    assert r.fov.as_dict()["linearisation_error_max_m"] == pytest.approx(err.max())
