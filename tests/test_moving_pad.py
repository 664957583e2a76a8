"""A moving pad (issue 21): the optional ``[target] velocity`` and ``yaw_rate_deg`` of
conventions.md, validated like every other field, recorded in the trajectory file's ``target``
block, set by ``--pad-velocity`` / ``--pad-yaw-rate``; the planner meets a translating pad in
its frame; a rotating pad, and every other path that reads the touchdown point (the NLPs, the
OCP export), refuse it with a typed error instead of aiming at the pad's start pose (the
simulator's moving pad: tests/test_moving_pad_loop.py)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from avp_opt.errors import ScenarioError
from avp_opt.planner import plan
from avp_opt.scenario import G, load_scenario, scenario_from_flags
from avp_opt.trajectory import scenario_blocks


def _toml(tmp_path, target_lines: str):
    path = tmp_path / "moving.toml"
    path.write_text("[target]\nposition = [3.5, 0.0, 1.5]\n" + target_lines)
    return path


def test_the_file_keys_load_and_default_to_a_static_pad(tmp_path):
    static = load_scenario(_toml(tmp_path, ""))
    assert not static.moving and static.target.velocity == (0.0, 0.0, 0.0)
    moving = load_scenario(_toml(tmp_path, "velocity = [0.0, 1.0, 0.0]\nyaw_rate_deg = 10.0\n"))
    assert moving.moving
    assert moving.target.velocity == (0.0, 1.0, 0.0) and moving.target.yaw_rate_deg == 10.0
    spinning = load_scenario(_toml(tmp_path, "yaw_rate_deg = -5.0\n"))
    assert spinning.moving  # a rotation alone moves the pad's axes


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        ("velocity = [1.0, 2.0]\n", "target.velocity must be a list of 3 numbers"),
        ("velocity = [1.0, nan, 0.0]\n", r"target.velocity\[1\]"),
        ("velocity = [150.0, 0.0, 0.0]\n", "at most 100 m/s"),
        ('yaw_rate_deg = "fast"\n', "target.yaw_rate_deg"),
        ("speed = 1.0\n", "unknown key 'target.speed'"),
    ],
)
def test_bad_motion_is_a_scenario_error(tmp_path, lines, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_toml(tmp_path, lines))


def test_the_trajectory_target_block_records_the_motion_only_when_moving():
    static = scenario_from_flags(distance=3.5)
    assert "velocity" not in scenario_blocks(static)["target"]
    moving = scenario_from_flags(distance=3.5, pad_velocity=(0.0, -1.0, 0.0), pad_yaw_rate_deg=3)
    block = scenario_blocks(moving)["target"]
    assert block["velocity"] == [0.0, -1.0, 0.0] and block["yaw_rate_deg"] == 3.0
    # position and axes are those at t0: the static pad's
    assert block["position"] == scenario_blocks(static)["target"]["position"]
    assert block["normal"] == scenario_blocks(static)["target"]["normal"]
    json.dumps(block)  # JSON as written


@pytest.mark.parametrize("velocity", [(0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.5, -0.5, 0.2)])
def test_a_translating_pad_is_met_where_it_is_at_touchdown(velocity):
    """Checked on the world-frame trajectory alone: it starts at the start state (the world
    velocity), ends on the pad's position at touchdown, with the impact velocity relative to
    the pad and b3 on its normal; and it is the pad-frame plan moved by the pad's motion."""
    sc = scenario_from_flags(distance=3.5, pad_velocity=velocity)
    res = plan(sc)
    traj = res.trajectory
    vp = np.asarray(velocity)
    pad = sc.pad
    T, tf = traj.duration, traj.t_final
    np.testing.assert_allclose(traj.evaluate(traj.t0, 0)[:3], sc.start.position, atol=1e-6)
    np.testing.assert_allclose(traj.evaluate(traj.t0, 1)[:3], sc.start.velocity, atol=1e-6)
    pad_at_touchdown = np.asarray(sc.target.position) + vp * T
    np.testing.assert_allclose(traj.evaluate(tf, 0)[:3], pad_at_touchdown, atol=1e-5)
    v_rel = traj.evaluate(tf, 1)[:3] - vp
    assert -v_rel @ pad.normal == pytest.approx(sc.perch.v_in, abs=1e-5)
    assert v_rel @ pad.upslope == pytest.approx(sc.perch.v_slope, abs=1e-5)
    a_f = traj.evaluate(tf, 2)[:3]
    np.testing.assert_allclose(a_f, sc.perch.alpha * pad.normal - [0.0, 0.0, G], atol=1e-5)
    # the metrics are the pad frame's: the touchdown and impact relative to the pad
    m = res.metrics
    assert m.touchdown_position_error_m < 1e-5 and m.v_in == pytest.approx(sc.perch.v_in, abs=1e-5)
    # the same plan as the static request of the pad frame at the duration of the search's
    # final plan (tests/test_duration_search.py), moved: a Galilean change of frame
    chosen = traj.meta["planner"]["duration_search"]["final"]["requested_s"]
    pad_frame = sc.in_pad_frame()
    pinned = dataclasses.replace(pad_frame.planner, duration=chosen)
    rel = plan(pad_frame.replace(planner=pinned)).trajectory
    t = traj.sample(50)
    for order, shift in ((0, vp[None, :] * (t - traj.t0)[:, None]), (1, vp[None, :]), (2, 0.0)):
        np.testing.assert_allclose(
            traj.evaluate(t, order)[:, :3], rel.evaluate(t, order)[:, :3] + shift, atol=1e-9
        )
    # and the file records the motion
    assert traj.to_dict()["target"]["velocity"] == list(velocity)


