"""The exact check of the dynamic limits: :func:`check_dynamics`."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..exact_poly import QPoly
from ..scenario import Vehicle
from ..trajectory import Trajectory
from .construction import _bound_for, _grid, _sigma_for
from .limits import DynamicCheck, DynamicLimits
from .negativity import _prove_negative
from .quantities import _segment_quantities
from .segment import _segment


def check_dynamics(
    traj: Trajectory, vehicle: Vehicle, limits: DynamicLimits, samples: int = 201
) -> list[DynamicCheck]:
    """Exact check of the dynamic limits that are set, on every segment.

    For each segment and each set limit :math:`L` (in :data:`QUANTITIES` order within a
    segment) the bound of :func:`bound_polynomial` is formed and
    :math:`P(t) - L^2 F(t)^K < 0` is decided exactly on the closed segment; ``satisfied`` is
    True only if that, and for the rate quantities the roll precondition
    :math:`\\rho^2 > \\sigma^2`, are proved. Being sufficient conditions, a False may be
    conservative; a True is a proof about the polynomials whose coefficients are exactly the
    trajectory's floats. No thrust precondition is needed (module notes).

    Parameters
    ----------
    traj : Trajectory
        Flat-output spline.
    vehicle : Vehicle
        Mass (kg) and diagonal inertia (kg m^2).
    limits : DynamicLimits
        Thrust rate (N/s), body rate (rad/s), angular acceleration (rad/s^2), moment (N m).
    samples : int, default 201
        Grid size per segment for ``sampled_max``/``bound_max`` and the bound's tuning.

    Returns
    -------
    list of DynamicCheck
        One per (segment, set limit), segment by segment.

    Raises
    ------
    ValueError
        A limit that is not finite and positive, or ``samples < 2``.
    """
    items = limits.items()
    out: list[DynamicCheck] = []
    if not items:
        return out
    for seg in range(len(traj.durations)):
        sg = _segment(traj, seg)
        t = _grid(float(sg.T), samples)
        q = _segment_quantities(traj, seg, vehicle, t)
        sigma: tuple[Fraction | None, bool] = (None, True)
        if any(name != "thrust_rate" for name, _ in items):
            sigma = _sigma_for(sg, q)
        for name, limit in items:
            true_vals = np.abs(q[name])
            sampled = float(np.max(true_vals)) if np.all(np.isfinite(true_vals)) else math.inf
            bp = _bound_for(name, seg, sg, vehicle, t, sigma)
            if not bp.groups:
                out.append(
                    DynamicCheck(
                        name, seg, False, limit, sampled, math.inf, "roll precondition not proved"
                    )
                )
                continue
            bvals = bp.value(t)
            bmax = float(np.max(bvals)) if np.all(np.isfinite(bvals)) else math.inf
            lim2 = Fraction(limit) ** 2
            h = QPoly(bp.numerator) - QPoly(bp.thrust_sq) ** bp.power * lim2
            hint = Fraction(float(t[int(np.argmax(bvals))])) if bmax >= limit else None
            ok = bp.roll_proved and _prove_negative(h, Fraction(0), sg.T, hint=hint)
            if ok:
                detail = "proved"
            elif not bp.roll_proved:
                detail = "roll precondition not proved"
            elif sampled >= limit:
                detail = "limit exceeded"
            else:
                detail = "bound exceeds limit"
            out.append(DynamicCheck(name, seg, ok, limit, sampled, bmax, detail))
    return out
