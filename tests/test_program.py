"""The perching program (formulations/program.py): one description feeding the QP, the NLP and C."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil

import casadi as ca
import numpy as np
import pytest

from avp_opt.codegen.binding import CReplanner, python_replan
from avp_opt.codegen.export import build_c, export_c
from avp_opt.formulations import program
from avp_opt.formulations.nlp import build_coefficient_nlp
from avp_opt.formulations.program import Point, Row, SplineExpr, pad_axes, touchdown_yaw
from avp_opt.formulations.qp import PerchingQP, build_perching_qp
from avp_opt.formulations.rows import RowSpec
from avp_opt.scenario import PadFrame, scenario_from_flags
from avp_opt.spline_layout import CoefficientLayout

HAS_CC = shutil.which("cc") is not None and shutil.which("make") is not None


def test_spline_expressions_are_the_trajectory_they_build():
    """A derivative of the symbolic spline, at a known segment or at a time located at run time,
    equals the exchange-format trajectory's derivative (monomials in seconds, numpy) there."""
    rng = np.random.default_rng(4)
    lay = CoefficientLayout(3, 9)
    durations = np.array([0.4, 0.7, 0.55])
    z_val = rng.normal(size=lay.n)
    traj = PerchingQP(None, None, durations, 9).trajectory(z_val)  # type: ignore[arg-type]
    z, t = ca.SX.sym("z", lay.n), ca.SX.sym("t")
    spl = SplineExpr(lay, z, durations.tolist())
    for order in range(5):
        for axis in range(4):
            located = ca.Function("f", [z, t], [spl.derivative(Point(t=t), axis, order)])
            for when in (0.05, 0.4 + 0.3, 1.5):
                want = traj.evaluate(when, order)[axis]
                got = float(located(z_val, when))
                assert got == pytest.approx(want, rel=1e-9, abs=1e-9 * (1 + abs(want)))
            seg, tau = 1, 0.35
            known = ca.Function("g", [z], [spl.derivative(Point(seg=seg, tau=tau), axis, order)])
            want = traj.evaluate(durations[0] + tau * durations[1], order)[axis]
            assert float(known(z_val)) == pytest.approx(want, rel=1e-9, abs=1e-9 * (1 + abs(want)))


@pytest.mark.parametrize(
    "inclination, azimuth, start_yaw",
    [(90.0, 0.0, 0.0), (40.0, 25.0, -170.0), (75.0, 180.0, 0.0), (30.0, -135.0, 350.0)],
)
def test_pad_axes_and_touchdown_yaw_are_the_scenarios(inclination, azimuth, start_yaw):
    """The program's symbolic pad frame and touchdown yaw (used by the C export) equal the
    scenario's numpy ones, including the tie of a pad straight behind the start yaw."""
    frame = PadFrame.from_angles(math.radians(inclination), math.radians(azimuth))
    normal, upslope = pad_axes(math.radians(inclination), math.radians(azimuth))
    assert np.allclose([float(v) for v in normal], frame.normal, atol=1e-15)
    assert np.allclose([float(v) for v in upslope], frame.upslope, atol=1e-15)
    sc = scenario_from_flags(distance=3.0, incline_deg=inclination, azimuth_deg=azimuth)
    sc = sc.replace(start=dataclasses.replace(sc.start, yaw_deg=start_yaw))
    got = float(touchdown_yaw(math.radians(start_yaw), math.radians(azimuth)))
    assert got == pytest.approx(sc.touchdown_yaw, abs=1e-12)


def test_a_group_may_not_write_rows_of_another():
    def stray(spl, inp):
        return [Row(spl.z[0], 0.0, 1.0, RowSpec("start"))]

    lay = CoefficientLayout(2, 9)
    inputs = program.PerchInputs(
        start=np.zeros((5, 4)),
        touchdown_position=np.zeros(3),
        normal=np.array([-1.0, 0.0, 0.0]),
        upslope=np.array([0.0, 0.0, 1.0]),
        touchdown_yaw=0.0,
        alpha=2.0,
        q=0.2,
        v_in=None,
        v_slope=None,
    )
    spl = SplineExpr(lay, ca.SX.sym("z", lay.n), [0.5, 0.5])
    with pytest.raises(ValueError, match="group 'extra' made a row of group 'start'"):
        program.program_rows(spl, inputs, groups=(("extra", stray),))


