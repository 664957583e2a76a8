"""The episode file's log (``avp_opt.episode/1``), its loader, the interactive viewer
(``avp_opt.view``, ``avp-opt view``) and the fitted matplotlib 3-D axes.

Episodes are short (1.5 m) with the analytic detector; every check compares with an independent
computation (the physics-rate samples, the in-memory plans, the project's own FoV test, the
thrust from the flat outputs), not with numbers the code under test produced."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from avp_opt.avp import AvpSettings, EpisodeResult, run_episode
from avp_opt.avp.episode_file import episode_from_dict, load_episode
from avp_opt.avp.plots import plot_episode
from avp_opt.cli import main
from avp_opt.errors import ScenarioError
from avp_opt.metrics import visibility
from avp_opt.planner import plan
from avp_opt.plotting import plot_trajectory
from avp_opt.scenario import Camera, G, Scenario, scenario_from_flags
from avp_opt.trajectory import Trajectory, load_trajectory
from avp_opt.view import view_figure, write_view
from avp_opt.view.episode import FLOWN
from avp_opt.view.traces import frustum_points
from avp_opt.view.trajectory import PLANNED
from avp_opt.viewpoint import PadPose, fitted_box, view_direction

FAST = AvpSettings(detection="analytic", keep_frames=0)


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return scenario_from_flags(distance=1.5, incline_deg=90.0)


@pytest.fixture(scope="module")
def episode(scenario: Scenario) -> EpisodeResult:
    return run_episode(scenario, FAST, seed=3)


@pytest.fixture(scope="module")
def doc(episode: EpisodeResult) -> dict[str, Any]:
    # through strict JSON, as the file holds it
    return dict(json.loads(json.dumps(episode.as_dict(log=True), allow_nan=False)))


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory: pytest.TempPathFactory, doc: dict[str, Any]) -> Path:
    path = tmp_path_factory.mktemp("episode") / "episode.json"
    path.write_text(json.dumps(doc, indent=2))
    return path


@pytest.fixture(scope="module")
def trajectory_file(tmp_path_factory: pytest.TempPathFactory, scenario: Scenario) -> Path:
    path = tmp_path_factory.mktemp("trajectory") / "traj.json"
    plan(scenario).trajectory.save(path)
    return path


def _trace(fig: Any, name: str) -> Any:
    found = [t for t in fig.data if t.name == name]
    assert len(found) == 1, [t.name for t in fig.data]
    return found[0]


def _xyz(trace: Any) -> np.ndarray:
    """A 3-D trace's points, m, shape (K, 3) (a gap as a NaN row)."""
    cols = [[np.nan if v is None else v for v in getattr(trace, axis)] for axis in "xyz"]
    return np.column_stack([np.asarray(c, float) for c in cols])


# -- the log ----------------------------------------------------------------------------------
def test_the_log_holds_the_physics_samples_decimated_with_the_last_kept(
    episode: EpisodeResult, doc: dict[str, Any]
) -> None:
    lg, log = episode.log, doc["log"]
    n = len(lg.t)
    stride = round(1.0 / (50.0 * FAST.dt))  # 50 Hz from 1 ms steps
    idx = list(range(0, n, stride))
    if idx[-1] != n - 1:
        idx.append(n - 1)
    assert log["t"] == [lg.t[i] for i in idx]
    assert log["t"][-1] == lg.t[-1]
    assert np.array_equal(log["position"], np.asarray(lg.x)[idx])
    assert np.array_equal(log["velocity"], np.asarray(lg.v)[idx])
    assert np.array_equal(np.reshape(log["R"], (-1, 3, 3)), np.asarray(lg.R)[idx])
    assert np.array_equal(log["tau"], np.asarray(lg.tau)[idx])
    assert log["rate_hz"] == pytest.approx(50.0)
    assert np.allclose(np.diff(log["t"][:-1]), 1.0 / 50.0)


