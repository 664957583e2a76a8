"""Property tests (hypothesis) of the input validation: the scenario loader (TOML and dict), the
flags, the trajectory format, the planner, the solver look-up and the exact bound checkers raise
their documented exception types only, with a message that names what is wrong.

Every test is derandomised (fixed examples in CI) and has no example database.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avp_opt.avp.settings import AvpSettings
from avp_opt.bounds import BoundCheck, check_lower_bound, check_upper_bound
from avp_opt.errors import (
    InfeasibleError,
    ScenarioError,
    SolverError,
    SolverNotFound,
    UnknownSolverError,
)
from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import (
    Camera,
    Perch,
    PlannerSettings,
    Scenario,
    Start,
    Target,
    Vehicle,
    load_scenario,
    scenario_from_flags,
    scenario_from_mapping,
)
from avp_opt.solvers import BACKENDS
from avp_opt.trajectory import Trajectory, load_trajectory


def _profile(n: int) -> settings:
    return settings(
        derandomize=True,
        database=None,
        max_examples=n,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


# -- the scenario schema and its mutations ------------------------------------------------------
SECTIONS: dict[str, type] = {
    "target": Target,
    "start": Start,
    "perch": Perch,
    "vehicle": Vehicle,
    "camera": Camera,
    "planner": PlannerSettings,
}
# A valid value for the optional fields whose default is None (omitting them is valid too).
OPTIONAL_VALID = {
    "thrust_rate_max": 50.0,
    "body_rate_max": 20.0,
    "angular_accel_max": 200.0,
    "moment_max": 1.0,
    "yaw_moment_max": 0.5,
    "duration": 2.0,
}


def _default(field: dataclasses.Field[Any]) -> Any:
    value = field.default if field.default is not dataclasses.MISSING else field.default_factory()  # type: ignore[operator]
    if value is None:
        value = OPTIONAL_VALID[field.name]
    return list(value) if isinstance(value, tuple) else value


SCHEMA: dict[str, dict[str, Any]] = {
    name: {f.name: _default(f) for f in dataclasses.fields(cls)} for name, cls in SECTIONS.items()
}
KEYS = [(sec, key) for sec, table in SCHEMA.items() for key in table]

# Values a TOML file can hold that are wrong somewhere (and right elsewhere).
SCALARS = st.one_of(
    st.sampled_from(
        [
            math.nan,
            math.inf,
            -math.inf,
            1e308,
            -1e308,
            1e30,
            -1e30,
            0.0,
            -0.0,
            -1.0,
            1e-300,
            0,
            -1,
            1,
            2**62,
            -(2**62),
            "free",
            "",
            "osqp",
            "gurobi",
            "text",
            True,
            False,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-200.0, 200.0),
    st.integers(-100, 100),
    st.text(max_size=6),
)
TOML_VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.sampled_from(["a", "b", "x"]), inner, max_size=2),
    ),
    max_leaves=6,
)
# Dicts handed to scenario_from_mapping may hold what no TOML file can.
DICT_VALUES = st.one_of(
    TOML_VALUES,
    st.sampled_from([None, 10**400, -(10**400), (1.0, 2.0, 3.0), (math.nan,) * 3, b"bytes"]),
    st.builds(np.float64, st.floats(allow_nan=True, allow_infinity=True)),
)


def _near_default(default: Any) -> st.SearchStrategy[Any]:
    """Plausible values of the default's type: scaled, negated, or of the wrong length."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(-3, 3 * max(default, 1) + 20)
    if isinstance(default, float):
        return st.one_of(
            st.floats(-3.0, 3.0).map(lambda k: k * (default or 1.0)), st.floats(-1e5, 1e5)
        )
    if isinstance(default, list):
        n = len(default)
        return st.lists(st.floats(-10.0, 10.0), min_size=max(n - 1, 0), max_size=n + 1)
    if isinstance(default, str):
        return st.sampled_from(
            sorted(BACKENDS) + ["progressive", "strict", "drop-all", "drop-relaxed", "nope"]
        )
    return st.nothing()


