"""The three visibility experiments: fov-velocity, fov-ablation, start-offsets (paper tables
"FoV percent", "FoV ablation", "FoV lateral motion")."""

from __future__ import annotations

import csv
import math

import matplotlib
import numpy as np
import pytest

from avp_opt.cli import main
from avp_opt.experiments import (
    RunConfig,
    fov_ablation,
    fov_velocity,
    get_experiment,
    start_offsets,
    write_outputs,
)
from avp_opt.experiments.visibility import Cell, plan_cell, start_view
from avp_opt.planner import plan
from avp_opt.scenario import Perch, PlannerSettings, Vehicle, scenario_from_flags

matplotlib.use("Agg")

G = 9.81


def _cone_visible(traj, scenario, t: np.ndarray) -> np.ndarray:
    """Visibility recomputed from the conventions alone (Z-Y-X rotation from the flat outputs,
    optical axis b1 for an untilted camera at the centre of mass, half angle fov/2)."""
    flat = traj.evaluate(t, 0)
    acc = traj.evaluate(t, 2)[:, :3]
    f = acc + np.array([0.0, 0.0, G])
    b3 = f / np.linalg.norm(f, axis=1, keepdims=True)
    psi = flat[:, 3]
    b2_des = np.column_stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)])
    b1 = np.cross(b2_des, b3)
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    n_d = np.asarray(scenario.target.position) - flat[:, :3]
    front = np.sum(n_d * b1, axis=1)
    side = np.linalg.norm(n_d - front[:, None] * b1, axis=1)
    return (front > 0) & (side <= math.tan(math.radians(scenario.camera.fov_deg / 2)) * front)


def test_time_and_path_shares_match_an_independent_dense_check():
    sc = scenario_from_flags(distance=3.5, perch=Perch(v_in=2.0, v_slope=-1.0))
    row = plan_cell(Cell((("case", "x"),), sc))
    assert row["status"] == "ok" and row["case"] == "x"
    traj = plan(sc).trajectory
    t = traj.sample(40001)
    vis = _cone_visible(traj, sc, t)
    speed = np.linalg.norm(traj.evaluate(t, 1)[:, :3], axis=1)
    assert 5.0 < 100 * vis.mean() < 95.0  # a cell with the tag both in and out of view
    assert row["time_pct"] == pytest.approx(100 * vis.mean(), abs=0.2)
    path = np.trapezoid(speed, t)
    assert row["path_m"] == pytest.approx(path, rel=1e-4)
    assert row["path_pct"] == pytest.approx(100 * np.trapezoid(speed * vis, t) / path, abs=0.3)
    assert row["duration_s"] == pytest.approx(traj.duration)


def test_start_view_is_the_cone_half_angle_test():
    far = scenario_from_flags(distance=1.5, lateral=-4.0)
    seen, angle = start_view(far)
    assert not seen and angle == pytest.approx(math.degrees(math.atan2(4.0, 1.5)), abs=1e-6)
    for height in (0.8, -1.0):  # the paper's height offsets at 1.5 m: inside our 35 deg
        seen, angle = start_view(scenario_from_flags(distance=1.5, height=height))
        assert seen and angle == pytest.approx(math.degrees(math.atan2(abs(height), 1.5)))
    # the same start, camera tilted 14.3 deg down: the pad 0.8 m above is then 42 deg off axis
    tilted = scenario_from_flags(distance=1.5, height=0.8).replace(camera=start_offsets.CODE_CAMERA)
    assert not start_view(tilted)[0]


def test_lateral_offsets_of_opposite_sign_mirror_each_other():
    left, right = (
        plan_cell(Cell((), scenario_from_flags(distance=3.5, lateral=y))) for y in (0.5, -0.5)
    )
    for key in ("duration_s", "path_m", "start_off_axis_deg"):
        assert left[key] == pytest.approx(right[key], abs=1e-6)
    # the mirrored plans differ by round-off, which may move one sample (0.05 pp) of the
    # visibility grid across the cone
    for key in ("time_pct", "path_pct"):
        assert left[key] == pytest.approx(right[key], abs=0.11)
    # issue 17's target: a lateral offset costs at most 5 pp against the aligned start
    aligned = plan_cell(Cell((), scenario_from_flags(distance=3.5)))["time_pct"]
    assert left["time_pct"] >= aligned - 5.0


def test_a_planner_failure_becomes_a_row():
    sc = scenario_from_flags(distance=3.5, vehicle=Vehicle(thrust_min=1.5))  # m alpha = 1 N
    row = plan_cell(Cell((("distance_m", 3.5),), sc))
    assert row["status"] == "InfeasibleError" and "touchdown thrust" in row["detail"]
    assert math.isnan(row["time_pct"]) and math.isnan(row["path_pct"])


