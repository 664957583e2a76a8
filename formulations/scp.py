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

Thrust (:attr:`ScpSettings.thrust_rows`). The penalty pulls the plan towards attitudes that
point the camera, which can take the thrust below ``thrust_min`` (measured: a random request of
the robustness campaign whose FoV-free plan met the limits failed the exact thrust check at ten
durations in a row). So each point also carries the rows ``f_min <= e_k . (a_k + g e3) <=
f_max``, ``f = thrust / mass`` moved :data:`THRUST_ROW_MARGIN` inside the limits, with ``e_k``
the unit specific force of the iterate there. The
lower row is a supporting half-space of the ball ``|a + g e3| >= f_min``: it implies the bound
(conservative), the upper row is its linearisation (not conservative: the exact check of the
planner and its time extension stay the judges). Neither row is tighter than the iterate itself,
so every subproblem stays feasible.

Second-order model (:attr:`ScpSettings.second_order`, on by default). The linear model of a
strongly curved cone overpredicts (measured: on the 60-degree pad the trust radius shrank to
0.02 of its base before the first-order iteration stopped), so the subproblem also carries the
curvature the penalty sees, ``1/2 sum_k lam_k dxi_k' [-hess h_k]_+ dxi_k`` with ``lam_k`` in
``[0, w dt_k]`` the multiplier of point ``k``'s cone row in the last accepted subproblem (``w
dt_k`` where the iterate is out of view) and ``[.]_+`` the positive semidefinite part, point by
point: the model of Fletcher's Sl1QP (R. Fletcher, "Practical Methods of Optimization", 2nd ed.,
section 14.4), kept convex. ``L`` includes the term, so the ratio test is unchanged.

Stationarity. A stop on a small predicted decrease says little when the radius is small (the
model's decrease shrinks with the radius), so a converged run is confirmed by the criticality
measure :attr:`ScpResult.criticality`: the decrease of the *first-order* model ``L`` within the
trust box of radius 1 (the paper's radii). It is zero exactly at a stationary point of the
exact-penalty problem whatever the radius (``L`` is convex, and ``z_i`` minimises it iff ``z_i``
is stationary); above ``tol`` the status is ``"stalled"`` instead of ``"converged"``. The
curvature term hides part of a first-order decrease, so when the second-order model stops, the
iteration goes on with the first-order model (classic SCvx) from radius ``max(r, 1)`` until that
too predicts less than ``tol``. Measured on 11 one-shot requests (walls at 1.5, 3.5, 7.5 m,
pads at 60, 45 and 20 degrees, lateral starts): 8 converged (2 before this finish), 3 stalled
with a criticality of 2e-4 to 8e-4 of the FoV-free cost (at radii 0.02 to 0.08).

View. ``h_k`` is the margin of :func:`~avp_opt.formulations.fov.view_cone` for
:attr:`ScpSettings.view`: by default ``"image"``, the tag's bounding sphere inside the cone
inscribed in the camera image (what the detector needs); ``"cone"`` is the paper's cone of
eq. "fov nonlinear" for the pad centre. The reported margins and shares are always those of the
paper's exact cone.

Starts. The FoV-free plan of an approach aligned with the pad is a point of symmetry: mirrored
left and right, the cone's gradient in yaw vanishes there, and the iteration never turns the
camera sideways, although turning it is what keeps the tag in view while the vehicle pitches up
to brake. So a first plan starts (``yaw_bump``) from the FoV-free plan with its yaw turned by
``A sin(pi (t/T)^3)``, projected onto the rows, with ``A`` = ``planner.fov_yaw_start`` (2 rad)
towards the side of the pad. Measured (share of time in view, FoV-free start -> yaw-bump start):
3.5 m wall 76 -> 86 %, 7.5 m wall 83 -> 90 %, 60-degree pad at 3.5 m 66 -> 89 %, at 7.5 m 77 ->
92 %, 45-degree 62 -> 90 %, 20-degree 52 -> 86 %; on 17 requests (walls, inclined pads, lateral
offsets up to 2 m) the penalised cost from the bump towards the pad was never above the one from
the FoV-free start (from the bump away from the pad it was, on the lateral starts).

Warm start. With ``previous`` (replanning), the iteration starts from the request's plan nearest
to the previous plan at the penalty points (a QP under the same linear rows), when that has the
lower ``J``: each replan continues the iteration of the plan being flown.

Limits. The vehicle's optional dynamic limits (body rate, moments: nonlinear in the jerk, snap
and yaw derivatives) are not rows of the subproblem. The caller's ``accept`` test (the planner
passes the sampled check of those limits) filters the iterates instead: a step whose trajectory
breaks a limit is rejected like one that does not decrease ``J``, so the radius shrinks and the
iteration approaches the limit from inside, starting from the FoV-free plan, which the planner
has checked first. The criticality measure ignores the filter: an iteration stopped at a limit
is reported "stalled" or at the radius floor, not "converged".

