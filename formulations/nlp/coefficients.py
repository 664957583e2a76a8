"""The polynomial-coefficient NLP: the QP's decision variables with the exact FoV cone.

Same spline, same cost (eq. "cost integral"), same start, continuity, touchdown, impact-velocity
and attitude-window rows as :func:`avp_opt.formulations.qp.build_perching_qp`, built from that
function's own rows; only the FoV rows differ: at the QP's ``n_p`` points the smooth margin
``h(xi) >= target_k`` of :mod:`avp_opt.models.fov` (eq. "fov nonlinear", conservative by at most
``FOV_EPS`` = 1 mm) replaces its linearisation eq. "FoV linear", and there is no trust region (it
exists only to keep the linearisation valid). Comparing this program with the QP therefore
isolates the effect of linearising. The thrust bounds of eq. "global constraint" are added as
``(tau_min/m)^2 <= |a + g e3|^2 <= (tau_max/m)^2`` on a grid of samples per segment (the QP
leaves them to the Sturm check; the Sturm check of the answer is still what decides).

Variables: the equalities are eliminated as for the QP backends
(:func:`~avp_opt.formulations.reduce.eliminate_equalities`), ``z = z0 + T w``, so the NLP is in
the well-conditioned ``w``.

**Elastic.** With ``elastic`` (:class:`ElasticFov`) the FoV rows give way to the exact cone made
elastic at dense points, as in the SCP of :mod:`..scp`: a slack ``s_k >= 0`` per point with
``h_view(xi_k) - c + s_k >= 0`` and ``w dt sum_k s_k`` added to the scaled cost, an exact L1
penalty of the view deficit. The same problem as the SCP's, solved by a general NLP solver
instead of a sequence of QPs (with the thrust as sampled rows, not the SCP's linearised ones).
At free final time the points keep their normalised times and each weighs ``w lam dt``: the
penalty stays the integral of the deficit over the (scaled) flight.

**Free final time.** All segment durations scale by one factor ``lam`` (the QP's equal
allocation is kept). In normalised time an order-``r`` row scales by ``lam^-r``, so the equality
system is ``E z = b(lam)`` with ``E`` fixed and ``b_i(lam) = lam^{r_i} b_i``: the null space
stays, ``z = sum_r lam^r z0_r + T w``. The cost becomes ``lam^(1-2j) c'Qc + w_T lam T0``
(``w_T`` = ``time_weight``, in cost units per second): a time-optimal perch regularised by the
snap energy (pure time optimality leaves the snap unbounded). The FoV points and the thrust
samples sit at fixed fractions of the duration; the attitude-window samples at fixed times
before touchdown move in normalised time, so their rows are nonlinear in ``lam``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...errors import ScenarioError
from ...scenario import Scenario
from ...spline import from_monomial, from_seconds, locate, locate_many, to_monomial, to_seconds
from ...spline_layout import CoefficientLayout
from ...trajectory import Trajectory
from ..fov import fov_times, view_cone
from ..free_time import TIME_WEIGHT, free_time_bounds
from ..program import LINEARISED_GROUPS, Point, SplineExpr, exact_fov_rows, program_rows
from ..qp import build_perching_qp, scenario_inputs, window_times
from ..reduce import eliminate_equalities
from ..rows import RowSpec
from ..scp import DEFAULT_SPACING, DEFAULT_WEIGHT, penalty_points
from .problem import ConstraintRows, NLPProblem, exact_cone_margin_sx, reference_cost, thrust_row

__all__ = ["ElasticFov", "build_coefficient_nlp", "THRUST_SAMPLES"]

THRUST_SAMPLES = 40
"""Thrust-bound samples per segment (equally spaced in normalised time, ends included)."""


@dataclass(frozen=True)
class ElasticFov:
    """The elastic exact cone of :func:`build_coefficient_nlp` (module docstring, "Elastic"):
    weight ``w``, (m s)^-1 on the scaled cost, point spacing, s, and the view
    (:func:`~avp_opt.formulations.fov.view_cone`); the defaults are the SCP's."""

    weight: float = DEFAULT_WEIGHT
    spacing: float = DEFAULT_SPACING
    view: str = "image"


