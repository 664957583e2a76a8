"""The C export of the replanning step: generated QP, build with -Werror, answers against Python."""

from __future__ import annotations

import ctypes
import dataclasses
import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from avp_opt.bounds import check_upper_bound
from avp_opt.cli import main
from avp_opt.codegen import interface
from avp_opt.codegen.binding import CReplanner, python_replan, replan_request
from avp_opt.codegen.export import build_c, export_c, write_input_file
from avp_opt.codegen.interface import (
    INPUT_FIELDS,
    OUTPUT_FIELDS,
    PARAMETERS,
    count_of,
    ctypes_struct,
    header,
    parameter_sizes,
)
from avp_opt.codegen.layout import reference_scenario
from avp_opt.codegen.qp_workspace import workspace_doubles
from avp_opt.codegen.symbolic_qp import qp_data_function, qp_parameter_vector
from avp_opt.errors import CodegenError, ScenarioError
from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.models import fov_linearization_function
from avp_opt.planner import initial_duration, plan
from avp_opt.scenario import G, PlannerSettings, Scenario, Vehicle, scenario_from_flags

from conftest import CODEGEN_CASES, assert_c_step_is_its_pad_frame_step_moved, codegen_other_layout

HAS_CC = shutil.which("cc") is not None and shutil.which("make") is not None
needs_cc = pytest.mark.skipif(not HAS_CC, reason="no C compiler or make")

REL_TOL = 1e-6


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if not HAS_CC:
        pytest.skip("no C compiler or make")
    out = tmp_path_factory.mktemp("cexport")
    export_c(scenario_from_flags(distance=3.5, incline_deg=90), out)
    build_c(out)
    return CReplanner(out)


@pytest.fixture(scope="module")
def lib_other(tmp_path_factory):
    """A second layout: degree 11, 3 segments, 4 FoV points, v_slope free, strict policy."""
    if not HAS_CC:
        pytest.skip("no C compiler or make")
    out = tmp_path_factory.mktemp("cexport_other")
    export_c(codegen_other_layout(scenario_from_flags(distance=3.5, incline_deg=90)), out)
    build_c(out)
    return CReplanner(out)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# -- the generated QP is the Python QP ---------------------------------------------------------


