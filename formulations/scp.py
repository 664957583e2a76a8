"""Sequential convex programming on the spline coefficients with the exact FoV cone made elastic.

Issue 17, points 1 and 2: the planner's FoV step (:mod:`avp_opt.fov_planning`) makes one pass of
rows linearised around the FoV-free optimum (eq. "FoV linear") inside the paper's small trust
region (eq. "FoV region"); this module iterates the linearisation to convergence instead, on the
same decision vector ``z`` (:mod:`.qp`) and under every linear perching row of
:func:`~avp_opt.formulations.qp.build_perching_qp`, by the SCvx scheme of Mao, Szmuk and Acikmese
("Successive convexification of non-convex optimal control problems and its convergence
properties", CDC 2016, arXiv:1608.05133).

Exact problem (an exact L1 penalty of eq. "fov nonlinear" added to eq. "op_problem")::

    min_z  J(z) = snap(z) / S + w * sum_k dt_k * max(0, -h_k(z))
    s.t.   every linear row of build_perching_qp (start, continuity, touchdown,
           impact velocity, attitude window) held exactly,

where ``snap(z) = 1/2 z'Pz`` is the QP's cost (eq. "cost integral"), ``S`` the FoV-free QP's
optimal cost (at least 1, as :func:`~avp_opt.formulations.nlp.problem.reference_cost`), ``h_k`` the
smooth cone margin of :mod:`avp_opt.models.fov` (m, ``h >= 0`` implies the pad centre is in view)
at the flat state ``xi_k = (x, y, z, psi, a_x, a_y, a_z)`` of time ``t_k``, and ``dt_k`` the time
each point stands for (s). The points are dense, ``t_k = k T / (K + 1)``, ``k = 1..K``, with
``K + 1 = ceil(T / spacing)`` (``spacing`` 15 ms by default; both ends excluded, as in
:func:`~avp_opt.formulations.fov.fov_times`), so that the penalty is the time integral of the
margin deficit, ``w * int max(0, -h) dt`` (m s), whatever the number of points.

Weight rule (:data:`DEFAULT_WEIGHT`): ``w = 1 / (delta_ref * t_ref)`` with ``delta_ref = 0.05 m``
(the paper's trust-region radius on position, eq. "FoV region", the scale of a small view
defect) and ``t_ref = 1 s``: one second with the pad 5 cm outside the cone costs as much as the
whole FoV-free snap cost, so ``w = 20 (m s)^-1``. (The issue's probe, 40 points with slack weight
1 each on the scaled cost over 1.8 s, is ``w`` = 22 in these units.)

Convex subproblem at the iterate ``z_i`` (a QP, :class:`~avp_opt.formulations.qp.QPData`, on the
variables ``(z, s)``, solved by :func:`avp_opt.solvers.solve_qp`)::

    min  snap(z) / S + w * sum_k dt_k s_k + (mu / 2) sum_k s_k^2
    s.t. the linear perching rows
         s_k >= 0,   s_k + grad_h_k(xi_k(z_i)) . xi_k(z) >= grad_h_k . xi_k(z_i) - h_k(z_i)
         |xi_k(z) - xi_k(z_i)| <= r_i * base          (componentwise, at every point k)

The term ``mu = SLACK_REGULARISATION`` only makes the Hessian positive definite on the slack
columns (the equality elimination of :mod:`.reduce` whitens with a Cholesky factor); it never
changes which slacks are active (``s_k = max(0, -h_lin_k)`` at the optimum).

Trust region: a box on the flat state at the penalty points, radius ``r_i`` times ``base`` =
(0.05 m, 0.05 m, 0.05 m, 0.1 rad, 0.2 m/s^2 x 3), the paper's radii of eq. "FoV region". The
margins ``h_k`` depend on ``z`` only through ``xi_k``, so a box on ``xi_k`` bounds exactly what
the linearisation error depends on, in physical units; a box on the coefficients would need a
scaling per power and per segment duration (the normalised coefficients of high powers move
the position by orders of magnitude less than those of low powers) and would also restrict the
components the cone does not see.

Yaw is a flat output and its coefficients are free apart from the start rows and the touchdown
yaw row (``touchdown:yaw``): the cone's gradient with respect to ``psi`` turns the camera to the
pad wherever that is cheaper than moving or tilting.

SCvx step (Mao et al., Algorithm 1): with ``J`` the exact penalised cost and ``L`` the model
(the subproblem's cost without ``mu``, ``L(z_i) = J(z_i)``), the ratio
``rho = (J(z_i) - J(z_new)) / (J(z_i) - L(z_new))`` decides: ``rho < rho0`` reject and shrink
``r <- r / alpha``; ``rho0 <= rho < rho1`` accept and shrink; ``rho1 <= rho < rho2`` accept;
``rho >= rho2`` accept and grow ``r <- beta r`` (capped at ``r_max``). Values ``rho0 = 0``,
``rho1 = 0.25``, ``rho2 = 0.7``, ``alpha = 2``, ``beta = 3.2`` (the paper's example). One
departure: a shrink starts from the step actually taken, ``r <- min(r, |dxi / base|_inf) /
alpha``, since any radius above the step gives the same subproblem answer again (a standard
trust-region safeguard; it only skips subproblems that would be rejected the same way).

Stopping: when the predicted decrease ``J(z_i) - L(z_new)`` is below ``tol`` (a share of the
FoV-free cost), the iterate is stationary for the exact-penalty problem at that resolution: ``L``
is convex, so the model's best decrease within any radius ``r' <= r`` is at most the one within
``r``, and no step inside the trust region improves the model by more than ``tol``. The statement
is the stronger the larger the final radius (:attr:`ScpResult.radius`), which is therefore
reported. The iteration also stops at ``max_iter`` subproblems, or when the radius falls below
``r_min``.

The penalty carries the same ``(mu / 2) max(0, -h_k)^2`` term as the subproblem, in ``J`` and in
``L`` alike, so that the ratio test compares like with like (with ``mu`` = 1e-6 it changes ``J``
by less than 1e-5 of the FoV-free cost at margins of 1 m).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ..fov_planning import exact_cone_margin
from ..scenario import Scenario
from ..solvers import DEFAULT_SOLVER, SolveStatus, solve_qp
from ..spline import derivative_rows
from ..trajectory import Trajectory
from .fov import margin_and_gradient
from .qp import PerchingQP, QPData, _locate_many, build_perching_qp

__all__ = [
    "DEFAULT_SPACING",
    "DEFAULT_WEIGHT",
    "SLACK_REGULARISATION",
    "TRUST_BASE",
    "ScpSettings",
    "ScpResult",
    "penalty_points",
    "flat_state_map",
    "solve_scp",
]

DEFAULT_SPACING = 0.015
"""Largest spacing of the penalty points, s."""

DEFAULT_WEIGHT = 1.0 / (0.05 * 1.0)
"""``w`` of the exact penalty, (m s)^-1 on the scaled cost (module docstring: 1 s with the pad
5 cm outside the cone costs the FoV-free snap cost)."""

SLACK_REGULARISATION = 1e-6
"""``mu`` of the subproblem, m^-2 on the scaled cost (per slack, squared): positive definiteness
on the slack columns (module docstring)."""

TRUST_BASE = np.array([0.05, 0.05, 0.05, 0.1, 0.2, 0.2, 0.2])
"""Unit trust box on ``xi = (x, y, z, psi, a_x, a_y, a_z)``: m, rad, m/s^2 (eq. "FoV region")."""


@dataclass(frozen=True)
class ScpSettings:
    """Settings of :func:`solve_scp` (module docstring for the meaning of each)."""

    weight: float = DEFAULT_WEIGHT
    spacing: float = DEFAULT_SPACING
    radius0: float = 4.0
    """Initial trust radius, in units of :data:`TRUST_BASE` (0.2 m, 0.4 rad, 0.8 m/s^2)."""
    radius_min: float = 1e-3
    radius_max: float = 100.0
    rho0: float = 0.0
    rho1: float = 0.25
    rho2: float = 0.7
    alpha: float = 2.0
    beta: float = 3.2
    tol: float = 1e-4
    """Stop when the predicted decrease of ``J`` (dimensionless: a share of the FoV-free cost)
    is below this."""
    max_iter: int = 60
    solver: str = DEFAULT_SOLVER
    fallback: tuple[str, ...] = ("piqp",)
    """Backends tried in turn when a subproblem is not solved (DAQP's active set can reach its
    iteration limit when many trust-box and slack rows are active at once; PIQP, an interior
    point method, does not depend on the number of active rows)."""


@dataclass(frozen=True)
class ScpResult:
    """Outcome of :func:`solve_scp`.

    ``z`` the coefficients, ``trajectory`` its trajectory; ``status`` is ``"converged"``
    (predicted decrease below ``tol``), ``"max_iter"``, ``"radius_min"`` (trust region
    collapsed) or ``"solver_failed"`` (a subproblem not solved; the last accepted iterate is
    returned). ``J_history`` holds ``J`` at the start point and after each accepted step;
    ``times`` are the penalty points (s from the start), ``margin`` the exact cone margin
    ``min(front, cone)`` of eq. "fov nonlinear" there (m, negative = out of view) and
    ``share_in_view`` the share of the points with ``margin >= 0``.
    """

    z: np.ndarray
    trajectory: Trajectory
    qp: PerchingQP
    status: str
    iterations: int
    accepted: int
    wall_time_s: float
    J_history: np.ndarray
    predicted_decrease: float
    radius: float
    times: np.ndarray
    margin: np.ndarray
    share_in_view: float
    snap_cost: float
    reference_cost: float
    weight: float
    z_free: np.ndarray
    """The FoV-free optimum the iteration starts from."""
    rho_history: np.ndarray = field(default_factory=lambda: np.zeros(0))
    radius_history: np.ndarray = field(default_factory=lambda: np.zeros(0))
    solvers: tuple[str, ...] = ()
    """The backend that solved each subproblem."""

    @property
    def converged(self) -> bool:
        return self.status == "converged"


def penalty_points(total: float, spacing: float = DEFAULT_SPACING) -> tuple[np.ndarray, float]:
    """Dense points ``t_k = k T / (K + 1)``, ``k = 1..K`` (s, both ends excluded), with the
    smallest ``K`` giving a spacing of at most ``spacing`` s, and the weight ``dt = T / (K + 1)``
    (s) of each."""
    parts = max(2, math.ceil(total / spacing - 1e-9))
    dt = total / parts
    return dt * np.arange(1, parts), dt


def flat_state_map(pqp: PerchingQP, times: np.ndarray) -> np.ndarray:
    """Linear map from ``z`` to the flat states at ``times`` (s from the start): an array
    ``(K, 7, n)`` with ``xi_k = M[k] @ z``, ``xi = (x, y, z, psi, a_x, a_y, a_z)``."""
    d = pqp.durations
    N = pqp.degree
    w = N + 1
    n = pqp.data.n
    seg, tau = _locate_many(d, np.asarray(times, float))
    pos = derivative_rows(N, 0, tau, d[seg])
    acc = derivative_rows(N, 2, tau, d[seg])
    out = np.zeros((seg.size, 7, n))
    k = np.arange(seg.size)[:, None]
    for j, (axis, vals) in enumerate(
        [(0, pos), (1, pos), (2, pos), (3, pos), (0, acc), (1, acc), (2, acc)]
    ):
        cols = ((seg * 4 + axis) * w)[:, None] + np.arange(w)
        out[k, j, cols] = vals
    return out


def _subproblem(
    base: QPData,
    P_scaled: sp.csc_matrix,
    M: np.ndarray,
    xi0: np.ndarray,
    h0: np.ndarray,
    grad: np.ndarray,
    weight_dt: float,
    half: np.ndarray,
) -> QPData:
    """The convex subproblem of the module docstring on ``(z, s)``."""
    K = M.shape[0]
    n = base.n
    cone = np.einsum("ki,kin->kn", grad, M)  # (K, n)
    rhs = np.einsum("ki,ki->k", grad, xi0) - h0
    I_K = sp.identity(K, format="csc")
    zeros_nK = sp.csc_matrix((base.m, K))
    trust = sp.csc_matrix(M.reshape(K * 7, n))
    A = sp.vstack(
        [
            sp.hstack([base.A, zeros_nK]),
            sp.hstack([sp.csc_matrix((K, n)), I_K]),
            sp.hstack([sp.csc_matrix(cone), I_K]),
            sp.hstack([trust, sp.csc_matrix((K * 7, K))]),
        ],
        format="csc",
    )
    box_lo = (xi0 - half).ravel()
    box_hi = (xi0 + half).ravel()
    lo = np.concatenate([base.l, np.zeros(K), rhs, box_lo])
    hi = np.concatenate([base.u, np.full(K, np.inf), np.full(K, np.inf), box_hi])
    names = ("x", "y", "z", "yaw", "ax", "ay", "az")
    labels = (
        base.labels
        + tuple(f"scp_slack[{k}]:nonneg" for k in range(K))
        + tuple(f"scp_cone[{k}]:linear" for k in range(K))
        + tuple(f"scp_trust[{k}]:{x}" for k in range(K) for x in names)
    )
    P = sp.block_diag([P_scaled, SLACK_REGULARISATION * I_K], format="csc")
    q = np.concatenate([np.zeros(n), np.full(K, weight_dt)])
    return QPData(P=P, q=q, A=A, l=lo, u=hi, labels=labels)


def solve_scp(
    scenario: Scenario,
    durations: np.ndarray,
    settings: ScpSettings | None = None,
) -> ScpResult:
    """Run SCvx on the exact-penalty problem of the module docstring for one time allocation
    (one duration per segment, s), from the FoV-free optimum.

    Raises
    ------
    avp_opt.errors.SolverError
        The FoV-free QP (the start point and the cost scale ``S``) is not solved.
    """
    st = settings or ScpSettings()
    tic = time.perf_counter()
    pqp = build_perching_qp(scenario, list(np.asarray(durations, float)))
    base = pqp.data
    free = solve_qp(base, st.solver)
    if free.status is not SolveStatus.SOLVED:
        raise SolverError(f"the FoV-free QP is not solved ({free.status.value})")
    z = np.asarray(free.x, float)
    value = float(base.objective(z))
    S = max(1.0, value) if np.isfinite(value) else 1.0
    P_scaled = sp.csc_matrix(base.P / S)
    total = float(np.sum(pqp.durations))
    times, dt = penalty_points(total, st.spacing)
    M = flat_state_map(pqp, times)
    wdt = st.weight * dt

    def snap(zv: np.ndarray) -> float:
        return float(0.5 * zv @ (base.P @ zv)) / S

    def penalty(margin: np.ndarray) -> float:
        deficit = np.maximum(0.0, -margin)
        return wdt * float(deficit.sum()) + 0.5 * SLACK_REGULARISATION * float(deficit @ deficit)

    def exact(zv: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        xi = np.einsum("kin,n->ki", M, zv)
        h, g = margin_and_gradient(scenario, xi)
        return snap(zv) + penalty(h), xi, h, g

    J, xi, h, g = exact(z)
    history = [J]
    rhos: list[float] = []
    solvers_used: list[str] = []
    radii: list[float] = []
    r = st.radius0
    status = "max_iter"
    pred = math.inf
    iterations = accepted = 0
    n = base.n
    while iterations < st.max_iter:
        iterations += 1
        radii.append(r)
        sub = _subproblem(base, P_scaled, M, xi, h, g, wdt, r * TRUST_BASE)
        for backend in (st.solver, *st.fallback):
            sol = solve_qp(sub, backend)
            if sol.status is SolveStatus.SOLVED:
                break
        if sol.status is not SolveStatus.SOLVED:
            status = "solver_failed"
            break
        solvers_used.append(backend)
        z_new = np.asarray(sol.x[:n], float)
        xi_new = np.einsum("kin,n->ki", M, z_new)
        h_lin = h + np.einsum("ki,ki->k", g, xi_new - xi)
        L_new = snap(z_new) + penalty(h_lin)
        pred = J - L_new
        if pred <= st.tol:
            status = "converged"
            break
        J_new, xi_n, h_n, g_n = exact(z_new)
        xi_old = xi
        rho = (J - J_new) / pred
        rhos.append(rho)
        if rho >= st.rho0:
            z, J, xi, h, g = z_new, J_new, xi_n, h_n, g_n
            history.append(J)
            accepted += 1
        if rho < st.rho1:
            # shrink from the step actually taken: a radius above it gives the same step again
            step = float(np.max(np.abs(xi_new - xi_old) / TRUST_BASE))
            r = min(r, step) / st.alpha
        elif rho >= st.rho2:
            r = min(st.beta * r, st.radius_max)
        if r < st.radius_min:
            status = "radius_min"
            break
    traj = pqp.trajectory(z)
    margin = exact_cone_margin(scenario, traj, traj.t0 + times)
    return ScpResult(
        z=z,
        trajectory=traj,
        qp=pqp,
        status=status,
        iterations=iterations,
        accepted=accepted,
        wall_time_s=time.perf_counter() - tic,
        J_history=np.array(history),
        predicted_decrease=float(pred),
        radius=float(r),
        times=times,
        margin=margin,
        share_in_view=float(np.mean(margin >= 0.0)),
        snap_cost=snap(z) * S,
        reference_cost=S,
        weight=st.weight,
        z_free=np.asarray(free.x, float),
        rho_history=np.array(rhos),
        radius_history=np.array(radii),
        solvers=tuple(solvers_used),
    )
