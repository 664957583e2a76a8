"""The perching QP on spline coefficients (paper eq. "op_problem").

Decision vector ``z``: the normalised-time coefficients (:mod:`avp_opt.spline`) laid out
segment-major, ``z[((i * 4) + a) * (N + 1) + k]`` for segment ``i``, axis ``a`` (x, y, z, yaw) and
power ``k``. The problem is stored in the OSQP form

.. math:: \\min_z \\tfrac12 z^T P z + q^T z \\quad \\text{s.t.} \\quad l \\le A z \\le u,

with equality rows ``l = u``. Every row carries a label ``"group:detail"``; the groups are
``start``, ``continuity``, ``touchdown``, ``impact_velocity``, ``attitude_window`` and, when the
FoV constraint is on, ``fov[k]`` and ``trust_region[k]`` for each expansion point ``k``.

The paper's ``c^T Q c`` (eq. "op_problem") is ``1/2 z^T P z`` with ``P = 2 Q``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import ScenarioError
from ..scenario import Scenario
from ..spline import cost_matrix, derivative_row, to_seconds
from ..trajectory import Trajectory
from .fov import FovLinearization, trust_half_widths

__all__ = [
    "QPData",
    "PerchingQP",
    "build_perching_qp",
    "attitude_window",
    "window_times",
    "var_slice",
]

START_ORDERS = 5
"""Start state and continuity are imposed from position (0) up to snap (4)."""


@dataclass(frozen=True)
class QPData:
    """A QP ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u`` with one label per row."""

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray  # noqa: E741 - the standard name of the lower bound
    u: np.ndarray
    labels: tuple[str, ...]

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.q.size)

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return int(self.l.size)

    @property
    def equality_mask(self) -> np.ndarray:
        """Rows with ``l == u``."""
        return np.asarray(self.l == self.u)

    def groups(self) -> dict[str, np.ndarray]:
        """Row indices per constraint group (the label before ``:``)."""
        out: dict[str, list[int]] = {}
        for i, lab in enumerate(self.labels):
            out.setdefault(lab.split(":", 1)[0], []).append(i)
        return {k: np.array(v, dtype=int) for k, v in out.items()}

    def objective(self, z: np.ndarray) -> float:
        """``1/2 z'Pz + q'z``."""
        return float(0.5 * z @ (self.P @ z) + self.q @ z)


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

    def normalised_coeffs(self, z: np.ndarray) -> np.ndarray:
        """``z`` as an array (segments, 4, N+1) of normalised-time coefficients."""
        return np.asarray(z, float).reshape(len(self.durations), 4, self.degree + 1)

    def trajectory(self, z: np.ndarray, meta: dict | None = None) -> Trajectory:
        """The trajectory of a solution ``z``, in the monomial-in-seconds exchange basis."""
        c = self.normalised_coeffs(z)
        secs = np.stack([to_seconds(c[i], T) for i, T in enumerate(self.durations)])
        return Trajectory(durations=self.durations.copy(), coeffs=secs, meta=dict(meta or {}))


def var_slice(seg: int, axis: int, degree: int) -> slice:
    """Slice of ``z`` holding the coefficients of segment ``seg`` and axis ``axis``."""
    w = degree + 1
    start = (seg * 4 + axis) * w
    return slice(start, start + w)


class _Rows:
    """Accumulates labelled sparse rows."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[np.ndarray] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.labels: list[str] = []

    def add(self, row: np.ndarray, lo: float, hi: float, label: str) -> None:
        self.rows.append(row)
        self.lo.append(lo)
        self.hi.append(hi)
        self.labels.append(label)

    def matrix(self) -> sp.csc_matrix:
        if not self.rows:
            return sp.csc_matrix((0, self.n))
        dense = np.vstack(self.rows)
        dense[np.abs(dense) < 1e-300] = 0.0
        return sp.csc_matrix(dense)


