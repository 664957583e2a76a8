"""The perching QP on spline coefficients (paper eq. "op_problem").

Decision vector ``z``: the Bernstein coefficients in normalised time (:mod:`avp_opt.spline`,
which says why not the paper's monomials) laid out segment-major by
:class:`~avp_opt.spline_layout.CoefficientLayout`. The problem is a
:class:`~avp_opt.formulations.problem.QPData`
(``min 1/2 z'Pz + q'z s.t.  l <= A z <= u``, equality rows ``l = u``). Every row carries a
:class:`~.rows.RowSpec` (label ``"group[k]:detail"``); the groups are ``start``,
``continuity``, ``touchdown``, ``impact_velocity``, ``attitude_window`` and, when the FoV
constraint is on, ``fov[k]`` and ``trust_region[k]`` for each expansion point ``k``.

The paper's ``c^T Q c`` (eq. "op_problem") is ``1/2 z^T P z`` with ``P = 2 Q``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import scipy.sparse as sp

from ..errors import ScenarioError
from ..scenario import Scenario
from ..spline import cost_matrix, derivative_rows, locate_many, to_monomial, to_seconds
from ..spline_layout import AXES, CoefficientLayout
from ..trajectory import Trajectory
from .fov import FovLinearization, trust_half_widths
from .problem import QPData
from .rows import RowSpec

__all__ = [
    "PerchingQP",
    "build_perching_qp",
    "attitude_window",
    "window_times",
    "FOV_GROUPS",
    "TRUST_STATES",
    "continuity_spec",
    "fov_specs",
    "impact_spec",
    "start_spec",
    "touchdown_spec",
    "trust_specs",
    "window_spec",
]

START_ORDERS = 5
"""Start state and continuity are imposed from position (0) up to snap (4)."""


def window_times(scenario: Scenario, total: float) -> np.ndarray:
    """Sample times of the pre-impact window, ``t_f - t_k + j dt`` for ``0 <= j < t_k/dt``
    (eq. "acceleration discrete ineq constraint"), measured from the start, s."""
    p = scenario.perch
    count = math.ceil(p.t_k / p.dt - 1e-9)
    t = total - p.t_k + p.dt * np.arange(count)
    return t[t >= 0.0]


def attitude_window(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Componentwise bounds ``lo <= a(t) <= hi`` of the pre-impact window.

    The paper writes ``(alpha n - g e3) <= a(t) <= (1 + q)(alpha n - g e3)``, which is only a
    box when every component is non-negative. We use the box between the two vectors,
    ``[min(c, (1+q)c), max(c, (1+q)c)]`` per component ``c``, so that negative components (the
    vertical one always, the horizontal one on a wall) are handled. A component that is (near)
    zero would make that box an equality at every sample, which is not what the constraint is
    for (keeping b3 near the pad normal); every component's interval is therefore widened
    symmetrically to an absolute width of at least ``q * alpha`` (0.4 m/s^2 with the paper's
    values), i.e. a lateral tilt of b3 of about ``atan(q/2)`` = 2.9 deg at most from that
    component alone.
    """
    a = scenario.touchdown_acceleration
    q = scenario.perch.q
    lo = np.minimum(a, (1.0 + q) * a)
    hi = np.maximum(a, (1.0 + q) * a)
    width = q * scenario.perch.alpha
    centre = 0.5 * (lo + hi)
    narrow = hi - lo < width
    lo = np.where(narrow, centre - 0.5 * width, lo)
    hi = np.where(narrow, centre + 0.5 * width, hi)
    return lo, hi


@dataclass(frozen=True)
class PerchingQP:
    """The QP of one scenario and one time allocation, with the map back to a trajectory."""

    data: QPData
    scenario: Scenario
    durations: np.ndarray
    degree: int

    def basis_coeffs(self, z: np.ndarray) -> np.ndarray:
        """``z`` as an array (segments, 4, N+1) of Bernstein coefficients; variables after the
        coefficients (the slacks of an elastic formulation, :mod:`.scp`) are ignored."""
        return CoefficientLayout(len(self.durations), self.degree).blocks(z)

    def normalised_coeffs(self, z: np.ndarray) -> np.ndarray:
        """:meth:`basis_coeffs` as monomial coefficients in normalised time, (segments, 4, N+1)."""
        return to_monomial(self.basis_coeffs(z))

    def trajectory(self, z: np.ndarray, meta: dict | None = None) -> Trajectory:
        """The trajectory of a solution ``z``, in the monomial-in-seconds exchange basis."""
        c = self.normalised_coeffs(z)
        secs = np.stack([to_seconds(c[i], T) for i, T in enumerate(self.durations)])
        return Trajectory(durations=self.durations.copy(), coeffs=secs, meta=dict(meta or {}))


