"""The true dynamic quantities in floats, from the exact closed-form flatness map (chain
rule, no numerical differentiation): :func:`dynamic_quantities`."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..scenario import G, Vehicle
from ..trajectory import Trajectory


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.sum(u * v, axis=-1, keepdims=True)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of samples ``(K, 3)``: the same products and differences as
    :func:`numpy.cross` (so the same bits) without its axis bookkeeping, which cost a third of
    the sampled flight-limit check."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _unit(
    u: np.ndarray, ud: np.ndarray, udd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unit vector ``b = u/|u|`` of samples ``(K, 3)`` and its first two time derivatives
    from those of ``u``, by the chain rule; also ``n = |u|`` and ``dn/dt = b . du/dt``::

        b' = (u' - n' b) / n,   n'' = b' . u' + b . u'',   b'' = (u'' - n'' b - 2 n' b') / n.
    """
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    b = u / n
    nd = _dot(b, ud)
    bd = (ud - nd * b) / n
    ndd = _dot(bd, ud) + _dot(b, udd)
    bdd = (udd - ndd * b - 2 * nd * bd) / n
    return b, bd, bdd, n, nd


def _flat(
    a: np.ndarray,
    j: np.ndarray,
    s: np.ndarray,
    psi: np.ndarray,
    dpsi: np.ndarray,
    ddpsi: np.ndarray,
    vehicle: Vehicle,
) -> dict[str, np.ndarray]:
    """Closed-form quantities for samples ``(K, 3)`` / ``(K,)``: :math:`\\mathbf R`,
    :math:`\\dot{\\mathbf R}`, :math:`\\ddot{\\mathbf R}` by the chain rule, then
    :math:`\\hat{\\boldsymbol\\Omega} = \\mathbf R^T\\dot{\\mathbf R}`,
    :math:`\\hat{\\dot{\\boldsymbol\\Omega}} = \\dot{\\mathbf R}^T\\dot{\\mathbf R} +
    \\mathbf R^T\\ddot{\\mathbf R}`."""

    with np.errstate(divide="ignore", invalid="ignore"):
        b3, b3d, b3dd, _, nd = _unit(a + np.array([0.0, 0.0, G]), j, s)
        cp, sp = np.cos(psi)[:, None], np.sin(psi)[:, None]
        zero = np.zeros_like(cp)
        c = np.concatenate([-sp, cp, zero], axis=-1)  # b2_des
        xc = np.concatenate([cp, sp, zero], axis=-1)  # c x e3
        cd = -dpsi[:, None] * xc
        cdd = -ddpsi[:, None] * xc - dpsi[:, None] ** 2 * c
        u = _cross(c, b3)
        ud = _cross(cd, b3) + _cross(c, b3d)
        udd = _cross(cdd, b3) + 2 * _cross(cd, b3d) + _cross(c, b3dd)
        b1, b1d, b1dd, rho, _ = _unit(u, ud, udd)
        b2 = _cross(b3, b1)
        b2d = _cross(b3d, b1) + _cross(b3, b1d)
        b2dd = _cross(b3dd, b1) + 2 * _cross(b3d, b1d) + _cross(b3, b1dd)
        rot = np.stack([b1, b2, b3], axis=-1)
        rot_d = np.stack([b1d, b2d, b3d], axis=-1)
        rot_dd = np.stack([b1dd, b2dd, b3dd], axis=-1)
        rt = np.swapaxes(rot, -1, -2)
        om_hat = rt @ rot_d
        omd_hat = np.swapaxes(rot_d, -1, -2) @ rot_d + rt @ rot_dd

        def vee(m: np.ndarray) -> np.ndarray:
            return 0.5 * np.stack(
                [m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]],
                axis=-1,
            )

        om = vee(om_hat)
        omd = vee(omd_hat)
        jd = np.asarray(vehicle.inertia, dtype=float)
        mom = omd * jd + _cross(om, om * jd)
    return {
        "thrust_rate": vehicle.mass * nd[:, 0],
        "body_rate": np.linalg.norm(om, axis=-1),
        "angular_accel": np.linalg.norm(omd, axis=-1),
        "moment": np.linalg.norm(mom, axis=-1),
        "omega": om,
        "omega_dot": omd,
        "moment_vector": mom,
        "rotation": rot,
        "roll_cos_sq": (rho**2)[:, 0],
    }