def test_the_logged_attitudes_are_rotations(doc: dict[str, Any]) -> None:
    R = np.reshape(doc["log"]["R"], (-1, 3, 3))
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_every_logged_plan_is_a_trajectory_file_that_flies_the_same_path(
    episode: EpisodeResult, doc: dict[str, Any], tmp_path: Path
) -> None:
    plans = doc["log"]["replans"]
    flown = episode.log.trajectories
    assert len(plans) == len(flown) == episode.replans + 1  # the first plan and every switch
    assert [p["t"] for p in plans] == [0.0, *episode.log.switch_times]
    for k, (item, traj) in enumerate(zip(plans, flown, strict=True)):
        path = tmp_path / f"plan{k}.json"
        path.write_text(json.dumps(item["trajectory"]))
        back = load_trajectory(path)  # the trajectory file's own loader
        t = np.linspace(traj.t0, traj.t_final, 57)
        assert np.allclose(back.evaluate(t), traj.evaluate(t), rtol=0, atol=1e-12)
        assert back.meta["target"]["position"] == pytest.approx(
            list(traj.scenario.target.position)  # the pad estimate it aimed at
        )
        assert item["t_planned"] <= item["t"]


def test_every_detection_tick_is_logged_with_its_world_frame_measurement(
    episode: EpisodeResult, doc: dict[str, Any], scenario: Scenario
) -> None:
    dets = doc["log"]["detections"]
    assert [(d["t"], d["detected"]) for d in dets] == episode.log.detections
    seen = [d for d in dets if d["detected"]]
    assert len(seen) == len(episode.log.observations) > 0
    for d, obs in zip(seen, episode.log.observations, strict=True):
        assert np.array_equal(d["pad_position"], obs.position)
        assert np.array_equal(d["pad_normal"], obs.normal)
        # the analytic detector's world-frame pad: near the true one
        assert np.linalg.norm(np.subtract(d["pad_position"], scenario.target.position)) < 0.2
        assert np.dot(d["pad_normal"], scenario.pad.normal) > math.cos(math.radians(20))
    assert all(
        d["pad_position"] is None and d["pad_normal"] is None for d in dets if not d["detected"]
    )


def test_the_log_carries_the_pad_camera_and_scenario_flown(
    episode: EpisodeResult, doc: dict[str, Any], episode_file: Path
) -> None:
    log = doc["log"]
    assert log["pad"]["position"] == list(episode.scenario.target.position)
    assert np.allclose(log["pad"]["normal"], episode.scenario.pad.normal)
    assert log["camera"]["fov_deg"] == episode.scenario.camera.fov_deg
    back = load_episode(episode_file)
    assert back.log is not None
    assert back.log.scenario == episode.scenario  # the flown one: with the flight limits
    assert back.log.camera == episode.scenario.camera
    assert np.array_equal(back.log.position, log["position"])
    assert back.log.R.shape == (len(log["t"]), 3, 3)
    assert len(back.log.replans) == len(log["replans"])


def test_the_metrics_alone_by_default_and_the_file_stays_small(
    episode: EpisodeResult, doc: dict[str, Any]
) -> None:
    plain = episode.as_dict()
    assert "log" not in plain  # what other callers store does not grow
    assert {k: v for k, v in doc.items() if k != "log"} == json.loads(json.dumps(plain))
    assert len(json.dumps(doc, indent=2)) < 2_000_000


def test_a_hovering_oneshot_logs_its_one_plan_not_the_hold(scenario: Scenario) -> None:
    s = dataclasses.replace(FAST, mode="oneshot", oneshot_hover_s=0.2)
    r = run_episode(scenario, s, seed=1)
    plans = r.as_dict(log=True)["log"]["replans"]
    assert len(r.log.trajectories) == 2  # the hold, then the plan
    assert len(plans) == 1
    assert plans[0]["t"] == pytest.approx(0.2) and plans[0]["t_planned"] == pytest.approx(0.2)
    back = Trajectory.from_dict(plans[0]["trajectory"])
    t = r.log.trajectories[1].sample(31)
    assert np.allclose(back.evaluate(t), r.log.trajectories[1].evaluate(t), rtol=0, atol=1e-12)


