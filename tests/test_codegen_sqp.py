"""The C library's ``sqp`` formulation against the coefficient NLP solved by ipopt (Python).

The FoV cone makes that NLP non-convex: the C SQP and ipopt, started from the same point, may end
in different local minima, and which one can depend on the CPU's round-off. The tests therefore
compare coefficients only where the minimum is unique (no FoV row imposed: the convex QP), and
otherwise check the C answer against the problem itself (feasibility, KKT conditions with
multipliers estimated from the point, positive curvature: a strict local minimum) and its cost
against ipopt's by a stated margin and against the FoV-free QP's from below.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess

import numpy as np
import pytest

from avp_opt.codegen.binding import CReplanner, replan_request
from avp_opt.codegen.export import build_c, export_c
from avp_opt.codegen.sqp_reference import python_sqp_replan, reference_nlp
from avp_opt.formulations.nlp import FEAS_TOL, check_local_minimum, solve_nlp
from avp_opt.scenario import Scenario, scenario_from_flags
from avp_opt.thrust_bounds import check_thrust
from avp_opt.trajectory import Trajectory

from conftest import CODEGEN_CASES, assert_c_step_is_its_pad_frame_step_moved, codegen_other_layout

HAS_CC = shutil.which("cc") is not None and shutil.which("make") is not None
pytestmark = pytest.mark.skipif(not HAS_CC, reason="no C compiler or make")

REL_TOL = 1e-6
"""Relative coefficient difference allowed where the minimum is unique (the convex QP)."""
KKT_CHECK_TOL = 1e-5
"""Largest KKT residual of a certified local minimum (stationarity relative to the size of its
terms, :attr:`~avp_opt.formulations.nlp.LocalMinimumCheck.stationarity_scale`). The C SQP
stops on a vanishing step (``NOISE_STEP_TOL`` = 1e-5 relative, ``avp_sqp.c``), not on a KKT
residual: on the 1.5 m, 45-degree pad its stationarity is about 2e-6 relative, ipopt's 1e-9."""
COST_MARGIN = 0.5
"""How much dearer than ipopt's local minimum the C library's may be: the cone makes the NLP
non-convex, and on the 45-degree pad at azimuth 30 degrees two strict local minima 28 % apart
in snap cost are reached from the same start, by either solver depending on round-off."""


def _export(tmp_path_factory, sc: Scenario, name: str) -> CReplanner:
    out = tmp_path_factory.mktemp(name)
    export_c(sc, out, formulation="sqp")
    build_c(out)
    return CReplanner(out)


@pytest.fixture(scope="module")
def lib_sqp(tmp_path_factory):
    return _export(tmp_path_factory, scenario_from_flags(distance=3.5, incline_deg=90), "sqp")


@pytest.fixture(scope="module")
def lib_sqp_other(tmp_path_factory):
    sc = codegen_other_layout(scenario_from_flags(distance=3.5, incline_deg=90))
    return _export(tmp_path_factory, sc, "sqp_other")


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _mirror(coeffs: np.ndarray) -> np.ndarray:
    """The plan reflected in the vertical plane y = 0: y and yaw change sign."""
    m = coeffs.copy()
    m[:, 1, :] *= -1.0
    m[:, 3, :] *= -1.0
    return m


def _certified_cost(req: Scenario, prev: Trajectory | None, t: float, traj: Trajectory) -> float:
    """``traj`` (the C library's answer) is a strict local minimum of the coefficient NLP that the
    C library solves at ``traj``'s durations, checked from the problem alone; its snap cost lies
    above that of the FoV-free QP (a convex relaxation, so a bound on every feasible plan)."""
    nlp = reference_nlp(req, traj.durations, prev, t)
    assert nlp is not None
    x = nlp.x_from_trajectory(Trajectory(durations=traj.durations, coeffs=traj.coeffs))
    check = check_local_minimum(nlp, x)
    assert check.violation <= FEAS_TOL, check.violation
    assert check.is_strict_local_minimum(kkt_tol=KKT_CHECK_TOL), (check.kkt, check.min_curvature)
    cost = nlp.snap_cost_of(x)
    assert cost >= nlp.cost_scale * (1.0 - 1e-9)
    return cost


