"""The full rigid-body NLP: the reference that tests the flatness QP's assumptions on the real
inputs (issue 20, point 4; in the spirit of Paneque et al., RA-L 2022, a one-shot rigid-body NLP
of about 31 stages).

Model (paper eq. "model", conventions.md): position ``p`` (m), velocity ``v`` (m/s), attitude as
a quaternion ``q = (w, x, y, z)`` (Hamilton, body to world), body rate ``omega`` (rad/s, body
frame); inputs collective thrust ``f`` (N) and body moments ``M`` (N m)::

    p' = v,   v' = (f/m) R(q) e3 - g e3,   q' = q (x) (0, omega) / 2,
    J omega' = M - omega x J omega,   J = diag(vehicle.inertia).

``R(q)`` is the rotation of ``q/|q|`` (every entry divided by ``|q|^2``), so the model is exact
for any norm: the quaternion carries no norm row (the flow keeps ``|q|`` and RK4 drifts it by
less than 1e-6 here, which changes nothing since only ``q/|q|`` is read). A fourteenth state
``fbar`` holds the previous step's thrust (``fbar_{k+1} = f_k``, ``fbar_0`` the start thrust)
so that the thrust-rate term of the cost and the touchdown thrust are stage-local.

Discretisation: multiple shooting, inputs held over each step, ``substeps`` RK4 steps per step,
on the two-phase grid of :mod:`.discrete` (``K_a`` steps over ``[0, T - t_k]``, ``K_w`` over the
pre-impact window). Stage order ``x = (s_0, u_0, s_1, ..., s_K)``, each stage's dynamics rows
first (:class:`~.problem.StageLayout`), so fatrop can take it.

Constraints:

* start: ``p, v`` of ``scenario.start``; ``R`` from its acceleration and yaw (eq. "R_des"),
  ``omega`` from its jerk and yaw rate (eq. "w12b12 def",
  :func:`~avp_opt.models.flatness.body_rate_function`), ``fbar_0 = m |a_0 + g e3|`` (eq.
  "thrust");
* touchdown (eq. "acceleration constraint" on the state): ``p_K = s``, ``b3 = n`` as the two
  rows ``b3.l = 0``, ``b3.u = 0``, the touchdown yaw (``b2`` parallel to ``l``) as ``b1.l = 0``,
  so ``R_K = [u, l, n]``, the QP's touchdown attitude; the touchdown thrust ``fbar_K = m alpha``;
  impact velocity ``v_in``, ``v_slope`` as in the QP;
* attitude window (eq. "acceleration discrete ineq constraint", the QP's box of
  :func:`~avp_opt.formulations.qp.attitude_window`) on ``a_k = (f_k/m) b3_k - g e3`` at every
  window node;
* thrust (eq. "global constraint") as bounds ``tau_min <= f_k <= tau_max`` on the input;
  ``|M_k| <= moment_max`` (a row), ``|M_k . e3| <= yaw_moment_max`` (a bound),
  ``|omega_k| <= body_rate_max`` (a row) when the vehicle sets them;
* exact FoV cone (eq. "fov nonlinear", the smooth margin of :mod:`avp_opt.models.fov` written
  on ``R`` directly, :func:`cone_margin_sx`) at every node of ``[T/(n_p+1), n_p T/(n_p+1)]``.

Cost: the *effort* of the real inputs,
``E = sum_k h_k |M_k|^2 + lambda^2 sum_k (f_k - fbar_k)^2 / h_k``
(N^2 m^2 s), the exact integral of the held moments squared plus the finite-difference integral
of the thrust rate squared. ``lambda = r_J tau_J`` (m s) with ``r_J = sqrt(J_xy / m)`` the radius
of gyration and ``tau_J = sqrt(r_J / g)``: the natural moment ``m g r_J`` weighs against the
natural thrust rate ``m g / tau_J``. The snap integral of the QP is not available: with a held
thrust the flown acceleration jumps at the nodes and the flown path's snap is impulsive, so
:attr:`NLPProblem.snap_cost_of` is NaN and :func:`plan_effort` measures the same ``E`` on a
flat trajectory for the comparison.

:attr:`NLPProblem.to_trajectory`: per step, the quintic Hermite interpolant of the flown ``p``,
``v``, ``a`` and of the yaw ``psi = atan2(b1_y, b1_x)`` with its two rates, each end's
acceleration from that step's own held input (the flown acceleration and yaw acceleration jump
at the nodes, and so does the interpolant's): it agrees with the flown path at the nodes, and
between them to the interpolation error (the exact flown states are :func:`flown_states`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from ...errors import ScenarioError
from ...metrics import flatness_along
from ...models import (
    body_rate_function,
    evaluate_many,
    rotation_function,
)
from ...models.fov import fov_margin_of_rotation
from ...scenario import G, Scenario, Vehicle
from ...trajectory import Trajectory
from ..qp import attitude_window
from ..rows import RowSpec
from .discrete import fov_span_nodes, node_times
from .problem import ConstraintRows, NLPProblem, StageLayout, stage_indices, stage_vector

__all__ = [
    "STATES",
    "INPUTS",
    "RigidBodyGrid",
    "build_rigid_body_nlp",
    "quaternion_rotation_sx",
    "quaternion_from_rotation",
    "cone_margin_sx",
    "rk4_function",
    "rigid_body_grid",
    "thrust_rate_weight",
]

STATES = 14
"""Per node: p (3), v (3), q (4), omega (3), fbar (the previous step's thrust, N)."""
INPUTS = 4
"""Per step: thrust f (N), moments M (3, N m), held over the step."""
_P, _V, _Q, _W, _FB = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), 13