# -- the loader's errors ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d.update(schema="avp_opt.episode/9"), "schema must be"),
        (lambda d: d.pop("replans"), "missing required keys ['replans']"),
        (lambda d: d["log"]["position"].pop(), "log.position must be a"),
        (lambda d: d["log"]["R"][0].append(1.0), "log.R must be a"),
        (lambda d: d["log"]["replans"][1]["trajectory"].pop("segments"), "replans[1].trajectory"),
        (lambda d: d["log"]["detections"][0].update(detected="yes"), "detected must be"),
    ],
)
def test_a_malformed_episode_is_one_readable_error(
    doc: dict[str, Any], change: Any, words: str
) -> None:
    bad = json.loads(json.dumps(doc))
    change(bad)
    with pytest.raises(ScenarioError) as e:
        episode_from_dict(bad, "ep.json")
    assert words in str(e.value) and "\n" not in str(e.value)


# -- the figures ------------------------------------------------------------------------------
def test_the_episode_figure_draws_the_logged_path_and_a_step_per_plan(
    episode_file: Path, doc: dict[str, Any]
) -> None:
    fig = view_figure(episode_file)
    flown = _trace(fig, FLOWN)
    assert np.array_equal(_xyz(flown), doc["log"]["position"])
    plans = doc["log"]["replans"]
    assert len(fig.layout.sliders[0].steps) == len(plans) == len(fig.frames)
    assert fig.layout.scene.aspectmode == "data"
    names = [t.name for t in fig.data]
    k = len(plans) // 2  # one step: the plan switched to then, and the path flown up to then
    frame = {names[i]: tr for i, tr in zip(fig.frames[k].traces, fig.frames[k].data, strict=True)}
    traj = Trajectory.from_dict(plans[k]["trajectory"])
    shown = _xyz(frame["plan switched to at the slider's time"])
    assert np.allclose(shown[0], traj.evaluate(traj.t0)[:3])
    assert np.allclose(shown[-1], traj.evaluate(traj.t_final)[:3])
    upto = _xyz(frame["flown up to the slider's time"])
    t = np.asarray(doc["log"]["t"])
    assert np.array_equal(upto, np.asarray(doc["log"]["position"])[t <= plans[k]["t"] + 1e-9])


def test_the_viewer_of_an_episode_result_matches_its_file(
    episode: EpisodeResult, episode_file: Path
) -> None:
    a, b = view_figure(episode), view_figure(episode_file)
    assert np.array_equal(_xyz(_trace(a, FLOWN)), _xyz(_trace(b, FLOWN)))


def test_the_page_is_self_contained(episode_file: Path, tmp_path: Path) -> None:
    out = write_view(episode_file, tmp_path / "deep" / "ep.html")
    html = out.read_text("utf-8")
    assert html.lstrip().lower().startswith("<!doctype html>") or "<html>" in html[:200]
    assert "plotly.js v" in html and len(html) > 1_000_000  # the library inlined
    assert not re.search(r"<script[^>]*\ssrc\s*=", html)  # nothing fetched


def test_the_trajectory_figure_draws_the_plan_its_view_and_its_thrust(
    trajectory_file: Path, scenario: Scenario
) -> None:
    traj = load_trajectory(trajectory_file)
    fig = view_figure(trajectory_file, scenario)
    assert fig.layout.scene.aspectmode == "data"
    path = _xyz(_trace(fig, PLANNED))
    assert np.allclose(path[0], scenario.start.position, atol=1e-9)
    assert np.allclose(path[-1], traj.evaluate(traj.t_final)[:3])
    # thrust from the flat outputs: m |a + g e3|
    thrust = _trace(fig, "thrust, N")
    t = np.asarray(thrust.x, float) + traj.t0
    a = traj.evaluate(t, 2)[:, :3] + np.array([0.0, 0.0, G])
    assert np.allclose(thrust.y, scenario.vehicle.mass * np.linalg.norm(a, axis=1), rtol=1e-9)
    v = scenario.vehicle
    assert list(_trace(fig, f"thrust_max {v.thrust_max:g} N").y) == [v.thrust_max] * 2
    assert list(_trace(fig, f"thrust_min {v.thrust_min:g} N").y) == [v.thrust_min] * 2
    # the "in view" part is where the project's own FoV test says the pad is in the cone
    seen = np.all(np.isfinite(_xyz(_trace(fig, "pad in the camera's cone"))), axis=1)
    times = np.linspace(traj.t0, traj.t_final, path.shape[0])
    assert np.array_equal(seen, visibility(traj, scenario, times))