def _compare(lib: CReplanner, req: Scenario, prev: Trajectory | None, t: float) -> dict:
    """The C library's answer against the Python path's on one request (module docstring)."""
    py = python_sqp_replan(req, previous=prev, t0=t)
    c = lib.replan(req, previous=prev, previous_offset=t, t0=t)
    assert c.status == py.status, (c.reason_text, py.error)
    if py.status:
        return {"compared": False}
    assert (c.fov_passes == 1) == py.imposed
    assert all(b.satisfied for b in check_thrust(c.trajectory, req.vehicle))
    if not py.imposed:
        # The convex QP of the FoV pass: a unique minimum, the same coefficients.
        assert c.extensions == py.extensions
        assert _rel(c.trajectory.coeffs, py.trajectory.coeffs) <= REL_TOL
        return {"compared": True, "imposed": False}
    assert c.sqp_converged and c.fov_violation <= 1e-6
    cost = _certified_cost(req, prev, t, c.trajectory)
    if c.extensions == py.extensions:
        assert py.nlp is not None
        assert cost <= (1.0 + COST_MARGIN) * py.nlp.snap_cost
    return {"compared": True, "imposed": True}


def test_sqp_matches_ipopt_over_scenarios(lib_sqp):
    """16 first plans and 8 replans 0.3 s later (24 requests): the same status and FoV decision
    as the Python path; on the convex requests (no FoV row imposed) the same time extensions and
    coefficients to 1e-6; on the others the C answer is a strict local minimum of the NLP it
    solves (feasible, KKT with multipliers estimated from the point alone, positive curvature on
    the active rows' null space), whichever minimum ipopt reaches, at most 50 % dearer than
    ipopt's (``COST_MARGIN``)."""
    compared = imposed = 0
    for i, flags in enumerate(CODEGEN_CASES):
        sc = scenario_from_flags(**flags)
        requests = [(sc, None, 0.0)]
        if i % 2 == 0:
            prev = python_sqp_replan(sc).trajectory
            requests.append((replan_request(sc, prev, 0.3), prev, 0.3))
        for req, prev, t in requests:
            out = _compare(lib_sqp, req, prev, t)
            compared += out["compared"]
            imposed += out.get("imposed", False)
    assert compared >= 20 and imposed >= 15


def test_two_local_minima_on_the_oblique_pad(lib_sqp):
    """The 45-degree pad at azimuth 30 degrees, 2.5 m: the cone makes the coefficient NLP
    non-convex. Whatever each solver reaches from the same start, every answer it returns is a
    strict local minimum, and the certificate's multipliers, estimated from the point alone,
    are ipopt's own (unique under strict complementarity and independent active gradients)."""
    sc = scenario_from_flags(distance=2.5, incline_deg=45, azimuth_deg=30)
    py = python_sqp_replan(sc)
    c = lib_sqp.replan(sc)
    assert py.status == c.status == 0 and py.imposed and py.nlp is not None
    nlp = reference_nlp(sc, py.trajectory.durations)
    assert nlp is not None
    check = check_local_minimum(nlp, py.nlp.x)
    assert check.is_strict_local_minimum(kkt_tol=KKT_CHECK_TOL)
    assert np.max(np.abs(check.lam_g - py.nlp.lam_g)) <= 1e-6 * max(
        1.0, float(np.max(np.abs(py.nlp.lam_g)))
    )
    _certified_cost(sc, None, 0.0, c.trajectory)


def test_the_check_rejects_what_is_not_a_minimum(lib_sqp):
    """The certificate fails a perturbed answer (infeasible, not stationary) and, on the 7.5 m
    wall, the symmetric plan: a KKT point whose reduced Hessian has a negative eigenvalue."""
    sc = scenario_from_flags(distance=2.5, incline_deg=45, azimuth_deg=30)
    py = python_sqp_replan(sc)
    assert py.nlp is not None
    nlp = reference_nlp(sc, py.trajectory.durations)
    assert nlp is not None
    x = py.nlp.x + 1e-3 * np.random.default_rng(0).standard_normal(py.nlp.x.size)
    bad = check_local_minimum(nlp, x)
    assert not bad.is_kkt_point() and bad.violation > 1e-4
    wall = scenario_from_flags(distance=7.5, incline_deg=90)
    ref = python_sqp_replan(wall)
    c = lib_sqp.replan(wall)
    wall_nlp = reference_nlp(wall, c.trajectory.durations)
    assert wall_nlp is not None
    sym = solve_nlp(
        wall_nlp,
        "ipopt",
        x0=wall_nlp.x_from_trajectory(_symmetrised(c.trajectory)),
        tol=1e-10,
        max_iter=500,
    )
    assert ref.status == 0
    if sym.status.ok and sym.trajectory is not None:
        y = sym.trajectory.evaluate(np.linspace(0.0, sym.trajectory.t_final, 400), 0)[:, 1]
        if np.max(np.abs(y)) < 1e-6:  # ipopt stayed on the symmetry plane: the saddle
            check = check_local_minimum(wall_nlp, sym.x)
            assert check.is_kkt_point(kkt_tol=KKT_CHECK_TOL)
            assert check.min_curvature < 0.0


