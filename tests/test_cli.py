"""The avp-opt command line: the happy path and every documented error path."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from avp_opt.cli import main

EXAMPLES = Path(__file__).parents[1] / "examples"
DATA = Path(__file__).parent / "data"


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_from_flags_writes_json_and_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, png = tmp_path / "t.json", tmp_path / "t.png"
    code, stdout, err = _run(
        ["plan", "--distance", "3.5", "--incline", "90", "--out", str(out), "--plot", str(png)],
        capsys,
    )
    assert code == 0, err
    for word in ("duration", "thrust", "b3 error", "solver", "build", "time extensions"):
        assert word in stdout
    doc = json.loads(out.read_text())
    assert doc["schema"] == "avp_opt.trajectory/1"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


@pytest.mark.parametrize("solver", ["proxsuite", "daqp", "piqp", "cvxpy"])
def test_plan_from_example_file_with_other_solvers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], solver: str
) -> None:
    out = tmp_path / "t.json"
    code, _, err = _run(
        [
            "plan",
            "--scenario",
            str(EXAMPLES / "ramp_60deg_lateral.toml"),
            "--solver",
            solver,
            "--out",
            str(out),
            "--no-fov",
        ],
        capsys,
    )
    assert code == 0, err
    assert json.loads(out.read_text())["solver"]["name"] == solver


def test_free_velocity_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "t.json"
    code, _, err = _run(["plan", "--v-slope", "free", "--v-in", "0.5", "--out", str(out)], capsys)
    assert code == 0, err
    assert json.loads(out.read_text())["metrics"]["v_in"] == pytest.approx(0.5, abs=1e-6)


BAD_FILES = {
    "unknown key": "[target]\nposition = [3.5, 0, 1.5]\nfoo = 1\n",
    "inclination": "[target]\ninclination_deg = 91.0\n",
    "nan": "[perch]\nalpha = nan\n",
    "start inside pad": "[start]\nposition = [3.5, 0.0, 1.5]\n",
    "negative mass": "[vehicle]\nmass = -0.25\n",
    "not toml": "[target\nposition = 3\n",
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_scenario_files_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(BAD_FILES[name])
    code, _, err = _run(["plan", "--scenario", str(f), "--out", str(tmp_path / "t.json")], capsys)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("avp-opt: error:")
    assert "Traceback" not in err
    assert not (tmp_path / "t.json").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "--solver", "gurobi9", "--out", "x.json"],
        ["plan", "--scenario", str(DATA / "bad_fallback.toml"), "--out", "x.json"],
        ["plan", "--scenario", "/no/such/file.toml", "--out", "x.json"],
        ["plan", "--distance", "nan", "--out", "x.json"],
        ["plan", "--incline", "120", "--out", "x.json"],
        ["plan", "--distance", "abc", "--out", "x.json"],
        ["plan", "--v-in", "fast", "--out", "x.json"],
        [
            "plan",
            "--scenario",
            str(EXAMPLES / "wall_3p5m.toml"),
            "--distance",
            "2",
            "--out",
            "x.json",
        ],
        ["plan"],
    ],
)
def test_bad_flags_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    argv = [a if a != "x.json" else str(tmp_path / "x.json") for a in argv]
    code, _, err = _run(argv, capsys)
    assert code == 2
    assert err.startswith("avp-opt: error:") and err.count("\n") == 1
    assert "Traceback" not in err
    if "--scenario" in argv and "no/such" not in argv[argv.index("--scenario") + 1]:
        assert "not found" not in err  # the file exists: the error is about its content


@pytest.mark.parametrize(
    "extra,message",
    [
        ("[vehicle]\nthrust_max = 2.0\n", "too weak to hover"),
        ("[vehicle]\nthrust_max = 3.0\n[planner]\nmax_extensions = 2\n", "still violated"),
    ],
)
def test_infeasible_requests_exit_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: str, message: str
) -> None:
    f = tmp_path / "s.toml"
    f.write_text("[perch]\nv_in = 0.3\nv_slope = -2.0\n" + extra)
    code, _, err = _run(["plan", "--scenario", str(f), "--out", str(tmp_path / "t.json")], capsys)
    assert code == 3
    assert message in err and err.count("\n") == 1


def test_console_script_help() -> None:
    exe = Path(sys.executable).parent / "avp-opt"
    for argv in ([str(exe), "--help"], [str(exe), "plan", "--help"]):
        res = subprocess.run(argv, capture_output=True, text=True, check=True, timeout=60)
        assert "usage" in res.stdout
    plan_help = subprocess.run([str(exe), "plan", "--help"], capture_output=True, text=True).stdout
    for flag, unit in (
        ("--distance", "m"),
        ("--incline", "deg"),
        ("--v-in", "m/s"),
        ("--duration", "s"),
    ):
        assert flag in plan_help and unit in plan_help


def test_infeasible_qp_exits_3_naming_groups(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(
        ["plan", "--segments", "1", "--degree", "7", "--no-fov", "--out", str(tmp_path / "t.json")],
        capsys,
    )
    assert code == 3 and err.count("\n") == 1
    assert "attitude_window" in err and "start" in err


def test_fov_policy_help_states_the_progress_share() -> None:
    import argparse

    from avp_opt.cli import build_parser
    from avp_opt.formulations.fov import PROGRESS_SHARE

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name in ("plan", "simulate"):
        helps = {o: a.help or "" for a in sub.choices[name]._actions for o in a.option_strings}
        assert f"by {PROGRESS_SHARE:g} times the most" in helps["--fov-policy"]


def test_simulate_passes_fov_fallback_to_the_loop(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import avp_opt.cli
    from avp_opt.avp import AvpSettings

    seen: list[AvpSettings] = []

    class _Result:
        def table(self) -> str:
            return "episode"

    def fake_run_episode(scenario: object, settings: AvpSettings, seed: int = 0) -> _Result:
        seen.append(settings)
        return _Result()

    monkeypatch.setattr(avp_opt.cli, "run_episode", fake_run_episode)  # the name the CLI calls
    for argv, expected in (
        ([], "drop-relaxed"),  # the loop's default
        (["--fov-fallback", "drop-all"], "drop-all"),
    ):
        code, out, _ = _run(["simulate", "--distance", "3.5", *argv], capsys)
        assert code == 0 and "episode" in out
        assert seen[-1].fov_fallback == expected
