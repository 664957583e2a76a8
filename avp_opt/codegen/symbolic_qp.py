"""The perching QP as one CasADi function of the run-time inputs (for C code generation).

:func:`avp_opt.formulations.qp.build_perching_qp` assembles the QP numerically for one scenario.
The exported C library needs the same QP as a function of the inputs the AVP loop changes between
calls (:mod:`.layout`), with a fixed sparsity pattern, so that CasADi can generate it and a QP
solver of fixed structure can take it. :func:`qp_data_function` builds exactly the rows of
``build_perching_qp`` (same order, same labels, same scaling; ``tests/test_codegen.py`` compares
them entry by entry):

* cost (eq. "cost integral") with the segment length ``D = T/S`` symbolic;
* start, continuity and touchdown equalities (eq. "acceleration constraint"), impact velocity;
* the attitude window (eq. "acceleration discrete ineq constraint"): the sample times
  ``T - t_k + j dt`` move between segments as ``T`` changes, so each row is the sum over the
  segments of an indicator times that segment's row (``if_else``, a fixed pattern);
* the FoV rows (eqs. "FoV linear", "FoV region"), linearised around the previous plan evaluated
  at ``offset + k T/(n_p + 1)`` (piecewise, like :meth:`Trajectory.evaluate`, including the
  extrapolation past its end), with the same CasADi margin as the Python path
  (:func:`avp_opt.models.fov_linearization_function`) and the same target policy. A flag
  ``use_fov`` sets their bounds to +-inf, which gives the FoV-free QP of the same pattern.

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

import math

import casadi as ca
import numpy as np

from ..formulations.fov import PROGRESS_SHARE, trust_half_widths
from ..formulations.qp import (
    START_ORDERS,
    continuity_spec,
    fov_specs,
    impact_spec,
    start_spec,
    touchdown_spec,
    window_spec,
)
from ..formulations.rows import RowSpec
from ..models import fov_linearization_function
from ..scenario import G, Scenario
from ..spline import basis_derivative, cost_matrix
from .interface import PARAMETERS, parameter_sizes
from .layout import ReplanLayout, layout_of

__all__ = ["QP_INPUTS", "qp_data_function", "qp_parameter_vector"]

QP_INPUTS = tuple(name for name, _ in PARAMETERS)
"""The run-time inputs the QP depends on, concatenated in this order into its parameter ``p``."""


def _derivative_row(N: int, order: int, tau: ca.SX | float, D: ca.SX) -> list[ca.SX | None]:
    """Symbolic :func:`avp_opt.spline.derivative_row`: the Bernstein basis' ``order``-th
    derivative at ``tau`` (:func:`avp_opt.spline.basis_derivative`) over ``D^r``; ``None``
    where it is exactly zero (a numeric ``tau`` at an end of the segment)."""
    return [
        None if isinstance(w, float) and w == 0.0 else w / D**order
        for w in basis_derivative(N, order, tau)
    ]


class _Rows:
    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[ca.SX] = []
        self.lo: list[ca.SX] = []
        self.hi: list[ca.SX] = []
        self.specs: list[RowSpec] = []

    def add(self, row: ca.SX, lo, hi, spec: RowSpec) -> None:
        self.rows.append(row)
        self.lo.append(ca.SX(lo) if not isinstance(lo, ca.SX) else lo)
        self.hi.append(ca.SX(hi) if not isinstance(hi, ca.SX) else hi)
        self.specs.append(spec)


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
    of :mod:`avp_opt.formulations.qp`, and the rows' specifications (the same as the numpy
    builder's, from the same constructors). ``p`` is :data:`QP_INPUTS`
    concatenated (:func:`qp_parameter_vector`); ``targets`` has one entry per FoV point (m);
    the last two inputs and four outputs are those of the module docstring's SQP."""
    lay = layout_of(scenario)
    pl, perch = scenario.planner, scenario.perch
    N, S, cl = lay.degree, lay.segments, lay.coefficients
    n = cl.n
    sizes = parameter_sizes(S, n)
    p = ca.SX.sym("p", sum(sizes))
    use_fov = ca.SX.sym("use_fov")
    targets = ca.SX.sym("targets", lay.fov_points)
    fixed = ca.SX.sym("fixed_targets")
    parts = ca.vertsplit(p, list(np.cumsum([0, *sizes])))
    pos, vel, acc, jerk, snap, yaw, pad_s, incl, azim, T, prev_d, prev_c, offset = parts
    D = T / S

    H = _cost_hessian(lay, pl.cost_derivative, pl.yaw_weight, D)

    rows = _Rows(n)

    def row_of(seg: int, axis: int, order: int, tau) -> ca.SX:
        r = ca.SX(1, n)
        vals = _derivative_row(N, order, tau, D)
        for k, v in enumerate(vals):
            if v is not None:
                r[cl.start(seg, axis) + k] = v
        return r

    start = [pos, vel, acc, jerk, snap]
    yaw0 = [yaw[0], yaw[1], yaw[2], ca.SX(0), ca.SX(0)]
    for order in range(START_ORDERS):
        for axis in range(4):
            value = start[order][axis] if axis < 3 else yaw0[order]
            rows.add(row_of(0, axis, order, 0.0), value, value, start_spec(order, axis))
    for i in range(S - 1):
        for order in range(START_ORDERS):
            for axis in range(4):
                r = row_of(i, axis, order, 1.0) - row_of(i + 1, axis, order, 0.0)
                rows.add(r, 0.0, 0.0, continuity_spec(i + 1, order, axis))

    # Pad frame (PadFrame.from_angles) and touchdown (Scenario.touchdown_*).
    dvec = ca.vertcat(ca.cos(azim), ca.sin(azim), 0)
    e3 = ca.vertcat(0, 0, 1)
    normal = ca.cos(incl) * e3 - ca.sin(incl) * dvec
    upslope = ca.sin(incl) * e3 + ca.cos(incl) * dvec
    s_td = pad_s + perch.standoff * normal
    a_td = perch.alpha * normal - ca.vertcat(0, 0, G)
    last = S - 1
    for axis in range(3):
        rows.add(row_of(last, axis, 0, 1.0), s_td[axis], s_td[axis], touchdown_spec(0, axis, S))
    for axis in range(3):
        rows.add(
            row_of(last, axis, 2, 1.0),
            a_td[axis],
            a_td[axis],
            touchdown_spec(2, axis, S),
        )
    diff = azim - yaw[0]
    psi_f = yaw[0] + diff - 2 * math.pi * ca.floor(diff / (2 * math.pi) + 0.5)
    rows.add(row_of(last, 3, 0, 1.0), psi_f, psi_f, touchdown_spec(0, 3, S))
    vel_rows = [row_of(last, axis, 1, 1.0) for axis in range(3)]
    if perch.v_in is not None:
        r = -(normal[0] * vel_rows[0] + normal[1] * vel_rows[1] + normal[2] * vel_rows[2])
        rows.add(r, perch.v_in, perch.v_in, impact_spec("v_in", S))
    if perch.v_slope is not None:
        r = upslope[0] * vel_rows[0] + upslope[1] * vel_rows[1] + upslope[2] * vel_rows[2]
        rows.add(r, perch.v_slope, perch.v_slope, impact_spec("v_slope", S))

    lo, hi = _window_box(scenario, a_td)
    for j in range(lay.window_samples):
        u = (T - perch.t_k + perch.dt * j) / D  # segment index plus local time
        for axis in range(3):
            r = ca.SX(1, n)
            for seg in range(S):
                after = u >= seg if seg > 0 else ca.SX(1)
                before = u < seg + 1 if seg < S - 1 else ca.SX(1)
                r = r + ca.if_else(ca.logic_and(after, before), 1, 0) * row_of(
                    seg, axis, 2, u - seg
                )
            rows.add(r, lo[axis], hi[axis], window_spec(j, axis))

    margins: list[ca.SX] = []
    policy: list[ca.SX] = []
    gradient: list[ca.SX] = []
    curvature: list[ca.SX] = []
    if lay.fov:
        sqp = (targets, fixed, margins, policy, gradient, curvature)
        _fov_rows(rows, scenario, lay, row_of, T, prev_d, prev_c, offset, pad_s, use_fov, sqp)

    A = ca.vertcat(*rows.rows)
    lba = ca.vertcat(*rows.lo)
    uba = ca.vertcat(*rows.hi)
    g = ca.SX(n, 1)
    f = ca.Function(
        "avp_qp_data",
        [p, use_fov, targets, fixed],
        [H, g, A, lba, uba] + [ca.vertcat(*x) for x in (margins, policy, gradient, curvature)],
        ["p", "use_fov", "targets", "fixed_targets"],
        ["h", "g", "a", "lba", "uba", "margin", "target", "gradient", "curvature"],
    )
    return f, tuple(rows.specs)