The penalty carries the same ``(mu / 2) max(0, -h_k)^2`` term as the subproblem, in ``J`` and in
``L`` alike, so that the ratio test compares like with like (it changes ``J``
by 5e-3 of the FoV-free cost per metre-squared of deficit: ``mu`` = 1e-2 rather than smaller,
because the equality elimination whitens the slack columns by ``1 / sqrt(mu)``; with ``mu`` =
1e-6 DAQP's answers to the replanning subproblems missed slack and cone rows by up to 6e-4).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ..fov_planning import exact_cone_margin
from ..scenario import G, Scenario
from ..solvers import DEFAULT_SOLVER, Solution, SolveStatus, solve_qp
from ..spline import derivative_rows, locate_many
from ..spline_layout import CoefficientLayout
from ..trajectory import Trajectory
from .fov import margin_and_gradient, margin_curvature
from .problem import QPData
from .program import trust_specs
from .qp import PerchingQP, build_perching_qp
from .reduce import EqualityCache
from .rows import RowSpec

__all__ = [
    "DEFAULT_SPACING",
    "DEFAULT_WEIGHT",
    "SLACK_REGULARISATION",
    "THRUST_ROW_MARGIN",
    "TRUST_BASE",
    "ScpSettings",
    "ScpResult",
    "penalty_points",
    "flat_state_map",
    "solve_scp",
    "trust_points",
]

DEFAULT_SPACING = 0.015
"""Largest spacing of the penalty points, s."""

DEFAULT_WEIGHT = 1.0 / (0.05 * 1.0)
"""``w`` of the exact penalty, (m s)^-1 on the scaled cost (module docstring: 1 s with the pad
5 cm outside the cone costs the FoV-free snap cost)."""

SLACK_REGULARISATION = 1e-2
"""``mu`` of the subproblem, m^-2 on the scaled cost (per slack, squared): positive definiteness
on the slack columns, and their conditioning after the whitening (module docstring)."""

THRUST_ROW_MARGIN = 0.05
"""The thrust rows hold the specific force this share of ``(f_max - f_min)`` inside the limits
(1.3 m/s^2 for the default vehicle): they are sampled, and a plan riding a limit at the points
dips past it between them (measured: the 7.5 m wall planned in 1.5 s failed the exact check on
``thrust_min`` at four durations in a row without the margin)."""

BUMP_POWER = 3.0
"""Shape of the yaw-bump start, ``sin(pi (t/T)^p)``: ``p = 3`` peaks at ``t = 0.79 T``, where the
vehicle pitches up to brake (module docstring, "Starts")."""

TRUST_BASE = np.array([0.05, 0.05, 0.05, 0.1, 0.2, 0.2, 0.2])
"""Unit trust box on ``xi = (x, y, z, psi, a_x, a_y, a_z)``: m, rad, m/s^2 (eq. "FoV region")."""


@dataclass(frozen=True)
class ScpSettings:
    """Settings of :func:`solve_scp` (module docstring for the meaning of each)."""

    weight: float = DEFAULT_WEIGHT
    spacing: float = DEFAULT_SPACING
    radius0: float = 4.0
    """Initial trust radius, in units of :data:`TRUST_BASE` (0.2 m, 0.4 rad, 0.8 m/s^2)."""
    radius_min: float = 1e-2
    """Smallest trust radius (0.5 mm, 1 mrad, 2 mm/s^2): below it a rejected step comes from
    the subproblem's round-off, not from the linearisation."""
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
    view: str = "image"
    """The cone the penalty keeps the tag in (:func:`~avp_opt.formulations.fov.view_cone`):
    ``"image"`` (the tag's bounding sphere inside the cone inscribed in the image) or
    ``"cone"`` (the pad centre inside the paper's cone of eq. "fov nonlinear")."""
    thrust_rows: bool = True
    """Thrust rows at the penalty points (module docstring, "Thrust")."""
    trust_stride: int = 3
    """The trust box holds at every ``trust_stride``-th penalty point and the last
    (:func:`trust_points`)."""
    second_order: bool = True
    """Add the cone's curvature to the model (module docstring, "Second-order model")."""
    first_order_finish: bool = True
    """When the second-order model stops, go on with the first-order model until it stops too
    (module docstring, "Stationarity")."""
    criticality: bool = True
    """After convergence with a radius below 1, solve one more subproblem at radius 1 (the
    paper's trust region) to report :attr:`ScpResult.criticality`."""


@dataclass(frozen=True)
class ScpResult:
    """Outcome of :func:`solve_scp`.

    ``z`` the coefficients, ``trajectory`` its trajectory; ``status`` is ``"converged"``
    (predicted decrease below ``tol``, and :attr:`criticality` too when computed),
    ``"stalled"`` (the predicted decrease fell below ``tol``, but the first-order model at
    radius 1 still promises more than ``tol``: not shown stationary),
    ``"max_iter"``, ``"radius_min"`` (trust region collapsed) or ``"solver_failed"`` (a
    subproblem not solved; the last accepted iterate is returned). ``J_history`` holds ``J``
    at the start point and after each accepted step;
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
    final_qp: QPData | None = None
    """The subproblem whose answer is :attr:`z` (its first ``n`` variables), or the FoV-free QP
    when no step was accepted."""
    final_solution: Solution | None = None
    """That QP's solution (``x = (z, s)``), whose KKT residuals certify the last step."""
    criticality: float = float("nan")
    """Model decrease ``J(z) - min L`` over the trust box of radius ``max(radius, 1)`` around
    the final iterate (dimensionless, a share of the FoV-free cost): 0 exactly at a stationary
    point of the exact-penalty problem (``L`` is its convex first-order model), whatever the
    radius; NaN when not computed (:attr:`ScpSettings.criticality`)."""
    warm_start: str = "fov-free"
    """Where the iteration started: ``"fov-free"`` (the FoV-free optimum) or ``"previous"``
    (the previous plan projected onto this request's rows, when its ``J`` was lower)."""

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


def trust_points(K: int, stride: int) -> np.ndarray:
    """Indices of the penalty points that carry the trust box: every ``stride``-th and the last.
    Still a norm on the step: with 45 ms between boxed points (15 ms spacing, stride 3) a
    segment of 0.9 s has 20 of them, each fixing 4 flat outputs and 3 accelerations, against
    the 10 coefficients per axis and segment; the spline cannot move far between them."""
    return np.unique(np.append(np.arange(0, K, max(1, stride)), K - 1))


def flat_state_map(pqp: PerchingQP, times: np.ndarray) -> np.ndarray:
    """Linear map from ``z`` to the flat states at ``times`` (s from the start): an array
    ``(K, 7, n)`` with ``xi_k = M[k] @ z``, ``xi = (x, y, z, psi, a_x, a_y, a_z)``."""
    d = pqp.durations
    N = pqp.degree
    lay = CoefficientLayout(len(d), N)
    n = pqp.data.n
    seg, tau = locate_many(d, np.asarray(times, float))
    pos = derivative_rows(N, 0, tau, d[seg])
    acc = derivative_rows(N, 2, tau, d[seg])
    out = np.zeros((seg.size, 7, n))
    k = np.arange(seg.size)[:, None]
    for j, (axis, vals) in enumerate(
        [(0, pos), (1, pos), (2, pos), (3, pos), (0, acc), (1, acc), (2, acc)]
    ):
        out[k, j, lay.columns(seg, axis)] = vals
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
    trusted: np.ndarray,
    curvature: np.ndarray | None = None,
    z0: np.ndarray | None = None,
    thrust: tuple[float, float] | None = None,
) -> QPData:
    """The convex subproblem of the module docstring on ``(z, s)``; ``curvature`` (n, n), PSD,
    adds ``1/2 (z - z0)' curvature (z - z0)`` (the second-order term); ``thrust`` = (f_min,
    f_max), m/s^2, adds the thrust rows of the module docstring at every point."""
    K = M.shape[0]
    n = base.n
    cone = np.einsum("ki,kin->kn", grad, M)  # (K, n)
    rhs = np.einsum("ki,ki->k", grad, xi0) - h0
    I_K = sp.identity(K, format="csc")
    zeros_nK = sp.csc_matrix((base.m, K))
    Mt = M[trusted]
    Kt = trusted.size
    trust = sp.csc_matrix(Mt.reshape(Kt * 7, n))
    A = sp.vstack(
        [
            sp.hstack([base.A, zeros_nK]),
            sp.hstack([sp.csc_matrix((K, n)), I_K]),
            sp.hstack([sp.csc_matrix(cone), I_K]),
            sp.hstack([trust, sp.csc_matrix((Kt * 7, K))]),
        ],
        format="csc",
    )
    box_lo = (xi0[trusted] - half).ravel()
    box_hi = (xi0[trusted] + half).ravel()
    lo = np.concatenate([base.l, np.zeros(K), rhs, box_lo])
    hi = np.concatenate([base.u, np.full(K, np.inf), np.full(K, np.inf), box_hi])
    specs = (
        base.rows
        + tuple(RowSpec("scp_slack", "nonneg", index=k, sample=k) for k in range(K))
        + tuple(RowSpec("scp_cone", "linear", index=k, sample=k) for k in range(K))
        + tuple(r for k in trusted for r in trust_specs("scp_trust", int(k)))
    )
    if thrust is not None:
        f = xi0[:, 4:] + np.array([0.0, 0.0, G])  # specific force of the iterate, m/s^2
        norm = np.linalg.norm(f, axis=1)
        e = f / np.maximum(norm, 1e-9)[:, None]
        rows = np.einsum("ki,kin->kn", e, M[:, 4:, :])  # e_k . a_k(z)
        offset = e[:, 2] * G  # e_k . g e3
        # never tighter than the iterate itself, so that it stays feasible
        t_lo = np.minimum(thrust[0], norm) - offset
        t_hi = np.maximum(thrust[1], norm) - offset
        A = sp.vstack([A, sp.hstack([sp.csc_matrix(rows), sp.csc_matrix((K, K))])], format="csc")
        lo = np.concatenate([lo, t_lo])
        hi = np.concatenate([hi, t_hi])
        specs = specs + tuple(
            RowSpec("scp_thrust", "linear", index=k, order=2, sample=k) for k in range(K)
        )
    q_z = np.zeros(n)
    P_z = P_scaled
    if curvature is not None and z0 is not None:
        P_z = sp.csc_matrix(P_scaled + sp.csc_matrix(curvature))
        q_z = -(curvature @ z0)
    P = sp.block_diag([P_z, SLACK_REGULARISATION * I_K], format="csc")
    q = np.concatenate([q_z, np.full(K, weight_dt)])
    return QPData(P=P, q=q, A=A, l=lo, u=hi, rows=specs)