def _symmetrised(traj: Trajectory) -> Trajectory:
    """The average of a plan and its mirror image in y = 0: a start on the symmetry plane."""
    coeffs = 0.5 * (traj.coeffs + _mirror(traj.coeffs))
    return Trajectory(durations=traj.durations, coeffs=coeffs)


def test_sqp_leaves_the_symmetric_saddle(lib_sqp):
    """On the 7.5 m wall the symmetric plan is a KKT point with negative curvature (a saddle):
    the C SQP leaves it and swerves; its answer and the answer's mirror image are both strict
    local minima of the NLP, of the same cost."""
    sc = scenario_from_flags(distance=7.5, incline_deg=90)
    c = lib_sqp.replan(sc)
    py = python_sqp_replan(sc)
    assert c.status == py.status == 0 and c.sqp_converged
    t = np.linspace(0.0, c.trajectory.t_final, 400)
    assert np.max(np.abs(c.trajectory.evaluate(t, 0)[:, 1])) > 0.01  # m off the symmetry plane
    mirror = dataclasses.replace(c.trajectory, coeffs=_mirror(c.trajectory.coeffs))
    costs = [_certified_cost(sc, None, 0.0, tr) for tr in (c.trajectory, mirror)]
    assert costs[1] == pytest.approx(costs[0], rel=1e-9)


def test_sqp_second_layout_matches_ipopt(lib_sqp_other):
    """Degree 11, 3 segments, 4 FoV points, strict policy (targets 0), v_slope free."""
    compared = 0
    for flags in CODEGEN_CASES[4:8] + CODEGEN_CASES[-2:]:
        out = _compare(lib_sqp_other, codegen_other_layout(scenario_from_flags(**flags)), None, 0.0)
        compared += out["compared"]
    assert compared >= 4


@pytest.mark.parametrize(
    "change, status",
    [
        (dict(vehicle=dict(thrust_max=2.6)), 2),  # bounds still violated after 10 extensions
        (dict(vehicle=dict(thrust_max=2.0)), 2),  # motors too weak
        (dict(target=dict(inclination_deg=120.0)), 1),  # outside [0, 90] degrees
    ],
)
def test_sqp_failures_give_python_status(lib_sqp, change, status):
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    if "vehicle" in change:
        sc = sc.replace(vehicle=dataclasses.replace(sc.vehicle, **change["vehicle"]))
        assert python_sqp_replan(sc).status == status
        assert lib_sqp.replan(sc).status == status
    else:  # the Python scenario loader refuses it; the C library checks the raw input
        inp = lib_sqp.request(sc)
        inp.pad_inclination = math.radians(change["target"]["inclination_deg"])
        assert lib_sqp.call(inp).status == status


def test_sqp_example_program_reports_convergence(lib_sqp):
    run = subprocess.run(
        [str(lib_sqp.directory / "avp_example"), "example_input.txt"],
        cwd=lib_sqp.directory,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    fields = dict(line.split(maxsplit=1) for line in run.stdout.splitlines() if " " in line)
    assert fields["status"].startswith("0") and fields["sqp_converged"] == "1"
    assert float(fields["fov_violation"]) <= 1e-6


@pytest.mark.parametrize("velocity", [(0.0, 1.0, 0.0), (-1.0, 1.0, 0.0)])
def test_sqp_on_a_moving_pad_is_its_pad_frame_step_moved_back(lib_sqp, velocity):
    """The sqp formulation re-linearises the exact cone around its own (pad-frame) iterates: on
    a translating pad its answer, first plan and replan, is bitwise its static answer in the
    pad's frame moved back by v (t - t0) (the Python reference, an NLP, refuses moving pads),
    and that answer is a certified local minimum of the pad-frame NLP."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90, pad_velocity=velocity)
    assert_c_step_is_its_pad_frame_step_moved(lib_sqp, sc)
    first = lib_sqp.replan(sc)
    assert first.sqp_converged
    assert_c_step_is_its_pad_frame_step_moved(
        lib_sqp, replan_request(sc, first.trajectory, 0.3), first.trajectory, 0.3
    )
    rel = sc.in_pad_frame()
    still = lib_sqp.replan(rel).trajectory
    assert _certified_cost(rel, None, 0.0, still) > 0.0
