"""The front camera's field of view (paper section "Field of View Constraint").

Camera centre ``x_c = x + R o`` (offset ``o`` in the body frame), optical axis ``e_c = R c_B`` with
``c_B = (cos beta, 0, -sin beta)`` for a downward tilt ``beta``, cone ratio ``r/h = tan(fov/2)``.
With ``n_d = s - x_c`` and ``n_proj = (n_d . e_c) e_c`` the target is visible when (eq. "fov
nonlinear", conventions.md)::

    n_d . e_c > 0   and   |n_d - n_proj| <= (r/h) |n_proj|.

For the QP both conditions are folded into one margin (m),

    h = (r/h) (n_d . e_c) - sqrt(|n_d - n_proj|^2 + eps^2),   eps = 1e-3 m,

which is ``>= 0`` only if the target is in front *and* inside the cone (``|n_proj| = n_d . e_c``
when in front; ``sqrt(v^2 + eps^2) >= |v|`` makes it conservative by at most ``eps``). The
smoothing keeps the gradient defined when the target is exactly on the optical axis, where the
paper's ``|n_d - n_proj|`` is not differentiable. Its first-order expansion in ``(x, psi, a)`` is
eq. "FoV linear".
"""

from __future__ import annotations

import functools

import casadi as ca

from .flatness import rotation_sx

__all__ = [
    "FOV_EPS",
    "fov_function",
    "fov_margin_of_rotation",
    "fov_rotation_function",
    "fov_hessian_function",
    "fov_margin_function",
    "fov_linearization_function",
]

FOV_EPS = 1e-3
"""Smoothing length of the FoV margin, m."""


def _camera_of_rotation(x, R, s, offset, tilt):
    """``n_d``, ``e_c`` and ``front = n_d . e_c`` of a body at ``x`` with attitude ``R``."""
    e_c = R @ ca.vertcat(ca.cos(tilt), 0, -ca.sin(tilt))
    n_d = s - (x + R @ offset)
    front = ca.dot(n_d, e_c)
    return n_d, e_c, front


def _camera(x: ca.SX, psi: ca.SX, a: ca.SX, s: ca.SX, offset: ca.SX, tilt: ca.SX):
    return _camera_of_rotation(x, rotation_sx(a, psi), s, offset, tilt)


def _cone_of(n_d, e_c, front, ratio):
    n_proj = front * e_c
    return ratio * ca.norm_2(n_proj) - ca.norm_2(n_d - n_proj)


def _smooth_margin_of(n_d, e_c, front, ratio):
    lateral = n_d - front * e_c
    return ratio * front - ca.sqrt(ca.dot(lateral, lateral) + FOV_EPS**2)


def fov_margin_of_rotation(x, R, s, offset, tilt, ratio):
    """The smooth margin ``h`` (m) of the module docstring for a body at ``x`` (m) with the
    attitude ``R`` (body to world) itself rather than the flatness rotation of ``(a, psi)``:
    the rigid-body NLP's cone (:mod:`avp_opt.formulations.nlp.rigid_body`). Any mix of CasADi
    expressions and numbers."""
    return _smooth_margin_of(*_camera_of_rotation(x, R, s, offset, tilt), ratio)


@functools.lru_cache(maxsize=1)
def fov_rotation_function() -> ca.Function:
    """The exact test of eq. "fov nonlinear" for a position ``x`` and an attitude given as
    ``r = vec(R)`` (9 entries, column-major): outputs ``front`` and ``cone`` (m) as
    :func:`fov_function`."""
    x, r, s, offset = (ca.SX.sym(n, k) for n, k in (("x", 3), ("r", 9), ("s", 3), ("offset", 3)))
    tilt, ratio = ca.SX.sym("tilt"), ca.SX.sym("ratio")
    n_d, e_c, front = _camera_of_rotation(x, ca.reshape(r, 3, 3), s, offset, tilt)
    return ca.Function(
        "fov_rotation",
        [x, r, s, offset, tilt, ratio],
        [front, _cone_of(n_d, e_c, front, ratio)],
        ["x", "r", "s", "offset", "tilt", "ratio"],
        ["front", "cone"],
    )


def _symbols():
    return (
        ca.SX.sym("x", 3),
        ca.SX.sym("psi"),
        ca.SX.sym("a", 3),
        ca.SX.sym("s", 3),
        ca.SX.sym("offset", 3),
        ca.SX.sym("tilt"),
        ca.SX.sym("ratio"),
    )


_NAMES = ["x", "psi", "a", "s", "offset", "tilt", "ratio"]


@functools.lru_cache(maxsize=1)
def fov_function() -> ca.Function:
    """The exact test of eq. "fov nonlinear": outputs ``front = n_d . e_c`` (m) and
    ``cone = (r/h)|n_proj| - |n_d - n_proj|`` (m); visible when both are >= 0 and front > 0."""
    x, psi, a, s, offset, tilt, ratio = syms = _symbols()
    n_d, e_c, front = _camera(x, psi, a, s, offset, tilt)
    cone = _cone_of(n_d, e_c, front, ratio)
    return ca.Function("fov", list(syms), [front, cone], _NAMES, ["front", "cone"])


def _margin_sx(x, psi, a, s, offset, tilt, ratio):
    return _smooth_margin_of(*_camera(x, psi, a, s, offset, tilt), ratio)


@functools.lru_cache(maxsize=1)
def fov_margin_function() -> ca.Function:
    """The smooth margin ``h`` of the module docstring (m); ``h >= 0`` implies visibility."""
    syms = _symbols()
    return ca.Function("fov_margin", list(syms), [_margin_sx(*syms)], _NAMES, ["h"])


@functools.lru_cache(maxsize=1)
def fov_linearization_function() -> ca.Function:
    """``h`` and its gradient with respect to ``xi = (x, psi, a)`` (7 entries), for eq. "FoV
    linear": ``h(xi) ~ h(xi0) + grad_h(xi0) (xi - xi0) >= 0``."""
    x, psi, a, s, offset, tilt, ratio = syms = _symbols()
    h = _margin_sx(*syms)
    grad = ca.jacobian(h, ca.vertcat(x, psi, a))
    return ca.Function("fov_linearization", list(syms), [h, grad.T], _NAMES, ["h", "grad"])


@functools.lru_cache(maxsize=1)
def fov_hessian_function() -> ca.Function:
    """``h``, its gradient and its Hessian with respect to ``xi = (x, psi, a)`` (7 and 7 x 7):
    the curvature of the cone that the SCP's second-order model uses
    (:mod:`avp_opt.formulations.scp`)."""
    x, psi, a, s, offset, tilt, ratio = syms = _symbols()
    h = _margin_sx(*syms)
    xi = ca.vertcat(x, psi, a)
    H, grad = ca.hessian(h, xi)
    return ca.Function("fov_hessian", list(syms), [h, grad, H], _NAMES, ["h", "grad", "H"])