def test_the_frustum_is_the_pinhole_cameras_view() -> None:
    cam = Camera(fov_deg=70.0, tilt_deg=0.0, offset=(0.1, 0.0, 0.0), resolution=(640, 480))
    x = np.array([1.0, 2.0, 3.0])
    pts = frustum_points(cam, x, np.eye(3), depth=2.0)
    corners = pts[:4]
    apex = x + np.array([0.1, 0.0, 0.0])
    assert np.allclose(pts[5], apex)
    assert np.allclose(corners[:, 0], apex[0] + 2.0)  # the optical axis is the body's x
    half_w = 2.0 * math.tan(math.radians(35.0))  # the horizontal FoV is fov_deg
    assert np.allclose(np.sort(np.unique(np.round(corners[:, 1] - apex[1], 12))), [-half_w, half_w])
    assert np.allclose(np.abs(corners[:, 2] - apex[2]), half_w * 480 / 640)


def test_a_moving_pad_is_drawn_where_it_goes(tmp_path: Path) -> None:
    sc = scenario_from_flags(distance=1.5, incline_deg=90.0, pad_velocity=(0.2, 0.1, 0.0))
    r = run_episode(sc, FAST, seed=0)
    fig = view_figure(r)
    motion = _xyz(_trace(fig, "pad centre's motion"))
    t = np.linspace(0.0, r.log.t[-1], motion.shape[0])
    expected = np.asarray(sc.target.position) + t[:, None] * np.array([0.2, 0.1, 0.0])
    assert np.allclose(motion, expected)
    assert any(t.name == "pad at the slider's time" for t in fig.frames[-1].data)
    assert (tmp_path / "path3d.png") in plot_episode(r, sc, tmp_path)  # the pad at both ends