def _rhs_order(spec: RowSpec) -> int:
    """Time-derivative order of an equality row's right-hand side (how it scales with ``lam``):
    the row's own :attr:`~avp_opt.formulations.rows.RowSpec.order`."""
    if spec.order is None:
        raise ValueError(f"no derivative order known for equality row {spec.label!r}")
    return spec.order


def build_coefficient_nlp(
    scenario: Scenario,
    durations: Sequence[float],
    fov_targets: Sequence[float] | None = None,
    *,
    fov: bool = True,
    free_time: bool = False,
    time_weight: float = TIME_WEIGHT,
    duration_bounds: tuple[float, float] | None = None,
    thrust_samples: int = THRUST_SAMPLES,
    cost_scale: float | None = None,
    elastic: ElasticFov | None = None,
) -> NLPProblem:
    """The coefficient NLP for a time allocation (``durations``, s; module docstring).

    Parameters
    ----------
    fov_targets : right-hand side ``target_k`` (m) per FoV point (``planner.fov_points`` of them,
        at ``t_k = k T / (n_p + 1)`` as in the QP); ``-inf`` leaves a point out. Default 0
        everywhere: the exact cone at every point. Pass a
        :class:`~avp_opt.formulations.fov.FovLinearization`'s ``targets`` to impose the QP's rows
        exactly instead of linearised.
    fov : impose the FoV rows at all (``planner.fov`` is not consulted, so that both can be
        compared on one scenario).
    free_time : the common scale of the durations is a variable (module docstring).
    time_weight : ``w_T``, cost per second of duration (free time only; default
        :data:`~avp_opt.formulations.free_time.TIME_WEIGHT`).
    duration_bounds : ``(T_min, T_max)`` of the total duration, s (free time only); default
        :func:`~avp_opt.formulations.free_time.free_time_bounds`, ``(max(4 t_k, T/3), 3 T)``.
    thrust_samples : samples of the thrust bounds per segment.
    cost_scale : divisor of the cost in ``f``; default :func:`.problem.reference_cost`.
    elastic : the elastic exact cone instead of the FoV rows (module docstring, "Elastic").
    """
    pl = scenario.planner
    D = np.asarray(durations, float)
    base = build_perching_qp(scenario, D.tolist())
    data = base.data
    red = eliminate_equalities(data)
    N, S = pl.degree, pl.segments
    lay = CoefficientLayout(S, N)
    total0 = float(D.sum())
    eq = red.eq_rows
    orders = np.array([_rhs_order(data.rows[i]) for i in eq], dtype=int)

    if free_time:
        lo_T, hi_T = duration_bounds or free_time_bounds(scenario.perch.t_k, total0)
        if not 0.0 < lo_T <= total0 <= hi_T or not math.isfinite(hi_T):
            raise ScenarioError(
                f"duration_bounds must satisfy 0 < T_min <= {total0:.3f} s <= T_max, "
                f"got ({lo_T}, {hi_T})"
            )
        lam = ca.SX.sym("lam")
    else:
        lam = ca.SX(1.0)
    w = ca.SX.sym("w", red.T.shape[1])
    z = ca.mtimes(ca.DM(red.T), w)
    b = data.l[eq]
    E = data.A[eq].toarray()
    z0_parts: dict[int, np.ndarray] = {}
    for r in sorted(set(orders.tolist())):
        b_r = np.where(orders == r, b, 0.0)
        z0_parts[r] = np.linalg.lstsq(E, b_r, rcond=None)[0]
        z = z + (lam**r) * ca.DM(z0_parts[r])

    # Cost (eq. "cost integral"): 1/2 z'Pz at the base allocation, scaled by lam^(1-2j).
    P = ca.DM(data.P.toarray())
    snap = 0.5 * ca.dot(z, ca.mtimes(P, z)) * lam ** (1 - 2 * pl.cost_derivative)
    scale = reference_cost(scenario, D) if cost_scale is None else float(cost_scale)
    f = (snap + (time_weight * lam * total0 if free_time else 0.0)) / scale

    rows = ConstraintRows()
    add = rows.add
    # The program's inequality groups (the attitude window, eq. "acceleration discrete ineq
    # constraint", and any other) at z(w, lam), on durations lam D; the linearised cone and its
    # trust region give way to the exact cone below. The window samples sit at fixed times
    # before touchdown: at free time they move in normalised time (rows nonlinear in lam).
    spl = SplineExpr(lay, z, [lam * float(T) for T in D])
    t_win = window_times(scenario, total0)
    if free_time:
        window = [Point(seg=S - 1, tau=1.0 - (total0 - float(t)) / (lam * D[-1])) for t in t_win]
    else:
        seg_w, tau_w = locate_many(D, t_win)
        window = [Point(seg=int(s_), tau=float(t_)) for s_, t_ in zip(seg_w, tau_w, strict=True)]
    for r in program_rows(spl, scenario_inputs(scenario, window), skip=LINEARISED_GROUPS):
        if not r.spec.equality:
            add(r.expr, float(r.lo), float(r.hi), r.spec)

    margin = functools.partial(exact_cone_margin_sx, scenario)

    # Exact FoV cone (eq. "fov nonlinear") at the QP's points.
    frac = fov_times(1.0, pl.fov_points)
    targets = np.zeros(frac.size) if fov_targets is None else np.asarray(fov_targets, float)
    if targets.shape != frac.shape:
        raise ScenarioError(f"fov_targets needs {frac.size} entries, got {targets.size}")
    if fov and elastic is None:
        points = []
        for k, phi in enumerate(frac):
            if np.isfinite(targets[k]):
                seg, tau = locate(D, phi * total0)
                points.append((k, Point(seg=seg, tau=tau), float(targets[k])))
        for r in exact_fov_rows(spl, points, margin):
            add(r.expr, r.lo, r.hi, r.spec)

    # Elastic exact cone (the planning counterpart of the elastic analysis): one slack per dense
    # point, h_view(xi_k) - c + s_k >= 0, s_k >= 0, cost w dt sum s_k (as the SCP's penalty).
    slack = ca.SX.sym("s", 0)
    slack_of = None
    if elastic is not None:
        times, dt = penalty_points(total0, elastic.spacing)
        ratio, c = view_cone(scenario, elastic.view)
        slack = ca.SX.sym("s", times.size)
        need = []
        points = [(k, Point(*locate(D, float(t))), 0.0) for k, t in enumerate(times)]
        view_margin = functools.partial(exact_cone_margin_sx, scenario, ratio=ratio)
        cone = exact_fov_rows(spl, points, view_margin, "fov_elastic")
        for k, r in enumerate(cone):
            need.append(c - r.expr)
            add(r.expr - c + slack[k], 0.0, np.inf, r.spec)
        # the points sit at fixed normalised times: at free time each stands for lam dt
        f = f + elastic.weight * dt * lam * ca.sum1(slack)
        ins = [w, lam] if free_time else [w]
        slack_of = ca.Function("slack", ins, [ca.fmax(0.0, ca.vertcat(*need))])

    # Thrust (eq. "global constraint") on samples.
    for seg in range(S):
        for tau in np.linspace(0.0, 1.0, thrust_samples)[(1 if seg else 0) :]:
            pt = Point(seg=seg, tau=float(tau))
            acc = ca.vertcat(*[spl.derivative(pt, axis, 2) for axis in range(3)])
            add(*thrust_row(scenario, acc), RowSpec("thrust", f"{seg}.{tau:.4f}", order=2))

    x = ca.vertcat(w, slack, lam) if free_time else ca.vertcat(w, slack)
    big = np.full(red.T.shape[1], np.inf)
    lbx, ubx = -big, big.copy()
    guess = np.zeros(red.T.shape[1])
    if slack_of is not None:
        lbx = np.append(lbx, np.zeros(slack.numel()))
        ubx = np.append(ubx, np.full(slack.numel(), np.inf))
        at = (guess, 1.0) if free_time else (guess,)
        guess = np.append(guess, np.asarray(slack_of(*at), float).ravel())
    if free_time:
        lbx = np.append(lbx, lo_T / total0)
        ubx = np.append(ubx, hi_T / total0)
        guess = np.append(guess, 1.0)
    z_fn = ca.Function("z", [x], [z])

    def coeffs_of(xv: np.ndarray) -> np.ndarray:
        return np.asarray(z_fn(xv), float).ravel()

    def scale_of(xv: np.ndarray) -> float:
        return float(np.asarray(xv, float).ravel()[-1]) if free_time else 1.0

    def to_trajectory(xv: np.ndarray) -> Trajectory:
        c = to_monomial(lay.blocks(coeffs_of(xv)))
        d = D * scale_of(xv)
        secs = np.stack([to_seconds(c[i], d[i]) for i in range(S)])
        # the backend's name, status and time are the NLPResult's; the file's metrics, vehicle
        # and target blocks are computed from the scenario when it is written
        solver = {"name": "casadi", "problem": "coefficients"}
        return Trajectory(durations=d, coeffs=secs, meta={"solver": solver}, scenario=scenario)

    snap_fn = ca.Function("snap", [x], [snap])
    pinv_T = np.linalg.pinv(red.T)

    def x_from_trajectory(traj: Trajectory) -> np.ndarray:
        """``w = T^+ (z - z0)`` (and ``lam``) of a trajectory with proportional durations; exact
        when it satisfies the equalities (e.g. the QP's solution on the same allocation)."""
        d = np.asarray(traj.durations, float)
        scale = float(d.sum() / total0)
        if d.shape != D.shape or not np.allclose(d, D * scale, rtol=1e-9):
            raise ScenarioError(
                f"the trajectory's durations {d.tolist()} are not a multiple of this NLP's "
                f"allocation {D.tolist()}"
            )
        if not free_time and abs(scale - 1.0) > 1e-9:
            raise ScenarioError("a fixed-time NLP needs a trajectory of the same duration")
        c = from_monomial(np.stack([from_seconds(traj.coeffs[i], d[i]) for i in range(S)]))
        c = c.ravel()
        # Undo the scaling: the coefficients at lam are those of the base allocation.
        zb = c - sum(scale**r * z0_r for r, z0_r in z0_parts.items())
        wv = pinv_T @ zb
        if slack_of is not None:  # the slacks that make the trajectory feasible
            at = (wv, scale) if free_time else (wv,)
            wv = np.append(wv, np.asarray(slack_of(*at), float).ravel())
        return np.append(wv, scale) if free_time else wv

    return NLPProblem(
        kind="coefficients",
        scenario=scenario,
        x=x,
        f=f,
        g=ca.vertcat(*rows.g),
        lbx=lbx,
        ubx=ubx,
        lbg=np.array(rows.lo),
        ubg=np.array(rows.hi),
        rows=tuple(rows.specs),
        guess=guess,
        free_time=free_time,
        fov_times=(
            penalty_points(total0, elastic.spacing)[0] / total0
            if elastic is not None
            else frac[np.isfinite(targets)]
            if fov
            else np.zeros(0)
        ),
        to_trajectory=to_trajectory,
        duration_of=lambda xv: total0 * scale_of(xv),
        snap_cost_of=lambda xv: float(snap_fn(xv)),
        x_from_trajectory=x_from_trajectory,
        cost_scale=scale,
        info={"time_weight": float(time_weight), "variables": float(len(guess))},
    )