def _cost_hessian(lay: ReplanLayout, order: int, yaw_weight: float, D: ca.SX) -> ca.SX:
    """``P`` of eq. "cost integral": block diagonal ``2 w_a H(D)`` per segment and axis."""
    cl = lay.coefficients
    w = cl.width
    h = cost_matrix(lay.degree, order, 1.0)
    scale = D ** (1 - 2 * order)
    H = ca.SX(lay.coeffs, lay.coeffs)
    for i in range(lay.segments):
        for axis in range(4):
            base = cl.start(i, axis)
            weight = 2.0 * (yaw_weight if axis == 3 else 1.0)
            for k in range(w):
                for m in range(w):
                    if h[k, m] != 0.0 and weight != 0.0:
                        H[base + k, base + m] = weight * h[k, m] * scale
    return H


def _window_box(scenario: Scenario, a_td: ca.SX) -> tuple[list[ca.SX], list[ca.SX]]:
    """Symbolic :func:`avp_opt.formulations.qp.attitude_window` of the touchdown acceleration."""
    q = scenario.perch.q
    width = q * scenario.perch.alpha
    lo, hi = [], []
    for axis in range(3):
        a = a_td[axis]
        low = ca.fmin(a, (1.0 + q) * a)
        high = ca.fmax(a, (1.0 + q) * a)
        centre = 0.5 * (low + high)
        narrow = high - low < width
        lo.append(ca.if_else(narrow, centre - 0.5 * width, low))
        hi.append(ca.if_else(narrow, centre + 0.5 * width, high))
    return lo, hi


