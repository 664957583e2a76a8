"""Differential flatness of the quadrotor (paper section "Perching Physical and Perception
Constraints" and appendix "Flat Output Polynomial bounds"), written once in CasADi.

From the flat outputs' derivatives -- acceleration ``a``, jerk ``j``, snap ``s`` (m/s^2, m/s^3,
m/s^4) and yaw ``psi`` with its rates (rad, rad/s, rad/s^2) -- to:

* rotation, Z-Y-X construction (eq. "R_des", conventions.md)::

      f = a + g e3,  b3 = f/|f|,  b2_des = (-sin psi, cos psi, 0),
      b1 = b2_des x b3 / |b2_des x b3|,  b2 = b3 x b1,  R = [b1 b2 b3];

* thrust ``tau = m |f|`` (eq. "thrust") and its rate ``tau_dot = m b3 . j``;
* body rates ``Omega`` from ``hat(Omega) = R^T dR/dt`` (eq. "model"); ``dR/dt`` is the exact
  chain rule ``dR/da j + dR/dpsi psi_dot`` (CasADi forward differentiation), which reproduces the
  paper's ``omega_1 = -m b2.j / tau``, ``omega_2 = m b1.j / tau`` (eq. "w12b12 def");
* angular acceleration ``dOmega/dt`` by one more exact time derivative (eq. "second order
  translational");
* moments ``M = J dOmega/dt + Omega x J Omega`` for a diagonal inertia (eq. "model", "moment det").

The construction is singular when ``b2_des`` is parallel to ``b3`` (roll of +-90 deg, eq. "roll
limit"); perching maneuvers pitch, not roll, so the planner stays away from it.
"""

from __future__ import annotations

import functools

import casadi as ca

from ..scenario import G

__all__ = [
    "rotation_sx",
    "rotation_function",
    "thrust_function",
    "body_rate_function",
    "flatness_function",
]


def rotation_sx(a: ca.SX, psi: ca.SX) -> ca.SX:
    """Rotation matrix (columns b1, b2, b3) from acceleration and yaw, eq. "R_des"."""
    f = a + ca.vertcat(0, 0, G)
    b3 = f / ca.norm_2(f)
    b2_des = ca.vertcat(-ca.sin(psi), ca.cos(psi), 0)
    b1 = ca.cross(b2_des, b3)
    b1 = b1 / ca.norm_2(b1)
    b2 = ca.cross(b3, b1)
    return ca.horzcat(b1, b2, b3)


@functools.lru_cache(maxsize=1)
def rotation_function() -> ca.Function:
    """``R(a, psi)``: rotation from acceleration (m/s^2) and yaw (rad)."""
    a = ca.SX.sym("a", 3)
    psi = ca.SX.sym("psi")
    return ca.Function("rotation", [a, psi], [rotation_sx(a, psi)], ["a", "psi"], ["R"])


@functools.lru_cache(maxsize=1)
def thrust_function() -> ca.Function:
    """``tau(a, m) = m |a + g e3|`` (N), eq. "thrust"."""
    a = ca.SX.sym("a", 3)
    m = ca.SX.sym("m")
    tau = m * ca.norm_2(a + ca.vertcat(0, 0, G))
    return ca.Function("thrust", [a, m], [tau], ["a", "m"], ["tau"])


def _vee(W: ca.SX) -> ca.SX:
    return ca.vertcat(W[2, 1], W[0, 2], W[1, 0])


def _body_rate_sx(R: ca.SX, a: ca.SX, j: ca.SX, psi: ca.SX, dpsi: ca.SX) -> ca.SX:
    """``Omega = (R' R_dot)^vee`` with ``R_dot = dR/d(a, psi) (j, psi_dot)`` (rad/s, body)."""
    state = ca.vertcat(a, psi)
    R_dot = ca.reshape(ca.jtimes(ca.vec(R), state, ca.vertcat(j, dpsi)), 3, 3)
    return _vee(R.T @ R_dot)


@functools.lru_cache(maxsize=1)
def body_rate_function() -> ca.Function:
    """The body rate of the flatness map alone (the ``Omega`` output of
    :func:`flatness_function`, built from the same expression): inputs ``a, j`` (m/s^2, m/s^3),
    ``psi, psi_dot`` (rad, rad/s); output ``Omega`` (rad/s, body frame). A fifth of the work of
    the whole map, for checks that only need the rate."""
    a, j = ca.SX.sym("a", 3), ca.SX.sym("j", 3)
    psi, dpsi = ca.SX.sym("psi"), ca.SX.sym("psi_dot")
    Omega = _body_rate_sx(rotation_sx(a, psi), a, j, psi, dpsi)
    return ca.Function(
        "body_rate", [a, j, psi, dpsi], [Omega], ["a", "j", "psi", "psi_dot"], ["Omega"]
    )


@functools.lru_cache(maxsize=1)
def flatness_function() -> ca.Function:
    """The whole flatness map as one function.

    Inputs: ``a, j, s`` (3 each), ``psi, psi_dot, psi_ddot``, mass ``m`` (kg), inertia diagonal
    ``J`` (3, kg m^2). Outputs: ``R`` (3x3), ``tau`` (N), ``tau_dot`` (N/s), ``Omega`` (rad/s, body
    frame), ``Omega_dot`` (rad/s^2), ``M`` (N m, body frame).
    """
    a, j, s = ca.SX.sym("a", 3), ca.SX.sym("j", 3), ca.SX.sym("s", 3)
    psi, dpsi, ddpsi = ca.SX.sym("psi"), ca.SX.sym("psi_dot"), ca.SX.sym("psi_ddot")
    m, J = ca.SX.sym("m"), ca.SX.sym("J", 3)
    R = rotation_sx(a, psi)
    f = a + ca.vertcat(0, 0, G)
    tau = m * ca.norm_2(f)
    tau_dot = m * ca.dot(R[:, 2], j)
    Omega = _body_rate_sx(R, a, j, psi, dpsi)
    state2 = ca.vertcat(a, j, psi, dpsi)
    Omega_dot = ca.jtimes(Omega, state2, ca.vertcat(j, s, dpsi, ddpsi))
    JO = J * Omega
    M = J * Omega_dot + ca.cross(Omega, JO)
    return ca.Function(
        "flatness",
        [a, j, s, psi, dpsi, ddpsi, m, J],
        [R, tau, tau_dot, Omega, Omega_dot, M],
        ["a", "j", "s", "psi", "psi_dot", "psi_ddot", "m", "J"],
        ["R", "tau", "tau_dot", "Omega", "Omega_dot", "M"],
    )