class _Rows:
    """Accumulates dense row blocks and their specifications."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.blocks: list[np.ndarray] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.specs: list[RowSpec] = []

    def add(self, row: np.ndarray, lo: float, hi: float, spec: RowSpec) -> None:
        """One row ``(n,)``."""
        self.blocks.append(row.reshape(1, -1))
        self.lo.append(float(lo))
        self.hi.append(float(hi))
        self.specs.append(spec)

    def add_many(
        self, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, specs: Sequence[RowSpec]
    ) -> None:
        """Rows ``(K, n)`` with ``K`` bounds each and their specifications."""
        self.blocks.append(rows)
        self.lo.extend(np.asarray(lo, float).tolist())
        self.hi.extend(np.asarray(hi, float).tolist())
        self.specs.extend(specs)

    def matrix(self) -> sp.csc_matrix:
        if not self.blocks:
            return sp.csc_matrix((0, self.n))
        dense = np.vstack(self.blocks)
        dense[np.abs(dense) < 1e-300] = 0.0
        return sp.csc_matrix(dense)


@functools.lru_cache(maxsize=32)
def _cost_hessian(
    degree: int, order: int, yaw_weight: float, durations: tuple[float, ...]
) -> sp.csc_matrix:
    """``P`` of eq. "cost integral", block diagonal over segments and axes (shared between the
    QPs of one planning step, which have the same durations; never modified in place)."""
    yaw_scale = (1.0, 1.0, 1.0, yaw_weight)
    blocks = [
        2.0 * cost_matrix(degree, order, T) * yaw_scale[axis]
        for T in durations
        for axis in range(4)
    ]
    return sp.csc_matrix(sp.block_diag(blocks))


def start_spec(order: int, axis: int) -> RowSpec:
    """The start row of derivative ``order`` on ``axis`` (eq. "op_problem", initial state)."""
    return RowSpec("start", f"d{order}.{AXES[axis]}", True, order=order, axis=axis, sample=0)


def continuity_spec(brk: int, order: int, axis: int) -> RowSpec:
    """The continuity row of derivative ``order`` on ``axis`` at inner break ``brk`` (1..S-1)."""
    detail = f"{brk}.d{order}.{AXES[axis]}"
    return RowSpec("continuity", detail, True, order=order, axis=axis, sample=brk)


def touchdown_spec(order: int, axis: int, segments: int) -> RowSpec:
    """The touchdown row: position (order 0) or acceleration (order 2, eq. "acceleration
    constraint") on x, y, z, or the yaw (axis 3, order 0), at the last break."""
    detail = "yaw" if axis == 3 else f"{('position', '', 'acceleration')[order]}.{AXES[axis]}"
    return RowSpec("touchdown", detail, True, order=order, axis=axis, sample=segments)


def impact_spec(which: str, segments: int) -> RowSpec:
    """The impact-velocity row ``v_in`` (into the pad) or ``v_slope`` (up its slope)."""
    return RowSpec("impact_velocity", which, True, order=1, sample=segments)


def window_spec(sample: int, axis: int) -> RowSpec:
    """The attitude-window row (acceleration, eq. "acceleration discrete ineq constraint") of
    ``sample`` on ``axis`` (x, y, z)."""
    return RowSpec("attitude_window", f"{sample}.{AXES[axis]}", order=2, axis=axis, sample=sample)


@functools.lru_cache(maxsize=32)
def _fixed_rows(degree: int, segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """The start, continuity and touchdown rows of a layout for unit durations, the derivative
    order of each row and the segment of each column (row ``r`` of the QP is
    ``unit[r] / T[col_seg] ** orders[r]``), and their specifications. Read-only, shared."""
    lay = CoefficientLayout(segments, degree)
    n = lay.n
    rows: list[np.ndarray] = []
    orders: list[int] = []
    specs: list[RowSpec] = []

    def put(seg: int, axis: int, order: int, tau: float, sign: float, row: np.ndarray) -> None:
        row[lay.block(seg, axis)] = sign * _unit_row(degree, order, tau)

    def keep(row: np.ndarray, spec: RowSpec) -> None:
        rows.append(row)
        orders.append(cast(int, spec.order))
        specs.append(spec)

    for order in range(START_ORDERS):
        for axis in range(4):
            r = np.zeros(n)
            put(0, axis, order, 0.0, 1.0, r)
            keep(r, start_spec(order, axis))
    for i in range(segments - 1):
        for order in range(START_ORDERS):
            for axis in range(4):
                r = np.zeros(n)
                put(i, axis, order, 1.0, 1.0, r)
                put(i + 1, axis, order, 0.0, -1.0, r)
                keep(r, continuity_spec(i + 1, order, axis))
    last = segments - 1
    for order in (0, 2):
        for axis in range(3):
            r = np.zeros(n)
            put(last, axis, order, 1.0, 1.0, r)
            keep(r, touchdown_spec(order, axis, segments))
    r = np.zeros(n)
    put(last, 3, 0, 1.0, 1.0, r)
    keep(r, touchdown_spec(0, 3, segments))
    unit = np.vstack(rows)
    order_arr = np.array(orders)
    col_seg = np.repeat(np.arange(segments), len(AXES) * lay.width)
    for arr in (unit, order_arr, col_seg):
        arr.setflags(write=False)
    return unit, order_arr, col_seg, tuple(specs)


@functools.lru_cache(maxsize=64)
def _window_specs(count: int) -> tuple[RowSpec, ...]:
    """The rows of ``count`` attitude-window samples (acceleration), sample-major then axis."""
    return tuple(window_spec(j, a) for j in range(count) for a in range(3))


TRUST_STATES = ("x", "y", "z", "yaw", "ax", "ay", "az")
"""The flat state of a FoV point, in the order of its trust-region rows (eq. "FoV linear")."""


def trust_specs(group: str, point: int) -> tuple[RowSpec, ...]:
    """The seven trust-region rows ``group[point]`` on the flat state of a FoV point
    (:data:`TRUST_STATES`: position and yaw, order 0; acceleration, order 2)."""
    return tuple(
        RowSpec(
            group,
            x,
            index=point,
            order=0 if j < 4 else 2,
            axis=j if j < 4 else j - 4,
            sample=point,
        )
        for j, x in enumerate(TRUST_STATES)
    )


FOV_GROUPS = ("fov", "trust_region")
"""The groups a FoV point adds to the QP (:func:`fov_specs`): its cone row and its trust region."""


@functools.lru_cache(maxsize=256)
def fov_specs(pid: int) -> tuple[RowSpec, tuple[RowSpec, ...]]:
    """The rows of FoV point ``pid``: its cone row (eq. "FoV linear") and its seven
    trust-region rows."""
    return RowSpec("fov", "cone", index=pid, sample=pid), trust_specs("trust_region", pid)


@functools.lru_cache(maxsize=256)
def _unit_row(degree: int, order: int, tau: float) -> np.ndarray:
    """:func:`~avp_opt.spline.derivative_row` for ``T = 1`` (read-only, shared): the start,
    continuity and touchdown rows only need ``tau`` = 0 or 1."""
    row = derivative_rows(degree, order, np.array([tau]), 1.0)[0]
    row.setflags(write=False)
    return row


def build_perching_qp(
    scenario: Scenario, durations: Sequence[float], fov: FovLinearization | None = None
) -> PerchingQP:
    """Assemble the perching QP for a time allocation (one duration per segment, s).

    Equalities: start state position..snap for x, y, z and yaw; continuity position..snap at
    every inner break; touchdown position ``x(t_f) = s``, acceleration ``alpha n - g e3``
    (eq. "acceleration constraint"), yaw facing the pad; impact velocity ``-v.n = v_in`` and
    ``v.u = v_slope`` when given. Inequalities: the pre-impact attitude window
    (:func:`attitude_window`, eq. "acceleration discrete ineq constraint"); with ``fov``, the
    linearised FoV rows and their trust-region boxes (:mod:`avp_opt.formulations.fov`).
    Cost: ``int ||d^j (x,y,z)/dt^j||^2 + w_psi (d^j psi/dt^j)^2 dt`` (eq. "cost integral").
    """
    pl = scenario.planner
    d = np.asarray(durations, dtype=float)
    if d.shape != (pl.segments,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ScenarioError(
            f"durations must be {pl.segments} positive numbers (one per segment), got {list(d)}"
        )
    N = pl.degree
    S = pl.segments
    lay = CoefficientLayout(S, N)
    n = lay.n

    P = _cost_hessian(N, pl.cost_derivative, pl.yaw_weight, tuple(d.tolist()))

    rows = _Rows(n)

    def place(vals: np.ndarray, seg: np.ndarray, axis: int) -> np.ndarray:
        """Rows ``(K, n)`` holding ``vals[k]`` (``(K, N+1)``) in the block of ``(seg_k, axis)``."""
        out = np.zeros((seg.size, n))
        out[np.arange(seg.size)[:, None], lay.columns(seg, axis)] = vals
        return out

    def row_of(seg: int, axis: int, order: int, tau: float) -> np.ndarray:
        out = np.zeros(n)
        out[lay.block(seg, axis)] = _unit_row(N, order, tau) / d[seg] ** order
        return out

    st = scenario.start
    start_state = np.array(
        [st.position, st.velocity, st.acceleration, st.jerk, st.snap], dtype=float
    )  # (orders, 3)
    yaw0 = np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0, 0.0])
    # start (order-major, then axis), continuity, touchdown position, acceleration and yaw:
    # the unit-duration rows of the layout divided by T_seg^order (:func:`_fixed_rows`)
    unit, orders, col_seg, fixed_specs = _fixed_rows(N, S)
    last = S - 1
    s = scenario.touchdown_position
    a_f = scenario.touchdown_acceleration
    values = np.concatenate(
        (
            np.column_stack((start_state, yaw0)).ravel(),
            np.zeros(START_ORDERS * 4 * (S - 1)),
            s,
            a_f,
            [scenario.touchdown_yaw],
        )
    )
    # T ** r by the same scalar power as row_of, so that both give the same bits
    powers = np.array([[d[i] ** r for i in range(S)] for r in range(START_ORDERS)])
    fixed = unit / powers[orders][:, col_seg]
    rows.add_many(fixed, values, values, fixed_specs)

    pad = scenario.pad
    vel = [row_of(last, axis, 1, 1.0) for axis in range(3)]
    if scenario.perch.v_in is not None:
        r = cast(np.ndarray, -sum(pad.normal[a] * vel[a] for a in range(3)))
        rows.add(r, scenario.perch.v_in, scenario.perch.v_in, impact_spec("v_in", S))
    if scenario.perch.v_slope is not None:
        r = cast(np.ndarray, sum(pad.upslope[a] * vel[a] for a in range(3)))
        rows.add(r, scenario.perch.v_slope, scenario.perch.v_slope, impact_spec("v_slope", S))

    lo, hi = attitude_window(scenario)
    t_win = window_times(scenario, float(d.sum()))
    if t_win.size:
        seg_w, tau_w = locate_many(d, t_win)
        acc_w = derivative_rows(N, 2, tau_w, d[seg_w])
        per_axis = [place(acc_w, seg_w, axis) for axis in range(3)]
        # row order: sample-major, then axis (x, y, z), as the specifications say
        win = np.stack(per_axis, axis=1).reshape(-1, n)
        rows.add_many(
            win, np.tile(lo, t_win.size), np.tile(hi, t_win.size), _window_specs(t_win.size)
        )

    if fov is not None and len(fov.times):
        half = trust_half_widths()
        seg_f, tau_f = locate_many(d, np.asarray(fov.times, float))
        # xi = (x, y, z, psi, a_x, a_y, a_z): S[i] (K, n) maps z to xi_i at every point
        pos_f = derivative_rows(N, 0, tau_f, d[seg_f])
        acc_f = derivative_rows(N, 2, tau_f, d[seg_f])
        sel = [place(pos_f, seg_f, axis) for axis in range(4)]
        sel += [place(acc_f, seg_f, axis) for axis in range(3)]
        Sx = np.stack(sel, axis=1)  # (K, 7, n)
        g, xi0 = np.asarray(fov.grad, float), np.asarray(fov.xi0, float)
        cone = np.einsum("ki,kin->kn", g, Sx)
        rhs = np.array([g[k] @ xi0[k] for k in range(len(g))]) - fov.h0 + fov.targets
        for k, pid in enumerate(np.asarray(fov.ids, int).tolist()):
            cone_spec, box_specs = fov_specs(pid)
            rows.add(cone[k], rhs[k], np.inf, cone_spec)
            rows.add_many(Sx[k], xi0[k] - half, xi0[k] + half, box_specs)

    data = QPData(
        P=P,
        q=np.zeros(n),
        A=rows.matrix(),
        l=np.array(rows.lo),
        u=np.array(rows.hi),
        rows=tuple(rows.specs),
    )
    return PerchingQP(data=data, scenario=scenario, durations=d, degree=N)
