"""Scenario files: the conventions' format, defaults, and every documented error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avp_opt import ScenarioError, load_scenario, scenario_from_flags
from avp_opt.scenario import PadFrame, Scenario, Vehicle

DATA = Path(__file__).parent / "data"


def test_conventions_example_loads_with_its_values() -> None:
    s = load_scenario(DATA / "conventions_example.toml")
    assert s.target.position == (3.5, 0.0, 1.5)
    assert s.perch.v_in == 0.3 and s.perch.v_slope == -2.0
    assert s.vehicle.inertia == (6.0e-4, 6.0e-4, 1.1e-3)
    assert s.camera.resolution == (640, 480)
    assert s.planner.degree == 9 and s.planner.solver == "osqp"


@pytest.mark.parametrize(
    "theta,phi,n,u,l",
    [
        (90.0, 0.0, (-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        (0.0, 0.0, (0, 0, 1), (1, 0, 0), (0, 1, 0)),
        (90.0, 90.0, (0, -1, 0), (0, 0, 1), (-1, 0, 0)),
    ],
)
def test_pad_axes_follow_conventions(theta, phi, n, u, l) -> None:  # noqa: E741
    pad = PadFrame.from_angles(math.radians(theta), math.radians(phi))
    assert np.allclose(pad.normal, n, atol=1e-15)
    assert np.allclose(pad.upslope, u, atol=1e-15)
    assert np.allclose(pad.lateral, l, atol=1e-15)
    assert np.allclose(np.cross(pad.normal, pad.upslope), pad.lateral)


def test_omitted_impact_velocities_are_free(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text("[target]\nposition = [3.0, 0.0, 1.5]\n[perch]\nv_in = 0.5\n")
    s = load_scenario(f)
    assert s.perch.v_in == 0.5 and s.perch.v_slope is None
    f.write_text('[perch]\nv_in = "free"\nv_slope = -1\n')
    s = load_scenario(f)
    assert s.perch.v_in is None and s.perch.v_slope == -1.0


def test_touchdown_yaw_faces_pad_and_unwraps() -> None:
    s = scenario_from_flags(distance=3.0, azimuth_deg=170.0)
    assert s.touchdown_yaw == pytest.approx(math.radians(170.0))
    b2 = np.array([-math.sin(s.touchdown_yaw), math.cos(s.touchdown_yaw), 0.0])
    assert np.allclose(b2, s.pad.lateral)


def test_flags_place_pad_relative_to_start() -> None:
    s = scenario_from_flags(distance=2.0, lateral=1.0, height=0.5, azimuth_deg=90.0)
    assert np.allclose(s.target.position, (-1.0, 2.0, 2.0))


BAD = {
    "unknown key": (
        '[target]\nposition = [3.5, 0, 1.5]\ncolour = "red"\n',
        "unknown key 'target.colour'",
    ),
    "unknown table": ("[wind]\nspeed = 3\n", "unknown table [wind]"),
    "inclination": ("[target]\ninclination_deg = 120.0\n", "outside the supported range"),
    "nan": ("[target]\nposition = [nan, 0.0, 1.5]\n", "finite"),
    "negative mass": ("[vehicle]\nmass = -1.0\n", "vehicle.mass"),
    "start inside pad": ("[start]\nposition = [3.5, 0.0, 1.5]\n", "pad plane"),
    "start behind pad": ("[start]\nposition = [4.0, 0.0, 1.5]\n", "pad plane"),
    "wrong shape": ("[target]\nposition = [1.0, 2.0]\n", "list of 3 numbers"),
    "string number": ('[perch]\nalpha = "four"\n', "perch.alpha must be a number"),
    "bad resolution": ("[camera]\nresolution = [640.5, 480]\n", "two positive integers"),
    "thrust order": ("[vehicle]\nthrust_min = 5.0\nthrust_max = 2.0\n", "must exceed"),
    "not toml": ("this is = not [ toml", "not valid TOML"),
    "degree": ("[planner]\ndegree = 3\n", "planner.degree"),
    "negative v_in": ("[perch]\nv_in = -0.5\n", "speed INTO the pad"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_files_raise_scenario_error(tmp_path: Path, name: str) -> None:
    text, message = BAD[name]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_scenario(f)


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario("/nonexistent/scenario.toml")


def test_dataclass_validation_is_the_same_path() -> None:
    with pytest.raises(ScenarioError, match="vehicle.mass"):
        Scenario(vehicle=Vehicle(mass=0.0))