def dynamic_quantities(
    traj: Trajectory, vehicle: Vehicle, t: float | np.ndarray
) -> dict[str, np.ndarray]:
    """True dynamic quantities at absolute times ``t`` (s), from the closed-form flatness map.

    :math:`\\mathbf R = [\\mathbf b_1\\ \\mathbf b_2\\ \\mathbf b_3]` of the Z-Y-X construction,
    its first and second time derivatives by the chain rule (no numerical differentiation), then
    :math:`\\hat{\\boldsymbol\\Omega} = \\mathbf R^T\\dot{\\mathbf R}`,
    :math:`\\hat{\\dot{\\boldsymbol\\Omega}} = \\dot{\\mathbf R}^T\\dot{\\mathbf R} +
    \\mathbf R^T\\ddot{\\mathbf R}`, :math:`\\mathbf M = \\mathbf J\\dot{\\boldsymbol\\Omega} +
    \\boldsymbol\\Omega\\times\\mathbf J\\boldsymbol\\Omega`, :math:`\\dot\\tau = m\\,\\mathbf b_3
    \\cdot\\mathbf j`. Values are NaN/inf where the construction is singular (:math:`F = 0` or
    :math:`\\mathbf b_{2,des}\\parallel\\mathbf b_3`).

    Parameters
    ----------
    traj : Trajectory
        Flat-output spline; times outside ``[t0, t_f]`` are extrapolated (as
        :meth:`Trajectory.evaluate`).
    vehicle : Vehicle
        Mass (kg) and inertia diagonal (kg m^2).
    t : float or ndarray
        Absolute times, s.

    Returns
    -------
    dict of str to ndarray
        ``thrust_rate`` (signed :math:`\\dot\\tau`, N/s), ``body_rate``
        (:math:`\\lVert\\boldsymbol\\Omega\\rVert`, rad/s), ``angular_accel``
        (:math:`\\lVert\\dot{\\boldsymbol\\Omega}\\rVert`, rad/s^2), ``moment``
        (:math:`\\lVert\\mathbf M\\rVert`, N m), each of shape ``t.shape``; ``omega``,
        ``omega_dot``, ``moment_vector`` (body frame, shape ``t.shape + (3,)``), ``rotation``
        (``t.shape + (3, 3)``) and ``roll_cos_sq`` (:math:`\\rho^2 = \\cos^2\\phi`).
    """
    tt = np.asarray(t, dtype=float)
    flat_t = tt.reshape(-1)
    d = [traj.evaluate(flat_t, order) for order in range(5)]
    out = _flat(d[2][:, :3], d[3][:, :3], d[4][:, :3], d[0][:, 3], d[1][:, 3], d[2][:, 3], vehicle)
    return {k: v.reshape(tt.shape + v.shape[1:]) for k, v in out.items()}


def _segment_quantities(
    traj: Trajectory, seg: int, vehicle: Vehicle, t_local: np.ndarray
) -> dict[str, np.ndarray]:
    """As :func:`dynamic_quantities`, from segment ``seg``'s own polynomials at local times
    (so that the segment's right end uses this segment, not the next)."""
    c = traj.coeffs[seg]

    def ev(axis: int, order: int) -> np.ndarray:
        p = npoly.polyder(c[axis], order) if order else c[axis]
        return np.asarray(npoly.polyval(t_local, p), dtype=float)

    a, j, s = (np.stack([ev(ax, o) for ax in range(3)], axis=-1) for o in (2, 3, 4))
    return _flat(a, j, s, ev(3, 0), ev(3, 1), ev(3, 2), vehicle)
