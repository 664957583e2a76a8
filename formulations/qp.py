"""The perching QP on spline coefficients (paper eq. "op_problem").

Decision vector ``z``: the Bernstein coefficients in normalised time (:mod:`avp_opt.spline`,
which says why not the paper's monomials) laid out segment-major by
:class:`~avp_opt.spline_layout.CoefficientLayout`. The problem is a
:class:`~avp_opt.formulations.problem.QPData`
(``min 1/2 z'Pz + q'z s.t.  l <= A z <= u``, equality rows ``l = u``). Every row carries a
:class:`~.rows.RowSpec` (label ``"group[k]:detail"``); the groups are ``start``,
``continuity``, ``touchdown``, ``impact_velocity``, ``attitude_window`` and, when the FoV
constraint is on, ``fov[k]`` and ``trust_region[k]`` for each expansion point ``k``.

The rows are not written here: they are the groups of :mod:`.program`, linear in ``z``. For each
structure (layout, impact rows, the segments that hold the window samples and the FoV points, the
program's groups) one CasADi function of the numbers that change between calls (start state,
touchdown, durations, local sample times, linearisation data) gives ``A = d rows/d z`` and the
bounds; it is built on the first call of that structure and evaluated by CasADi's virtual
machine afterwards (about 0.5 ms for a paper-case QP with 8 FoV points).

The paper's ``c^T Q c`` (eq. "op_problem") is ``1/2 z^T P z`` with ``P = 2 Q``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import shutil
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any, cast

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..errors import ScenarioError
from ..scenario import Scenario
from ..spline import locate_many, to_monomial, to_seconds
from ..spline_layout import CoefficientLayout
from ..trajectory import Trajectory
from . import program
from .fov import FovLinearization, trust_half_widths
from .problem import QPData
from .program import (
    LINEARISED_GROUPS,
    START_ORDERS,
    FovPoint,
    PerchInputs,
    Point,
    SplineExpr,
    cost_hessian,
    program_rows,
    window_box,
)
from .rows import RowSpec

__all__ = [
    "FOV_GROUPS",
    "FUNCTIONS",
    "PerchingQP",
    "ProgramFunctions",
    "SHARED_FUNCTIONS",
    "attitude_window",
    "build_perching_qp",
    "scenario_inputs",
    "window_times",
]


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
    perch = scenario.perch
    lo, hi = window_box(list(scenario.touchdown_acceleration), perch.q, perch.alpha)
    return np.array([float(v) for v in lo]), np.array([float(v) for v in hi])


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


FOV_GROUPS = LINEARISED_GROUPS
"""The groups a FoV point adds to the QP: its linearised cone row and its trust region."""

_FOV_FIELDS = 17
"""Parameters of one FoV point in the QP function: tau, xi0 (7), h0, grad (7), target."""


@dataclass(frozen=True)
class _QPFunction:
    """The program's rows for one structure (layout, impact rows, the segments of the window
    samples and of the FoV points, the groups), as one CasADi function of the numbers that
    change between calls: ``f(p) -> (nonzeros of A, l, u)``."""

    function: ca.Function
    shape: tuple[int, int]
    indices: np.ndarray
    indptr: np.ndarray
    specs: tuple[RowSpec, ...]
    fov_rows: np.ndarray  # positions of the rows indexed by a FoV point (their spec's index)


def _qp_function(key: tuple, compiled: bool = False) -> _QPFunction:
    """The QP function of a structure ``key``: (degree, segments, v_in given, v_slope given,
    the segment of each window sample, of each FoV point, the program's groups)."""
    degree, segments, has_v_in, has_v_slope, window_segs, fov_segs, groups = key
    lay = CoefficientLayout(segments, degree)
    z = ca.SX.sym("z", lay.n)
    sizes = [20, 3, 3, 3, 1, 1, 1, 1, 1, segments, len(window_segs), _FOV_FIELDS * len(fov_segs)]
    p = ca.SX.sym("p", sum(sizes))
    start, s_td, normal, upslope, yaw, alpha, q, v_in, v_slope, d, tau_w, fov = ca.vertsplit(
        p, list(np.cumsum([0, *sizes]))
    )
    half = trust_half_widths().tolist()
    points = []
    for k, seg in enumerate(fov_segs):
        f = fov[_FOV_FIELDS * k : _FOV_FIELDS * (k + 1)]
        at = Point(seg=seg, tau=f[0])
        points.append(FovPoint(k, at, ca.vertsplit(f[1:8]), f[8], ca.vertsplit(f[9:16]), f[16]))
    inputs = PerchInputs(
        start=[[start[4 * r + a] for a in range(4)] for r in range(START_ORDERS)],
        touchdown_position=ca.vertsplit(s_td),
        normal=ca.vertsplit(normal),
        upslope=ca.vertsplit(upslope),
        touchdown_yaw=yaw,
        alpha=alpha,
        q=q,
        v_in=v_in if has_v_in else None,
        v_slope=v_slope if has_v_slope else None,
        window=[Point(seg=s, tau=tau_w[j]) for j, s in enumerate(window_segs)],
        fov=points,
        trust=half,
    )
    rows = program_rows(SplineExpr(lay, z, ca.vertsplit(d)), inputs, groups=groups)
    g = ca.vertcat(*[ca.SX(r.expr) for r in rows])
    A = ca.jacobian(g, z)
    lo = ca.vertcat(*[ca.SX(r.lo) for r in rows])
    hi = ca.vertcat(*[ca.SX(r.hi) for r in rows])
    opts: dict = {}
    if compiled:
        jit = {"flags": ["-O1"], "verbose": False}
        opts = {"jit": True, "compiler": "shell", "jit_options": jit, "jit_temp_suffix": True}
    outputs = [ca.vertcat(*cast(list, A.nonzeros())), lo, hi]
    fn = ca.Function("perching_qp", [p], outputs, opts)
    sparsity = A.sparsity()
    colind, row = sparsity.get_ccs()
    specs = tuple(r.spec for r in rows)
    indices, indptr = np.array(row, np.int32), np.array(colind, np.int32)
    for arr in (indices, indptr):
        arr.setflags(write=False)
    fov_rows = np.array([i for i, s in enumerate(specs) if s.group in FOV_GROUPS], int)
    return _QPFunction(fn, (len(rows), lay.n), indices, indptr, specs, fov_rows)


@functools.lru_cache(maxsize=1024)
def _reindexed(spec: RowSpec, index: int) -> RowSpec:
    return dataclasses.replace(spec, index=index, sample=index)


def _cost_function(degree: int, segments: int, order: int, yaw_weight: float) -> ca.Function:
    """:func:`.program.cost_hessian` as a function of the segment durations (s): built once per
    layout, evaluated at each allocation (a replan's durations change every time: building the
    symbolic matrix entry by entry took about 17 ms a replan)."""
    T = ca.SX.sym("T", segments)
    lay = CoefficientLayout(segments, degree)
    durations = [T[i] for i in range(segments)]
    return ca.Function("cost_hessian", [T], [cost_hessian(lay, order, yaw_weight, durations)])


class ProgramFunctions:
    """The program's QP functions, one per structure, built on first use and kept (least
    recently used first out beyond ``size``), and the cost Hessians of recent durations.

    They are code, not state: a function is immutable once built, and CasADi evaluates it with
    per-call memory, so one instance may serve every thread (the lock guards the table only).
    By default the functions run in CasADi's virtual machine; ``compiled=True`` JIT-compiles
    each with the system C compiler (``cc``; without one the virtual machine is used). Measured
    on the paper case (no test times it): 59 us per evaluation in the virtual machine, 42 us
    compiled, after 1.4 s of compilation per structure; the evaluation is bound by the call's
    conversions, not by the arithmetic.
    """

    def __init__(self, compiled: bool = False, size: int = 256) -> None:
        self.compiled = bool(compiled and shutil.which("cc"))
        self.size = size
        self._functions: OrderedDict[tuple, _QPFunction] = OrderedDict()
        self._costs: OrderedDict[tuple, sp.csc_matrix] = OrderedDict()
        self._cost_functions: OrderedDict[tuple, ca.Function] = OrderedDict()
        self._lock = threading.Lock()

    def qp_function(self, key: tuple) -> _QPFunction:
        """The function of a structure ``key`` (see :func:`_qp_function`)."""
        return self._kept(self._functions, key, lambda: _qp_function(key, self.compiled), self.size)

    def cost_hessian(
        self, degree: int, order: int, yaw_weight: float, durations: tuple[float, ...]
    ) -> sp.csc_matrix:
        """``P`` of eq. "cost integral" (:func:`.program.cost_hessian` at these durations;
        shared between the QPs of one planning step, which have the same durations; never
        modified)."""

        def build() -> sp.csc_matrix:
            shape = (degree, len(durations), order, yaw_weight)
            fn = self._kept(self._cost_functions, shape, lambda: _cost_function(*shape), 32)
            return sp.csc_matrix(fn(ca.DM(durations)).sparse())

        return self._kept(self._costs, (degree, order, yaw_weight, durations), build, 32)

    def _kept(self, table: OrderedDict, key: tuple, build: Callable[[], Any], size: int) -> Any:
        """``table[key]``, built (outside the lock: a QP function takes ~0.2 s) and kept when
        absent; the least recently used entries beyond ``size`` go."""
        with self._lock:
            hit = table.get(key)
            if hit is not None:
                table.move_to_end(key)
                return hit
        built = build()
        with self._lock:
            hit = table.setdefault(key, built)
            while len(table) > size:
                table.popitem(last=False)
        return hit


SHARED_FUNCTIONS = ProgramFunctions()
"""The functions :func:`build_perching_qp` uses unless told otherwise (:data:`FUNCTIONS`)."""

FUNCTIONS: ContextVar[ProgramFunctions] = ContextVar(
    "avp_program_functions", default=SHARED_FUNCTIONS
)
"""The functions of the current thread or task (:meth:`contextvars.ContextVar.set`;
:class:`avp_opt.planner.PlanContext` sets its own for the length of a planning call)."""


def scenario_inputs(scenario: Scenario, window: Sequence[Point]) -> PerchInputs:
    """The program's inputs (:class:`~.program.PerchInputs`) of a scenario, as numbers: its start
    state, touchdown (:attr:`~avp_opt.scenario.Scenario.touchdown_position`, ``_yaw``), pad axes,
    perch settings, and the attitude-window samples ``window``; no FoV point."""
    st, perch, pad = scenario.start, scenario.perch, scenario.pad
    start = np.column_stack(
        (
            np.array([st.position, st.velocity, st.acceleration, st.jerk, st.snap], float),
            np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0, 0.0]),
        )
    )
    return PerchInputs(
        start=start,
        touchdown_position=scenario.touchdown_position,
        normal=pad.normal,
        upslope=pad.upslope,
        touchdown_yaw=scenario.touchdown_yaw,
        alpha=perch.alpha,
        q=perch.q,
        v_in=perch.v_in,
        v_slope=perch.v_slope,
        window=tuple(window),
    )