def test_a_rotating_pad_and_the_other_paths_refuse_a_moving_pad():
    spinning = scenario_from_flags(distance=3.5, pad_yaw_rate_deg=5.0)
    with pytest.raises(ScenarioError, match="rotating pad"):
        plan(spinning)
    moving = scenario_from_flags(distance=3.5, pad_velocity=(0.0, 0.5, 0.0))
    with pytest.raises(ScenarioError, match="does not support a moving pad"):
        _ = moving.touchdown_position
    from avp_opt.formulations.nlp import build_discrete_nlp

    with pytest.raises(ScenarioError, match="does not support a moving pad"):
        build_discrete_nlp(moving, 1.8, 0.05)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "avp_opt.cli", *args], capture_output=True, text=True
    )


@pytest.mark.parametrize(
    ("flags", "match"),
    [
        (("--pad-velocity", "0,1"), "--pad-velocity takes three comma-separated numbers"),
        (("--pad-velocity", "0,x,0"), "--pad-velocity takes three comma-separated numbers"),
        (("--pad-yaw-rate", "10"), "rotating pad"),
        (("--pad-yaw-rate", "nan"), "target.yaw_rate_deg"),
    ],
)
def test_cli_motion_flags_fail_in_one_line(tmp_path, flags, match):
    proc = _cli("plan", "--distance", "3.5", "--out", str(tmp_path / "t.json"), *flags)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], proc.stderr


def test_the_simulator_refuses_a_rotating_pad_before_flying():
    from avp_opt.avp import run_episode

    spinning = scenario_from_flags(distance=3.5).replace(
        target=dataclasses.replace(scenario_from_flags(distance=3.5).target, yaw_rate_deg=5.0)
    )
    with pytest.raises(ScenarioError, match="rotating pad"):
        run_episode(spinning)


def test_cli_plans_onto_a_translating_pad(tmp_path):
    out = tmp_path / "t.json"
    proc = _cli("plan", "--distance", "3.5", "--pad-velocity", "0,0.5,0", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["target"]["velocity"] == [0.0, 0.5, 0.0] and doc["target"]["yaw_rate_deg"] == 0.0


def test_the_view_of_a_moving_tag_is_the_pad_frame_view():
    """The world-frame trajectory seen against the moving tag, and the pad-frame trajectory
    against the still one: the same margins at every time (the relative geometry is the same)."""
    from avp_opt.metrics import fov_margins

    sc = scenario_from_flags(distance=3.5, pad_velocity=(0.0, 1.0, 0.0))
    traj = plan(sc).trajectory
    rel = sc.in_pad_frame()
    back = traj.drifted(-np.asarray(sc.target.velocity), traj.t0, rel)
    t = traj.sample(101)
    for got, want in zip(fov_margins(traj, sc, t), fov_margins(back, rel, t), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-9)
