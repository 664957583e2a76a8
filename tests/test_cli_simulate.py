"""``avp-opt simulate``: the JSON contract of the issue, plots, and one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from avp_opt import cli
from avp_opt.avp import settings as avp_settings
from avp_opt.cli import main

REQUIRED = {
    "success": bool,
    "exit_status": str,
    "interception_error": dict,
    "visibility": dict,
    "tracking_rmse": dict,
    "anticipation_rmse": dict,
    "replans": int,
    "fov_dropped": int,
    "plan_latency_ms": dict,
}


def test_simulate_writes_the_metrics_json_and_every_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ep.json"
    plots = tmp_path / "plots"
    code = main(
        [
            "simulate",
            "--distance",
            "1.5",
            "--incline",
            "90",
            "--seed",
            "3",
            "--json",
            str(out),
            "--plots",
            str(plots),
        ]
    )
    text = capsys.readouterr().out
    assert code == 0, text
    assert "outcome" in text and "anticipation RMSE" in text
    doc = json.loads(out.read_text())
    for key, kind in REQUIRED.items():
        assert isinstance(doc[key], kind), key
    assert set(doc["interception_error"]) == {"lateral", "upslope", "normal"}
    assert set(doc["visibility"]) == {"time", "space"}
    assert set(doc["tracking_rmse"]) == set(doc["anticipation_rmse"]) == {"x", "y", "z"}
    assert {"p50", "p99"} <= set(doc["plan_latency_ms"])
    assert doc["detection"] == "rendered" and doc["mode"] == "avp"
    assert doc["success"] is (doc["exit_status"] == "contact" and not doc["failed_criteria"])
    assert doc["replans"] > 10
    lat = doc["interception_error"]
    assert math.hypot(lat["lateral"], lat["upslope"]) < 0.15
    names = {p.name for p in plots.iterdir()}
    assert names == {"path3d.png", "inputs.png", "body_rate.png", "visibility.png", "frames.png"}
    for p in plots.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_oneshot_analytic_from_an_example_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    example = Path(__file__).resolve().parent.parent / "examples" / "wall_3p5m.toml"
    out = tmp_path / "ep.json"
    argv = ["simulate", "--scenario", str(example), "--mode", "oneshot", "--detection"]
    code = main([*argv, "analytic", "--json", str(out)])
    assert code == 0, capsys.readouterr()
    doc = json.loads(out.read_text())
    assert doc["mode"] == "oneshot" and doc["replans"] == 0
    assert doc["anticipation_rmse"]["x"] is None  # no switch: nothing to measure


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--distance", "1.5", "--mode", "twice"],
        ["simulate", "--distance", "1.5", "--detection", "oracle"],
        ["simulate", "--distance", "-1"],
        ["simulate", "--distance", "1.5", "--noise", "-0.1"],
        ["simulate", "--distance", "1.5", "--latency", "nan"],
    ],
)
def test_simulate_bad_input_exits_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("avp-opt: error:") and err.count("\n") == 1
    assert "Traceback" not in err


def test_cli_choices_match_the_library() -> None:
    assert cli.MODES == avp_settings.MODES
    assert cli.DETECTION_MODES == avp_settings.DETECTION_MODES


def test_simulate_solver_flag_is_the_loop_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[object] = []

    def fake(scenario, settings, seed=0):  # noqa: ANN001, ANN202
        seen.append(settings.solver)
        raise SystemExit(0)

    monkeypatch.setattr(cli, "run_episode", fake)  # the name the CLI calls
    for argv, want in ((["--solver", "daqp"], "daqp"), ([], avp_settings.AvpSettings().solver)):
        with pytest.raises(SystemExit):
            main(["simulate", "--distance", "1.5", "--detection", "analytic", *argv])
        assert seen.pop() == want


def test_simulate_noise_flags_scale_the_named_model(monkeypatch: pytest.MonkeyPatch) -> None:
    """``--noise S`` multiplies every standard deviation of ``--noise-model`` by S (the rate and
    the correlation time kept); ``--noise-in control`` is the paper's protocol."""
    seen: list[object] = []

    def fake(scenario, settings, seed=0):  # noqa: ANN001, ANN202
        seen.append(settings)
        raise SystemExit(0)

    monkeypatch.setattr(cli, "run_episode", fake)  # the name the CLI calls
    base = ["simulate", "--distance", "1.5", "--detection", "analytic"]
    with pytest.raises(SystemExit):
        main(base)
    default = seen.pop()
    assert default.noise == avp_settings.VIO_NOISE and default.noise_in == "estimate"
    with pytest.raises(SystemExit):
        main([*base, "--noise", "2", "--noise-model", "white", "--noise-in", "control"])
    s = seen.pop()
    w = avp_settings.WHITE_NOISE
    assert s.noise.position_std == pytest.approx(2 * w.position_std)
    assert s.noise.attitude_std == pytest.approx(2 * w.attitude_std)
    assert s.noise.rate_hz == w.rate_hz and s.noise_in == "control"
    with pytest.raises(SystemExit):
        main([*base, "--noise", "0.5"])
    v = seen.pop().noise
    assert v.velocity_walk_std == pytest.approx(0.5 * avp_settings.VIO_NOISE.velocity_walk_std)
    assert v.correlation_time == avp_settings.VIO_NOISE.correlation_time
