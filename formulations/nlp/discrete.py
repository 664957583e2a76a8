"""The discretised NLP of the paper's ACADOS comparison (section "Experimental Results", table
"solving time"): flat-state setpoints instead of polynomial coefficients.

Nodes ``k = 0..K`` on two phases: the approach, ``K_a`` steps of ``h_a = (T - t_k) / K_a``, then
the pre-impact window, ``K_w`` steps of ``h_w = t_k / K_w`` (both about the requested step: the
paper's 1 ms, coarser for speed). The window phase has a fixed length, so the window constraint
covers exactly the last ``t_k`` seconds even when the final time is free.

State per node: position, velocity, acceleration and jerk of ``(x, y, z)`` and yaw with its first
three derivatives (16 numbers); input between nodes: the snap of ``(x, y, z, psi)``, held constant
over the step (4 numbers). The dynamics are the exact zero-order-hold discretisation of the
quadruple integrator, ``s_{k+1} = Phi(h) s_k + Gamma(h) u_k``, so that the setpoints are an exact
piecewise-quartic trajectory (:attr:`NLPProblem.to_trajectory` returns it, one segment per step,
and every check of the QP path applies to it).

Cost: ``sum_k h (|u_k,xyz|^2 + w_psi u_k,psi^2)``, the exact integral of the held snap
(eq. "cost integral" with ``j`` = 4).

Constraints, written with the CasADi models of :mod:`avp_opt.models` (not re-derived):

* start: node 0 is the start state (position to jerk, yaw to its third derivative) and the first
  input the start snap (the QP fixes position to snap at the start);
* touchdown: position ``s``, acceleration ``alpha n - g e3`` (eq. "acceleration constraint"), yaw,
  impact velocity ``v_in`` and ``v_slope``;
* attitude window (eq. "acceleration discrete ineq constraint", the QP's box of
  :func:`~avp_opt.formulations.qp.attitude_window`) at every node of the window phase (the
  acceleration between nodes is cubic and can leave the box slightly: ``avp-opt compare``
  reports it);
* exact FoV cone ``h(xi) >= 0`` (eq. "fov nonlinear", through the smooth margin of
  :mod:`avp_opt.models.fov`, conservative by 1 mm) at every ``fov_every``-th node of the QP's FoV
  span ``[T/(n_p+1), n_p T/(n_p+1)]`` (at touchdown the camera reaches the pad and the cone
  degenerates, so the ends are excluded as in the QP);
* thrust (eq. "global constraint") ``(tau_min/m)^2 <= |a_k + g e3|^2 <= (tau_max/m)^2`` at every
  node.

Order: the program is written in stages, ``x = (s_0, u_0, s_1, u_1, ..., s_K)`` and each stage's
rows after its dynamics (:class:`~.problem.StageLayout`), the optimal-control structure that
fatrop and HPIPM exploit (:mod:`.solve`); a free final time couples every stage and has none.

Free final time: ``T`` is a variable in ``[T_min, T_max]``, ``h_a = (T - t_k)/K_a``; the cost adds
``w_T T`` (``time_weight``). The FoV nodes keep their indices (chosen for the initial duration).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from ...errors import ScenarioError
from ...scenario import Scenario
from ...trajectory import Trajectory
from ..free_time import TIME_WEIGHT, free_time_bounds
from ..qp import attitude_window
from ..rows import RowSpec
from .problem import (
    ConstraintRows,
    NLPProblem,
    StageLayout,
    exact_cone_margin_sx,
    reference_cost,
    stage_indices,
    stage_vector,
    thrust_row,
)

__all__ = [
    "build_discrete_nlp",
    "fov_span_nodes",
    "node_times",
    "zoh_matrices",
    "STATES",
    "INPUTS",
]

STATES = 16
"""Per node: (x, y, z) position, velocity, acceleration, jerk; yaw and its 3 derivatives."""
INPUTS = 4
"""Per step: snap of x, y, z and yaw."""


def zoh_matrices(h):
    """``Phi(h)`` (4x4) and ``Gamma(h)`` (4,) of one axis' quadruple integrator with the snap
    held over a step ``h`` (s); ``h`` may be a number or a CasADi expression."""
    Phi = ca.vertcat(
        ca.horzcat(1, h, h**2 / 2, h**3 / 6),
        ca.horzcat(0, 1, h, h**2 / 2),
        ca.horzcat(0, 0, 1, h),
        ca.horzcat(0, 0, 0, 1),
    )
    Gamma = ca.vertcat(h**4 / 24, h**3 / 6, h**2 / 2, h)
    return Phi, Gamma


def _idx(axis: int, order: int) -> int:
    """Index in a node's state of ``axis`` (0..3) and derivative ``order`` (0..3)."""
    return axis * 4 + order