def quaternion_rotation_sx(q: ca.SX) -> ca.SX:
    """Rotation matrix (body to world) of ``q/|q|``, ``q = (w, x, y, z)`` (Hamilton)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n2 = w * w + x * x + y * y + z * z
    R = ca.vertcat(
        ca.horzcat(w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z),
    )
    return R / n2


def quaternion_from_rotation(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` (Hamilton, scalar first) of rotation matrices ``R``
    (..., 3, 3), through :class:`scipy.spatial.transform.Rotation` (which is scalar last)."""
    R = np.asarray(R, float)
    xyzw = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    return np.roll(xyzw, 1, axis=1).reshape(R.shape[:-2] + (4,))


def _rhs_sx(s: ca.SX, u: ca.SX, mass: float | ca.SX, inertia: ca.DM | ca.SX) -> ca.SX:
    """Time derivative of the 13 rigid-body states (eq. "model"); ``s`` may carry ``fbar``."""
    q, w = s[_Q], s[_W]
    R = quaternion_rotation_sx(q)
    dv = u[0] / mass * R[:, 2] - ca.DM([0.0, 0.0, G])
    qw, qv = q[0], q[1:4]
    dq = 0.5 * ca.vertcat(-ca.dot(qv, w), qw * w + ca.cross(qv, w))
    dw = (u[1:4] - ca.cross(w, inertia * w)) / inertia
    return ca.vertcat(s[_V], dv, dq, dw)


@functools.lru_cache(maxsize=16)
def rk4_function(mass: float, inertia: tuple[float, float, float], substeps: int) -> ca.Function:
    """``F(s, u, h)``: ``substeps`` RK4 steps of the rigid body over ``h`` (s) with the input
    ``u = (f, M)`` held; ``s`` the 14 states (``fbar`` is carried through unchanged)."""
    s, u, h = ca.SX.sym("s", STATES), ca.SX.sym("u", INPUTS), ca.SX.sym("h")
    J = ca.DM(list(inertia))
    x = s[:13]
    dt = h / substeps
    for _ in range(substeps):
        k1 = _rhs_sx(x, u, mass, J)
        k2 = _rhs_sx(x + dt / 2 * k1, u, mass, J)
        k3 = _rhs_sx(x + dt / 2 * k2, u, mass, J)
        k4 = _rhs_sx(x + dt * k3, u, mass, J)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(
        "rigid_body_rk4", [s, u, h], [ca.vertcat(x, s[_FB])], ["s", "u", "h"], ["next"]
    )


def _rk4(vehicle: Vehicle, substeps: int) -> ca.Function:
    jx, jy, jz = (float(j) for j in vehicle.inertia)
    return rk4_function(float(vehicle.mass), (jx, jy, jz), int(substeps))


