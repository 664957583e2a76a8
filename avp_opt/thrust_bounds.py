"""Global bound check of the thrust on a trajectory (paper eq. "global constraint", Algorithm
"GBC").

Per segment, in local time ``t`` in seconds on ``[0, T_i]``, the polynomial

.. math:: H(t) = m^2 \\left( \\ddot x^2 + \\ddot y^2 + (\\ddot z + g)^2 \\right)
          = \\lVert m \\ddot{\\mathbf x} + m g \\mathbf e_3 \\rVert^2

must satisfy ``tau_min^2 < H(t) < tau_max^2``. The statement checked is about the exact ``H``
of the trajectory's float coefficients (the ones written to the JSON file), of the float mass,
``g`` and the float thrust limits. The strict inequality makes a bound touched exactly count as
violated.

Two stages decide it (Algorithm "GBC"):

1. *Float prefilter* (:func:`avp_opt.bounds_float.thrust_float_proof`, all segments at once in
   numpy, far cheaper than the exact path; ``python -m benchmarks.sturm`` times both): the
   Bernstein coefficients of ``H - tau_max^2`` and ``tau_min^2 - H`` on every segment in
   binary64 with a rigorous a-priori bound of their
   rounding error (the error analysis is in :mod:`avp_opt.bounds_float`). If they are all
   negative even after adding the error bound, the exact coefficients are negative and the bound
   holds (method ``"bernstein-float"``). It can only prove, never refute.
2. *Exact path*, for every bound the prefilter did not prove: ``H`` is formed exactly in
   rational arithmetic (:func:`thrust_squared_poly`, a :class:`~avp_opt.exact_poly.QPoly`) and
   decided exactly by
   :func:`avp_opt.bounds.check_upper_bound` / :func:`~avp_opt.bounds.check_lower_bound`
   (end points, exact Bernstein, exact sample, Sturm), as without the prefilter.

So round-off can never turn a violated bound into a satisfied one, and the decision is the same
with and without the prefilter (``check_thrust(..., float_prefilter=False)`` is the exact-only
path).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .bounds import FLOAT_METHOD, BoundCheck, check_lower_bound, check_upper_bound
from .bounds_float import as_exact_float, thrust_float_proof
from .exact_poly import QPoly, as_fraction
from .scenario import G, Vehicle
from .trajectory import Trajectory

__all__ = ["ThrustCheck", "thrust_squared_poly", "check_thrust"]


@dataclass(frozen=True)
class ThrustCheck:
    """Outcome of both thrust bounds on one segment; thrusts in N, times local in s."""

    segment: int
    upper: BoundCheck
    lower: BoundCheck

    @property
    def satisfied(self) -> bool:
        return self.upper.satisfied and self.lower.satisfied

    @property
    def thrust_max(self) -> float:
        """Largest sampled thrust on the segment, N (for messages; it does not decide)."""
        return float(np.sqrt(max(self.upper.max_value, 0.0)))

    @property
    def thrust_min(self) -> float:
        """Smallest sampled thrust on the segment, N (for messages; it does not decide)."""
        return float(np.sqrt(max(self.lower.max_value, 0.0)))


def thrust_squared_poly(traj: Trajectory, segment: int, mass: float) -> QPoly:
    """Exact ``H(t) = |m a(t) + m g e3|^2`` on one segment, N^2 (local time ``t`` in s): the
    trajectory's float coefficients, the mass and ``g`` are used at their exact values."""
    total = QPoly()
    for axis in range(3):
        acc = QPoly(traj.coeffs[segment, axis]).derivative(2)
        if axis == 2:
            acc = acc + G
        total = total + acc * acc
    return total * as_fraction(mass, "mass") ** 2


_SAMPLES = 64  # float samples per segment for the reports (check_upper_bound's default)


def check_thrust(
    traj: Trajectory, vehicle: Vehicle, *, float_prefilter: bool = True
) -> list[ThrustCheck]:
    """Check ``tau_min < tau(t) < tau_max`` on every segment (paper eq. "global constraint",
    Algorithm "GBC"); thrusts in N, local times in s.

    Parameters
    ----------
    traj : Trajectory
        The planned trajectory (its float coefficients are used exactly).
    vehicle : Vehicle
        ``mass`` (kg), ``thrust_min`` and ``thrust_max`` (N).
    float_prefilter : bool, default True
        Try the rigorous float proof first (module notes); False gives the exact-only path. The
        decisions (``satisfied``) are the same either way; ``method`` says which step decided
        (``"bernstein-float"`` for the prefilter) and the float reports ``max_value`` /
        ``t_at_max`` may differ in the last bits.

    Returns
    -------
    list of ThrustCheck
        One per segment.
    """
    fast = None
    if float_prefilter:
        mass = as_exact_float(vehicle.mass)
        tmin = as_exact_float(vehicle.thrust_min)
        tmax = as_exact_float(vehicle.thrust_max)
        if mass is not None and tmin is not None and tmax is not None:
            fast = thrust_float_proof(
                traj.coeffs, traj.durations, mass, float(G), tmin, tmax, _SAMPLES
            )
    if fast is not None and fast.upper.all() and fast.lower.all():  # the common case
        return [
            ThrustCheck(
                seg,
                BoundCheck(True, FLOAT_METHOD, hmax, tmax_s, -1),
                BoundCheck(True, FLOAT_METHOD, hmin, tmin_s, -1),
            )
            for seg, (hmax, tmax_s, hmin, tmin_s) in enumerate(
                zip(
                    fast.h_max.tolist(),
                    fast.t_max.tolist(),
                    fast.h_min.tolist(),
                    fast.t_min.tolist(),
                    strict=True,
                )
            )
        ]
    upper_b = Fraction(vehicle.thrust_max) ** 2
    lower_b = Fraction(vehicle.thrust_min) ** 2
    out = []
    for seg, T in enumerate(traj.durations):
        h: QPoly | None = None
        hi = Fraction(float(T))
        if fast is not None and fast.upper[seg]:
            upper = BoundCheck(
                True, FLOAT_METHOD, float(fast.h_max[seg]), float(fast.t_max[seg]), -1
            )
        else:
            h = thrust_squared_poly(traj, seg, vehicle.mass)
            upper = check_upper_bound(h, upper_b, Fraction(0), hi)
        if fast is not None and fast.lower[seg]:
            lower = BoundCheck(
                True, FLOAT_METHOD, float(fast.h_min[seg]), float(fast.t_min[seg]), -1
            )
        else:
            if h is None:
                h = thrust_squared_poly(traj, seg, vehicle.mass)
            lower = check_lower_bound(h, lower_b, Fraction(0), hi)
        out.append(ThrustCheck(segment=seg, upper=upper, lower=lower))
    return out