def node_times(total: float, t_k: float, K_a: int, K_w: int) -> np.ndarray:
    """Node times (s from the start) of the two-phase grid: ``K_a`` steps over the approach
    ``[0, total - t_k]``, then ``K_w`` over the pre-impact window."""
    approach = np.linspace(0.0, total - t_k, K_a + 1)
    window = total - t_k + t_k * np.arange(1, K_w + 1) / K_w
    return np.concatenate([approach, window])


def fov_span_nodes(node_t: np.ndarray, duration: float, n_p: int, every: int = 1) -> list[int]:
    """Every ``every``-th node of the QP's FoV span ``[T/(n_p+1), n_p T/(n_p+1)]`` (its ends
    the nodes nearest them; none when ``n_p`` is 0): at touchdown the camera reaches the pad
    and the cone degenerates, so the ends are excluded as in the QP."""
    if n_p <= 0:
        return []
    first = int(np.argmin(np.abs(node_t - duration / (n_p + 1))))
    last = int(np.argmin(np.abs(node_t - duration * n_p / (n_p + 1))))
    return list(range(first, last + 1, every))


def build_discrete_nlp(
    scenario: Scenario,
    duration: float,
    step: float = 0.02,
    *,
    fov: bool = True,
    fov_every: int = 1,
    fov_points: Sequence[float] | None = None,
    fov_targets: Sequence[float] | None = None,
    free_time: bool = False,
    time_weight: float = TIME_WEIGHT,
    duration_bounds: tuple[float, float] | None = None,
    cost_scale: float | None = None,
) -> NLPProblem:
    """The discretised NLP (module docstring) for a duration ``T`` (s) and a step ``h`` (s; the
    phases get ``K_a = round((T - t_k)/h)`` and ``K_w = round(t_k/h)`` steps).

    ``fov_every`` imposes the cone at every k-th node of the FoV span; ``fov=False`` drops it.
    ``fov_points`` (fractions of the duration) and ``fov_targets`` (m) instead impose
    ``h >= target_k`` at the node nearest each point (e.g. the QP's points and targets, so that
    both programs carry the same FoV rows; ``-inf`` leaves a point out).
    Free time: ``duration`` is the initial guess, ``duration_bounds`` default
    :func:`~avp_opt.formulations.free_time.free_time_bounds`, ``(max(4 t_k, T/3), 3 T)``;
    ``time_weight`` default :data:`~avp_opt.formulations.free_time.TIME_WEIGHT`.
    ``cost_scale``: divisor of the cost in ``f``, default :func:`.problem.reference_cost` on
    ``planner.segments`` equal segments.
    """
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(step) and step > 0):
        raise ScenarioError(f"duration and step must be positive, got {duration}, {step}")
    per0 = scenario.perch
    if duration <= per0.t_k:
        raise ScenarioError(
            f"duration {duration:.3f} s must exceed the pre-impact window t_k = {per0.t_k:g} s"
        )
    K_w = max(int(round(per0.t_k / step)), 1)
    K_a = max(int(round((duration - per0.t_k) / step)), 2)
    K = K_a + K_w
    if fov_every < 1:
        raise ScenarioError(f"fov_every must be a positive integer, got {fov_every}")
    pl = scenario.planner
    per = scenario.perch
    if free_time:
        lo_T, hi_T = duration_bounds or free_time_bounds(per.t_k, duration)
        lo_T = max(lo_T, 1.01 * per.t_k)
        if not 0.0 < lo_T <= duration <= hi_T or not math.isfinite(hi_T):
            raise ScenarioError(
                f"duration_bounds must satisfy 0 < T_min <= {duration:.3f} s <= T_max, "
                f"got ({lo_T}, {hi_T})"
            )
        T = ca.SX.sym("T")
    else:
        lo_T = duration
        T = ca.SX(duration)
    h_a = (T - per.t_k) / K_a
    h_w = per.t_k / K_w
    s_nodes = ca.SX.sym("s", STATES, K + 1)
    u_nodes = ca.SX.sym("u", INPUTS, K)

    # Rows in stage order (what fatrop's structure detection needs): stage k holds the
    # dynamics from node k to k + 1, then the rows of node k; the last node's rows close it.
    node_rows: list[list[tuple]] = [[] for _ in range(K + 1)]

    def at_node(k: int, expr: ca.SX, lo: float, hi: float, spec: RowSpec) -> None:
        node_rows[k].append((expr, lo, hi, spec))

    # Dynamics: exact zero-order hold per axis.
    matrices = []
    for hk in (h_a, ca.SX(h_w)):
        Phi, Gamma = zoh_matrices(hk)
        matrices.append((ca.diagcat(Phi, Phi, Phi, Phi), ca.diagcat(Gamma, Gamma, Gamma, Gamma)))
    dynamics = []
    for k in range(K):
        A, B = matrices[0 if k < K_a else 1]
        nxt = ca.mtimes(A, s_nodes[:, k]) + ca.mtimes(B, u_nodes[:, k])
        dynamics.append(
            (s_nodes[:, k + 1] - nxt, 0.0, 0.0, RowSpec("dynamics", f"{k}", True, sample=k))
        )

    # Variable bounds: start state and snap, touchdown position/acceleration/yaw, window box.
    big = np.inf
    lbs = np.full((STATES, K + 1), -big)
    ubs = np.full((STATES, K + 1), big)
    lbu = np.full((INPUTS, K), -big)
    ubu = np.full((INPUTS, K), big)
    st = scenario.start
    start = np.array([st.position, st.velocity, st.acceleration, st.jerk], float)  # (4, 3)
    yaw0 = np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0])
    for order in range(4):
        for axis in range(3):
            lbs[_idx(axis, order), 0] = ubs[_idx(axis, order), 0] = start[order, axis]
        lbs[_idx(3, order), 0] = ubs[_idx(3, order), 0] = yaw0[order]
    lbu[:3, 0] = ubu[:3, 0] = np.asarray(st.snap, float)
    lbu[3, 0] = ubu[3, 0] = 0.0
    s_f = scenario.touchdown_position
    a_f = scenario.touchdown_acceleration
    lo_w, hi_w = attitude_window(scenario)
    for k in range(K_a, K + 1):
        for axis in range(3):
            i = _idx(axis, 2)
            lbs[i, k] = max(lbs[i, k], lo_w[axis])
            ubs[i, k] = min(ubs[i, k], hi_w[axis])
    for axis in range(3):
        lbs[_idx(axis, 0), K] = ubs[_idx(axis, 0), K] = s_f[axis]
        lbs[_idx(axis, 2), K] = ubs[_idx(axis, 2), K] = a_f[axis]
    lbs[_idx(3, 0), K] = ubs[_idx(3, 0), K] = scenario.touchdown_yaw

    # Touchdown velocity (the impact-velocity rows of the QP).
    pad = scenario.pad
    vel_f = s_nodes[[_idx(a, 1) for a in range(3)], K]
    if per.v_in is not None:
        spec = RowSpec("impact_velocity", "v_in", True, order=1, sample=K)
        at_node(K, -ca.dot(ca.DM(pad.normal), vel_f), per.v_in, per.v_in, spec)
    if per.v_slope is not None:
        spec = RowSpec("impact_velocity", "v_slope", True, order=1, sample=K)
        at_node(K, ca.dot(ca.DM(pad.upslope), vel_f), per.v_slope, per.v_slope, spec)

    # Exact FoV cone (eq. "fov nonlinear") over the QP's span.
    n_p = pl.fov_points
    node_t = node_times(duration, per.t_k, K_a, K_w)

    def nearest(t: float) -> int:
        return int(np.argmin(np.abs(node_t - t)))

    fov_nodes = fov_span_nodes(node_t, duration, n_p, fov_every) if fov else []
    node_targets = [0.0] * len(fov_nodes)
    if fov and fov_points is not None:
        frac = np.asarray(fov_points, float)
        tg = np.zeros(frac.size) if fov_targets is None else np.asarray(fov_targets, float)
        if tg.shape != frac.shape:
            raise ScenarioError(f"fov_targets needs {frac.size} entries, got {tg.size}")
        keep = np.isfinite(tg)
        fov_nodes = [nearest(f * duration) for f in frac[keep]]
        node_targets = tg[keep].tolist()

    def pos_yaw_acc(k: int):
        col = s_nodes[:, k]
        pos = ca.vertcat(*[col[_idx(a, 0)] for a in range(3)])
        acc = ca.vertcat(*[col[_idx(a, 2)] for a in range(3)])
        return pos, col[_idx(3, 0)], acc

    for j, (k, target) in enumerate(zip(fov_nodes, node_targets, strict=True)):
        pos, yaw, acc = pos_yaw_acc(k)
        spec = RowSpec("fov", f"node{k}", index=j, sample=k)
        at_node(k, exact_cone_margin_sx(scenario, pos, yaw, acc), target, np.inf, spec)

    # Thrust (eq. "global constraint") at every node.
    for k in range(K + 1):
        _, _, acc = pos_yaw_acc(k)
        at_node(k, *thrust_row(scenario, acc), RowSpec("thrust", f"{k}", order=2, sample=k))

    rows = ConstraintRows()
    for k in range(K + 1):
        for row in ([dynamics[k]] if k < K else []) + node_rows[k]:
            rows.add(*row)

    weights = ca.DM([1.0, 1.0, 1.0, pl.yaw_weight])
    energy = ca.sum1(u_nodes**2 * weights)  # (1, K): weighted squared snap per step
    snap = h_a * ca.sum2(energy[:, :K_a]) + h_w * ca.sum2(energy[:, K_a:])
    if cost_scale is None:
        cost_scale = reference_cost(scenario, np.full(pl.segments, duration / pl.segments))
    f = (snap + (time_weight * T if free_time else 0.0)) / cost_scale

    # x in stage order: s_0, u_0, s_1, u_1, ..., s_K (then T at free time)
    state_at, input_at = stage_indices(STATES, INPUTS, K)  # (16, K + 1), (4, K)
    x = stage_vector(s_nodes, u_nodes)
    n_x = STATES * (K + 1) + INPUTS * K
    lbx, ubx = np.empty(n_x), np.empty(n_x)
    for vec, ls, lu in ((lbx, lbs, lbu), (ubx, ubs, ubu)):
        vec[state_at] = ls
        vec[input_at] = lu
    if free_time:
        x = ca.vertcat(x, T)
        lbx = np.append(lbx, lo_T)
        ubx = np.append(ubx, hi_T)

    def split(xv: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        xv = np.asarray(xv, float).ravel()
        return xv[state_at], xv[input_at], float(xv[-1]) if free_time else float(duration)

    def to_trajectory(xv: np.ndarray) -> Trajectory:
        states, inputs, total = split(xv)
        hh = np.diff(node_times(total, per.t_k, K_a, K_w))
        coeffs = np.zeros((K, 4, 5))
        fact = np.array([1.0, 1.0, 2.0, 6.0])
        for axis in range(4):
            base = states[axis * 4 : axis * 4 + 4, :K].T  # (K, 4) derivative values
            coeffs[:, axis, :4] = base / fact
            coeffs[:, axis, 4] = inputs[axis] / 24.0
        # the backend's name, status and time are the NLPResult's; the file's metrics, vehicle
        # and target blocks are computed from the scenario when it is written
        solver = {"name": "casadi", "problem": "discrete"}
        return Trajectory(durations=hh, coeffs=coeffs, meta={"solver": solver}, scenario=scenario)

    def x_from_trajectory(traj: Trajectory) -> np.ndarray:
        """Setpoints sampled from a trajectory; the input of each step is the snap at its
        midpoint (so the result satisfies the dynamics only up to O(h^4) defects)."""
        total = traj.duration
        if not free_time and abs(total - duration) > 1e-9 * max(1.0, duration):
            raise ScenarioError(
                f"a fixed-time NLP of {duration:.3f} s needs a trajectory of that duration, "
                f"got {total:.3f} s"
            )
        t = traj.t0 + node_times(total, per.t_k, K_a, K_w)
        states = np.zeros((STATES, K + 1))
        for order in range(4):
            val = traj.evaluate(t, order)  # (K+1, 4)
            for axis in range(4):
                states[_idx(axis, order)] = val[:, axis]
        mid = 0.5 * (t[1:] + t[:-1])
        inputs = traj.evaluate(mid, 4).T  # (4, K)
        xv = np.empty(n_x)
        xv[state_at] = states
        xv[input_at] = inputs
        return np.append(xv, total) if free_time else xv

    snap_fn = ca.Function("snap", [x], [snap])
    total_fn = ca.Function("T", [x], [T])
    guess = np.zeros(x.numel())
    if free_time:
        guess[-1] = duration
    return NLPProblem(
        kind="discrete",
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
        fov_times=node_t[fov_nodes] / duration,
        to_trajectory=to_trajectory,
        duration_of=lambda xv: float(total_fn(xv)),
        snap_cost_of=lambda xv: float(snap_fn(xv)),
        x_from_trajectory=x_from_trajectory,
        cost_scale=float(cost_scale),
        stage_layout=(
            None if free_time else StageLayout(STATES, INPUTS, tuple(len(r) for r in node_rows))
        ),
        info={
            "nodes": float(K + 1),
            "step_s": float((duration - per.t_k) / K_a),
            "window_step_s": float(h_w),
            "time_weight": float(time_weight),
            "variables": float(x.numel()),
        },
    )
