"""The container shared by both nonlinear formulations, and their KKT residuals.

An :class:`NLPProblem` is a CasADi NLP in the form ``nlpsol`` takes,

.. math:: \\min_x f(x) \\quad\\text{s.t.}\\quad lbg \\le g(x) \\le ubg, \\quad lbx \\le x \\le ubx,

with one label ``"group:detail"`` per row of ``g`` (the groups of the QP where they mean the same
thing: ``start``, ``touchdown``, ``impact_velocity``, ``attitude_window``, plus ``fov[k]`` for the
exact cone, ``thrust`` for eq. "global constraint" and ``dynamics`` for the discretisation) and the
map from a solution to a :class:`~avp_opt.trajectory.Trajectory`, so that every check of the QP
path (exact Sturm thrust check, dense metrics, exact cone) applies to it unchanged.

KKT residuals (:func:`nlp_kkt_residuals`) come from :func:`avp_opt.formulations.kkt.kkt_residuals`
applied to the QP that linearises the NLP at the answer: ``P`` the Hessian of the Lagrangian,
``q = grad f``, ``A = [dg/dx; I]``. At ``dx = 0`` its residuals are exactly the NLP's first-order
conditions: stationarity ``grad f + J' lam_g + lam_x``, primal feasibility of ``g`` and of the
variable bounds, the multipliers' signs and complementarity. CasADi's multipliers already follow
the convention of :mod:`avp_opt.formulations.kkt` (positive on an active upper bound).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ...models import fov_margin_function
from ...scenario import G, Scenario
from ...solvers import DEFAULT_SOLVER, solve_qp
from ...trajectory import Trajectory
from ..kkt import KKTResiduals, kkt_residuals
from ..problem import QPData
from ..qp import build_perching_qp
from ..rows import RowSpec

__all__ = [
    "NLPProblem",
    "StageLayout",
    "stage_indices",
    "stage_vector",
    "ConstraintRows",
    "exact_cone_margin_sx",
    "thrust_row",
    "nlp_kkt_residuals",
    "constraint_violation",
    "reference_cost",
]


class ConstraintRows:
    """Accumulates the rows ``lo <= g <= hi`` of an NLP and their specifications (a vector
    expression gets one per entry, its detail suffixed ``.i``)."""

    def __init__(self) -> None:
        self.g: list[ca.SX] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.specs: list[RowSpec] = []

    def add(self, expr: ca.SX, lo: float, hi: float, spec: RowSpec) -> None:
        expr = ca.vec(expr)
        size = int(expr.numel())
        self.g.append(expr)
        self.lo.extend([float(lo)] * size)
        self.hi.extend([float(hi)] * size)
        if size == 1:
            self.specs.append(spec)
        else:
            self.specs.extend(
                dataclasses.replace(spec, detail=f"{spec.detail}.{i}") for i in range(size)
            )


def exact_cone_margin_sx(
    scenario: Scenario, pos: ca.SX, yaw: ca.SX, acc: ca.SX, ratio: float | None = None
) -> ca.SX:
    """The FoV margin ``h`` (m) of eq. "fov nonlinear" at a flat state, through the smooth
    margin of :mod:`avp_opt.models.fov` (``h >= 0`` implies the pad centre is visible; it is
    conservative by at most ``FOV_EPS`` = 1 mm); ``ratio`` is the cone's ``r/h``, default the
    paper's ``tan(fov/2)``."""
    cam = scenario.camera
    return fov_margin_function()(
        pos,
        yaw,
        acc,
        ca.DM(np.asarray(scenario.target.position, float)),
        ca.DM(np.asarray(cam.offset, float)),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0) if ratio is None else ratio,
    )


def thrust_row(scenario: Scenario, acc: ca.SX) -> tuple[ca.SX, float, float]:
    """Eq. "global constraint" as a smooth row: ``|a + g e3|^2`` between
    ``(tau_min/m)^2`` and ``(tau_max/m)^2`` (m^2/s^4)."""
    v = scenario.vehicle
    f_vec = acc + ca.DM([0.0, 0.0, G])
    return ca.dot(f_vec, f_vec), (v.thrust_min / v.mass) ** 2, (v.thrust_max / v.mass) ** 2


def reference_cost(scenario: Scenario, durations: np.ndarray) -> float:
    """Optimal snap cost of the FoV-free perching QP on ``durations`` (the default backend,
    :data:`~avp_opt.solvers.DEFAULT_SOLVER`), at least 1: the cost scale of both NLPs."""
    qp = build_perching_qp(scenario, list(durations))
    sol = solve_qp(qp.data, DEFAULT_SOLVER)
    value = float(sol.objective)
    return max(1.0, value) if np.isfinite(value) else 1.0