@st.composite
def scenario_documents(draw: st.DrawFn, values: st.SearchStrategy[Any]) -> tuple[dict, set[str]]:
    """A document of the real schema (some sections, some keys, valid values), then 1-3
    mutations; returns the document and the names a rejection may cite."""
    doc: dict[Any, Any] = {}
    for sec in draw(st.lists(st.sampled_from(sorted(SCHEMA)), unique=True)):
        keys = draw(st.lists(st.sampled_from(sorted(SCHEMA[sec])), unique=True))
        doc[sec] = {k: SCHEMA[sec][k] for k in keys}
    named: set[str] = set()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["value", "value", "value", "near", "near", "key", "table"]))
        if kind in ("value", "near"):
            sec, key = draw(st.sampled_from(KEYS))
            table = doc.setdefault(sec, {})
            if not isinstance(table, dict):
                continue
            value = draw(values if kind == "value" else _near_default(SCHEMA[sec][key]))
            table[key] = value
            named.add(f"{sec}.{key}")
        elif kind == "key":
            sec = draw(st.sampled_from(sorted(SCHEMA)))
            table = doc.setdefault(sec, {})
            if not isinstance(table, dict):
                continue
            key = draw(st.sampled_from(["colour", "positon", "v_out", "Degree", "extra"]))
            table[key] = 1.0
            named.add(f"{sec}.{key}")
        else:
            name = draw(st.sampled_from(["wind", "Target", "planner", "camera"]))
            if name in SCHEMA:  # a section that is not a table
                doc[name] = draw(st.sampled_from([1.0, "x", [1, 2]]))
                named.add(f"[{name}]")
            else:
                doc[name] = {"speed": 3.0}
                named.add(f"[{name}]")
    return doc, named


def _check_outcome(build: Any, named: set[str]) -> None:
    """Either a valid Scenario or a ScenarioError whose message cites one of ``named``."""
    try:
        s = build()
    except ScenarioError as e:
        msg = str(e)
        assert msg.strip(), "empty message"
        assert any(n in msg for n in named), f"message {msg!r} names none of {sorted(named)}"
        return
    assert isinstance(s, Scenario)
    s.validate()


# -- a minimal TOML writer (tomllib reads only) --------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):  # a TOML basic string: JSON's escapes, plus DEL
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml(doc: dict[str, Any]) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for sec, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


@_profile(300)
@given(scenario_documents(TOML_VALUES))
def test_scenario_file_is_valid_or_a_scenario_error(
    tmp_path_factory: pytest.TempPathFactory, case: tuple[dict, set[str]]
) -> None:
    doc, named = case
    f = tmp_path_factory.mktemp("toml") / "s.toml"
    f.write_text(_toml(doc), encoding="utf-8")
    _check_outcome(lambda: load_scenario(f), named)


@_profile(300)
@given(scenario_documents(DICT_VALUES))
def test_scenario_mapping_is_valid_or_a_scenario_error(case: tuple[dict, set[str]]) -> None:
    doc, named = case
    _check_outcome(lambda: scenario_from_mapping(doc), named)


@_profile(40)
@given(
    st.one_of(
        st.binary(max_size=40),
        st.text(max_size=40),
        st.sampled_from([b"\xff\xfe[target]", "[target]\nposition = [1, 2, 3", "a = 1\n[a]\n"]),
    )
)
def test_arbitrary_file_content_is_a_scenario_error_or_valid(
    tmp_path_factory: pytest.TempPathFactory, content: bytes | str
) -> None:
    f = tmp_path_factory.mktemp("raw") / "s.toml"
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content, encoding="utf-8")
    try:
        s = load_scenario(f)
    except ScenarioError as e:
        assert str(e).strip()
        return
    assert isinstance(s, Scenario)


def test_mapping_that_is_not_a_mapping() -> None:
    with pytest.raises(ScenarioError, match="mapping of tables"):
        scenario_from_mapping([("target", {})])  # type: ignore[arg-type]


# -- scenario_from_flags ---------------------------------------------------------------------------
WIDE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-20.0, 20.0),
    st.sampled_from([0.0, 90.0, 90.0000001, -1e-9, 1e4, 1e5, 361.0]),
    st.integers(-(10**20), 10**20),
)
FLAG_NAMES = {"distance", "incline", "lateral", "height", "azimuth", "start"}
FLAG_CITES = FLAG_NAMES | {
    "target.position",
    "target.inclination_deg",
    "target.azimuth_deg",
    "start.position",
}


@_profile(300)
@given(
    distance=WIDE,
    incline=WIDE,
    lateral=WIDE,
    height=WIDE,
    azimuth=WIDE,
    start=st.one_of(st.lists(WIDE, min_size=0, max_size=4), st.sampled_from([1.0, "abc", None])),
)
def test_scenario_from_flags_is_valid_or_a_scenario_error(
    distance: Any, incline: Any, lateral: Any, height: Any, azimuth: Any, start: Any
) -> None:
    _check_outcome(
        lambda: scenario_from_flags(
            distance=distance,
            incline_deg=incline,
            lateral=lateral,
            height=height,
            azimuth_deg=azimuth,
            start=start,
        ),
        FLAG_CITES,
    )


def test_scenario_from_flags_unknown_section() -> None:
    with pytest.raises(ScenarioError, match="unknown section 'wind'"):
        scenario_from_flags(wind=1.0)