def _locate(durations: np.ndarray, t: float) -> tuple[int, float]:
    """Segment index and normalised local time of an absolute time ``t`` (from the start)."""
    breaks = np.concatenate(([0.0], np.cumsum(durations)))
    seg = int(np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(durations) - 1))
    return seg, float(np.clip((t - breaks[seg]) / durations[seg], 0.0, 1.0))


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
    w = N + 1
    S = pl.segments
    n = S * 4 * w

    # Cost (eq. "cost integral"), block diagonal.
    blocks = []
    for i in range(S):
        h = cost_matrix(N, pl.cost_derivative, d[i])
        for axis in range(4):
            blocks.append(2.0 * h * (pl.yaw_weight if axis == 3 else 1.0))
    P = sp.csc_matrix(sp.block_diag(blocks))

    rows = _Rows(n)

    def row_of(seg: int, axis: int, order: int, tau: float) -> np.ndarray:
        r = np.zeros(n)
        r[var_slice(seg, axis, N)] = derivative_row(N, order, tau, d[seg])
        return r

    names = ("x", "y", "z", "yaw")
    st = scenario.start
    start_state = np.array(
        [st.position, st.velocity, st.acceleration, st.jerk, st.snap], dtype=float
    )  # (orders, 3)
    yaw0 = np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0, 0.0])
    for order in range(START_ORDERS):
        for axis in range(4):
            value = start_state[order, axis] if axis < 3 else float(yaw0[order])
            rows.add(row_of(0, axis, order, 0.0), value, value, f"start:d{order}.{names[axis]}")

    for i in range(S - 1):
        for order in range(START_ORDERS):
            for axis in range(4):
                r = row_of(i, axis, order, 1.0) - row_of(i + 1, axis, order, 0.0)
                rows.add(r, 0.0, 0.0, f"continuity:{i + 1}.d{order}.{names[axis]}")

    last = S - 1
    s = scenario.touchdown_position
    a_f = scenario.touchdown_acceleration
    for axis in range(3):
        rows.add(row_of(last, axis, 0, 1.0), s[axis], s[axis], f"touchdown:position.{names[axis]}")
    for axis in range(3):
        rows.add(
            row_of(last, axis, 2, 1.0),
            a_f[axis],
            a_f[axis],
            f"touchdown:acceleration.{names[axis]}",
        )
    psi_f = scenario.touchdown_yaw
    rows.add(row_of(last, 3, 0, 1.0), psi_f, psi_f, "touchdown:yaw")

    pad = scenario.pad
    vel = [row_of(last, axis, 1, 1.0) for axis in range(3)]
    if scenario.perch.v_in is not None:
        r = -sum(pad.normal[a] * vel[a] for a in range(3))
        rows.add(r, scenario.perch.v_in, scenario.perch.v_in, "impact_velocity:v_in")
    if scenario.perch.v_slope is not None:
        r = sum(pad.upslope[a] * vel[a] for a in range(3))
        rows.add(r, scenario.perch.v_slope, scenario.perch.v_slope, "impact_velocity:v_slope")

    lo, hi = attitude_window(scenario)
    for j, t in enumerate(window_times(scenario, float(d.sum()))):
        seg, tau = _locate(d, float(t))
        for axis in range(3):
            rows.add(
                row_of(seg, axis, 2, tau), lo[axis], hi[axis], f"attitude_window:{j}.{names[axis]}"
            )

    if fov is not None:
        half = trust_half_widths()
        state_names = ("x", "y", "z", "yaw", "ax", "ay", "az")
        for k, t in enumerate(fov.times):
            seg, tau = _locate(d, float(t))
            S = [row_of(seg, axis, 0, tau) for axis in range(4)]
            S += [row_of(seg, axis, 2, tau) for axis in range(3)]
            g, xi0 = fov.grad[k], fov.xi0[k]
            cone = sum(g[i] * S[i] for i in range(7))
            rhs = float(g @ xi0 - fov.h0[k] + fov.targets[k])
            pid = int(fov.ids[k])
            rows.add(cone, rhs, np.inf, f"fov[{pid}]:cone")
            for i in range(7):
                lo_i, hi_i = xi0[i] - half[i], xi0[i] + half[i]
                rows.add(S[i], lo_i, hi_i, f"trust_region[{pid}]:{state_names[i]}")

    data = QPData(
        P=P,
        q=np.zeros(n),
        A=rows.matrix(),
        l=np.array(rows.lo),
        u=np.array(rows.hi),
        labels=tuple(rows.labels),
    )
    return PerchingQP(data=data, scenario=scenario, durations=d, degree=N)
