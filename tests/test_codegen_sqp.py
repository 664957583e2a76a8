"""The C library's ``sqp`` formulation against the coefficient NLP solved by ipopt (Python)."""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess

import numpy as np
import pytest

from avp_opt.codegen.binding import CReplanner, replan_request
from avp_opt.codegen.export import build_c, export_c
from avp_opt.codegen.layout import reference_scenario
from avp_opt.codegen.sqp_reference import python_sqp_replan
from avp_opt.formulations.nlp import build_coefficient_nlp, constraint_violation
from avp_opt.scenario import Scenario, scenario_from_flags
from avp_opt.trajectory import Trajectory

from conftest import CODEGEN_CASES, codegen_other_layout

HAS_CC = shutil.which("cc") is not None and shutil.which("make") is not None
pytestmark = pytest.mark.skipif(not HAS_CC, reason="no C compiler or make")

REL_TOL = 1e-6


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


def _symmetric(sc: Scenario) -> bool:
    """The request is its own mirror image in y = 0 (then so are the NLP's solutions, as a set)."""
    st, tg = sc.start, sc.target
    lateral = [st.position[1], st.velocity[1], st.acceleration[1], st.jerk[1], st.snap[1]]
    return (
        max(abs(v) for v in lateral) < 1e-12
        and abs(tg.position[1]) < 1e-12
        and tg.azimuth_deg == 0.0
        and st.yaw_deg == st.yaw_rate_deg == st.yaw_accel_deg == 0.0
    )


def _compare(lib: CReplanner, req: Scenario, prev: Trajectory | None, t: float) -> dict:
    py = python_sqp_replan(req, previous=prev, t0=t)
    c = lib.replan(req, previous=prev, previous_offset=t, t0=t)
    assert c.status == py.status, (c.reason_text, py.error)
    if py.status:
        return {"compared": False}
    assert c.extensions == py.extensions
    assert (c.fov_passes == 1) == py.imposed
    if py.imposed:
        assert c.sqp_converged and c.fov_violation <= 1e-6
    err = _rel(c.trajectory.coeffs, py.trajectory.coeffs)
    mirrored = _rel(c.trajectory.coeffs, _mirror(py.trajectory.coeffs))
    if _symmetric(req) and mirrored < err:
        err = mirrored
    assert err <= REL_TOL
    return {"compared": True, "imposed": py.imposed, "iterations": c.sqp_iterations}


def test_sqp_matches_ipopt_over_scenarios(lib_sqp):
    """16 first plans and 8 replans 0.3 s later (24 requests): same status, time extensions and
    FoV decision as the Python path, the C SQP converged on every imposed cone, and the same
    coefficients to 1e-6 (or those of the mirror-image plan on a request symmetric in y = 0,
    where the NLP has two mirror-image minima and either solver may pick either)."""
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


def test_sqp_leaves_the_symmetric_saddle(lib_sqp):
    """On the 7.5 m wall the symmetric plan is a KKT point with negative curvature (a saddle):
    the C SQP leaves it and swerves; its mirror image is as feasible and as cheap."""
    sc = scenario_from_flags(distance=7.5, incline_deg=90)
    c = lib_sqp.replan(sc)
    py = python_sqp_replan(sc)
    assert c.status == py.status == 0 and c.sqp_converged
    t = np.linspace(0.0, c.trajectory.t_final, 400)
    assert np.max(np.abs(c.trajectory.evaluate(t, 0)[:, 1])) > 0.01  # m off the symmetry plane
    ref = reference_scenario(sc)
    ref = ref.replace(planner=dataclasses.replace(ref.planner, fov_passes=1))
    nlp = build_coefficient_nlp(
        ref, c.trajectory.durations, fov_targets=py.targets, thrust_samples=0
    )
    for coeffs in (c.trajectory.coeffs, _mirror(c.trajectory.coeffs)):
        x = nlp.x_from_trajectory(Trajectory(durations=c.trajectory.durations, coeffs=coeffs))
        assert max(constraint_violation(nlp, x).values()) <= 1e-7
        assert float(nlp.function("f")(x)) * nlp.cost_scale == pytest.approx(
            py.nlp.snap_cost, rel=1e-8
        )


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