QPSolve = Callable[[QPData], Solution]
"""Solves a QP and returns its :class:`~avp_opt.solvers.Solution` whatever the status."""


def _chain(st: ScpSettings) -> QPSolve:
    """``st.solver`` then ``st.fallback``, the first answer with status solved; the
    subproblems of one :func:`solve_scp` call share an equality cache (the same equality rows;
    the cost too while no curvature term enters it)."""
    cache = EqualityCache()

    def run(qp: QPData) -> Solution:
        sol = solve_qp(qp, st.solver, None, cache)
        for backend in st.fallback:
            if sol.status is SolveStatus.SOLVED:
                break
            sol = solve_qp(qp, backend, None, cache)
        return sol

    return run


def _projection(base: QPData, P_scaled: sp.csc_matrix, M: np.ndarray, target: np.ndarray) -> QPData:
    """The QP ``min (1/K) sum_k |(xi_k(z) - target_k) / TRUST_BASE|^2 + 1e-6 snap(z)/S`` under the
    linear perching rows: the request's plan nearest (in trust-box units, at the penalty points)
    to the flat states ``target`` (K, 7) of a previous plan."""
    K, _, n = M.shape
    W = (1.0 / TRUST_BASE) ** 2
    Ms = M * np.sqrt(W)[None, :, None] / math.sqrt(K)
    flat = Ms.reshape(K * 7, n)
    goal = (target * np.sqrt(W)[None, :] / math.sqrt(K)).ravel()
    P = sp.csc_matrix(2.0 * flat.T @ flat) + 1e-6 * P_scaled
    q = -2.0 * flat.T @ goal
    return QPData(P=P, q=q, A=base.A, l=base.l, u=base.u, rows=base.rows)


