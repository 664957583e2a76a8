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


def test_cells_flown_with_fewer_methods_leave_their_bars_out() -> None:
    """A lateral cell flown with FoV off and the SCP only: the summary names its two methods,
    the figure draws no bar for the others (NaN, not a zero that would read as a result)."""
    from avp_opt.experiments.fov_closed_loop import _figure, _summary

    aligned, lateral = (3.5, 90.0, 0.0), (3.5, 90.0, 2.0)
    by = {
        (aligned, "off"): [{"frames_detected": 0.4}, {"frames_detected": 0.5}],
        (aligned, "passes"): [{"frames_detected": 0.45}, {"frames_detected": 0.5}],
        (aligned, "scp"): [{"frames_detected": 0.6}, {"frames_detected": 0.7}],
        (lateral, "off"): [{"frames_detected": 0.3}, {"frames_detected": 0.2}],
        (lateral, "scp"): [{"frames_detected": 0.5}, {"frames_detected": 0.6}],
    }
    methods = ("off", "passes", "scp")
    text = _summary(by, (aligned, lateral), methods, 2, "analytic")
    assert "lateral +2 m: FoV off 25.0 %, SCP 55.0 %" in text
    fig = _figure(by, (aligned, lateral), methods)
    heights = [b.get_height() for b in fig.axes[0].patches]
    assert heights[:2] == pytest.approx([45.0, 25.0])  # FoV off, both cells
    assert heights[2] == pytest.approx(47.5) and math.isnan(heights[3])  # passes: lateral absent
