"""Experiment ``fov-closed-loop`` (the paper's protocol for the FoV tables) in quick mode."""

from __future__ import annotations

import math

import pytest

from avp_opt.experiments import RunConfig, get_experiment, write_outputs
from avp_opt.experiments.closed_loop import EpisodeTask, scenario_for


def test_tasks_set_the_fov_step_and_the_lateral_start() -> None:
    off = scenario_for(EpisodeTask(3.5, "avp", "analytic", 0, fov="off", lateral=2.0))
    assert not off.planner.fov
    assert off.target.position[1] - off.start.position[1] == pytest.approx(2.0)
    scp = scenario_for(EpisodeTask(3.5, "avp", "analytic", 0, fov="passes", incline_deg=60.0))
    assert scp.planner.fov and scp.planner.fov_method == "passes"
    assert scp.target.inclination_deg == 60.0


def test_quick_run_counts_detected_frames_and_pairs_the_methods(tmp_path) -> None:
    out = get_experiment("fov-closed-loop").run(RunConfig(quick=True))
    assert {r["fov"] for r in out.rows} == {"off", "scp"}
    for r in out.rows:
        assert r["exit_status"] != "error", r["failed"]
        n = r["frames"]
        assert n >= 10  # about 1.8 s of flight at 10 Hz
        hits = r["frames_detected"] * n
        assert hits == pytest.approx(round(hits))  # a share of whole frames
        # the time share with the last detection successful weighs the same frames by their
        # interval: equal but for the last one
        assert abs(r["frames_detected"] - r["visibility_time"]) <= 1.0 / n + 1e-9
    off, scp = (next(r for r in out.rows if r["fov"] == m) for m in ("off", "scp"))
    gain = next(c for c in out.comparisons if "SCP - FoV off" in c.quantity)
    assert isinstance(gain.ours, float) and math.isclose(
        gain.ours, 100 * (scp["frames_detected"] - off["frames_detected"])
    )
    paths = write_outputs(out, tmp_path)
    assert set(paths) == {"csv", "md", "png"}
    assert "frames with the tag detected" in paths["md"].read_text()
