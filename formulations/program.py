"""The perching program, written once in CasADi: its spline, its inputs and its constraint groups.

Every consumer of the perching problem is generated from this module:

* the QP of :func:`~avp_opt.formulations.qp.build_perching_qp` is its linearisation: the rows
  below are linear in the coefficients ``z`` (the FoV group through the linearised cone), so
  ``A = d rows / d z`` and the bounds are evaluated by one CasADi function per structure, built
  once and evaluated per call;
* the C export (:func:`avp_opt.codegen.symbolic_qp.qp_data_function`) calls the same groups with
  the run-time inputs of the C library as symbols and generates C from them;
* the coefficient NLP (:func:`avp_opt.formulations.nlp.build_coefficient_nlp`) takes the
  inequality groups at its own ``z(w, lam)`` and replaces the linearised cone by the exact one
  (:func:`exact_fov_rows`).

A group is a function ``(spline, inputs) -> list[Row]`` in :data:`GROUPS`; a :class:`Row` is a
CasADi expression of ``z`` with its bounds and its :class:`~.rows.RowSpec`. Adding a group to
:data:`GROUPS` adds it to the QP, the NLP and the generated C (``tests/test_program.py`` does so).

The inputs are numbers or CasADi expressions alike (:class:`PerchInputs`): the Python path
passes symbols it fills at evaluation, the C path expressions of its parameter vector, the NLP
numbers. Where a row evaluates the spline is a :class:`Point`: a segment known when the program
is built and a normalised time (number or expression), or, for the C library whose durations
change at run time, an absolute time located among the segments by ``if_else`` (a fixed
sparsity pattern).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca

from ..scenario import G
from ..spline import basis_derivative, cost_matrix
from ..spline_layout import AXES, CoefficientLayout
from .rows import RowSpec

__all__ = [
    "FLAT_STATE",
    "GROUPS",
    "LINEARISED_GROUPS",
    "START_ORDERS",
    "TRUST_STATES",
    "FovPoint",
    "Group",
    "PerchInputs",
    "Point",
    "Row",
    "SplineExpr",
    "continuity_rows",
    "cost_hessian",
    "exact_fov_rows",
    "fov_cone_spec",
    "fov_rows",
    "impact_rows",
    "pad_axes",
    "program_rows",
    "start_rows",
    "touchdown_acceleration",
    "touchdown_rows",
    "touchdown_yaw",
    "trust_specs",
    "window_box",
    "window_rows",
]

START_ORDERS = 5
"""Start state and continuity are imposed from position (0) up to snap (4)."""

FLAT_STATE = ((0, 0), (1, 0), (2, 0), (3, 0), (0, 2), (1, 2), (2, 2))
"""``xi = (x, y, z, psi, a_x, a_y, a_z)`` of the FoV rows as (axis, derivative order) pairs."""

Num = Any
"""A float or a CasADi expression (``ca.SX``): the program is written for both."""


@dataclass(frozen=True)
class Point:
    """Where a row evaluates the spline: segment ``seg`` at normalised time ``tau`` in [0, 1]
    when the segment is known when the program is built; else (``seg`` None) the absolute time
    ``t`` (s from the start), located among the segments when it is evaluated."""

    seg: int | None = None
    tau: Num = 0.0
    t: Num = 0.0


class SplineExpr:
    """The spline of coefficients ``z`` (Bernstein in normalised time, laid out by
    :class:`~avp_opt.spline_layout.CoefficientLayout`) with segment ``durations`` (s), as CasADi
    expressions: every derivative is linear in ``z``."""

    def __init__(self, layout: CoefficientLayout, z: Any, durations: Sequence[Num]) -> None:
        self.layout = layout
        self.z = z
        self.durations = list(durations)
        if len(self.durations) != layout.segments:
            raise ValueError(f"{layout.segments} durations needed, got {len(self.durations)}")
        self._weights: dict[tuple[int, int], tuple[Any, list[Any]]] = {}

    def _basis(self, tau: Num, order: int) -> list[Any]:
        """:func:`~avp_opt.spline.basis_derivative` at ``tau``, kept per expression: the axes
        and rows that evaluate one point share its weights (building the CasADi graph of a
        symbolic ``tau`` is what takes the time)."""
        if isinstance(tau, (int, float)):
            return basis_derivative(self.layout.degree, order, float(tau))
        key = (id(tau), order)
        hit = self._weights.get(key)
        if hit is None:  # the expression is kept with its weights, so that its id stays its own
            hit = self._weights[key] = (tau, basis_derivative(self.layout.degree, order, tau))
        return hit[1]

    def _local(self, seg: int, tau: Num, axis: int, order: int) -> Any:
        start = self.layout.start(seg, axis)
        out: Any = 0.0
        for k, w in enumerate(self._basis(tau, order)):
            if isinstance(w, float) and w == 0.0:
                continue
            out = out + w * self.z[start + k]
        return out / self.durations[seg] ** order if order else out

    def derivative(self, point: Point, axis: int, order: int) -> Any:
        """``d^order / dt^order`` of ``axis`` (x, y, z, yaw) at ``point``, in s^-order."""
        if point.seg is not None:
            return self._local(point.seg, point.tau, axis, order)
        S = self.layout.segments
        out: Any = 0.0
        begin: Num = 0.0
        for seg in range(S):
            end = begin + self.durations[seg]
            after = point.t >= begin if seg > 0 else 1
            before = point.t < end if seg < S - 1 else 1
            inside = ca.if_else(ca.logic_and(after, before), 1, 0)
            tau = (point.t - begin) / self.durations[seg]
            out = out + inside * self._local(seg, tau, axis, order)
            begin = end
        return out

    def flat_state(self, point: Point) -> list[Any]:
        """``xi = (x, y, z, psi, a_x, a_y, a_z)`` at ``point`` (:data:`FLAT_STATE`)."""
        return [self.derivative(point, axis, order) for axis, order in FLAT_STATE]


@dataclass(frozen=True)
class FovPoint:
    """A FoV expansion point (eqs. "FoV linear", "FoV region"): where it is, the flat state
    ``xi0`` (7) and the margin ``h0`` (m) and gradient ``grad`` (7) of the smooth cone there,
    the right-hand side ``target`` (m), its instance ``index``, and ``on``: None for a point
    that is always imposed, else an expression whose value > 0.5 imposes it (the C library's
    ``use_fov``; off, its bounds are +-inf)."""

    index: int
    point: Point
    xi0: Sequence[Num]
    h0: Num
    grad: Sequence[Num]
    target: Num
    on: Num | None = None


@dataclass(frozen=True)
class PerchInputs:
    """What the rows depend on besides the coefficients (numbers or expressions).

    ``start`` (5 x 4): position .. snap of x, y, z and yaw (rad) at ``t = 0``;
    ``touchdown_position`` (3, m), the pad ``normal`` and ``upslope`` (3), ``touchdown_yaw``
    (rad), the perch's ``alpha`` (m/s^2) and ``q`` (eq. "acceleration constraint"),
    ``v_in`` / ``v_slope`` (m/s, None when free), the attitude-window samples ``window``
    (eq. "acceleration discrete ineq constraint"), the FoV points ``fov`` and their trust-region
    half-widths ``trust`` (7). Vectors are sequences or numpy arrays.
    """

    start: Any
    touchdown_position: Any
    normal: Any
    upslope: Any
    touchdown_yaw: Num
    alpha: Num
    q: Num
    v_in: Num | None
    v_slope: Num | None
    window: Sequence[Point] = ()
    fov: Sequence[FovPoint] = ()
    trust: Any = ()


@dataclass(frozen=True)
class Row:
    """One constraint row: ``lo <= expr(z) <= hi`` and its specification."""

    expr: Any
    lo: Num
    hi: Num
    spec: RowSpec


Group = Callable[[SplineExpr, PerchInputs], list[Row]]
"""A constraint group: its rows for a spline and the inputs."""


def pad_axes(inclination: Num, azimuth: Num) -> tuple[list[Num], list[Num]]:
    """The pad normal ``n`` and upslope ``u`` for an inclination and azimuth (rad), as
    :meth:`avp_opt.scenario.PadFrame.from_angles`: ``d = (cos phi, sin phi, 0)``,
    ``n = cos(beta) e3 - sin(beta) d``, ``u = sin(beta) e3 + cos(beta) d``."""
    c, s = ca.cos(inclination), ca.sin(inclination)
    d = (ca.cos(azimuth), ca.sin(azimuth), 0.0)
    normal = [-s * d[0], -s * d[1], c]
    upslope = [c * d[0], c * d[1], s]
    return normal, upslope


def touchdown_acceleration(alpha: Num, normal: Sequence[Num], g: float = G) -> list[Num]:
    """``alpha n - g e3`` (m/s^2; eq. "acceleration constraint": b3 along the pad normal)."""
    return [alpha * normal[0], alpha * normal[1], alpha * normal[2] - g]


def touchdown_yaw(start_yaw: Num, azimuth: Num) -> Num:
    """The touchdown yaw: the azimuth (b2 parallel to the pad's lateral axis) on the branch
    nearest the start yaw, ``psi0 + remainder(phi - psi0, 2 pi)`` (IEEE remainder, as
    :attr:`avp_opt.scenario.Scenario.touchdown_yaw`: a tie turns the positive way)."""
    return start_yaw + ca.remainder(azimuth - start_yaw, 2.0 * math.pi)


def window_box(a_td: Sequence[Num], q: Num, alpha: Num) -> tuple[list[Num], list[Num]]:
    """Componentwise bounds ``lo <= a(t) <= hi`` of the pre-impact window around the touchdown
    acceleration ``a_td`` (:func:`avp_opt.formulations.qp.attitude_window` says why a box and
    why each interval is at least ``q alpha`` wide)."""
    width = q * alpha
    lo, hi = [], []
    for a in a_td:
        low = ca.fmin(a, (1.0 + q) * a)
        high = ca.fmax(a, (1.0 + q) * a)
        centre = 0.5 * (low + high)
        narrow = high - low < width
        lo.append(ca.if_else(narrow, centre - 0.5 * width, low))
        hi.append(ca.if_else(narrow, centre + 0.5 * width, high))
    return lo, hi


def cost_hessian(
    layout: CoefficientLayout, order: int, yaw_weight: float, durations: Sequence[Num]
) -> Any:
    """``P`` of eq. "cost integral" (``1/2 z'Pz`` is the paper's ``c'Qc``): block diagonal
    ``2 w_a H_N,j T^(1-2j)`` per segment and axis (``w_a`` is 1 on x, y, z and the yaw
    weight on yaw), as a sparse CasADi matrix."""
    w = layout.width
    h = cost_matrix(layout.degree, order, 1.0)
    P = ca.SX(layout.n, layout.n)
    for seg, T in enumerate(durations):
        scale = T ** (1 - 2 * order)
        for axis in range(4):
            weight = 2.0 * (yaw_weight if axis == 3 else 1.0)
            if weight == 0.0:
                continue
            base = layout.start(seg, axis)
            for k in range(w):
                for m in range(w):
                    if h[k, m] != 0.0:
                        P[base + k, base + m] = weight * h[k, m] * scale
    return P


# -- the groups --------------------------------------------------------------------------------


def start_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """Position .. snap of x, y, z and yaw at ``t = 0`` (eq. "op_problem", initial state)."""
    at = Point(seg=0, tau=0.0)
    return [
        Row(spl.derivative(at, axis, order), v, v, _start_spec(order, axis))
        for order in range(START_ORDERS)
        for axis in range(4)
        for v in (inp.start[order][axis],)
    ]


def continuity_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """Position .. snap of every axis equal on both sides of each inner break."""
    out = []
    for brk in range(1, spl.layout.segments):
        left, right = Point(seg=brk - 1, tau=1.0), Point(seg=brk, tau=0.0)
        for order in range(START_ORDERS):
            for axis in range(4):
                expr = spl.derivative(left, axis, order) - spl.derivative(right, axis, order)
                detail = f"{brk}.d{order}.{AXES[axis]}"
                spec = RowSpec("continuity", detail, True, order=order, axis=axis, sample=brk)
                out.append(Row(expr, 0.0, 0.0, spec))
    return out


def touchdown_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """Position ``x(t_f) = s``, acceleration ``alpha n - g e3`` (eq. "acceleration constraint")
    and the yaw facing the pad, at the last break."""
    S = spl.layout.segments
    end = Point(seg=S - 1, tau=1.0)
    acc = touchdown_acceleration(inp.alpha, inp.normal)
    out = [
        Row(spl.derivative(end, a, 0), inp.touchdown_position[a], inp.touchdown_position[a], sp)
        for a in range(3)
        for sp in (_touchdown_spec(0, a, S),)
    ]
    out += [
        Row(spl.derivative(end, a, 2), acc[a], acc[a], _touchdown_spec(2, a, S)) for a in range(3)
    ]
    yaw = inp.touchdown_yaw
    out.append(Row(spl.derivative(end, 3, 0), yaw, yaw, _touchdown_spec(0, 3, S)))
    return out


def impact_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """Impact velocity ``-v.n = v_in`` into the pad and ``v.u = v_slope`` up its slope, each
    when given."""
    S = spl.layout.segments
    end = Point(seg=S - 1, tau=1.0)
    vel = [spl.derivative(end, a, 1) for a in range(3)]
    out = []
    if inp.v_in is not None:
        expr = -(inp.normal[0] * vel[0] + inp.normal[1] * vel[1] + inp.normal[2] * vel[2])
        out.append(Row(expr, inp.v_in, inp.v_in, _impact_spec("v_in", S)))
    if inp.v_slope is not None:
        expr = inp.upslope[0] * vel[0] + inp.upslope[1] * vel[1] + inp.upslope[2] * vel[2]
        out.append(Row(expr, inp.v_slope, inp.v_slope, _impact_spec("v_slope", S)))
    return out


def window_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """The attitude window (eq. "acceleration discrete ineq constraint") at every sample of
    ``inp.window``, sample-major then axis: the acceleration within :func:`window_box`."""
    lo, hi = window_box(touchdown_acceleration(inp.alpha, inp.normal), inp.q, inp.alpha)
    return [
        Row(spl.derivative(pt, axis, 2), lo[axis], hi[axis], _window_spec(j, axis))
        for j, pt in enumerate(inp.window)
        for axis in range(3)
    ]


def fov_rows(spl: SplineExpr, inp: PerchInputs) -> list[Row]:
    """Point by point, the linearised cone ``grad (xi - xi0) + h0 >= target`` (eq. "FoV
    linear", group ``fov``) and the trust region ``|xi_i - xi0_i| <= r_i`` (eq. "FoV region",
    group ``trust_region``, the boxes of
    :func:`~avp_opt.formulations.fov.trust_half_widths`)."""
    out = []
    for fp in inp.fov:
        xi = spl.flat_state(fp.point)
        expr = sum(fp.grad[i] * xi[i] for i in range(7))
        rhs = sum(fp.grad[i] * fp.xi0[i] for i in range(7)) - fp.h0 + fp.target
        on = None if fp.on is None else fp.on > 0.5
        lo = rhs if on is None else ca.if_else(on, rhs, -ca.inf)
        out.append(Row(expr, lo, math.inf, fov_cone_spec(fp.index)))
        for i, spec in enumerate(trust_specs("trust_region", fp.index)):
            low, high = fp.xi0[i] - inp.trust[i], fp.xi0[i] + inp.trust[i]
            if on is not None:
                low, high = ca.if_else(on, low, -ca.inf), ca.if_else(on, high, ca.inf)
            out.append(Row(xi[i], low, high, spec))
    return out


def exact_fov_rows(
    spl: SplineExpr,
    points: Sequence[tuple[int, Point, Num]],
    margin: Callable[[Any, Any, Any], Any],
    group: str = "fov",
) -> list[Row]:
    """The exact cone ``h(xi) >= target`` (eq. "fov nonlinear") at ``(index, point, target)``
    triples, ``margin(position, yaw, acceleration)`` the smooth margin (m): the coefficient
    NLP's replacement of :func:`fov_rows` (and, with ``group="fov_elastic"``, its elastic
    rows, whose slack the caller adds)."""
    out = []
    for index, pt, target in points:
        xi = spl.flat_state(pt)
        h = margin(ca.vertcat(*xi[0:3]), xi[3], ca.vertcat(*xi[4:7]))
        out.append(Row(h, target, math.inf, RowSpec(group, "cone", index=index, sample=index)))
    return out


GROUPS: tuple[tuple[str, Group], ...] = (
    ("start", start_rows),
    ("continuity", continuity_rows),
    ("touchdown", touchdown_rows),
    ("impact_velocity", impact_rows),
    ("attitude_window", window_rows),
    ("fov", fov_rows),
)
"""The program's constraint groups, in row order, each with the function that writes its rows.
``fov`` writes the linearised cone and its trust region (groups ``fov`` and ``trust_region``,
:data:`LINEARISED_GROUPS`), which the coefficient NLP replaces by :func:`exact_fov_rows`."""

LINEARISED_GROUPS = ("fov", "trust_region")
"""The groups that exist only as a linearisation (the NLPs impose the exact cone instead)."""


def program_rows(
    spl: SplineExpr, inp: PerchInputs, skip: Sequence[str] = (), groups: Any = None
) -> list[Row]:
    """Every row of the program (:data:`GROUPS`, or ``groups``) except the groups named in
    ``skip``: the equality rows first, then the inequality rows, each in program order. A
    group's rows are checked to carry their group's name."""
    out: list[Row] = []
    for name, group in GROUPS if groups is None else groups:
        if name in skip:
            continue
        rows = group(spl, inp)
        allowed = LINEARISED_GROUPS if name in LINEARISED_GROUPS else (name,)
        for r in rows:
            if r.spec.group not in allowed:
                raise ValueError(f"group {name!r} made a row of group {r.spec.group!r}")
        out.extend(rows)
    # the equality rows first, in program order (the backends' reduction and the C library take
    # them as the first rows), then the inequalities
    return [r for r in out if r.spec.equality] + [r for r in out if not r.spec.equality]


# -- row specifications (the one place each is written) ---------------------------------------


def _start_spec(order: int, axis: int) -> RowSpec:
    return RowSpec("start", f"d{order}.{AXES[axis]}", True, order=order, axis=axis, sample=0)


def _touchdown_spec(order: int, axis: int, segments: int) -> RowSpec:
    detail = "yaw" if axis == 3 else f"{('position', '', 'acceleration')[order]}.{AXES[axis]}"
    return RowSpec("touchdown", detail, True, order=order, axis=axis, sample=segments)


def _impact_spec(which: str, segments: int) -> RowSpec:
    return RowSpec("impact_velocity", which, True, order=1, sample=segments)


def _window_spec(sample: int, axis: int) -> RowSpec:
    return RowSpec("attitude_window", f"{sample}.{AXES[axis]}", order=2, axis=axis, sample=sample)


TRUST_STATES = ("x", "y", "z", "yaw", "ax", "ay", "az")
"""The flat state of a FoV point, in the order of its trust-region rows (eq. "FoV linear")."""


def trust_specs(group: str, point: int) -> tuple[RowSpec, ...]:
    """The seven trust-region rows ``group[point]`` on the flat state of a FoV point
    (:data:`TRUST_STATES`: position and yaw, order 0; acceleration, order 2)."""
    return tuple(
        RowSpec(group, x, index=point, order=order, axis=axis, sample=point)
        for x, (axis, order) in zip(TRUST_STATES, FLAT_STATE, strict=True)
    )


def fov_cone_spec(point: int) -> RowSpec:
    """The linearised cone row of FoV point ``point`` (eq. "FoV linear")."""
    return RowSpec("fov", "cone", index=point, sample=point)