# -- the command line -------------------------------------------------------------------------
def test_view_writes_a_page_of_an_episode_and_of_a_trajectory(
    episode_file: Path, trajectory_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    example = Path(__file__).resolve().parents[1] / "examples" / "wall_3p5m.toml"
    for src, extra in ((episode_file, []), (trajectory_file, ["--scenario", str(example)])):
        out = tmp_path / f"{src.stem}.html"
        code = main(["view", str(src), "--out", str(out), *extra])
        text = capsys.readouterr()
        assert code == 0, text.err
        assert out.stat().st_size > 1_000_000 and str(out) in text.out


def test_simulate_json_holds_the_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ep.json"
    argv = ["simulate", "--distance", "1.5", "--detection", "analytic", "--json", str(out)]
    assert main(argv) == 0, capsys.readouterr().err

    def no_nan(text: str) -> None:
        raise AssertionError(f"non-finite {text} in the episode file")

    doc = json.loads(out.read_text(), parse_constant=no_nan)
    assert episode_from_dict(doc).log is not None
    assert len(doc["log"]["replans"]) == doc["replans"] + 1


@pytest.mark.parametrize("kind", ["missing", "not-json", "wrong-schema", "a-list", "no-log"])
def test_view_of_a_bad_file_is_one_line_and_a_nonzero_exit(
    kind: str, tmp_path: Path, doc: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "in.json"
    if kind == "not-json":
        src.write_text("{ not json")
    elif kind == "wrong-schema":
        src.write_text(json.dumps({"schema": "avp_opt.scenario/1", "t0": 0}))
    elif kind == "a-list":
        src.write_text("[1, 2]")
    elif kind == "no-log":
        src.write_text(json.dumps({k: v for k, v in doc.items() if k != "log"}))
    code = main(["view", str(src), "--out", str(tmp_path / "out.html")])
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("avp-opt: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert not (tmp_path / "out.html").exists()


# -- the matplotlib axes ----------------------------------------------------------------------
def test_the_view_looks_at_the_approach_plane_from_its_side() -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=60.0, azimuth_deg=40.0)
    pad = PadPose.from_scenario(sc)
    d = np.array([math.cos(math.radians(40.0)), math.sin(math.radians(40.0)), 0.0])
    assert np.allclose(pad.approach, d)
    w = view_direction(pad, elevation_deg=20.0, behind_deg=30.0)
    b, e = math.radians(30.0), math.radians(20.0)
    horizontal = -math.cos(b) * np.cross([0.0, 0.0, 1.0], d) - math.sin(b) * d
    assert np.allclose(w, math.cos(e) * horizontal + math.sin(e) * np.array([0.0, 0.0, 1.0]))


def test_a_flat_path_gets_a_fitted_box_at_one_scale() -> None:
    wall = scenario_from_flags(distance=3.5, incline_deg=90.0)
    traj = plan(wall).trajectory
    fig = plot_trajectory(traj, wall)
    ax = fig.axes[0]
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect(), float)
    assert np.allclose(aspect / aspect.max(), spans / spans.max())  # one scale on every axis
    pos = traj.evaluate(traj.sample(200))[:, :3]
    assert spans[0] >= np.ptp(pos[:, 0]) and spans[2] >= np.ptp(pos[:, 2])
    assert spans[2] < 0.6 * spans[0]  # not a cube around a 3.5 m long, flat swoop
    lo, hi = fitted_box(np.zeros((2, 3)))
    assert np.all(hi - lo > 0.0)  # a degenerate path still gets a box


def test_the_episode_plots_are_written(episode: EpisodeResult, tmp_path: Path) -> None:
    assert episode.scenario is not None
    paths = plot_episode(episode, episode.scenario, tmp_path)
    assert tmp_path / "path3d.png" in paths
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_episode_ended_at_the_start_is_read_back_and_not_drawn() -> None:
    away = scenario_from_flags(distance=1.5, incline_deg=90.0, start=(0.0, 0.0, 1.5))
    away = away.replace(start=dataclasses.replace(away.start, yaw_deg=180.0))  # facing away
    r = run_episode(away, FAST, seed=0)
    assert r.exit_status.value == "no_detection"
    doc = json.loads(json.dumps(r.as_dict(log=True), allow_nan=False))
    back = episode_from_dict(doc, "ep.json")
    assert back.log is not None and back.log.t.size == 0 and back.log.position.shape == (0, 3)
    with pytest.raises(ScenarioError, match="no samples"):
        view_figure(doc)


def test_the_episode_file_holds_the_settings_that_reproduce_it(scenario: Scenario) -> None:
    """conventions.md: the episode file has "the settings and seed that reproduce it"; flying
    the scenario again with the settings rebuilt from the file gives the same episode."""
    settings = dataclasses.replace(FAST, replan_hz=20.0, stop_before_s=0.25)
    first = run_episode(scenario, settings, seed=5)
    doc = json.loads(json.dumps(first.as_dict(), allow_nan=False))
    stored = doc["settings"]
    assert stored == json.loads(json.dumps(dataclasses.asdict(settings), allow_nan=False))
    nested = {f.name: f.type for f in dataclasses.fields(AvpSettings)}
    rebuilt = dataclasses.replace(
        AvpSettings(),
        **{
            k: v
            for k, v in stored.items()
            if k in nested and not isinstance(v, (dict, list)) and v is not None
        },
        noise=type(settings.noise)(**stored["noise"]),
        criteria=type(settings.criteria)(**stored["criteria"]),
    )
    again = run_episode(scenario, rebuilt, seed=doc["seed"])
    assert again.replans == first.replans
    assert again.interception_error == pytest.approx(first.interception_error, abs=1e-6)
