"""The trajectory file: schema fields, round trip, and the touchdown conditions read from the
JSON alone (plain json + numpy, none of the library's evaluation code)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from avp_opt import ScenarioError, load_trajectory

from conftest import case_scenario, planned

G = 9.81


def _eval(coeffs: list[float], t: float, order: int) -> float:
    return sum(
        c * math.perm(k, order) * t ** (k - order) for k, c in enumerate(coeffs) if k >= order
    )


@pytest.mark.parametrize("case", ["wall_3.5m", "incline_30", "wall_lateral_2m"])
def test_touchdown_from_json_alone(tmp_path: Path, case: str) -> None:
    f = tmp_path / "traj.json"
    planned(case, "osqp").trajectory.save(f)
    doc = json.loads(f.read_text())
    assert doc["schema"] == "avp_opt.trajectory/1"
    for key in ("t0", "segments", "vehicle", "target", "solver", "metrics"):
        assert key in doc
    for key in ("duration_s", "thrust_max_N", "visibility_time", "visibility_space"):
        assert key in doc["metrics"]
    for key in ("name", "status", "solve_time_s"):
        assert key in doc["solver"]
    last = doc["segments"][-1]
    T = last["duration"]
    pos = np.array([_eval(last["coeffs"][a], T, 0) for a in range(3)])
    vel = np.array([_eval(last["coeffs"][a], T, 1) for a in range(3)])
    acc = np.array([_eval(last["coeffs"][a], T, 2) for a in range(3)])
    n = np.array(doc["target"]["normal"])
    u = np.array(doc["target"]["upslope"])
    assert np.allclose(pos, doc["target"]["position"], atol=1e-6)
    b3 = (acc + [0, 0, G]) / np.linalg.norm(acc + [0, 0, G])
    assert math.degrees(math.acos(min(1.0, b3 @ n))) < 0.5
    s = case_scenario(case)
    assert -vel @ n == pytest.approx(s.perch.v_in, abs=1e-6)
    assert vel @ u == pytest.approx(s.perch.v_slope, abs=1e-6)
    assert np.linalg.norm(acc + [0, 0, G]) == pytest.approx(s.perch.alpha, rel=1e-6)
    assert doc["metrics"]["duration_s"] == pytest.approx(
        sum(seg["duration"] for seg in doc["segments"])
    )


def test_round_trip(tmp_path: Path) -> None:
    traj = planned("wall_3.5m", "osqp").trajectory
    f = tmp_path / "t.json"
    traj.save(f)
    back = load_trajectory(f)
    t = traj.sample(101)
    assert np.array_equal(back.evaluate(t, 2), traj.evaluate(t, 2))
    assert back.meta["solver"]["name"] == "osqp"


@pytest.mark.parametrize(
    "text,message",
    [
        ("{", "not a readable JSON"),
        ('{"schema": "other/1"}', "schema must be"),
        ('{"schema": "avp_opt.trajectory/1", "t0": 0}', "missing required keys"),
        ("[1, 2]", "must be a JSON object"),
        (
            '{"schema": "avp_opt.trajectory/1", "t0": 0, "segments": [], "vehicle": {}, '
            '"target": {}, "solver": {}, "metrics": {}}',
            "'segments' must be a non-empty list",
        ),
        (
            '{"schema": "avp_opt.trajectory/1", "t0": 0, "segments": [{"duration": NaN, '
            '"coeffs": [[0], [0], [0], [0]]}], "vehicle": {}, "target": {}, "solver": {}, '
            '"metrics": {}}',
            r"segments\[0\].duration must be a finite number",
        ),
        (
            '{"schema": "avp_opt.trajectory/1", "t0": "0", "segments": [{"duration": 1, '
            '"coeffs": [[0], [0], [0], [0]]}], "vehicle": {}, "target": {}, "solver": {}, '
            '"metrics": {}}',
            "t0 must be a number",
        ),
    ],
)
def test_bad_trajectory_files(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "t.json"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        load_trajectory(f)
