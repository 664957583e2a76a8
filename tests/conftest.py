"""Shared fixtures: the paper's scenarios, the backends and their tolerances (one place)."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np
import pytest

from avp_opt.planner import PlanResult, plan
from avp_opt.scenario import PlannerSettings, Scenario, scenario_from_flags
from avp_opt.trajectory import Trajectory

BACKENDS = ("osqp", "proxsuite", "daqp", "piqp", "cvxpy")

# Per-backend tolerances of the checks in tests (with the planner's accurate options).
TOL = {
    "osqp": {"equality": 1e-7, "window": 1e-6},
    "proxsuite": {"equality": 1e-7, "window": 1e-6},
    "daqp": {"equality": 1e-7, "window": 1e-6},
    "piqp": {"equality": 1e-7, "window": 1e-6},
    "cvxpy": {"equality": 1e-7, "window": 1e-6},
}

# The "must show" list: 90-degree pad at 1.5, 3.5, 7.5 m; 60 and 30 degrees; 2 m lateral.
CASES = {
    "wall_1.5m": dict(distance=1.5, incline_deg=90.0),
    "wall_3.5m": dict(distance=3.5, incline_deg=90.0),
    "wall_7.5m": dict(distance=7.5, incline_deg=90.0),
    "incline_60": dict(distance=3.5, incline_deg=60.0),
    "incline_30": dict(distance=3.5, incline_deg=30.0),
    "wall_lateral_2m": dict(distance=3.5, incline_deg=90.0, lateral=2.0),
}

# Requests of the C-export comparisons: 12 distance x inclination pairs and 4 offset starts.
CODEGEN_CASES = [
    dict(distance=d, incline_deg=i) for d in (1.5, 3.5, 7.5) for i in (20, 45, 70, 90)
] + [
    dict(distance=3.5, incline_deg=90, lateral=1.0),
    dict(distance=3.5, incline_deg=90, height=-0.8),
    dict(distance=2.5, incline_deg=45, azimuth_deg=30),
    dict(distance=5.0, incline_deg=75, lateral=-2.0, height=1.0),
]


def codegen_other_layout(sc: Scenario) -> Scenario:
    """A second C-export layout: degree 11, 3 segments, 4 FoV points (strict policy, 2 passes),
    v_slope free."""
    pl = dataclasses.replace(
        sc.planner, degree=11, segments=3, fov_points=4, fov_policy="strict", fov_passes=2
    )
    return sc.replace(planner=pl, perch=dataclasses.replace(sc.perch, v_slope=None))


@functools.cache
def case_scenario(name: str, fov: bool = False) -> Scenario:
    """The case with the FoV step off (default) or on with the paper's passes (every FoV QP
    solved by the one backend a test names; the default elastic SCP has its own tests,
    ``tests/test_fov_elastic.py`` and ``tests/test_scp.py``)."""
    planner = PlannerSettings(fov=fov, fov_method="passes", fallback=())
    return scenario_from_flags(**CASES[name], planner=planner)


@functools.cache
def planned(name: str, backend: str, fov: bool = False) -> PlanResult:
    """Plans are cached across tests: each (case, backend, fov) is solved once per session.
    No fallback backend, so that each test exercises the backend it names."""
    return plan(case_scenario(name, fov), backend)


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(params=sorted(CASES))
def case(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def assert_c_step_is_its_pad_frame_step_moved(
    lib: Any, sc: Scenario, previous: Trajectory | None = None, t: float = 0.0
) -> None:
    """The exported C library ``lib`` (a :class:`~avp_opt.codegen.binding.CReplanner`) on a
    translating pad's request ``sc`` (world frame; ``previous`` a world-frame plan, the new one
    starting ``t`` s after it) returns bitwise its answer to the static request of the pad's
    frame (start velocity minus the pad velocity ``v``; the previous plan moved by
    ``-v (t' - t)``, computed here coefficient by coefficient), moved back by ``+v (t' - t)``:
    per segment the constant coefficient plus ``v`` times the segment's start, the linear one
    plus ``v``, everything else (higher orders, yaw, durations, status, cost) the same bits.
    Pick ``v`` and the start velocity so that ``start - v`` is exact."""
    v = np.asarray(sc.target.velocity, float)
    assert np.any(v) and sc.target.yaw_rate_deg == 0.0
    rel, rel_prev = sc.in_pad_frame(), None
    if previous is not None:
        c = previous.coeffs.copy()
        begins = np.concatenate(([0.0], np.cumsum(previous.durations)[:-1]))
        for seg, begin in enumerate(begins):
            c[seg, :3, 0] += -v * (begin - t)
            c[seg, :3, 1] += -v
        rel_prev = Trajectory(durations=previous.durations.copy(), coeffs=c, t0=previous.t0)
    moving = lib.replan(sc, previous=previous, previous_offset=t, t0=t)
    still = lib.replan(rel, previous=rel_prev, previous_offset=t, t0=t)
    assert (moving.status, moving.reason, moving.extensions) == (
        still.status,
        still.reason,
        still.extensions,
    )
    assert moving.status == 0, moving.reason_text
    assert (moving.cost, moving.fov_passes, moving.qp_iterations) == (
        still.cost,
        still.fov_passes,
        still.qp_iterations,
    )
    got, want = moving.trajectory, still.trajectory
    assert np.array_equal(got.durations, want.durations)
    expected = want.coeffs.copy()
    begins = np.concatenate(([0.0], np.cumsum(want.durations)[:-1]))
    for seg, begin in enumerate(begins):
        expected[seg, :3, 0] += v * begin
        expected[seg, :3, 1] += v
    assert np.array_equal(got.coeffs, expected)
    assert not np.array_equal(got.coeffs[:, :3, :2], want.coeffs[:, :3, :2])
