"""Global bound check of the thrust on a trajectory (paper eq. "global constraint", Algorithm
"GBC").

Per segment, in local time ``t`` in seconds on ``[0, T_i]``, the polynomial

.. math:: H(t) = m^2 \\left( \\ddot x^2 + \\ddot y^2 + (\\ddot z + g)^2 \\right)
          = \\lVert m \\ddot{\\mathbf x} + m g \\mathbf e_3 \\rVert^2

must satisfy ``tau_min^2 < H(t) < tau_max^2``. ``H`` is formed *exactly* in rational arithmetic
from the trajectory's float coefficients (the ones written to the JSON file), and the decision is
made exactly by :mod:`avp_opt.bounds`, so round-off can never turn a violated bound into a
satisfied one. The strict inequality makes a bound touched exactly count as violated.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .bounds import BoundCheck, check_lower_bound, check_upper_bound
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


def _mul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, ai in enumerate(a):
        if ai:
            for j, bj in enumerate(b):
                out[i + j] += ai * bj
    return out


def thrust_squared_poly(traj: Trajectory, segment: int, mass: float) -> list[Fraction]:
    """Exact ascending coefficients of ``H(t) = |m a(t) + m g e3|^2`` on one segment (N^2)."""
    m2 = Fraction(mass) ** 2
    total: list[Fraction] = [Fraction(0)]
    for axis in range(3):
        c = [Fraction(float(v)) for v in traj.coeffs[segment, axis]]
        acc = [c[k] * k * (k - 1) for k in range(2, len(c))] or [Fraction(0)]
        if axis == 2:
            acc[0] += Fraction(G)
        sq = _mul(acc, acc)
        if len(sq) > len(total):
            total = total + [Fraction(0)] * (len(sq) - len(total))
        for k, v in enumerate(sq):
            total[k] += v
    return [m2 * v for v in total]


def check_thrust(traj: Trajectory, vehicle: Vehicle) -> list[ThrustCheck]:
    """Exact check of ``tau_min < tau(t) < tau_max`` on every segment (Algorithm "GBC")."""
    upper_b = Fraction(vehicle.thrust_max) ** 2
    lower_b = Fraction(vehicle.thrust_min) ** 2
    out = []
    for seg, T in enumerate(traj.durations):
        h = thrust_squared_poly(traj, seg, vehicle.mass)
        hi = Fraction(float(T))
        out.append(
            ThrustCheck(
                segment=seg,
                upper=check_upper_bound(h, upper_b, Fraction(0), hi),
                lower=check_lower_bound(h, lower_b, Fraction(0), hi),
            )
        )
    return out
