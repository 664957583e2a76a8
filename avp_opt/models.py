"""Symbolic CasADi models of the vehicle's flatness and its camera (the single source of physics).

Each model is a :class:`casadi.Function`; numeric callers go through :func:`evaluate_many`, which
maps a function over many samples in one call.

Flatness (paper eqs. "thrust", "b3", "R_des", Z-Y-X construction of conventions.md)::

    b3 = (a + g e3) / |a + g e3|,  b2_des = (-sin psi, cos psi, 0),
    b1 = b2_des x b3 / |b2_des x b3|,  b2 = b3 x b1,  tau = m |a + g e3|.

Field of view (eq. "fov nonlinear"), camera at ``x_c = x + R o`` looking along ``e_c = R c_B``
with ``c_B = (cos beta, 0, -sin beta)``::

    n_d = s - x_c,  n_proj = (n_d . e_c) e_c,
    visible  <=>  n_d . e_c > 0  and  |n_d - n_proj| <= (r/h) |n_proj|,  r/h = tan(fov/2).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .scenario import G

__all__ = ["rotation_function", "thrust_function", "fov_function", "evaluate_many"]


def _rotation_sx(a: ca.SX, psi: ca.SX) -> ca.SX:
    f = a + ca.vertcat(0, 0, G)
    b3 = f / ca.norm_2(f)
    b2_des = ca.vertcat(-ca.sin(psi), ca.cos(psi), 0)
    b1 = ca.cross(b2_des, b3)
    b1 = b1 / ca.norm_2(b1)
    b2 = ca.cross(b3, b1)
    return ca.horzcat(b1, b2, b3)


@functools.lru_cache(maxsize=1)
def rotation_function() -> ca.Function:
    """``R(a, psi)``: rotation (columns b1, b2, b3) from acceleration (m/s^2) and yaw (rad)."""
    a = ca.SX.sym("a", 3)
    psi = ca.SX.sym("psi")
    return ca.Function("rotation", [a, psi], [_rotation_sx(a, psi)], ["a", "psi"], ["R"])


@functools.lru_cache(maxsize=1)
def thrust_function() -> ca.Function:
    """``tau(a, m) = m |a + g e3|`` (N), eq. "thrust"."""
    a = ca.SX.sym("a", 3)
    m = ca.SX.sym("m")
    return ca.Function(
        "thrust", [a, m], [m * ca.norm_2(a + ca.vertcat(0, 0, G))], ["a", "m"], ["tau"]
    )


@functools.lru_cache(maxsize=1)
def fov_function() -> ca.Function:
    """FoV margins at one flat state (eq. "fov nonlinear").

    Inputs: ``x`` (m), ``psi`` (rad), ``a`` (m/s^2), pad centre ``s`` (m), camera ``offset`` (m,
    body frame), ``tilt`` (rad, downward), ``ratio`` = r/h. Outputs: ``front = n_d . e_c`` (m) and
    ``cone = (r/h)|n_proj| - |n_d - n_proj|`` (m); the target is visible when both are positive.
    """
    x = ca.SX.sym("x", 3)
    psi = ca.SX.sym("psi")
    a = ca.SX.sym("a", 3)
    s = ca.SX.sym("s", 3)
    offset = ca.SX.sym("offset", 3)
    tilt = ca.SX.sym("tilt")
    ratio = ca.SX.sym("ratio")
    R = _rotation_sx(a, psi)
    e_c = R @ ca.vertcat(ca.cos(tilt), 0, -ca.sin(tilt))
    n_d = s - (x + R @ offset)
    front = ca.dot(n_d, e_c)
    n_proj = front * e_c
    cone = ratio * ca.norm_2(n_proj) - ca.norm_2(n_d - n_proj)
    return ca.Function(
        "fov",
        [x, psi, a, s, offset, tilt, ratio],
        [front, cone],
        ["x", "psi", "a", "s", "offset", "tilt", "ratio"],
        ["front", "cone"],
    )


def evaluate_many(fn: ca.Function, *inputs: np.ndarray | float) -> list[np.ndarray]:
    """Evaluate ``fn`` on ``K`` samples in one mapped call.

    A batched input is ``(K, n)`` for a vector input of size ``n`` or ``(K,)`` for a scalar one;
    a shared input is ``(n,)`` for a vector or a plain number for a scalar. Returns one array per
    output: ``(K,)`` for scalars, ``(K, r)`` for vectors, ``(K, r, c)`` for matrices.
    """
    arrays = [np.asarray(v, dtype=float) for v in inputs]
    batched = [
        arr.ndim == 2 or (arr.ndim == 1 and fn.size1_in(i) == 1) for i, arr in enumerate(arrays)
    ]
    sizes = {arr.shape[0] for arr, b in zip(arrays, batched, strict=True) if b}
    if len(sizes) != 1:
        raise ValueError(f"batched inputs must share one sample count, got sizes {sorted(sizes)}")
    k = sizes.pop()
    args = []
    for i, (arr, b) in enumerate(zip(arrays, batched, strict=True)):
        rows = fn.size1_in(i)
        col = arr.reshape(k, rows) if b else np.broadcast_to(arr.reshape(1, rows), (k, rows))
        args.append(ca.DM(np.ascontiguousarray(col.T)))
    out = fn.map(k)(*args)
    outs = list(out) if isinstance(out, (list, tuple)) else [out]
    result = []
    for j, o in enumerate(outs):
        r, c = fn.size1_out(j), fn.size2_out(j)
        arr = np.asarray(o).reshape(r, k, c).transpose(1, 0, 2)  # (k, r, c)
        if c == 1:
            arr = arr[:, :, 0] if r > 1 else arr[:, 0, 0]
        result.append(arr)
    return result