def test_equality_rows_come_first_whatever_the_group_order():
    """The solvers and the C library take the equality rows as the first ones: a group of
    equalities listed after the inequalities still gives its rows before them."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)

    def pinned(spl, inp):
        mid = Point(seg=0, tau=0.5)
        return [Row(spl.derivative(mid, 3, 1), 0.0, 0.0, RowSpec("pinned", "yaw_rate", True))]

    d = [0.6] * sc.planner.segments
    plain = build_perching_qp(sc, d).data
    groups = program.GROUPS + (("pinned", pinned),)
    old, program.GROUPS = program.GROUPS, groups
    try:
        data = build_perching_qp(sc, d).data
    finally:
        program.GROUPS = old
    eq = data.equality_mask
    assert data.m == plain.m + 1 and eq.sum() == plain.equality_mask.sum() + 1
    assert eq[: eq.sum()].all()
    assert data.rows[int(eq.sum()) - 1].group == "pinned"


def _rows(directory) -> int:
    """``AVP_ROWS`` of an exported library."""
    text = (directory / "avp_config.h").read_text()
    return int(re.search(r"#define AVP_ROWS (\d+)", text).group(1))  # type: ignore[union-attr]


def _ceiling_group(value: float):
    """An extra inequality group: the height at the first break at most ``value`` (m)."""

    def ceiling(spl: SplineExpr, inp: program.PerchInputs) -> list[Row]:
        at = Point(seg=0, tau=1.0)
        spec = RowSpec("ceiling", "z", order=0, axis=2, sample=1)
        return [Row(spl.derivative(at, 2, 0), -math.inf, value, spec)]

    return ceiling


@pytest.mark.skipif(not HAS_CC, reason="no C compiler or make")
def test_an_added_group_reaches_the_qp_the_nlp_and_the_c_library(monkeypatch, tmp_path):
    """A group written once, in the program, is a row of the QP that the planner honours, a row
    of the coefficient NLP with the same value, and a row of the generated C library, whose
    replan honours it and agrees with Python's."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    free = python_replan(sc).result.trajectory
    t1 = float(free.durations[0])
    height = float(free.evaluate(t1, 0)[2])
    ceiling = height - 0.03  # below the free optimum's height: the row binds
    export_c(sc, tmp_path / "plain")
    monkeypatch.setattr(program, "GROUPS", program.GROUPS + (("ceiling", _ceiling_group(ceiling)),))

    # the QP: the row with its bound, honoured by the plan
    res = python_replan(sc).result
    rows = [i for i, s in enumerate(res.qp.data.rows) if s.group == "ceiling"]
    assert len(rows) == 1 and res.qp.data.u[rows[0]] == ceiling
    traj = res.trajectory
    t1 = float(traj.durations[0])
    assert float(traj.evaluate(t1, 0)[2]) <= ceiling + 1e-6
    assert abs(float(free.evaluate(t1, 0)[2]) - height) < 1e-12  # (the free plan violated it)

    # the NLP: the same row, whose value at the plan is the plan's height there
    nlp = build_coefficient_nlp(sc, traj.durations.tolist(), fov=False)
    k = [i for i, s in enumerate(nlp.rows) if s.group == "ceiling"]
    assert len(k) == 1 and nlp.ubg[k[0]] == ceiling
    g = ca.Function("g", [nlp.x], [nlp.g])
    value = float(np.asarray(g(nlp.x_from_trajectory(traj))).ravel()[k[0]])
    assert value == pytest.approx(float(traj.evaluate(t1, 0)[2]), abs=1e-8)

    # the generated C library
    export_c(sc, tmp_path / "ceiling")
    assert _rows(tmp_path / "ceiling") == _rows(tmp_path / "plain") + 1
    build_c(tmp_path / "ceiling")
    c = CReplanner(tmp_path / "ceiling").replan(sc)
    assert c.status == 0, c.reason_text
    assert float(c.trajectory.evaluate(float(c.trajectory.durations[0]), 0)[2]) <= ceiling + 1e-6
    scale = max(1.0, float(np.abs(traj.coeffs).max()))
    assert float(np.abs(c.trajectory.coeffs - traj.coeffs).max()) / scale <= 1e-6
