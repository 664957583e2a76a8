"""The perching QP as one CasADi function of the run-time inputs (for C code generation).

:func:`avp_opt.formulations.qp.build_perching_qp` evaluates the program of
:mod:`avp_opt.formulations.program` for one scenario. The exported C library needs the same QP as
a function of the inputs the AVP loop changes between calls (:mod:`.layout`), with a fixed
sparsity pattern, so that CasADi can generate it and a QP solver of fixed structure can take it.
:func:`qp_data_function` calls the program's groups on those inputs as symbols, so its rows are
those of ``build_perching_qp`` (same order, same specifications; ``tests/test_codegen.py``
compares them entry by entry). What is particular to the C library is where the inputs come from:

* the durations are ``T/S`` each, ``T`` an input; the pad axes and the touchdown yaw come from the
  pad's angles (:func:`~avp_opt.formulations.program.pad_axes`,
  :func:`~avp_opt.formulations.program.touchdown_yaw`);
* a translating pad is planned in its frame, as :func:`avp_opt.planner.plan` does
  (:meth:`~avp_opt.scenario.Scenario.in_pad_frame`): the start rows hold the start velocity
  minus ``pad_velocity`` (m/s, world frame), the pad sits at ``pad_position`` (its centre at
  the plan's start), and the impact velocity rows are relative to the pad. The previous plan
  ``prev_c`` is that frame's: ``avp_replan.c`` moves the caller's world-frame plan into it
  (``x(t) - v (t - t0)``) and the answer back (``+ v (t - t0)``);
* the attitude-window samples ``T - t_k + j dt`` move between segments as ``T`` changes: they are
  located at run time (an ``if_else`` per segment, a fixed pattern);
* the FoV points are linearised around the previous plan evaluated at ``offset + k T/(n_p + 1)``
  (piecewise, like :meth:`Trajectory.evaluate`, including the extrapolation past its end), with
  the same CasADi margin as the Python path (:func:`avp_opt.models.fov_linearization_function`)
  and the same target policy. A flag ``use_fov`` sets their bounds to +-inf, which gives the
  FoV-free QP of the same pattern.

Two more inputs serve the C library's ``sqp`` formulation (:mod:`avp_opt.codegen.c` file
``avp_sqp.c``), which re-linearises the exact cone around its own iterates: ``targets`` replace
the policy's right-hand sides when ``fixed_targets`` is 1 (an NLP needs targets that do not move
with the linearisation point). Four more outputs give the exact smooth margin ``h(xi0_k)`` at
the linearisation points (``margin``, m), the policy's targets there (``target``, m), and the
margin's gradient and Hessian with respect to ``xi`` there (``gradient``, 7 entries per point;
``curvature``, 49 per point, row-major), which the SQP's Lagrangian and its convexification
need.
With ``fixed_targets = 0`` the rows are those of ``build_perching_qp``.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from ..formulations.fov import PROGRESS_SHARE, trust_half_widths
from ..formulations.program import (
    FovPoint,
    PerchInputs,
    Point,
    SplineExpr,
    cost_hessian,
    pad_axes,
    program_rows,
    touchdown_yaw,
)
from ..formulations.rows import RowSpec
from ..models import fov_linearization_function
from ..scenario import Scenario
from .interface import PARAMETERS, parameter_sizes
from .layout import ReplanLayout, layout_of

__all__ = ["QP_INPUTS", "pad_normal_function", "qp_data_function", "qp_parameter_vector"]

QP_INPUTS = tuple(name for name, _ in PARAMETERS)
"""The run-time inputs the QP depends on, concatenated in this order into its parameter ``p``."""


def _poly(c: list[ca.SX], t: ca.SX) -> ca.SX:
    out = c[-1]
    for k in range(len(c) - 2, -1, -1):
        out = out * t + c[k]
    return out


def _previous_state(lay: ReplanLayout, d: ca.SX, c: ca.SX, t: ca.SX) -> ca.SX:
    """``xi = (x, y, z, psi, a_x, a_y, a_z)`` of the previous plan at ``t`` s after its start,
    as :meth:`Trajectory.evaluate` (last segment extrapolated; first before its start)."""
    S, w, cl = lay.segments, lay.degree + 1, lay.coefficients
    breaks = [ca.SX(0)]
    for i in range(S):
        breaks.append(breaks[-1] + d[i])
    vals = []
    for axis, order in ((0, 0), (1, 0), (2, 0), (3, 0), (0, 2), (1, 2), (2, 2)):
        value = ca.SX(0)
        for i in range(S - 1, -1, -1):
            coef = [c[cl.start(i, axis) + k] for k in range(w)]
            for _ in range(order):
                coef = [coef[k] * k for k in range(1, len(coef))] or [ca.SX(0)]
            v = _poly(coef, t - breaks[i])
            value = v if i == S - 1 else ca.if_else(t < breaks[i + 1], v, value)
        vals.append(value)
    return ca.vertcat(*vals)


def qp_data_function(scenario: Scenario) -> tuple[ca.Function, tuple[RowSpec, ...]]:
    """``f(p, use_fov, targets, fixed_targets) -> (H, g, A, lba, uba, margin, target, gradient,
    curvature)``
    of the perching QP ``min 1/2 z'Hz + g'z, lba <= A z <= uba`` in the normalised coefficients
    of :mod:`avp_opt.formulations.qp`, and the rows' specifications: the groups of
    :mod:`avp_opt.formulations.program` at the C library's inputs. ``p`` is :data:`QP_INPUTS`
    concatenated (:func:`qp_parameter_vector`); ``targets`` has one entry per FoV point (m);
    the last two inputs and four outputs are those of the module docstring's SQP."""
    lay = layout_of(scenario)
    pl, perch = scenario.planner, scenario.perch
    S, cl = lay.segments, lay.coefficients
    n = cl.n
    sizes = parameter_sizes(S, n)
    p = ca.SX.sym("p", sum(sizes))
    use_fov = ca.SX.sym("use_fov")
    targets = ca.SX.sym("targets", lay.fov_points)
    fixed = ca.SX.sym("fixed_targets")
    part = dict(zip(QP_INPUTS, ca.vertsplit(p, list(np.cumsum([0, *sizes]))), strict=True))
    yaw, pad_s, incl, azim, T, prev_d, prev_c, offset = (
        part[k]
        for k in (
            "yaw",
            "pad_position",
            "pad_inclination",
            "pad_azimuth",
            "duration",
            "previous_durations",
            "previous_coeffs",
            "previous_offset",
        )
    )
    durations = [T / S] * S
    normal, upslope = pad_axes(incl, azim)
    # the pad's frame (Scenario.in_pad_frame): the start velocity relative to the pad (exactly
    # the start velocity for a static pad: x - 0 = x in floating point)
    vel = part["velocity"] - part["pad_velocity"]
    start = [part["position"], vel, part["acceleration"], part["jerk"], part["snap"]]
    yaw0 = [yaw[0], yaw[1], yaw[2], 0.0, 0.0]
    margins: list[ca.SX] = []
    policy: list[ca.SX] = []
    gradient: list[ca.SX] = []
    curvature: list[ca.SX] = []
    fov: list[FovPoint] = []
    if lay.fov:
        sqp = (targets, fixed, margins, policy, gradient, curvature)
        fov = _fov_points(scenario, lay, T, prev_d, prev_c, offset, pad_s, use_fov, sqp)
    inputs = PerchInputs(
        start=[[start[r][a] for a in range(3)] + [yaw0[r]] for r in range(5)],
        touchdown_position=[pad_s[a] + perch.standoff * normal[a] for a in range(3)],
        normal=normal,
        upslope=upslope,
        touchdown_yaw=touchdown_yaw(yaw[0], azim),
        alpha=perch.alpha,
        q=perch.q,
        v_in=perch.v_in,
        v_slope=perch.v_slope,
        # the samples t_f - t_k + j dt move between segments as T changes: located at run time
        window=[Point(t=T - perch.t_k + perch.dt * j) for j in range(lay.window_samples)],
        fov=fov,
        trust=trust_half_widths().tolist(),
    )
    z = ca.SX.sym("z", n)
    rows = program_rows(SplineExpr(cl, z, durations), inputs)
    A = ca.jacobian(ca.vertcat(*[ca.SX(r.expr) for r in rows]), z)
    lba = ca.vertcat(*[ca.SX(r.lo) for r in rows])
    uba = ca.vertcat(*[ca.SX(r.hi) for r in rows])
    H = cost_hessian(cl, pl.cost_derivative, pl.yaw_weight, durations)
    g = ca.SX(n, 1)
    f = ca.Function(
        "avp_qp_data",
        [p, use_fov, targets, fixed],
        [H, g, A, lba, uba] + [ca.vertcat(*x) for x in (margins, policy, gradient, curvature)],
        ["p", "use_fov", "targets", "fixed_targets"],
        ["h", "g", "a", "lba", "uba", "margin", "target", "gradient", "curvature"],
    )
    return f, tuple(r.spec for r in rows)