# -- the trajectory format -------------------------------------------------------------------------
def _trajectory_doc() -> dict[str, Any]:
    rng = np.random.default_rng(1)
    traj = Trajectory(
        np.array([0.8, 1.0]),
        rng.normal(size=(2, 4, 6)),
        meta={
            "vehicle": {"mass": 0.25, "thrust_min": 0.3, "thrust_max": 7.0},
            "target": {"position": [3.5, 0, 1.5], "normal": [-1, 0, 0]},
            "solver": {"name": "osqp", "status": "solved", "solve_time_s": 1e-3},
            "metrics": {"duration_s": 1.8},
        },
    )
    return json.loads(json.dumps(traj.to_dict()))


BASE_TRAJECTORY = _trajectory_doc()
JSON_VALUES = st.one_of(
    SCALARS.filter(lambda v: not isinstance(v, int) or abs(v) < 2**63),
    st.sampled_from([None, [], {}, [[]], [1.0, 2.0], {"duration": 1.0}, 10**400]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


PATHS = _paths(BASE_TRAJECTORY)


@st.composite
def trajectory_documents(draw: st.DrawFn) -> Any:
    doc = json.loads(json.dumps(BASE_TRAJECTORY))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = doc
        try:
            for p in path[:-1]:
                parent = parent[p]
            if draw(st.booleans()) and isinstance(parent, dict):
                del parent[path[-1]]
            else:
                parent[path[-1]] = draw(JSON_VALUES)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced the path
    if draw(st.integers(0, 9)) == 0:
        doc["unknown_extra"] = draw(JSON_VALUES)  # extra keys are allowed
    if draw(st.integers(0, 19)) == 0:
        return draw(JSON_VALUES)  # not an object at all
    return doc


def _valid_trajectory(t: Trajectory) -> None:
    assert t.durations.ndim == 1 and t.durations.size >= 1
    assert np.all(np.isfinite(t.durations)) and np.all(t.durations > 0)
    assert t.coeffs.shape[:2] == (t.durations.size, 4) and np.all(np.isfinite(t.coeffs))
    assert math.isfinite(t.t0) and math.isfinite(t.t_final)


@_profile(300)
@given(trajectory_documents())
def test_trajectory_from_dict_is_valid_or_a_scenario_error(doc: Any) -> None:
    try:
        t = Trajectory.from_dict(doc)
    except ScenarioError as e:
        assert str(e).strip()
        return
    _valid_trajectory(t)


@_profile(150)
@given(trajectory_documents())
def test_load_trajectory_is_valid_or_a_scenario_error(
    tmp_path_factory: pytest.TempPathFactory, doc: Any
) -> None:
    f = tmp_path_factory.mktemp("json") / "t.json"
    try:
        text = json.dumps(doc)  # NaN and Infinity as Python's json writes (and reads) them
    except (ValueError, OverflowError):
        text = "{"
    f.write_text(text, encoding="utf-8")
    try:
        t = load_trajectory(f)
    except ScenarioError as e:
        assert str(e).strip()
        return
    _valid_trajectory(t)


@pytest.mark.parametrize(
    "mutate,message",
    [
        (lambda d: d["segments"][0].update(duration=float("nan")), r"segments\[0\].duration"),
        (lambda d: d["segments"][1].update(duration=-1.0), "segment 1: duration"),
        (lambda d: d["segments"][0].update(duration="0.8"), "must be a number"),
        (lambda d: d["segments"][0]["coeffs"].__setitem__(2, "123"), r"coeffs\[2\] \(z\)"),
        (lambda d: d["segments"][0]["coeffs"][3].__setitem__(0, True), r"coeffs\[3\]\[0\]"),
        (lambda d: d.update(segments=[]), "non-empty list"),
        (lambda d: d.update(t0=float("inf")), "t0 must be a finite"),
        (lambda d: d.update(metrics=[1]), "'metrics' must be a JSON object"),
        (
            lambda d: (
                d["segments"][0].update(duration=1e308, coeffs=d["segments"][0]["coeffs"])
                or d["segments"][1].update(duration=1e308)
            ),
            "too large",
        ),
    ],
)
def test_trajectory_errors_name_the_field(mutate: Any, message: str) -> None:
    doc = json.loads(json.dumps(BASE_TRAJECTORY))
    mutate(doc)
    with pytest.raises(ScenarioError, match=message):
        Trajectory.from_dict(doc)


# -- plan() on valid scenarios ---------------------------------------------------------------------
@st.composite
def valid_requests(draw: st.DrawFn) -> Scenario | ScenarioError:
    cost = draw(st.integers(2, 4))
    degree = draw(st.integers(max(5, 2 * cost - 1), 11))
    planner = PlannerSettings(
        degree=degree,
        segments=draw(st.integers(1, 4)),
        cost_derivative=cost,
        fov=draw(st.booleans()),
        fov_points=draw(st.integers(0, 10)),
        fov_policy=draw(st.sampled_from(["progressive", "strict"])),
        fov_fallback=draw(st.sampled_from(["drop-relaxed", "drop-all"])),
        solver="daqp",
        fallback=(),
        max_extensions=draw(st.integers(0, 2)),
        extension_s=draw(st.floats(0.05, 0.5)),
        duration=draw(st.one_of(st.none(), st.floats(0.5, 4.0))),
    )
    perch = Perch(
        v_in=draw(st.one_of(st.none(), st.floats(0.0, 1.0))),
        v_slope=draw(st.one_of(st.none(), st.floats(-3.0, 1.0))),
        alpha=draw(st.floats(2.0, 12.0)),
    )
    try:
        return scenario_from_flags(
            distance=draw(st.floats(0.5, 8.0)),
            incline_deg=draw(st.floats(0.0, 90.0)),
            lateral=draw(st.floats(-2.0, 2.0)),
            height=draw(st.floats(-2.0, 1.0)),
            azimuth_deg=draw(st.floats(-180.0, 180.0)),
            perch=perch,
            planner=planner,
        )
    except ScenarioError as e:  # e.g. a floor pad above the start: documented, checked below
        return e


@_profile(30)
@given(valid_requests())
def test_plan_returns_or_raises_a_documented_error(request: Scenario | ScenarioError) -> None:
    if isinstance(request, ScenarioError):
        assert str(request).strip()
        return
    try:
        result = plan(request, diagnostics=False)
    except (InfeasibleError, SolverError, ScenarioError) as e:  # SolverNotFound is a SolverError
        assert str(e).strip()
        return
    assert isinstance(result, PlanResult)
    _valid_trajectory(result.trajectory)


# -- unknown solver names --------------------------------------------------------------------------
UNKNOWN_SOLVERS = st.text(min_size=1, max_size=12).filter(lambda s: s not in BACKENDS)


def _lists_backends(msg: str) -> bool:
    return all(name in msg for name in BACKENDS)


@_profile(40)
@given(UNKNOWN_SOLVERS)
def test_unknown_solver_names(name: str) -> None:
    with pytest.raises(SolverNotFound) as info:
        plan(Scenario(), solver=name)
    assert _lists_backends(str(info.value))
    for planner in (PlannerSettings(solver=name), PlannerSettings(fallback=("osqp", name))):
        with pytest.raises(UnknownSolverError) as load:
            Scenario(planner=planner)
        assert isinstance(load.value, ScenarioError) and isinstance(load.value, SolverNotFound)
        assert _lists_backends(str(load.value)) and "planner." in str(load.value)
    with pytest.raises(UnknownSolverError) as avp:
        AvpSettings(solver=name)
    assert _lists_backends(str(avp.value))


def test_unknown_solver_in_a_file(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[planner]\nsolver = "gurobi9"\n')
    with pytest.raises(UnknownSolverError, match="planner.solver = 'gurobi9'.*osqp"):
        load_scenario(f)


# -- the exact bound checkers ----------------------------------------------------------------------
REALS = st.one_of(
    st.floats(-1e3, 1e3),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1.0, -1.0]),
    st.integers(-50, 50),
)


@_profile(200)
@given(
    coeffs=st.lists(REALS, max_size=7),
    bound=REALS,
    lo=REALS,
    hi=REALS,
    samples=st.integers(-2, 80),
    upper=st.booleans(),
    prefilter=st.booleans(),
    as_array=st.booleans(),
)
def test_bound_checkers_raise_value_error_only(
    coeffs: list[float],
    bound: float,
    lo: float,
    hi: float,
    samples: int,
    upper: bool,
    prefilter: bool,
    as_array: bool,
) -> None:
    check = check_upper_bound if upper else check_lower_bound
    arg: Any = np.array(coeffs, dtype=float) if as_array else coeffs
    try:
        result = check(arg, bound, lo, hi, samples, float_prefilter=prefilter)
    except ValueError as e:
        assert str(e).strip()
        bad = (
            not coeffs
            or not all(math.isfinite(c) for c in (*coeffs, bound, lo, hi))
            or not lo < hi
            or samples < 2
        )
        assert bad, f"ValueError on valid input: {e}"
        return
    assert isinstance(result, BoundCheck) and isinstance(result.satisfied, bool)
    assert coeffs and all(math.isfinite(c) for c in (*coeffs, bound, lo, hi)) and lo < hi