def test_fov_velocity_cells_share_one_duration_and_reach_the_requested_velocity():
    cells = fov_velocity._cells(quick=True)
    assert len({c.scenario.planner.duration for c in cells}) == 1
    rows = [plan_cell(c) for c in cells[:2]]
    for c, r in zip(cells, rows, strict=False):
        m = plan(c.scenario).metrics
        assert r["duration_s"] == pytest.approx(c.scenario.planner.duration)
        assert m.v_in == pytest.approx(c.scenario.perch.v_in, abs=1e-5)
    assert len(fov_velocity.PAPER) == 18 and fov_velocity.PAPER[(0.0, -2.0)] == (77.5, 83.7)


def test_fov_ablation_quick_rows_equal_the_planner_with_and_without_fov(tmp_path):
    out = get_experiment("fov-ablation").run(RunConfig(quick=True))
    # the paper's four cases, then the baselines (passes, look-at) with v fixed
    assert len(out.rows) == 4 + len(fov_ablation.BASELINES)
    default = PlannerSettings().fov_method
    assert sorted(r["method"] for r in out.rows) == sorted(
        ["off", "off", default, default, *fov_ablation.BASELINES]
    )
    for row in out.rows:
        fixed = row["velocity"] == "fixed"
        sc = scenario_from_flags(
            distance=row["distance_m"],
            perch=fov_ablation.FIXED if fixed else fov_ablation.FREE,
            planner=PlannerSettings(fov=row["fov"], fov_method=row["method"])
            if row["fov"]
            else PlannerSettings(fov=False),
        )
        m = plan(sc).metrics
        assert row["time_pct"] == pytest.approx(100 * m.visibility_time)
        assert row["path_pct"] == pytest.approx(100 * m.visibility_space)
        assert (row["fov_points"] == 0) == (not row["fov"])
        assert (row["paper_time_pct"], row["paper_path_pct"]) == fov_ablation.PAPER[
            (row["fov"], fixed)
        ][3.5]
    by = {(r["method"], r["velocity"]): r for r in out.rows}
    best = by[(default, "fixed")]["best_time_pct"]
    # the best found is at least every plan the search saw (the planner's own among them)
    assert best >= by[(default, "fixed")]["time_pct"] - 1e-9
    # issue 17's one-shot target: the default FoV step at least 12 pp over FoV off
    assert by[(default, "fixed")]["time_pct"] >= by[("off", "fixed")]["time_pct"] + 12.0
    paths = write_outputs(out, tmp_path)
    assert set(paths) == {"csv", "md", "png"} and all(p.stat().st_size > 0 for p in paths.values())
    with paths["csv"].open() as fh:
        assert len(list(csv.DictReader(fh))) == len(out.rows)
    md = paths["md"].read_text()
    assert "82 / 76 %" in md  # the paper's FoV on, v fixed, 3.5 m
    assert "best time in view found (achievable, not a bound)" in md


def test_start_offsets_quick_marks_the_paper_dashes(tmp_path):
    out = get_experiment("start-offsets").run(RunConfig(quick=True))
    assert {(r["s2_m"], r["s3_m"]) for r in out.rows} == {(0, 0), (0.5, 0), (-0.5, 0), (0, 1)}
    methods = {r["method"] for r in out.rows}
    assert methods == {PlannerSettings().fov_method, *start_offsets.BASELINES}
    # the baselines on the lateral offsets (s3 = 0) only
    assert all(r["s3_m"] == 0 for r in out.rows if r["method"] in start_offsets.BASELINES)
    assert all(r["start_in_view"] and r["status"] == "ok" for r in out.rows)
    md = write_outputs(out, tmp_path)["md"].read_text()
    assert "mirror results" in md and "3.5 m, s2 +0.5, s3 +0" in md
    # the full grid's dashes: the 1.5 m starts at +-4 m are outside the cone, as the paper says
    dashes = [k for k, v in start_offsets.PAPER.items() if v[1.5] is None]
    assert sorted(dashes) == [(-4.0, 0.0), (0.0, -0.8), (0.0, 1.0), (4.0, 0.0)]
    for s2 in (4.0, -4.0):
        assert not start_view(scenario_from_flags(distance=1.5, lateral=-s2))[0]


def test_cli_quick_fov_velocity_writes_its_files(tmp_path):
    assert main(["experiment", "fov-velocity", "--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "fov-velocity.md").read_text()
    assert "65.5 / 70.3 %" in text and "Spearman" in text
    with (tmp_path / "fov-velocity.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {(r["v_in_mps"], r["v_slope_mps"]) for r in rows} == {
        ("0.0", "free"),
        ("2.0", "free"),
        ("0.0", "-2"),
        ("2.0", "-2"),
    }
    assert (tmp_path / "fov-velocity.png").stat().st_size > 0
