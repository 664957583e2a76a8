"""Scenario files: the conventions' format, defaults, and every documented error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avp_opt import ScenarioError, load_scenario, scenario_from_flags
from avp_opt.scenario import PadFrame, Scenario, Vehicle
from avp_opt.solvers import BACKENDS, DEFAULT_FALLBACK, DEFAULT_SOLVER

DATA = Path(__file__).parent / "data"


def test_conventions_example_loads_with_its_values() -> None:
    s = load_scenario(DATA / "conventions_example.toml")
    assert s.target.position == (3.5, 0.0, 1.5)
    assert s.perch.v_in == 0.3 and s.perch.v_slope == -2.0
    assert s.vehicle.inertia == (6.0e-4, 6.0e-4, 1.1e-3)
    assert s.camera.resolution == (640, 480)
    assert s.planner.degree == 9 and s.planner.solver == "osqp"  # named in the file
    assert s.planner.fallback == DEFAULT_FALLBACK  # not named: the default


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
    "unknown solver": ('[planner]\nsolver = "gurobi"\n', "planner.solver = 'gurobi'"),
    "unknown fallback": ('[planner]\nfallback = ["osqp", "cplex"]\n', "planner.fallback"),
    "resolution scalar": ("[camera]\nresolution = 640\n", "camera.resolution = 640"),
    "zero duration": ("[planner]\nduration = 0.0\n", "planner.duration = 0 s must be > 0"),
    "nan duration": ("[planner]\nduration = nan\n", "planner.duration must be a finite"),
    "zero extension": ("[planner]\nextension_s = 0\n", "planner.extension_s = 0 s"),
    "inf extension": ("[planner]\nextension_s = inf\n", "planner.extension_s must be a finite"),
    "huge extension": ("[planner]\nextension_s = 1e300\n", "planner.extension_s = 1e.300 s"),
    "huge velocity": ("[start]\nvelocity = [1e300, 0, 0]\n", "start.velocity.0. = 1e.300"),
    "huge yaw": ("[start]\nyaw_deg = 1e300\n", "start.yaw_deg = 1e.300 deg is out of range"),
    "huge rate limit": ("[vehicle]\nthrust_rate_max = 1e300\n", "vehicle.thrust_rate_max"),
    "window samples": ("[perch]\ndt = 1e-9\n", "attitude-window samples"),
    "zero yaw weight": ("[planner]\nyaw_weight = 0.0\n", "planner.yaw_weight = 0 must be > 0"),
    "free typo": ('[perch]\nv_in = "fre"\n', "perch.v_in must be a number in m/s or .free."),
    "degree vs cost": ("[planner]\ndegree = 5\n", "planner.cost_derivative = 4"),
    "floor above start": (
        "[target]\ninclination_deg = 0.0\n",
        "start.position = .* target.inclination_deg",
    ),
    "negative fov_points": ("[planner]\nfov_points = -1\n", "planner.fov_points"),
    "too many segments": ("[planner]\nsegments = 9\n", "planner.segments"),
    "too high degree": ("[planner]\ndegree = 16\n", "planner.degree"),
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


def test_unknown_solver_is_both_scenario_error_and_solver_not_found() -> None:
    from avp_opt.errors import SolverNotFound, UnknownSolverError
    from avp_opt.scenario import PlannerSettings

    with pytest.raises(UnknownSolverError) as info:
        Scenario(planner=PlannerSettings(solver="gurobi"))
    assert isinstance(info.value, ScenarioError) and isinstance(info.value, SolverNotFound)
    assert "cvxpy, daqp, osqp, piqp, proxsuite" in str(info.value)


def test_huge_integers_and_wrong_section_types_in_a_mapping() -> None:
    from avp_opt.scenario import scenario_from_mapping

    with pytest.raises(ScenarioError, match="target.inclination_deg must be a finite"):
        scenario_from_mapping({"target": {"inclination_deg": 10**400}})
    with pytest.raises(ScenarioError, match=r"\[camera\] in <mapping> must be a table"):
        scenario_from_mapping({"camera": [1, 2]})
    with pytest.raises(ScenarioError, match="Scenario.planner must be a PlannerSettings"):
        Scenario(planner={"degree": 9})  # type: ignore[arg-type]


def test_the_default_backend_is_named_once_and_used_by_the_planner_and_the_loop():
    import avp_opt.solvers as solvers
    from avp_opt.avp.settings import AvpSettings

    assert solvers.DEFAULT_SOLVER is DEFAULT_SOLVER and solvers.DEFAULT_FALLBACK is DEFAULT_FALLBACK
    assert {DEFAULT_SOLVER, *DEFAULT_FALLBACK} <= set(BACKENDS)
    assert DEFAULT_SOLVER not in DEFAULT_FALLBACK
    assert AvpSettings().solver == DEFAULT_SOLVER