def _fov_rows(rows, scenario, lay, row_of, T, prev_d, prev_c, offset, pad_s, use_fov, sqp) -> None:
    """Rows ``fov[k]:cone`` and ``trust_region[k]:*`` of :func:`build_perching_qp` (``sqp``:
    the fixed targets, their flag, and the lists that receive ``h0``, the policy's targets and
    the margin's gradient and Hessian)."""
    targets, fixed, margins, policy, gradient, curvature = sqp
    cam = scenario.camera
    half = trust_half_widths()
    lin = fov_linearization_function()
    ratio = math.tan(math.radians(cam.fov_deg) / 2.0)
    big = ca.inf
    xs, ps = ca.SX.sym("xi", 7), ca.SX.sym("s", 3)
    h_xs, _ = lin(xs[0:3], xs[3], xs[4:7], ps, ca.DM(cam.offset), math.radians(cam.tilt_deg), ratio)
    hess = ca.Function("fov_hessian", [xs, ps], [ca.vec(ca.hessian(h_xs, xs)[0].T)])
    S, n_p = lay.segments, lay.fov_points
    for k in range(1, n_p + 1):
        # t_k = k T / (n_p + 1) lies at the same place of the same segment whatever T is.
        u = k * S / (n_p + 1)
        seg = min(int(math.floor(u)), S - 1)
        tau = u - seg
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
        Srows = [row_of(seg, axis, 0, tau) for axis in range(4)]
        Srows += [row_of(seg, axis, 2, tau) for axis in range(3)]
        cone = sum(grad[i] * Srows[i] for i in range(7))
        rhs = sum(grad[i] * xi0[i] for i in range(7)) - h0 + target
        on = use_fov > 0.5
        cone_spec, box_specs = fov_specs(k - 1)
        rows.add(cone, ca.if_else(on, rhs, -big), big, cone_spec)
        for i in range(7):
            rows.add(
                Srows[i],
                ca.if_else(on, xi0[i] - half[i], -big),
                ca.if_else(on, xi0[i] + half[i], big),
                box_specs[i],
            )


def qp_parameter_vector(values: dict[str, np.ndarray | float]) -> np.ndarray:
    """Concatenate run-time inputs (names of :data:`QP_INPUTS`) into the QP's ``p``."""
    return np.concatenate([np.atleast_1d(np.asarray(values[k], float)).ravel() for k in QP_INPUTS])