def _fov_points(scenario, lay, T, prev_d, prev_c, offset, pad_s, use_fov, sqp) -> list[FovPoint]:
    """The FoV points of the program (:func:`~avp_opt.formulations.program.fov_rows`),
    linearised around the previous plan evaluated at ``offset + k T/(n_p + 1)`` (``sqp``: the
    fixed targets, their flag, and the lists that receive ``h0``, the policy's targets and the
    margin's gradient and Hessian)."""
    targets, fixed, margins, policy, gradient, curvature = sqp
    cam = scenario.camera
    half = trust_half_widths()
    lin = fov_linearization_function()
    ratio = math.tan(math.radians(cam.fov_deg) / 2.0)
    xs, ps = ca.SX.sym("xi", 7), ca.SX.sym("s", 3)
    h_xs, _ = lin(xs[0:3], xs[3], xs[4:7], ps, ca.DM(cam.offset), math.radians(cam.tilt_deg), ratio)
    hess = ca.Function("fov_hessian", [xs, ps], [ca.vec(ca.hessian(h_xs, xs)[0].T)])
    S, n_p = lay.segments, lay.fov_points
    points = []
    for k in range(1, n_p + 1):
        # t_k = k T / (n_p + 1) lies at the same place of the same segment whatever T is.
        u = k * S / (n_p + 1)
        seg = min(int(math.floor(u)), S - 1)
        xi0 = _previous_state(lay, prev_d, prev_c, offset + k * T / (n_p + 1))
        h0, grad = lin(
            xi0[0:3], xi0[3], xi0[4:7], pad_s, ca.DM(cam.offset), math.radians(cam.tilt_deg), ratio
        )
        if scenario.planner.fov_policy == "strict":
            target = ca.SX(0)
        else:
            best = sum(ca.fabs(grad[i]) * half[i] for i in range(7))
            target = ca.fmin(0, h0 + PROGRESS_SHARE * best)
        margins.append(h0)
        policy.append(target)
        gradient.append(ca.vec(grad))
        curvature.append(hess(xi0, pad_s))
        target = ca.if_else(fixed > 0.5, targets[k - 1], target)
        point = Point(seg=seg, tau=u - seg)
        points.append(
            FovPoint(k - 1, point, ca.vertsplit(xi0), h0, ca.vertsplit(grad), target, use_fov)
        )
    return points


@functools.lru_cache(maxsize=1)
def pad_normal_function() -> ca.Function:
    """``avp_pad_normal(inclination, azimuth) -> n`` (rad -> unit vector): the program's pad
    normal (:func:`~avp_opt.formulations.program.pad_axes`), which the C library's input check
    (start in front of the pad) evaluates."""
    incl, azim = ca.SX.sym("inclination"), ca.SX.sym("azimuth")
    normal, _ = pad_axes(incl, azim)
    return ca.Function(
        "avp_pad_normal", [incl, azim], [ca.vertcat(*normal)], ["inclination", "azimuth"], ["n"]
    )


def qp_parameter_vector(values: dict[str, np.ndarray | float]) -> np.ndarray:
    """Concatenate run-time inputs (names of :data:`QP_INPUTS`) into the QP's ``p``."""
    return np.concatenate([np.atleast_1d(np.asarray(values[k], float)).ravel() for k in QP_INPUTS])