def cone_margin_sx(scenario: Scenario, p: ca.SX, R: ca.SX) -> ca.SX:
    """The smooth FoV margin ``h`` (m) of :mod:`avp_opt.models.fov` (eq. "fov nonlinear") at a
    position and an attitude: the flat-state margin's formula with the camera axis
    ``e_c = R c_B`` of the rigid body's own attitude instead of the flatness rotation
    (:func:`~avp_opt.models.fov.fov_margin_of_rotation`)."""
    cam = scenario.camera
    return fov_margin_of_rotation(
        p,
        R,
        ca.DM(np.asarray(scenario.target.position, float)),
        ca.DM(np.asarray(cam.offset, float)),
        math.radians(cam.tilt_deg),
        math.tan(math.radians(cam.fov_deg) / 2.0),
    )


def thrust_rate_weight(vehicle: Vehicle) -> float:
    """``lambda = r_J tau_J`` (m s) of the cost (module docstring)."""
    r_j = math.sqrt(0.5 * (vehicle.inertia[0] + vehicle.inertia[1]) / vehicle.mass)
    return r_j * math.sqrt(r_j / G)


@dataclass(frozen=True)
class RigidBodyGrid:
    """The two-phase grid of a rigid-body NLP: ``K_a`` approach and ``K_w`` window steps over
    ``duration`` (s), ``substeps`` RK4 steps each, and the cost's thrust-rate weight (m s)."""

    duration: float
    approach_steps: int
    window_steps: int
    t_k: float
    substeps: int
    weight: float

    @property
    def steps(self) -> int:
        """``K``."""
        return self.approach_steps + self.window_steps

    @property
    def times(self) -> np.ndarray:
        """Node times, s from the start (``K + 1``): the two-phase grid of :mod:`.discrete`."""
        return node_times(self.duration, self.t_k, self.approach_steps, self.window_steps)

    def split(self, xv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (14, K + 1) and inputs (4, K) of a decision vector in stage order."""
        xv = np.asarray(xv, float).ravel()
        state_at, input_at = stage_indices(STATES, INPUTS, self.steps)
        return xv[state_at], xv[input_at]

    def join(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`split`."""
        state_at, input_at = stage_indices(STATES, INPUTS, self.steps)
        xv = np.empty(state_at.size + input_at.size)
        xv[state_at], xv[input_at] = states, inputs
        return xv


def rigid_body_grid(problem: NLPProblem) -> RigidBodyGrid:
    """The grid of a problem built by :func:`build_rigid_body_nlp` (from its ``info``)."""
    if problem.kind != "rigid_body":
        raise ScenarioError(f"expected a rigid_body NLP, got a {problem.kind} one")
    i = problem.info
    return RigidBodyGrid(
        i["duration_s"],
        int(i["approach_steps"]),
        int(i["window_steps"]),
        problem.scenario.perch.t_k,
        int(i["substeps"]),
        i["thrust_rate_weight_m_s"],
    )


def _start_state(scenario: Scenario) -> np.ndarray:
    st, veh = scenario.start, scenario.vehicle
    a0 = np.asarray(st.acceleration, float)
    psi0, dpsi0 = math.radians(st.yaw_deg), math.radians(st.yaw_rate_deg)
    R0 = np.asarray(rotation_function()(a0, psi0), float)  # eq. "R_des"
    w0 = np.asarray(body_rate_function()(a0, st.jerk, psi0, dpsi0), float).ravel()
    f0 = veh.mass * float(np.linalg.norm(a0 + [0.0, 0.0, G]))  # eq. "thrust"
    return np.concatenate([st.position, st.velocity, quaternion_from_rotation(R0), w0, [f0]])


@functools.lru_cache(maxsize=1)
def _node_flat_function() -> ca.Function:
    """``(s, u, m, J) -> (a, psi, psi_dot, psi_ddot)`` of a node with the held input ``u``:
    the flown acceleration and the yaw ``atan2(b1_y, b1_x)`` with its exact rates."""
    s, u = ca.SX.sym("s", STATES), ca.SX.sym("u", INPUTS)
    m, J = ca.SX.sym("m"), ca.SX.sym("J", 3)
    d = _rhs_sx(s, u, m, J)
    R = quaternion_rotation_sx(s[_Q])
    psi = ca.atan2(R[1, 0], R[0, 0])
    qw = ca.vertcat(s[_Q], s[_W])
    dqw = ca.vertcat(d[6:10], d[10:13])
    dpsi = ca.jtimes(psi, qw, dqw)
    ddpsi = ca.jtimes(dpsi, qw, dqw)
    return ca.Function("node_flat", [s, u, m, J], [d[3:6], psi, dpsi, ddpsi])


def _quintic(y0: np.ndarray, y1: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Monomial coefficients (n, 6) of the quintics with values, first and second derivatives
    ``y0`` (n, 3) at 0 and ``y1`` (n, 3) at ``h`` (n,)."""
    c = np.zeros((h.size, 6))
    c[:, 0], c[:, 1], c[:, 2] = y0[:, 0], y0[:, 1], y0[:, 2] / 2.0
    for i, hi in enumerate(h):
        A = np.array(
            [
                [hi**3, hi**4, hi**5],
                [3 * hi**2, 4 * hi**3, 5 * hi**4],
                [6 * hi, 12 * hi**2, 20 * hi**3],
            ]
        )
        base = np.array(
            [
                c[i, 0] + c[i, 1] * hi + c[i, 2] * hi**2,
                c[i, 1] + 2 * c[i, 2] * hi,
                2 * c[i, 2],
            ]
        )
        c[i, 3:] = np.linalg.solve(A, y1[i] - base)
    return c


def build_rigid_body_nlp(
    scenario: Scenario,
    duration: float,
    *,
    nodes: int = 41,
    substeps: int = 2,
    fov: bool = True,
    fov_every: int = 1,
    cost_scale: float | None = None,
    weight: float | None = None,
) -> NLPProblem:
    """The rigid-body NLP (module docstring) over a fixed ``duration`` (s) on ``nodes`` nodes
    (``K = nodes - 1`` steps: ``K_w = max(1, round(K t_k / T))`` in the window, the rest in the
    approach, at least 2), ``substeps`` RK4 steps per step. ``fov=False`` drops the cone,
    ``fov_every`` keeps every k-th node of the FoV span. ``cost_scale`` (N^2 m^2 s) divides the
    cost in ``f``: default ``(m g r_J)^2 T``; ``weight`` is ``lambda`` (m s), default
    :func:`thrust_rate_weight`."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ScenarioError(f"duration must be a positive number of seconds, got {duration!r}")
    per, veh, pad = scenario.perch, scenario.vehicle, scenario.pad
    if duration <= per.t_k:
        raise ScenarioError(
            f"duration {duration:.3f} s must exceed the pre-impact window t_k = {per.t_k:g} s"
        )
    for name, val, least in (
        ("nodes", nodes, 4),
        ("substeps", substeps, 1),
        ("fov_every", fov_every, 1),
    ):
        if isinstance(val, bool) or not isinstance(val, int) or val < least:
            raise ScenarioError(f"{name} must be an integer >= {least}, got {val!r}")
    K = nodes - 1
    K_w = max(1, int(round(K * per.t_k / duration)))
    K_a = K - K_w
    if K_a < 2:
        raise ScenarioError(
            f"nodes = {nodes} leaves {K_a} approach step(s) before the {per.t_k:g} s window "
            "(at least 2 are needed): use more nodes"
        )
    lam = thrust_rate_weight(veh) if weight is None else float(weight)
    grid = RigidBodyGrid(float(duration), K_a, K_w, per.t_k, substeps, lam)
    t_nodes = grid.times
    h = np.diff(t_nodes)
    F = _rk4(veh, substeps)
    S = ca.SX.sym("s", STATES, K + 1)
    U = ca.SX.sym("u", INPUTS, K)
    node_rows: list[list[tuple]] = [[] for _ in range(K + 1)]

    def at(k: int, expr: ca.SX, lo: float, hi: float, spec: RowSpec) -> None:
        node_rows[k].append((expr, lo, hi, spec))

    # Bounds: start state, touchdown position and thrust, thrust and yaw-moment limits.
    lbs, ubs = np.full((STATES, K + 1), -np.inf), np.full((STATES, K + 1), np.inf)
    lbu, ubu = np.full((INPUTS, K), -np.inf), np.full((INPUTS, K), np.inf)
    lbs[:, 0] = ubs[:, 0] = _start_state(scenario)
    lbs[_P, K] = ubs[_P, K] = scenario.touchdown_position
    lbs[_FB, K] = ubs[_FB, K] = veh.mass * per.alpha  # eq. "acceleration constraint": |a+g| = alpha
    lbu[0], ubu[0] = veh.thrust_min, veh.thrust_max  # eq. "global constraint"
    if veh.yaw_moment_max is not None:
        lbu[3], ubu[3] = -veh.yaw_moment_max, veh.yaw_moment_max

    R_nodes = [quaternion_rotation_sx(S[_Q, k]) for k in range(K + 1)]
    # Touchdown attitude: b3 = n (eq. "acceleration constraint"), b2 parallel to l (the yaw).
    R_f = R_nodes[K]
    n_, u_, l_ = (ca.DM(v) for v in (pad.normal, pad.upslope, pad.lateral))
    for detail, expr in (("b3.l", ca.dot(R_f[:, 2], l_)), ("b3.u", ca.dot(R_f[:, 2], u_)),
                         ("yaw:b1.l", ca.dot(R_f[:, 0], l_))):  # fmt: skip
        at(K, expr, 0.0, 0.0, RowSpec("touchdown", detail, True, order=2, sample=K))
    vel_f = S[_V, K]
    if per.v_in is not None:
        spec = RowSpec("impact_velocity", "v_in", True, order=1, sample=K)
        at(K, -ca.dot(n_, vel_f), per.v_in, per.v_in, spec)
    if per.v_slope is not None:
        spec = RowSpec("impact_velocity", "v_slope", True, order=1, sample=K)
        at(K, ca.dot(u_, vel_f), per.v_slope, per.v_slope, spec)

    # Attitude window (eq. "acceleration discrete ineq constraint") on the held acceleration.
    lo_w, hi_w = attitude_window(scenario)
    for k in range(K_a, K):
        acc = U[0, k] / veh.mass * R_nodes[k][:, 2] - ca.DM([0.0, 0.0, G])
        for a in range(3):
            spec = RowSpec("attitude_window", f"{k}.{'xyz'[a]}", order=2, axis=a, sample=k)
            at(k, acc[a], lo_w[a], hi_w[a], spec)

    # Exact FoV cone (eq. "fov nonlinear") over the QP's span.
    n_p = scenario.planner.fov_points
    fov_nodes = fov_span_nodes(t_nodes, duration, n_p, fov_every) if fov else []
    for j, k in enumerate(fov_nodes):
        spec = RowSpec("fov", f"node{k}", index=j, sample=k)
        at(k, cone_margin_sx(scenario, S[_P, k], R_nodes[k]), 0.0, np.inf, spec)

    # Body-rate and moment limits on the real state and inputs.
    for k in range(1, K + 1):
        if veh.body_rate_max is not None:
            w = S[_W, k]
            at(
                k,
                ca.dot(w, w),
                -np.inf,
                veh.body_rate_max**2,
                RowSpec("body_rate", f"{k}", sample=k),
            )
    for k in range(K):
        if veh.moment_max is not None:
            M = U[1:4, k]
            at(k, ca.dot(M, M), -np.inf, veh.moment_max**2, RowSpec("moment", f"{k}", sample=k))

    rows = ConstraintRows()
    for k in range(K + 1):
        if k < K:
            nxt = F(S[:, k], U[:, k], h[k])
            defect = ca.vertcat(S[:13, k + 1] - nxt[:13], S[_FB, k + 1] - U[0, k])
            rows.add(defect, 0.0, 0.0, RowSpec("dynamics", f"{k}", True, sample=k))
        for row in node_rows[k]:
            rows.add(*row)

    hs = ca.DM(h).T
    effort = ca.sum2(hs * ca.sum1(U[1:4, :] ** 2)) + lam**2 * ca.sum2(
        (U[0, :] - S[_FB, :K]) ** 2 / hs
    )
    if cost_scale is None:
        r_j = math.sqrt(0.5 * (veh.inertia[0] + veh.inertia[1]) / veh.mass)
        cost_scale = (veh.mass * G * r_j) ** 2 * duration
    x = stage_vector(S, U)
    lbx, ubx = grid.join(lbs, lbu), grid.join(ubs, ubu)
    node_flat = _node_flat_function()

    def to_trajectory(xv: np.ndarray) -> Trajectory:
        states, inputs = grid.split(xv)
        J = np.asarray(veh.inertia, float)
        left = evaluate_many(node_flat, states[:, :K].T, inputs.T, veh.mass, J)
        right = evaluate_many(node_flat, states[:, 1:].T, inputs.T, veh.mass, J)
        coeffs = np.zeros((K, 4, 6))
        for axis in range(3):
            y0 = np.column_stack([states[axis, :K], states[3 + axis, :K], left[0][:, axis]])
            y1 = np.column_stack([states[axis, 1:], states[3 + axis, 1:], right[0][:, axis]])
            coeffs[:, axis] = _quintic(y0, y1, h)
        psi = np.unwrap(np.append(left[1], right[1][-1]))
        psi += 2 * np.pi * np.round((math.radians(scenario.start.yaw_deg) - psi[0]) / (2 * np.pi))
        y0 = np.column_stack([psi[:K], left[2], left[3]])
        y1 = np.column_stack([psi[1:], right[2], right[3]])
        coeffs[:, 3] = _quintic(y0, y1, h)
        solver = {"name": "casadi", "problem": "rigid_body"}
        return Trajectory(
            durations=h.copy(), coeffs=coeffs, meta={"solver": solver}, scenario=scenario
        )

    def x_from_trajectory(traj: Trajectory) -> np.ndarray:
        """States from the flatness map at the nodes, inputs (thrust, moments) at each step's
        midpoint, ``fbar_k = f_{k-1}``: the dynamics then hold up to O(h^3) defects per step."""
        if abs(traj.duration - duration) > 1e-9 * max(1.0, duration):
            raise ScenarioError(
                f"a rigid-body NLP of {duration:.3f} s needs a trajectory of that duration, "
                f"got {traj.duration:.3f} s"
            )
        t = traj.t0 + t_nodes
        mid = 0.5 * (t[1:] + t[:-1])
        R, _, _, Om, _, _ = flatness_along(traj, veh, t)
        _, tau, _, _, _, M = flatness_along(traj, veh, mid)
        q = quaternion_from_rotation(R)
        q[0] = lbs[_Q, 0]
        for k in range(1, K + 1):  # a continuous sign
            if q[k] @ q[k - 1] < 0:
                q[k] = -q[k]
        states = np.vstack([traj.evaluate(t, 0)[:, :3].T, traj.evaluate(t, 1)[:, :3].T, q.T, Om.T,
                            np.append(lbs[_FB, 0], tau)])  # fmt: skip
        return grid.join(states, np.vstack([tau, M.T]))

    return NLPProblem(
        kind="rigid_body",
        scenario=scenario,
        x=x,
        f=effort / cost_scale,
        g=ca.vertcat(*rows.g),
        lbx=lbx,
        ubx=ubx,
        lbg=np.array(rows.lo),
        ubg=np.array(rows.hi),
        rows=tuple(rows.specs),
        guess=grid.join(
            np.repeat(lbs[:, :1], K + 1, axis=1), np.tile([[veh.mass * G], [0], [0], [0]], K)
        ),
        free_time=False,
        fov_times=t_nodes[fov_nodes] / duration,
        to_trajectory=to_trajectory,
        duration_of=lambda xv: float(duration),
        snap_cost_of=lambda xv: float("nan"),
        x_from_trajectory=x_from_trajectory,
        cost_scale=float(cost_scale),
        stage_layout=StageLayout(STATES, INPUTS, tuple(len(r) for r in node_rows)),
        info={
            "nodes": float(K + 1),
            "approach_steps": float(K_a),
            "window_steps": float(K_w),
            "substeps": float(substeps),
            "duration_s": float(duration),
            "step_s": float(h[0]),
            "window_step_s": float(h[-1]),
            "thrust_rate_weight_m_s": float(lam),
            "variables": float(x.numel()),
        },
    )
