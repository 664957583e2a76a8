"""Construction of the polynomial bounds :math:`Q^2 \\le P/F^K`: :class:`BoundPolynomial`,
the terms of each quantity's bound, the Cauchy-Schwarz weights and :func:`bound_polynomial`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..bounds import poly_eval_exact
from ..exact_poly import QPoly
from ..scenario import Vehicle
from ..trajectory import Trajectory
from .limits import QUANTITIES
from .quantities import _segment_quantities
from .rationals import _dyadic
from .roll import _choose_sigma2
from .segment import _BASES, _base_floats, _Segment, _segment, _Term, _term_values


@dataclass(frozen=True)
class BoundPolynomial:
    """The polynomial bound of one quantity on one segment: :math:`Q^2 \\le P / F^K`.

    Attributes
    ----------
    quantity : str
        One of :data:`QUANTITIES`.
    segment : int
        Segment index; times are local, s, on ``[0, duration]``.
    duration : float
        Segment duration, s.
    numerator : tuple of Fraction
        Exact ascending coefficients of :math:`P` (unit of the quantity squared times
        (m/s^2)^(2K)).
    power : int
        :math:`K`.
    thrust_sq : tuple of Fraction
        Exact coefficients of :math:`F = \\lVert\\mathbf a + g\\mathbf e_3\\rVert^2`, m^2/s^4.
    sigma2 : Fraction or None
        The roll constant :math:`\\sigma^2` the bound assumes (:math:`\\rho^2 > \\sigma^2`);
        ``None`` for the thrust rate, which needs none.
    roll_proved : bool
        Whether :math:`\\rho^2 > \\sigma^2` was proved exactly on the segment (always True for
        the thrust rate). The bound is valid wherever :math:`\\rho^2 \\ge \\sigma^2`.
    groups : tuple
        The terms, per Cauchy-Schwarz group; a term ``(c2, factors, k)`` means
        :math:`\\sqrt{c_2\\,p/F^k}` with :math:`p` the product of the named base polynomials:
        ``JJ`` :math:`= \\lVert\\mathbf j\\rVert^2`, ``Jp`` :math:`= F^2 W`, ``Xn``
        :math:`= F^4\\lVert\\mathbf X\\rVert^2/n^2`, ``dp2`` :math:`= \\dot\\psi^2`, ``ddp2``
        :math:`= \\ddot\\psi^2`.
    weights : tuple
        Positive rational Cauchy-Schwarz weights, same layout as ``groups``.
    coeffs : ndarray
        The segment's float coefficients ``(4, N+1)``, for :meth:`value`.
    """

    quantity: str
    segment: int
    duration: float
    numerator: tuple[Fraction, ...]
    power: int
    thrust_sq: tuple[Fraction, ...]
    sigma2: Fraction | None
    roll_proved: bool
    groups: tuple[tuple[_Term, ...], ...] = field(repr=False)
    weights: tuple[tuple[Fraction, ...], ...] = field(repr=False)
    coeffs: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((4, 1)))

    def value(self, t: float | np.ndarray) -> np.ndarray:
        """The bound on the quantity (not squared), at local times ``t`` (s), in floats.

        Evaluated term by term, :math:`\\sqrt{\\sum_g (\\sum_i w_i)\\sum_i x_i^2/w_i}`, which
        equals :math:`\\sqrt{P/F^K}`; each term is computed from the trajectory's own
        polynomials and vector projections (the expanded :math:`P` of degree up to ~90 would
        cancel catastrophically in floats). Infinite where :math:`F = 0`.
        """
        tt = np.asarray(t, dtype=float)
        if not self.groups:  # singular construction: no finite bound
            return np.full(tt.shape, np.inf)
        flat_t = tt.reshape(-1)
        xs = _term_values(self.groups, _base_floats(self.coeffs, flat_t))
        total = np.zeros_like(flat_t)
        for row, weights in zip(xs, self.weights, strict=True):
            wsum = float(sum(weights))
            for x, w in zip(row, weights, strict=True):
                total = total + wsum * x * x / float(w)
        return np.sqrt(total).reshape(tt.shape)

    def value_exact(self, t: Fraction) -> Fraction:
        """:math:`P(t)/F(t)^K` exactly (the squared bound) at a rational local time ``t``."""
        fv = poly_eval_exact(list(self.thrust_sq), t)
        return poly_eval_exact(list(self.numerator), t) / fv**self.power


# --------------------------------------------------------------------------------------------
# the terms of each bound
# --------------------------------------------------------------------------------------------


_RawTerm = tuple[Fraction, tuple[str, ...], int]


def _terms(quantity: str, vehicle: Vehicle, sigma2: Fraction | None) -> list[list[list[_RawTerm]]]:
    """The bound's terms ``(c2, factors, k)`` = :math:`\\sqrt{c_2\\,p/F^k}`, as parts of groups:
    :math:`Q \\le \\sum_m \\sqrt{\\sum_{g \\in m} (\\sum_{i \\in g} x_i)^2}` (module notes,
    "The bounds implemented"). Only the moment has two parts."""
    if quantity == "thrust_rate":
        return [[[(Fraction(vehicle.mass) ** 2, ("JJ",), 0)]]]
    if sigma2 is None:
        raise ValueError(f"{quantity} needs the roll constant sigma^2")
    one = Fraction(1)
    a2 = (1 - sigma2) / sigma2  # alpha^2
    is2 = 1 / sigma2  # 1/sigma^2
    if quantity == "body_rate":
        return [[[(one, ("Jp",), 2)], [(a2, ("Jp",), 2), (is2, ("dp2",), 0)]]]
    dp2_w = ("dp2", "Jp")  # (psidot sqrt W)^2 F^2
    w2 = ("Jp", "Jp")  # W^2 F^4
    a_terms = [
        (one, ("Xn",), 4),  # |X| / n = |s_perp - 2 ndot j_perp / n| / n
        (a2, w2, 4),  # alpha W
        (is2, dp2_w, 2),  # beta sqrt W
    ]
    r_terms = [
        (is2 * is2 / 4, w2, 4),  # W / (2 sigma^2)
        (a2 * is2, dp2_w, 2),  # (alpha/sigma) |psidot| sqrt W
        (4 * is2 * is2, dp2_w, 2),  # (2/sigma^2) |psidot| sqrt W
        (4 * a2 * is2, ("dp2", "dp2"), 0),  # (2 alpha/sigma) psidot^2
        (is2, ("ddp2",), 0),  # |psiddot| / sigma
    ]
    ar_terms = [(a2 * c, p, k) for c, p, k in a_terms] + r_terms  # alpha A + R
    if quantity == "angular_accel":
        return [[a_terms, ar_terms]]
    if quantity == "moment":
        j1, j2, j3 = (Fraction(float(x)) for x in vehicle.inertia)
        j12 = max(j1, j2)
        d3 = max(abs(j3 - j2), abs(j3 - j1))
        return [
            [  # |J Omegadot| <= sqrt((J12 A)^2 + (J3 (alpha A + R))^2)
                [(j12 * j12 * c, p, k) for c, p, k in a_terms],
                [(j3 * j3 * c, p, k) for c, p, k in ar_terms],
            ],
            [  # |Omega x J Omega|
                [
                    (d3 * d3 * a2, w2, 4),  # D3 alpha W
                    ((j2 - j1) ** 2 / 4, w2, 4),  # |J2 - J1| W / 2
                    (d3 * d3 * is2, dp2_w, 2),  # D3 beta sqrt W
                ]
            ],
        ]
    raise ValueError(f"unknown quantity {quantity!r}; known: {', '.join(QUANTITIES)}")


def _choose_weights(xs: list[list[np.ndarray]]) -> list[list[Fraction]]:
    """Cauchy-Schwarz weights from the sampled term values ``xs``: proportional to the terms at
    the time where the sharper (non-polynomial) bound :math:`\\sum_g(\\sum_i x_i)^2` is
    largest, then refined twice at the maximum of the resulting bound. Any positive weights
    give a valid bound; these make it nearly tight at the worst time."""
    xs = [[np.where(np.isfinite(x), x, 0.0) for x in g] for g in xs]

    def weights_at(i: int) -> list[list[float]]:
        return [[float(x[i]) + 1e-3 * float(np.max(x)) + 1e-300 for x in g] for g in xs]

    def cs_max(ws: list[list[float]]) -> tuple[float, int]:
        tot = np.zeros_like(xs[0][0])
        for g, w in zip(xs, ws, strict=True):
            sw = sum(w)
            for x, wi in zip(g, w, strict=True):
                tot = tot + sw * x * x / wi
        i = int(np.argmax(tot))
        return float(tot[i]), i

    sharp = np.zeros_like(xs[0][0])
    for row in xs:
        sharp = sharp + sum(row, np.zeros_like(sharp)) ** 2
    best_w = weights_at(int(np.argmax(sharp)))
    best, idx = cs_max(best_w)
    for _ in range(2):
        cand = weights_at(idx)
        val, idx = cs_max(cand)
        if val < best:
            best, best_w = val, cand
    return [[_dyadic(w) for w in g] for g in best_w]


def _build(
    quantity: str,
    seg: int,
    sg: _Segment,
    vehicle: Vehicle,
    sigma2: Fraction | None,
    roll_proved: bool,
    t: np.ndarray,
) -> BoundPolynomial:
    base = {name: sg.base(name) for name in _BASES}
    floats = _base_floats(sg.coeffs, t)
    parts_m = [
        [
            g2
            for g2 in (
                [
                    _Term(c2, fac, k)
                    for c2, fac, k in g
                    if c2 != 0 and not any(base[f].is_zero() for f in fac)
                ]
                for g in part
            )
            if g2
        ]
        for part in _terms(quantity, vehicle, sigma2)
    ]
    parts_m = [part for part in parts_m if part]
    groups: list[list[_Term]] = []
    if len(parts_m) == 1:
        groups = parts_m[0]
    elif parts_m:
        # (sum_m y_m)^2 <= sum_m y_m^2 / theta_m for theta_m > 0, sum theta_m <= 1
        ys = []
        for part in parts_m:
            sq = np.zeros_like(t)
            for row in _term_values(part, floats):
                sq = sq + sum(row, np.zeros_like(t)) ** 2
            ys.append(np.sqrt(np.where(np.isfinite(sq), sq, 0.0)))
        i = int(np.argmax(sum(ys, np.zeros_like(t))))
        raw = [float(y[i]) + 1e-3 * float(np.max(y)) + 1e-300 for y in ys]
        for part, r in zip(parts_m, raw, strict=True):
            theta = _dyadic(r / sum(raw))  # rounded down: sum(theta) <= 1
            groups.extend([_Term(tm.c2 / theta, tm.factors, tm.k) for tm in g] for g in part)
    if not groups:  # Q == 0 identically
        groups = [[_Term(Fraction(0), (), 0)]]
    weights = _choose_weights(_term_values(groups, floats))
    big_k = max(tm.k for g in groups for tm in g)
    fpow = [sg.F**i for i in range(big_k + 1)]
    products: dict[tuple[str, ...], QPoly] = {}
    numerator = QPoly()
    for g, ws in zip(groups, weights, strict=True):
        wsum = sum(ws, Fraction(0))
        for tm, w in zip(g, ws, strict=True):
            if tm.factors not in products:
                prod = QPoly([1])
                for name in tm.factors:
                    prod = prod * base[name]
                products[tm.factors] = prod
            num = products[tm.factors] * fpow[big_k - tm.k]
            numerator = numerator + num * (wsum * tm.c2 / w)
    return BoundPolynomial(
        quantity=quantity,
        segment=seg,
        duration=float(sg.T),
        numerator=numerator.coeffs,
        power=big_k,
        thrust_sq=sg.F.coeffs,
        sigma2=sigma2,
        roll_proved=roll_proved,
        groups=tuple(tuple(g) for g in groups),
        weights=tuple(tuple(w) for w in weights),
        coeffs=sg.coeffs,
    )


# --------------------------------------------------------------------------------------------
# bound on one segment
# --------------------------------------------------------------------------------------------


def _grid(T: float, samples: int) -> np.ndarray:
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    return np.linspace(0.0, T, samples)


def _sigma_for(sg: _Segment, q: dict[str, np.ndarray]) -> tuple[Fraction | None, bool]:
    rho2 = np.asarray(q["roll_cos_sq"])
    rho2_min = float(np.min(rho2)) if np.all(np.isfinite(rho2)) else math.nan
    return _choose_sigma2(sg, rho2_min)


def _bound_for(
    quantity: str,
    seg: int,
    sg: _Segment,
    vehicle: Vehicle,
    t: np.ndarray,
    sigma: tuple[Fraction | None, bool],
) -> BoundPolynomial:
    if quantity == "thrust_rate":
        return _build(quantity, seg, sg, vehicle, None, True, t)
    sigma2, proved = sigma
    if sigma2 is None:  # singular on the grid: no finite bound
        return BoundPolynomial(
            quantity, seg, float(sg.T), (Fraction(1),), 1, (Fraction(0),), None, False, (), ()
        )
    return _build(quantity, seg, sg, vehicle, sigma2, proved, t)


def bound_polynomial(
    traj: Trajectory, vehicle: Vehicle, segment: int, quantity: str, samples: int = 201
) -> BoundPolynomial:
    """The polynomial bound :math:`Q^2 \\le P/F^K` of ``quantity`` on ``segment``.

    For the rate quantities the roll constant :math:`\\sigma^2` is chosen from ``samples``
    sample points and :math:`\\rho^2 > \\sigma^2` is proved exactly (``roll_proved``); the
    Cauchy-Schwarz weights are chosen on the same grid. Neither choice affects validity, only
    tightness (module notes). If the construction is singular on the grid the result has no
    terms and :meth:`BoundPolynomial.value` is infinite.

    Parameters
    ----------
    traj : Trajectory
        Flat-output spline.
    vehicle : Vehicle
        Mass (kg) and diagonal inertia (kg m^2).
    segment : int
        Segment index, ``0 <= segment < len(traj.durations)``.
    quantity : str
        One of :data:`QUANTITIES`.
    samples : int, default 201
        Grid size on the segment.

    Returns
    -------
    BoundPolynomial
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; known: {', '.join(QUANTITIES)}")
    if isinstance(segment, bool) or not 0 <= segment < len(traj.durations):
        raise ValueError(f"segment {segment} out of range 0..{len(traj.durations) - 1}")
    sg = _segment(traj, segment)
    t = _grid(float(sg.T), samples)
    sigma: tuple[Fraction | None, bool] = (None, True)
    if quantity != "thrust_rate":
        sigma = _sigma_for(sg, _segment_quantities(traj, segment, vehicle, t))
    return _bound_for(quantity, segment, sg, vehicle, t, sigma)
