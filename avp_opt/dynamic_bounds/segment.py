"""Per-segment exact data (:class:`_Segment`: the flat output's thrust, jerk, snap and yaw
polynomials and the base polynomials of the bounds) and the float values of the bound terms."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..exact_poly import QPoly, dot
from ..scenario import G
from ..trajectory import Trajectory

_BASES = ("JJ", "Jp", "Xn", "dp2", "ddp2")
"""Names of the base polynomials a term's numerator is a product of (see :func:`_segment`)."""


@dataclass(frozen=True)
class _Term:
    """A nonnegative term :math:`\\sqrt{c_2\\,p(t)/F(t)^k}`, :math:`p` the product of the named
    base polynomials ``factors``."""

    c2: Fraction
    factors: tuple[str, ...]
    k: int


@dataclass(frozen=True)
class _Segment:
    """Exact polynomials of one segment in local time (s); the flat output's ``f = a + g e3``
    (m/s^2), jerk ``j`` (m/s^3), snap ``s`` (m/s^4), yaw ``psi`` (rad) and its derivatives, and
    the products the bounds are built from."""

    T: Fraction
    f: list[QPoly]
    j: list[QPoly]
    s: list[QPoly]
    psi: QPoly
    dpsi: QPoly
    ddpsi: QPoly
    F: QPoly  # |f|^2
    JJ: QPoly  # |j|^2
    FJ: QPoly  # f.j = n ndot
    Jp: QPoly  # F |j|^2 - (f.j)^2 = F^2 W
    Xn: QPoly  # F^4 |X|^2 / n^2, X = s_perp - 2 ndot j_perp / n
    Fh: QPoly  # fx^2 + fy^2
    coeffs: np.ndarray  # float coefficients (4, N+1)

    def base(self, name: str) -> QPoly:
        """Exact base polynomial ``name`` (one of :data:`_BASES`)."""
        if name == "dp2":
            return self.dpsi * self.dpsi
        if name == "ddp2":
            return self.ddpsi * self.ddpsi
        return {"JJ": self.JJ, "Jp": self.Jp, "Xn": self.Xn}[name]


def _segment(traj: Trajectory, seg: int) -> _Segment:
    c = [QPoly(traj.coeffs[seg, axis]) for axis in range(4)]  # the floats, exactly
    pos = c[:3]
    f = [p.derivative(2) for p in pos]
    f[2] = f[2] + G
    j = [p.derivative(3) for p in pos]
    s = [p.derivative(4) for p in pos]
    F = dot(f, f)
    JJ = dot(j, j)
    fj = dot(f, j)
    fs = dot(f, s)
    jp = F * JJ - fj * fj
    # F^3 |X|^2 = F^2 (F|s|^2 - (f.s)^2) - 4 F (f.j) (F s.j - (f.s)(f.j)) + 4 (f.j)^2 Jp
    xn = (
        (F * F) * (F * dot(s, s) - fs * fs)
        - 4 * ((F * fj) * (F * dot(s, j) - fs * fj))
        + 4 * ((fj * fj) * jp)
    )
    return _Segment(
        T=Fraction(float(traj.durations[seg])),
        f=f,
        j=j,
        s=s,
        psi=c[3],
        dpsi=c[3].derivative(1),
        ddpsi=c[3].derivative(2),
        F=F,
        JJ=JJ,
        FJ=fj,
        Jp=jp,
        Xn=xn,
        Fh=f[0] * f[0] + f[1] * f[1],
        coeffs=np.array(traj.coeffs[seg], dtype=float),
    )


def _base_floats(coeffs: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """The base quantities of :data:`_BASES` and ``F`` in floats at local times ``t``, from the
    trajectory's polynomials and vector projections (numerically stable)."""

    def ev(axis: int, order: int) -> np.ndarray:
        return np.asarray(npoly.polyval(t, npoly.polyder(coeffs[axis], order)), dtype=float)

    a, j, s = (np.stack([ev(ax, o) for ax in range(3)], axis=-1) for o in (2, 3, 4))
    f = a + np.array([0.0, 0.0, G])
    fsq = np.sum(f * f, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.sqrt(fsq)[:, None]
        b3 = f / n
        nd = np.sum(b3 * j, axis=-1, keepdims=True)
        jp = j - nd * b3
        sp = s - np.sum(b3 * s, axis=-1, keepdims=True) * b3
        x = sp - 2 * nd * jp / n
    return {
        "F": fsq,
        "JJ": np.sum(j * j, axis=-1),
        "Jp": fsq * np.sum(jp * jp, axis=-1),
        "Xn": fsq**3 * np.sum(x * x, axis=-1),
        "dp2": ev(3, 1) ** 2,
        "ddp2": ev(3, 2) ** 2,
    }


def _term_values(
    groups: tuple[tuple[_Term, ...], ...] | list[list[_Term]], base: dict[str, np.ndarray]
) -> list[list[np.ndarray]]:
    """Float values :math:`x_i \\ge 0` of every term (``inf`` where ``F = 0``)."""
    out = []
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for g in groups:
            row = []
            for tm in g:
                num = np.ones_like(base["F"])
                for name in tm.factors:
                    num = num * base[name]
                x2 = float(tm.c2) * np.maximum(num, 0.0) / base["F"] ** tm.k
                row.append(np.where(np.isnan(x2), np.inf, np.sqrt(x2)))
            out.append(row)
    return out