def build_perching_qp(
    scenario: Scenario,
    durations: Sequence[float],
    fov: FovLinearization | None = None,
    functions: ProgramFunctions | None = None,
) -> PerchingQP:
    """Assemble the perching QP for a time allocation (one duration per segment, s).

    Equalities: start state position..snap for x, y, z and yaw; continuity position..snap at
    every inner break; touchdown position ``x(t_f) = s``, acceleration ``alpha n - g e3``
    (eq. "acceleration constraint"), yaw facing the pad; impact velocity ``-v.n = v_in`` and
    ``v.u = v_slope`` when given. Inequalities: the pre-impact attitude window
    (:func:`attitude_window`, eq. "acceleration discrete ineq constraint"); with ``fov``, the
    linearised FoV rows and their trust-region boxes (:mod:`avp_opt.formulations.fov`).
    Cost: ``int ||d^j (x,y,z)/dt^j||^2 + w_psi (d^j psi/dt^j)^2 dt`` (eq. "cost integral").
    The numbers come from ``functions`` (default the current :data:`FUNCTIONS`).
    """
    pl = scenario.planner
    d = np.asarray(durations, dtype=float)
    if d.shape != (pl.segments,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ScenarioError(
            f"durations must be {pl.segments} positive numbers (one per segment), got {list(d)}"
        )
    N = pl.degree
    t_win = window_times(scenario, float(d.sum()))
    seg_w, tau_w = locate_many(d, t_win)
    if fov is not None and len(fov.times):
        seg_f, tau_f = locate_many(d, np.asarray(fov.times, float))
        ids = np.asarray(fov.ids, int).tolist()
        fov_p = np.column_stack(
            (tau_f, fov.xi0, fov.h0, fov.grad, np.asarray(fov.targets, float))
        ).ravel()
    else:
        seg_f, ids, fov_p = np.zeros(0, int), [], np.zeros(0)
    functions = FUNCTIONS.get() if functions is None else functions
    qf = functions.qp_function(
        (
            N,
            pl.segments,
            scenario.perch.v_in is not None,
            scenario.perch.v_slope is not None,
            tuple(seg_w.tolist()),
            tuple(seg_f.tolist()),
            program.GROUPS,  # read at each call: a group added to the program is in the next QP
        )
    )
    inp = scenario_inputs(scenario, ())
    p = np.concatenate(
        (
            np.ravel(inp.start),
            inp.touchdown_position,
            inp.normal,
            inp.upslope,
            [inp.touchdown_yaw, inp.alpha, inp.q, inp.v_in or 0.0, inp.v_slope or 0.0],
            d,
            tau_w,
            fov_p,
        )
    )
    values, lo, hi = qf.function(p)
    data = np.asarray(values, float).ravel()
    data[np.abs(data) < 1e-300] = 0.0
    # the pattern's arrays are copied: eliminate_zeros works in place and the pattern is shared
    A = sp.csc_matrix((data, qf.indices.copy(), qf.indptr.copy()), shape=qf.shape)
    if not data.all():
        A.eliminate_zeros()
    specs = qf.specs
    if ids:
        listed = list(specs)
        for i in qf.fov_rows.tolist():
            listed[i] = _reindexed(specs[i], ids[cast(int, specs[i].index)])
        specs = tuple(listed)
    P = functions.cost_hessian(N, pl.cost_derivative, pl.yaw_weight, tuple(d.tolist()))
    qp = QPData(
        P=P,
        q=np.zeros(qf.shape[1]),
        A=A,
        l=np.asarray(lo, float).ravel(),
        u=np.asarray(hi, float).ravel(),
        rows=specs,
    )
    return PerchingQP(data=qp, scenario=scenario, durations=d, degree=N)