def stage_indices(states: int, inputs: int, K: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the node states and step inputs sit in a stage-ordered ``x`` (:func:`stage_vector`):
    index arrays ``(states, K + 1)`` and ``(inputs, K)``."""
    stride = states + inputs
    state_at = np.arange(K + 1)[None, :] * stride + np.arange(states)[:, None]
    input_at = np.arange(K)[None, :] * stride + states + np.arange(inputs)[:, None]
    return state_at, input_at


def stage_vector(states: ca.SX, inputs: ca.SX) -> ca.SX:
    """``x = (s_0, u_0, s_1, u_1, ..., s_K)`` from the node states (n_s, K + 1) and the step
    inputs (n_u, K): the stage order of :class:`StageLayout`."""
    K = int(inputs.shape[1])
    parts = []
    for k in range(K + 1):
        parts.append(states[:, k])
        if k < K:
            parts.append(inputs[:, k])
    return ca.vertcat(*parts)


@dataclass(frozen=True)
class StageLayout:
    """An optimal-control program in stage order: ``x = (s_0, u_0, s_1, u_1, ..., s_K)`` with
    ``states`` numbers per node and ``inputs`` per step; ``g`` begins each stage with its
    dynamics (``states`` rows), then the ``rows[k]`` other rows of node ``k`` (``k = 0..K``)."""

    states: int
    inputs: int
    rows: tuple[int, ...]


@dataclass(frozen=True)
class NLPProblem:
    """A nonlinear perching program, ready for :func:`avp_opt.formulations.nlp.solve_nlp`.

    Attributes
    ----------
    kind : ``"coefficients"`` (spline coefficients, :mod:`.coefficients`), ``"discrete"``
        (flat-state setpoints, :mod:`.discrete`) or ``"rigid_body"`` (rigid-body states and
        inputs, :mod:`.rigid_body`).
    x, f, g : CasADi ``SX`` decision vector, objective and constraint vector.
    lbx, ubx, lbg, ubg : bounds (``+-inf`` where absent).
    rows : one :class:`~avp_opt.formulations.rows.RowSpec` per row of ``g``.
    guess : default initial point for the solvers.
    free_time : the duration is a decision variable (time-optimal variant).
    fov_times : times of the exact-cone constraints, as fractions of the duration.
    to_trajectory : decision vector -> trajectory (monomial basis in seconds).
    duration_of : decision vector -> duration, s.
    snap_cost_of : decision vector -> ``int |d^4 (x,y,z)/dt^4|^2 + w_psi (d^4 psi/dt^4)^2 dt``,
        the QP's objective (eq. "cost integral"), whatever ``f`` adds (the time weight); NaN
        for ``rigid_body``, whose held thrust makes the flown snap impulsive.
    x_from_trajectory : trajectory -> decision vector.
    cost_scale : divisor of the cost in ``f`` (the KKT residuals are those of the scaled ``f``).
    info : sizes and settings, for reports.
    stage_layout : the :class:`StageLayout` of an optimal-control program written in stage
        order, what the structure-exploiting solvers need; ``None`` for a program without that
        structure (the coefficient NLP, a free final time).
    """

    kind: str
    scenario: Scenario
    x: ca.SX
    f: ca.SX
    g: ca.SX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    rows: tuple[RowSpec, ...]
    guess: np.ndarray
    free_time: bool
    fov_times: np.ndarray
    to_trajectory: Callable[[np.ndarray], Trajectory]
    duration_of: Callable[[np.ndarray], float]
    snap_cost_of: Callable[[np.ndarray], float]
    x_from_trajectory: Callable[[Trajectory], np.ndarray]
    """Trajectory -> decision vector (an initial point from, e.g., the QP's solution)."""
    cost_scale: float = 1.0
    """``f`` is the cost divided by this (the FoV-free QP's optimal snap cost by default), so
    that the solvers' absolute tolerances mean the same on every scenario."""
    info: dict[str, float] = field(default_factory=dict)
    stage_layout: StageLayout | None = None
    _functions: dict[str, ca.Function] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def stages(self) -> int | None:
        """The horizon ``K`` of a stage-ordered program (:attr:`stage_layout`), else ``None``."""
        return None if self.stage_layout is None else len(self.stage_layout.rows) - 1

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return int(self.x.numel())

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return int(self.g.numel())

    def function(self, name: str) -> ca.Function:
        """Cached CasADi functions of ``x``: ``"f"``, ``"g"``, ``"grad_f"``, ``"jac_g"``, and
        ``"hess_lag"`` (inputs ``x, lam_g``; the Hessian of ``f + lam_g' g``)."""
        fn = self._functions.get(name)
        if fn is not None:
            return fn
        x = self.x
        if name == "f":
            fn = ca.Function("f", [x], [self.f])
        elif name == "g":
            fn = ca.Function("g", [x], [self.g])
        elif name == "grad_f":
            fn = ca.Function("grad_f", [x], [ca.gradient(self.f, x)])
        elif name == "jac_g":
            fn = ca.Function("jac_g", [x], [ca.jacobian(self.g, x)])
        elif name == "hess_lag":
            lam = ca.SX.sym("lam_g", self.m)
            lag = self.f + ca.dot(lam, self.g)
            fn = ca.Function("hess_lag", [x, lam], [ca.hessian(lag, x)[0]])
        else:
            raise ValueError(f"unknown function {name!r}")
        self._functions[name] = fn
        return fn

    def constraints(self, xv: np.ndarray) -> np.ndarray:
        """``g(x)`` as a numpy vector."""
        return np.asarray(self.function("g")(xv), dtype=float).ravel()

    @functools.cached_property
    def labels(self) -> tuple[str, ...]:
        """The rows' text labels (:attr:`~avp_opt.formulations.rows.RowSpec.label`)."""
        return tuple(r.label for r in self.rows)

    def groups(self) -> dict[str, np.ndarray]:
        """Row indices of ``g`` per group (:attr:`~avp_opt.formulations.rows.RowSpec.key`, e.g.
        ``fov[3]``)."""
        out: dict[str, list[int]] = {}
        for i, r in enumerate(self.rows):
            out.setdefault(r.key, []).append(i)
        return {k: np.array(v, dtype=int) for k, v in out.items()}


def _csc(m: ca.DM) -> sp.csc_matrix:
    return sp.csc_matrix(m.sparse()) if m.numel() else sp.csc_matrix(m.shape)


def linearised_qp(problem: NLPProblem, xv: np.ndarray, lam_g: np.ndarray) -> QPData:
    """The QP in ``dx`` that linearises ``problem`` at ``(xv, lam_g)`` (module docstring):
    rows ``g`` first, then one row per variable bound."""
    xv = np.asarray(xv, float)
    H = _csc(problem.function("hess_lag")(xv, lam_g))
    H = (H + H.T) * 0.5
    q = np.asarray(problem.function("grad_f")(xv), float).ravel()
    J = _csc(problem.function("jac_g")(xv))
    gv = problem.constraints(xv)
    A = sp.vstack([J, sp.identity(problem.n, format="csc")], format="csc")
    lower = np.concatenate([problem.lbg - gv, problem.lbx - xv])
    upper = np.concatenate([problem.ubg - gv, problem.ubx - xv])
    rows = problem.rows + tuple(RowSpec("bound", f"x{i}") for i in range(problem.n))
    return QPData(P=sp.csc_matrix(H), q=q, A=A, l=lower, u=upper, rows=rows)


def nlp_kkt_residuals(
    problem: NLPProblem, xv: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray
) -> KKTResiduals:
    """First-order KKT residuals of the NLP at ``(x, lam_g, lam_x)``, through
    :func:`~avp_opt.formulations.kkt.kkt_residuals` on :func:`linearised_qp` at ``dx = 0``."""
    qp = linearised_qp(problem, xv, lam_g)
    y = np.concatenate([np.asarray(lam_g, float).ravel(), np.asarray(lam_x, float).ravel()])
    return kkt_residuals(qp, np.zeros(problem.n), y)


def constraint_violation(problem: NLPProblem, xv: np.ndarray) -> dict[str, float]:
    """Largest violation per constraint group (and ``"bounds"``) at ``x``, in the rows' units."""
    gv = problem.constraints(xv)
    excess = np.maximum(problem.lbg - gv, 0.0) + np.maximum(gv - problem.ubg, 0.0)
    out = {name: float(excess[idx].max()) for name, idx in problem.groups().items()}
    xv = np.asarray(xv, float)
    bx = np.maximum(problem.lbx - xv, 0.0) + np.maximum(xv - problem.ubx, 0.0)
    out["bounds"] = float(bx.max()) if bx.size else 0.0
    return out