@pytest.mark.parametrize(
    "flags, offset, stretch",
    [
        (dict(distance=3.5, incline_deg=90), 0.0, 1.0),
        (dict(distance=2.0, incline_deg=40, lateral=0.5, azimuth_deg=25), 0.25, 0.9),
        (dict(distance=6.0, incline_deg=75, height=0.6), 0.6, 1.3),
        (dict(distance=3.5, incline_deg=90, pad_velocity=(-1.0, 1.0, 0.0)), 0.3, 1.0),
    ],
)
def test_symbolic_qp_equals_the_numeric_builder(flags, offset, stretch):
    """A moving pad: the generated QP of the world-frame start and the pad velocity, around the
    previous plan moved into the pad's frame (what avp_replan.c hands it), is the numeric QP of
    the pad-frame request (Scenario.in_pad_frame)."""
    world = scenario_from_flags(**flags)
    sc = world.in_pad_frame()
    assert world.moving == (not np.allclose(sc.start.velocity, world.start.velocity))
    f, specs = qp_data_function(world)
    T = initial_duration(sc) * stretch
    S = sc.planner.segments
    prev = plan(sc).trajectory  # the pad frame's
    st = world.start
    p = qp_parameter_vector(
        dict(
            position=st.position,
            velocity=st.velocity,
            acceleration=st.acceleration,
            jerk=st.jerk,
            snap=st.snap,
            yaw=np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg]),
            pad_position=sc.target.position,
            pad_inclination=math.radians(sc.target.inclination_deg),
            pad_azimuth=math.radians(sc.target.azimuth_deg),
            pad_velocity=world.target.velocity,
            duration=T,
            previous_durations=prev.durations,
            previous_coeffs=prev.coeffs.ravel(),
            previous_offset=offset,
        )
    )
    n_p = sc.planner.fov_points
    H, _, A, lo, hi, margin, target, gradient, curv = (
        np.array(ca.DM(x)) for x in f(p, 1, np.zeros(n_p), 0)
    )
    lin = linearize_fov(
        sc,
        prev,
        fov_times(T, sc.planner.fov_points),
        t_start=prev.t0 + offset,
        policy=sc.planner.fov_policy,
    )
    q = build_perching_qp(sc, np.full(S, T / S), lin).data
    assert specs == q.rows
    assert np.allclose(H, q.P.toarray(), rtol=1e-12, atol=1e-9 * np.abs(H).max())
    assert np.allclose(A, q.A.toarray(), rtol=1e-12, atol=1e-11 * np.abs(A).max())
    for got, want in ((lo[:, 0], q.l), (hi[:, 0], q.u)):
        fin = np.isfinite(want)
        assert np.array_equal(np.isfinite(got), fin)
        assert np.allclose(got[fin], want[fin], rtol=1e-12, atol=1e-12)
    # the SQP's outputs and inputs: h0, the policy's targets, the margin's gradient and Hessian;
    # fixed targets shift the cone rows' lower bounds by their difference, and nothing else
    # (both evaluate the previous plan's polynomials in seconds, by different arithmetic: their
    # round-off, amplified by the margin's curvature, reaches 1e-12 on the gradient)
    assert np.allclose(margin[:, 0], lin.h0, rtol=1e-9, atol=1e-10)
    assert np.allclose(target[:, 0], lin.targets, rtol=1e-9, atol=1e-10)
    assert np.allclose(gradient[:, 0], lin.grad.ravel(), rtol=1e-9, atol=1e-10)
    cam = sc.camera
    args = (
        np.asarray(sc.target.position, float),
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )
    grad_fn = fov_linearization_function()
    for k in range(n_p):  # the curvature is the finite-difference Jacobian of the gradient
        fd = np.zeros((7, 7))
        for i in range(7):
            step = np.zeros(7)
            step[i] = 1e-6
            up, dn = lin.xi0[k] + step, lin.xi0[k] - step
            g_up = np.array(grad_fn(up[:3], up[3], up[4:], *args)[1]).ravel()
            g_dn = np.array(grad_fn(dn[:3], dn[3], dn[4:], *args)[1]).ravel()
            fd[:, i] = (g_up - g_dn) / 2e-6
        got = curv[49 * k : 49 * (k + 1), 0].reshape(7, 7)
        assert np.allclose(got, got.T)
        assert np.allclose(got, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
    fixed = np.linspace(-0.3, 0.1, n_p)
    _, _, A2, lo2, hi2, _, _, _, _ = (np.array(ca.DM(x)) for x in f(p, 1, fixed, 1))
    assert np.array_equal(A2, A)
    cone = [i for i, r in enumerate(specs) if r.group == "fov"]
    assert np.allclose(lo2[cone, 0] - lo[cone, 0], fixed - lin.targets, atol=1e-12)
    others = [i for i in range(len(specs)) if i not in cone]
    assert np.array_equal(lo2[others], lo[others]) and np.array_equal(hi2, hi)
    # use_fov = 0: the FoV-free QP's rows, the FoV rows unbounded
    base = build_perching_qp(sc, np.full(S, T / S)).data
    _, _, A0, lo0, hi0, _, _, _, _ = (np.array(ca.DM(x)) for x in f(p, 0, np.zeros(n_p), 0))
    assert np.allclose(A0[: base.m], base.A.toarray(), atol=1e-11 * np.abs(A0).max())
    assert np.allclose(lo0[: base.m, 0], base.l) and np.allclose(hi0[: base.m, 0], base.u)
    assert np.all(np.isneginf(lo0[base.m :])) and np.all(np.isposinf(hi0[base.m :]))


# -- the built library --------------------------------------------------------------------------


@needs_cc
def test_library_depends_on_libc_and_libm_only(lib):
    needed = subprocess.run(
        ["readelf", "-d", str(lib.directory / "libavp_replan.so")], capture_output=True, text=True
    ).stdout
    libs = {line.split("[")[1].split("]")[0] for line in needed.splitlines() if "NEEDED" in line}
    assert libs and libs <= {"libc.so.6", "libm.so.6"}, libs
    makefile = (lib.directory / "Makefile").read_text()
    assert "-Werror" in makefile and "-pedantic" in makefile


@needs_cc
def test_c_replan_matches_python_over_scenarios(lib):
    """16 first plans and their 16 replans 0.3 s later (32 requests) give the same status, the
    same number of time extensions and FoV passes, and the same coefficients to 1e-6."""
    compared = 0
    for flags in CODEGEN_CASES:
        sc = scenario_from_flags(**flags)
        for previous, t in ((None, 0.0), ("first", 0.3)):
            req, prev = sc, None
            if previous:
                prev = python_replan(sc).result.trajectory
                req = replan_request(sc, prev, t)
            py = python_replan(req, previous=prev, t0=t)
            c = lib.replan(req, previous=prev, previous_offset=t, t0=t)
            assert c.status == py.status, (flags, previous, c.reason_text, py.error)
            if py.status:
                continue
            res = py.result
            assert c.extensions == res.extensions and c.fov_passes == res.fov.passes, flags
            assert _rel(c.trajectory.coeffs, res.trajectory.coeffs) <= REL_TOL, flags
            assert np.allclose(c.trajectory.durations, res.trajectory.durations, rtol=1e-12)
            assert c.cost == pytest.approx(res.solution.objective, rel=1e-6)
            compared += 1
    assert compared >= 20


@needs_cc
def test_a_reused_workspace_gives_the_fresh_answer(lib):
    """avp_qp.c keeps the equality elimination and the reduced cost of a step in the workspace;
    a call on a workspace that served other requests (other durations, a time extension, a
    failed request) returns bitwise what a fresh workspace returns."""
    cases = [scenario_from_flags(**flags) for flags in CODEGEN_CASES[:6]]
    fresh = [CReplanner(lib.directory).replan(sc) for sc in cases]
    for sc, want in zip(reversed(cases), reversed(fresh), strict=True):
        got = lib.replan(sc)
        assert got.status == want.status and got.extensions == want.extensions
        if want.trajectory is not None:
            assert np.array_equal(got.trajectory.coeffs, want.trajectory.coeffs)
            assert got.cost == want.cost


@needs_cc
def test_second_layout_matches_python(lib_other):
    for flags in CODEGEN_CASES[4:8] + CODEGEN_CASES[-2:]:
        sc = codegen_other_layout(scenario_from_flags(**flags))
        py = python_replan(sc)
        c = lib_other.replan(sc)
        assert c.status == py.status == 0, flags
        assert c.fov_passes == py.result.fov.passes
        assert _rel(c.trajectory.coeffs, py.result.trajectory.coeffs) <= REL_TOL, flags


@needs_cc
def test_time_extension_happens_in_both(lib):
    """A short duration and a low thrust limit force time extensions; both paths add the same."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    sc = sc.replace(
        vehicle=dataclasses.replace(sc.vehicle, thrust_max=4.0),
        planner=dataclasses.replace(sc.planner, duration=1.0),
    )
    py = python_replan(sc)
    c = lib.replan(sc)
    assert py.status == c.status == 0
    assert py.result.extensions == c.extensions == 3
    assert _rel(c.trajectory.coeffs, py.result.trajectory.coeffs) <= REL_TOL


@needs_cc
@pytest.mark.parametrize(
    "vehicle, reason",
    [
        (dict(thrust_max=2.6), "thrust bounds violated after the last time extension"),
        (dict(thrust_max=2.0), "thrust_max does not exceed the weight"),
        (dict(thrust_min=1.2), "the touchdown thrust m alpha is outside the limits"),
    ],
)
def test_infeasible_requests_give_python_status(lib, vehicle, reason):
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    sc = sc.replace(vehicle=dataclasses.replace(sc.vehicle, **vehicle))
    py = python_replan(sc)
    c = lib.replan(sc)
    assert py.status == c.status == 2, (py.error, c.reason_text)
    assert c.reason_text == reason and c.trajectory is None


@needs_cc
def test_bad_inputs_give_the_scenario_error_status(lib):
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    cases = {
        "nan": lambda r: r.position.__setitem__(0, float("nan")),
        "pad velocity nan": lambda r: r.pad_velocity.__setitem__(1, float("nan")),
        "pad velocity inf": lambda r: r.pad_velocity.__setitem__(0, float("-inf")),
        "inf": lambda r: setattr(r, "thrust_max", float("inf")),
        "behind": lambda r: r.pad_position.__setitem__(0, -1.0),
        "incline": lambda r: setattr(r, "pad_inclination", 2.0),
        "short": lambda r: setattr(r, "duration", 0.05),
        "mass": lambda r: setattr(r, "mass", 0.0),
        "previous": lambda r: (
            setattr(r, "has_previous", 1),
            r.previous_durations.__setitem__(0, 0.0),
        ),
    }
    for name, change in cases.items():
        req = lib.request(sc)
        change(req)
        out = lib.call(req)
        assert out.status == 1, name
    # Python raises ScenarioError for the same requests
    with pytest.raises(ScenarioError):
        scenario_from_flags(distance=-1.0, incline_deg=90)
    with pytest.raises(ScenarioError):
        sc.replace(planner=PlannerSettings(duration=0.05))


# -- a translating pad (issue 21): the pad velocity is a run-time input ------------------------

MOVING_PADS = {
    "lateral": (0.0, 1.0, 0.0),
    "toward the start": (-1.0, 0.0, 0.0),
    "lateral and toward the start": (-1.0, 1.0, 0.0),
}
"""Pad velocities (m/s, world frame) of the 3.5 m, 90-degree wall: ``+y`` is the pad's lateral
axis, ``-x`` points from the pad to the start."""


def _moving_wall(velocity) -> Scenario:
    return scenario_from_flags(distance=3.5, incline_deg=90, pad_velocity=velocity)


def _state(coeffs: np.ndarray, durations: np.ndarray, t: float, order: int) -> np.ndarray:
    """x, y, z, yaw (or a derivative) at ``t`` s after the plan's start, from the monomials in
    seconds (``numpy.polynomial``, not :class:`Trajectory`); the last segment includes its end."""
    P = np.polynomial.polynomial
    begins = np.concatenate(([0.0], np.cumsum(durations)))
    seg = min(int(np.searchsorted(begins, t, side="right")) - 1, len(durations) - 1)
    return np.array([P.polyval(t - begins[seg], P.polyder(c, order)) for c in coeffs[seg]])


def _check_moving_touchdown(coeffs, durations, t0: float, req: Scenario, world: Scenario) -> None:
    """The plan (world frame, starting at ``t0`` on ``world``'s clock, where the pad centre is
    ``world.target.position`` at 0) starts at ``req``'s start state, is continuous to snap at
    its breaks, and meets the pad at touchdown where it is then, ``s + v t_f``, with b3 on the
    normal, the yaw facing it, and the impact velocity relative to it: ``-(v_f - v).n = v_in``,
    ``(v_f - v).u = v_slope``. Pad axes from conventions.md, not from the library."""
    v = np.asarray(world.target.velocity, float)
    theta, phi = math.radians(world.target.inclination_deg), math.radians(world.target.azimuth_deg)
    d, e3 = np.array([math.cos(phi), math.sin(phi), 0.0]), np.array([0.0, 0.0, 1.0])
    n, u = math.cos(theta) * e3 - math.sin(theta) * d, math.sin(theta) * e3 + math.cos(theta) * d
    st = req.start
    for order, want in enumerate((st.position, st.velocity, st.acceleration, st.jerk, st.snap)):
        assert np.allclose(_state(coeffs, durations, 0.0, order)[:3], want, atol=1e-8), order
    P = np.polynomial.polynomial
    for k in range(len(durations) - 1):  # a drift that misses a segment's start breaks these
        for order in range(5):
            left = [P.polyval(durations[k], P.polyder(c, order)) for c in coeffs[k]]
            right = [P.polyval(0.0, P.polyder(c, order)) for c in coeffs[k + 1]]
            assert np.allclose(left, right, rtol=1e-9, atol=1e-7), (k, order)
    T = float(np.sum(durations))
    pad_at_touchdown = np.asarray(world.target.position, float) + v * (t0 + T)
    end = [_state(coeffs, durations, T, k) for k in range(3)]
    assert np.allclose(end[0][:3], pad_at_touchdown, atol=1e-6)
    v_rel = end[1][:3] - v
    assert -v_rel @ n == pytest.approx(world.perch.v_in, abs=1e-6)
    assert v_rel @ u == pytest.approx(world.perch.v_slope, abs=1e-6)
    assert np.allclose(end[2][:3], world.perch.alpha * n - [0.0, 0.0, G], atol=1e-6)
    assert end[0][3] == pytest.approx(phi, abs=1e-6)


@needs_cc
@pytest.mark.parametrize("velocity", list(MOVING_PADS.values()), ids=list(MOVING_PADS))
def test_c_replan_on_a_moving_pad_matches_python(lib, velocity):
    """A first plan and its replan 0.3 s later onto a translating pad: the C step (pad velocity
    at run time) and plan() (in the pad's frame) give the same status, time extensions and FoV
    passes, durations, cost and coefficients to the tolerance of the static comparisons; and
    the C answer, checked from its coefficients alone, meets the pad where it is at touchdown."""
    sc = _moving_wall(velocity)
    first_py = python_replan(sc)
    prev = first_py.result.trajectory
    req = replan_request(sc, prev, 0.3)
    assert np.allclose(req.target.position, np.add(sc.target.position, 0.3 * np.array(velocity)))
    for request, previous, t, py in (
        (sc, None, 0.0, first_py),
        (req, prev, 0.3, python_replan(req, previous=prev, t0=0.3)),
    ):
        c = lib.replan(request, previous=previous, previous_offset=t, t0=t)
        assert c.status == py.status == 0, (c.reason_text, py.error)
        res = py.result
        assert c.extensions == res.extensions and c.fov_passes == res.fov.passes >= 1
        assert _rel(c.trajectory.coeffs, res.trajectory.coeffs) <= REL_TOL, t
        assert np.allclose(c.trajectory.durations, res.trajectory.durations, rtol=1e-12)
        assert c.cost == pytest.approx(res.solution.objective, rel=1e-6)
        _check_moving_touchdown(c.trajectory.coeffs, c.trajectory.durations, t, request, sc)


@needs_cc
@pytest.mark.parametrize("velocity", list(MOVING_PADS.values()), ids=list(MOVING_PADS))
def test_a_moving_pad_is_the_static_step_of_its_frame_moved_back(lib, velocity):
    """Bitwise, first plan and replan: the C step on a moving pad is its static step on the
    pad-frame request (the pad velocity subtracted from the start velocity, the previous plan
    moved into the pad's frame), its position moved back by v (t - t0); a zero pad velocity is
    the static step itself."""
    sc = _moving_wall(velocity)
    assert_c_step_is_its_pad_frame_step_moved(lib, sc)
    prev = lib.replan(sc).trajectory
    assert_c_step_is_its_pad_frame_step_moved(lib, replan_request(sc, prev, 0.3), prev, 0.3)
    # the request of a static pad carries a zero pad velocity: the static step above
    static = lib.request(scenario_from_flags(distance=3.5, incline_deg=90))
    assert list(static.pad_velocity) == [0.0, 0.0, 0.0]


def test_a_rotating_pad_is_refused_in_one_line_and_export_ocp_refuses_a_moving_pad(tmp_path):
    """The QP export, its request builders and its CLI take a translating pad and refuse a
    rotating one (ScenarioError, one line, exit code 2); the structured-SQP export still
    refuses any moving pad."""
    from avp_opt.codegen.ocp_export import export_ocp

    spinning = scenario_from_flags(distance=3.5, incline_deg=90, pad_yaw_rate_deg=5.0)
    for call in (
        lambda: export_c(spinning, tmp_path / "spin"),
        lambda: write_input_file(spinning, tmp_path / "spin.txt"),
    ):
        with pytest.raises(ScenarioError, match="rotating pad") as info:
            call()
        assert "\n" not in str(info.value)
    assert not (tmp_path / "spin").exists()
    with pytest.raises(ScenarioError, match="does not support a moving pad"):
        export_ocp(_moving_wall((0.0, 1.0, 0.0)), tmp_path / "ocp")
    out = tmp_path / "c"
    assert main(["export", "--distance", "3.5", "--pad-velocity=-1,1,0", "--out", str(out)]) == 0
    lines = (out / "example_input.txt").read_text().splitlines()
    assert "pad_velocity -1.0 1.0 0.0" in lines
    assert "pad_velocity" in (out / "avp_interface.h").read_text()
    assert "`pad_velocity`" in (out / "README.md").read_text()


def test_cli_export_refuses_a_rotating_pad_in_one_line(tmp_path, capsys):
    code = main(["export", "--distance", "3.5", "--pad-yaw-rate", "5", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "rotating pad" in err, err


@needs_cc
def test_the_binding_refuses_a_rotating_pad(lib):
    with pytest.raises(ScenarioError, match="rotating pad"):
        lib.replan(scenario_from_flags(distance=3.5, incline_deg=90, pad_yaw_rate_deg=-3.0))


# -- the interval bound check -------------------------------------------------------------------


def _c_check(lib, coeffs, T):
    f = lib._lib.avp_check_negative
    f.restype = ctypes.c_int
    n = len(coeffs) - 1
    arr = (ctypes.c_double * (n + 1))(*coeffs)
    return f(n, arr, arr, ctypes.c_double(T))


@needs_cc
def test_interval_check_never_proves_a_violated_bound(lib):
    """Against the exact Sturm check: random polynomials of degree 14-16 shifted so that their
    maximum sits near 0, double roots touching 0, and a tiny margin below."""
    rng = np.random.default_rng(7)
    undecided = [0] * 5
    P = np.polynomial.polynomial
    for trial in range(500):
        deg = int(rng.integers(14, 17))
        T = float(rng.uniform(0.3, 2.0))
        kind = trial % 5
        t = np.linspace(0, T, 2001)
        if kind == 0:  # random scales, shifted to within 1e-3 of its sampled maximum
            c = rng.normal(size=deg + 1) * 10.0 ** rng.uniform(-3, 3, size=deg + 1)
            c[0] -= P.polyval(t, c).max() * (1 + rng.normal() * 1e-3)
        elif kind == 1:  # -(t - r)^2 g(t), g > 0 on the interval: touches 0 at r
            r = rng.uniform(0.1, 0.9) * T
            g = P.polyfromroots(rng.uniform(T + 0.5, T + 3, size=deg - 2))
            g = g * np.sign(P.polyval(0.0, g))
            c = -P.polymul(P.polyfromroots([r, r]), g)
        elif kind == 2:  # the same pushed below by 1e-9 of its scale
            r = rng.uniform(0.1, 0.9) * T
            c = -P.polyfromroots([r, r] + list(rng.uniform(-3, -1, deg - 2)))
            c = c * np.sign(P.polyval(T + 10, -c))
            c[0] -= 1e-9 * np.abs(c).max()
        elif kind == 3:  # violated by 10 % of the polynomial's range
            c = rng.normal(size=deg + 1)
            v = P.polyval(t, c)
            c[0] -= v.max() - 0.1 * (v.max() - v.min())
        else:  # satisfied with a margin of 1e-6 of the polynomial's range
            c = rng.normal(size=deg + 1)
            v = P.polyval(t, c)
            c[0] -= v.max() + 1e-6 * (v.max() - v.min()) + 1e-3 * abs(v.max() - v.min())
        c = [float(x) for x in c]
        exact = check_upper_bound(c, 0, 0, T).satisfied
        got = _c_check(lib, c, T)
        assert not (got == 0 and not exact), (trial, kind)  # never proves a violated bound
        assert not (got == 1 and exact), (trial, kind)  # a claimed violation is real
        undecided[kind] += got == 2
    # near-tangent cases may stay undecided (treated as violated); clear ones never do
    assert undecided[3] == 0 and undecided[4] == 0, undecided


# -- the example program and the CLI ------------------------------------------------------------


@needs_cc
def test_example_program_prints_the_python_plan(lib, tmp_path):
    sc = scenario_from_flags(distance=2.0, incline_deg=60, lateral=0.3)
    path = tmp_path / "in.txt"
    write_input_file(sc, path)
    run = subprocess.run(
        [str(lib.directory / "avp_example"), str(path)], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    rows = [line.split() for line in run.stdout.splitlines() if line.startswith("  ")]
    coeffs = np.array([[float(v) for v in r[1:]] for r in rows]).reshape(2, 4, 10)
    py = python_replan(sc)
    assert _rel(coeffs, py.result.trajectory.coeffs) <= REL_TOL
    bad = tmp_path / "bad.txt"
    bad.write_text("position 1 2\n")
    run = subprocess.run(
        [str(lib.directory / "avp_example"), str(bad)], capture_output=True, text=True
    )
    assert run.returncode == 2 and "too few numbers" in run.stderr


@needs_cc
def test_example_program_reads_a_moving_pad_replan_request(lib, tmp_path):
    """The request file names every field of the generated table (pad velocity, previous plan,
    has_previous): avp_example replans onto the moving pad as the binding and Python do."""
    sc = _moving_wall((-1.0, 1.0, 0.0))
    prev = python_replan(sc).result.trajectory
    req = replan_request(sc, prev, 0.3)
    path = tmp_path / "replan.txt"
    write_input_file(req, path, previous=prev, previous_offset=0.3)
    names = [line.split()[0] for line in path.read_text().splitlines()[1:]]
    assert names == [f.name for f in INPUT_FIELDS]
    run = subprocess.run(
        [str(lib.directory / "avp_example"), str(path)], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    rows = [line.split() for line in run.stdout.splitlines() if line.startswith("  ")]
    coeffs = np.array([[float(v) for v in r[1:]] for r in rows]).reshape(2, 4, 10)
    c = lib.replan(req, previous=prev, previous_offset=0.3, t0=0.3)
    assert np.array_equal(coeffs, c.trajectory.coeffs)  # printed with 17 digits
    py = python_replan(req, previous=prev, t0=0.3)
    assert _rel(coeffs, py.result.trajectory.coeffs) <= REL_TOL


@needs_cc
@pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake")
def test_cmake_build(lib, tmp_path):
    build = tmp_path / "build"
    for cmd in (
        ["cmake", "-S", str(lib.directory), "-B", str(build)],
        ["cmake", "--build", str(build)],
    ):
        run = subprocess.run(cmd, capture_output=True, text=True)
        assert run.returncode == 0, run.stdout + run.stderr
    run = subprocess.run(
        [str(build / "avp_example"), str(lib.directory / "example_input.txt")],
        capture_output=True,
        text=True,
    )
    assert run.stdout.startswith("status 0 ok")


def test_cli_export_and_errors(tmp_path, capsys):
    assert main(["export", "--distance", "3.5", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "avp_replan.h").exists()
    assert main(["export", "--out", str(tmp_path / "d"), "--solver", "qrqp"]) == 5
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "qrqp" in err
    assert main(["export", "--out", str(tmp_path / "d"), "--formulation", "nlp"]) == 5


def test_export_refuses_unsupported_limits(tmp_path):
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    sc = sc.replace(vehicle=Vehicle(body_rate_max=20.0))
    with pytest.raises(CodegenError, match="body_rate_max"):
        export_c(sc, tmp_path)
    yaw = sc.replace(vehicle=Vehicle(yaw_moment_max=0.03))  # sampled in Python, absent in C
    with pytest.raises(CodegenError, match="yaw_moment_max"):
        export_c(yaw, tmp_path)
    assert reference_scenario(sc).planner.fov_fallback == "drop-all"


@needs_cc
def test_bench_example_times_the_request_and_reports_failures_as_codegen_errors(lib, tmp_path):
    from avp_opt.codegen.export import bench_example

    bench = bench_example(lib.directory, "example_input.txt", 5)
    assert bench.status == 0 and bench.runs == 5 and 0.0 < bench.median_ms <= bench.p99_ms
    with pytest.raises(CodegenError, match="cannot open"):
        bench_example(lib.directory, tmp_path / "missing.txt", 5)
    with pytest.raises(CodegenError, match="cannot run"):
        bench_example(tmp_path, "example_input.txt", 5)


@needs_cc
def test_workspace_formula_matches_the_c_layout(lib):
    """qp_workspace.workspace_doubles (AVP_QP_WORK) is the compiled avp_qp_workspace of avp_qp.c
    (whose layout is generated from the same table), for this export's sizes and others."""
    f = lib._lib.avp_qp_workspace
    f.restype = ctypes.c_long
    f.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_int)
    for n, meq, m_in in ((80, 49, 109), (120, 70, 200), (40, 0, 10), (30, 29, 1)):
        assert f(n, meq, m_in) == workspace_doubles(n, meq, m_in), (n, meq, m_in)


@needs_cc
def test_generated_structs_match_the_ctypes_mirror_member_by_member(lib, tmp_path):
    """avp_interface.h (compiled) and interface.ctypes_struct (the binding) give every member of
    the input and output structs the same offset and the structs the same size."""
    macros = {"AVP_SEGMENTS": lib.segments, "AVP_COEFFS": lib.segments * 4 * (lib.degree + 1)}
    prog = [
        "#include <stdio.h>",
        "#include <stddef.h>",
        '#include "avp_replan.h"',
        "int main(void) {",
    ]
    for struct, fields in (
        ("avp_replan_input", INPUT_FIELDS),
        ("avp_replan_output", OUTPUT_FIELDS),
    ):
        prog.append(f'printf("{struct} %zu\\n", sizeof({struct}));')
        prog += [
            f'printf("{struct}.{f.name} %zu\\n", offsetof({struct}, {f.name}));' for f in fields
        ]
    prog += ["return 0;", "}"]
    (tmp_path / "layout.c").write_text("\n".join(prog))
    exe = tmp_path / "layout"
    subprocess.run(
        ["cc", "-std=c99", f"-I{lib.directory}", str(tmp_path / "layout.c"), "-o", str(exe)],
        check=True,
    )
    printed = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    compiled = dict(zip(printed[::2], (int(x) for x in printed[1::2]), strict=True))
    for struct, fields in (
        ("avp_replan_input", INPUT_FIELDS),
        ("avp_replan_output", OUTPUT_FIELDS),
    ):
        mirror = ctypes_struct(struct, fields, macros)
        assert compiled[struct] == ctypes.sizeof(mirror)
        for f in fields:
            assert compiled[f"{struct}.{f.name}"] == getattr(mirror, f.name).offset, f.name


def test_parameter_offsets_are_the_symbolic_qps_parameters():
    """The header's AVP_P_* offsets, evaluated, are the cumulative sizes of
    interface.PARAMETERS, whose total is the generated function's parameter count."""
    sc = reference_scenario(scenario_from_flags(distance=3.5, incline_deg=90))
    fn, _ = qp_data_function(sc)
    S, n = sc.planner.segments, sc.planner.segments * 4 * (sc.planner.degree + 1)
    sizes = parameter_sizes(S, n)
    assert sum(sizes) == fn.nnz_in(0)
    offsets = {"AVP_SEGMENTS": S, "AVP_COEFFS": n}
    for line in header().splitlines():
        if line.startswith("#define AVP_P_"):
            _, name, expr = line.split(maxsplit=2)
            offsets[name] = count_of(expr, offsets)
    assert [offsets[f"AVP_P_{name.upper()}"] for name, _ in PARAMETERS] == list(
        np.cumsum([0, *sizes[:-1]])
    )
    assert offsets["AVP_P_SIZE"] == fn.nnz_in(0)


def test_a_new_input_field_reaches_the_header_the_packing_and_the_binding(monkeypatch):
    """One row of the specification is all a new run-time input takes."""
    extra = interface.CField("wind", "double", "3", "mean wind, m/s")
    monkeypatch.setattr(interface, "INPUT_FIELDS", (*interface.INPUT_FIELDS, extra))
    monkeypatch.setattr(interface, "_INPUTS", {f.name: f for f in interface.INPUT_FIELDS})
    monkeypatch.setattr(interface, "PARAMETERS", (*interface.PARAMETERS, ("wind", None)))
    h, c = interface.header(), interface.source()
    assert "    double wind[3];  /* mean wind, m/s */" in h
    assert "#define AVP_P_WIND (AVP_P_PREVIOUS_OFFSET + 1)" in h
    assert "for (i = 0; i < 3; ++i) p[AVP_P_WIND + i] = in->wind[i];" in c
    assert '{"wind", offsetof(avp_replan_input, wind), 3, 0},' in c  # example.c reads it
    assert interface.parameter_sizes(2, 80)[-1] == 3
    mirror = interface.ctypes_struct(
        "Input", interface.INPUT_FIELDS, {"AVP_SEGMENTS": 2, "AVP_COEFFS": 80}
    )
    assert mirror.wind.size == 3 * ctypes.sizeof(ctypes.c_double)