def solve_scp(
    scenario: Scenario,
    durations: np.ndarray,
    settings: ScpSettings | None = None,
    *,
    solve: QPSolve | None = None,
    free: tuple[PerchingQP, Solution] | None = None,
    previous: Trajectory | None = None,
    t_start: float | None = None,
    force_previous: bool = False,
    yaw_bump: float = 0.0,
    accept: Callable[[Trajectory], bool] | None = None,
) -> ScpResult:
    """Run SCvx on the exact-penalty problem of the module docstring for one time allocation
    (one duration per segment, s).

    ``solve`` solves each QP (default: ``settings.solver`` then ``settings.fallback``); the
    planner passes its re-checked fallback chain. ``free`` is the FoV-free QP and its solved
    answer when the caller has them. The iteration starts from the FoV-free optimum, or, with
    ``previous`` (a plan on the absolute clock, e.g. the one being flown), from the request's
    plan nearest to ``previous`` at ``t_start + t_k`` (s; default ``previous.t0``) when that
    start has the lower ``J``: a replan then continues the previous plan's iteration instead
    of starting over (the replanning loop caps :attr:`ScpSettings.max_iter`);
    ``force_previous`` starts there whatever its ``J`` (a multi-start search). ``yaw_bump``
    (rad, without ``previous``) starts instead from the FoV-free plan with its yaw turned by
    ``yaw_bump sin(pi t / T)``, projected onto the rows: a start off the symmetry of an aligned
    approach, where the cone's gradient in yaw vanishes (module docstring, "Starts").
    ``accept`` (a test of a trajectory, e.g. the vehicle's dynamic limits sampled) turns every
    step whose trajectory fails it into a rejected step (``rho = -inf``: the radius shrinks),
    and a warm start that fails it into none (module docstring, "Limits").

    Raises
    ------
    avp_opt.errors.SolverError
        The FoV-free QP (the start point and the cost scale ``S``) is not solved.
    """
    st = settings or ScpSettings()
    run = solve or _chain(st)
    tic = time.perf_counter()
    if free is None:
        pqp = build_perching_qp(scenario, list(np.asarray(durations, float)))
        free_sol = run(pqp.data)
    else:
        pqp, free_sol = free
    base = pqp.data
    if free_sol.status is not SolveStatus.SOLVED:
        raise SolverError(f"the FoV-free QP is not solved ({free_sol.status.value})")
    n = base.n
    z_free = np.asarray(free_sol.x[:n], float)
    value = float(base.objective(z_free))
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
        h, g = margin_and_gradient(scenario, xi, st.view)
        return snap(zv) + penalty(h), xi, h, g

    def attempt(sub: QPData) -> Solution | None:
        try:
            sol = run(sub)
        except SolverError:  # a re-checked chain refusing every answer: a failed subproblem
            return None
        return sol if sol.status is SolveStatus.SOLVED else None

    z = z_free
    J, xi, h, g = exact(z)
    final_qp, final_sol = base, free_sol
    start = "fov-free"
    if previous is not None:
        t_prev = (previous.t0 if t_start is None else float(t_start)) + times
        t_prev = np.clip(t_prev, previous.t0, previous.t_final)
        pos = np.asarray(previous.evaluate(t_prev, 0), float)
        acc = np.asarray(previous.evaluate(t_prev, 2), float)
        target = np.column_stack([pos[:, :4], acc[:, :3]])
        proj_qp = _projection(base, P_scaled, M, target)
        proj = attempt(proj_qp)
        if proj is not None:
            z_p = np.asarray(proj.x[:n], float)
            J_p, xi_p, h_p, g_p = exact(z_p)
            if (J_p < J or force_previous) and (accept is None or accept(pqp.trajectory(z_p))):
                z, J, xi, h, g = z_p, J_p, xi_p, h_p, g_p
                final_qp, final_sol, start = proj_qp, proj, "previous"
    if yaw_bump and previous is None:
        target = xi.copy()
        target[:, 3] += yaw_bump * np.sin(np.pi * (times / total) ** BUMP_POWER)
        proj_qp = _projection(base, P_scaled, M, target)
        proj = attempt(proj_qp)
        z_b = None if proj is None else np.asarray(proj.x[:n], float)
        if z_b is not None and (accept is None or accept(pqp.trajectory(z_b))):
            z = z_b
            J, xi, h, g = exact(z)
            final_qp, final_sol, start = proj_qp, proj, f"yaw bump {yaw_bump:+g} rad"
    history = [J]
    rhos: list[float] = []
    solvers_used: list[str] = []
    radii: list[float] = []
    r = st.radius0
    status = "max_iter"
    pred = math.inf
    iterations = accepted = 0

    K = times.size
    trusted = trust_points(K, st.trust_stride)
    v = scenario.vehicle
    f_min, f_max = v.thrust_min / v.mass, v.thrust_max / v.mass
    pad_ = THRUST_ROW_MARGIN * (f_max - f_min)
    thrust = (f_min + pad_, f_max - pad_) if st.thrust_rows else None
    lam = np.where(h < 0.0, wdt, 0.0)  # the cone rows' multipliers, first guess

    def curvature_at(zv: np.ndarray, xiv: np.ndarray) -> np.ndarray | None:
        """``sum_k lam_k M_k' [-H_k]_+ M_k`` (n, n): the PSD part of the penalty's curvature."""
        if not st.second_order or not np.any(lam > 0.0):
            return None
        act = np.flatnonzero(lam > 0.0)
        Hk = margin_curvature(scenario, xiv, st.view)[act]  # all K: one mapped function
        w_, V = np.linalg.eigh(-Hk)
        B = (V * (np.maximum(w_, 0.0) * lam[act, None])[:, None, :]) @ np.transpose(V, (0, 2, 1))
        Ma = M[act]
        BM = B @ Ma  # (k, 7, n)
        return Ma.reshape(-1, n).T @ BM.reshape(-1, n)

    def step(
        radius: float, second: bool = True
    ) -> tuple[QPData, Solution, np.ndarray, np.ndarray, float] | None:
        C = curvature_at(z, xi) if second else None
        sub = _subproblem(
            base, P_scaled, M, xi, h, g, wdt, radius * TRUST_BASE, trusted, C, z, thrust
        )
        sol = attempt(sub)
        if sol is None:
            return None
        z_new = np.asarray(sol.x[:n], float)
        xi_new = np.einsum("kin,n->ki", M, z_new)
        h_lin = h + np.einsum("ki,ki->k", g, xi_new - xi)
        quad = 0.0 if C is None else 0.5 * float((z_new - z) @ C @ (z_new - z))
        return sub, sol, z_new, xi_new, J - (snap(z_new) + penalty(h_lin) + quad)

    second = st.second_order
    while iterations < st.max_iter:
        iterations += 1
        radii.append(r)
        out = step(r, second)
        if out is None:
            status = "solver_failed"
            break
        sub, sol, z_new, xi_new, pred = out
        solvers_used.append(sol.solver)
        m0 = base.m + K  # the cone rows follow the base rows and the slack rows
        y_cone = np.asarray(sol.y[m0 : m0 + K], float)
        if pred <= st.tol:
            if second and st.first_order_finish:
                # the curvature term can hide a first-order decrease: finish with the
                # first-order model (classic SCvx) until it too predicts less than tol
                second = False
                r = max(r, 1.0)
                continue
            status = "converged"
            break
        J_new, xi_n, h_n, g_n = exact(z_new)
        xi_old = xi
        rho = (J - J_new) / pred
        if accept is not None and rho >= st.rho0 and not accept(pqp.trajectory(z_new)):
            rho = -math.inf  # beyond a limit: rejected like a step that does not decrease J
        rhos.append(rho)
        if rho >= st.rho0:
            z, J, xi, h, g = z_new, J_new, xi_n, h_n, g_n
            final_qp, final_sol = sub, sol
            history.append(J)
            accepted += 1
            # multipliers of the accepted step's cone rows (a lower bound: y <= 0), plus the
            # full weight where the new iterate left the cone
            lam = np.clip(-y_cone, 0.0, wdt)
            lam = np.where(h < 0.0, np.maximum(lam, wdt), lam)
        if rho < st.rho1:
            # shrink from the step actually taken: a radius above it gives the same step again
            step_size = float(np.max(np.abs(xi_new[trusted] - xi_old[trusted]) / TRUST_BASE))
            r = min(r, step_size) / st.alpha
        elif rho >= st.rho2:
            r = min(st.beta * r, st.radius_max)
        if r < st.radius_min:
            status = "radius_min"
            break
    criticality = math.nan
    if status == "converged":
        criticality = max(pred, 0.0)
        # a small radius or the second-order model hid a first-order decrease: check it
        if (r < 1.0 or second) and st.criticality:
            out = step(1.0, second=False)
            if out is not None:
                criticality = max(out[4], 0.0)
            if not criticality <= st.tol:  # the small radius hid a decrease: not stationary
                status = "stalled"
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
        z_free=z_free,
        rho_history=np.array(rhos),
        radius_history=np.array(radii),
        solvers=tuple(solvers_used),
        final_qp=final_qp,
        final_solution=final_sol,
        criticality=float(criticality),
        warm_start=start,
    )
