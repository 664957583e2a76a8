r"""Exact global checks of the thrust rate, body rate, angular acceleration and moments
(paper appendix "Flat Output Polynomial bounds").

Each physical quantity :math:`Q(t)` (a norm) is bounded, per segment and in local time, by
:math:`Q(t)^2 \le P(t) / F(t)^K`, where :math:`P` is a polynomial built *exactly* in rational
arithmetic from the trajectory's float coefficients and :math:`F = \lVert\mathbf f\rVert^2`,
:math:`\mathbf f = \mathbf a + g\mathbf e_3`. The limit :math:`Q < L` is then implied by the
polynomial inequality

.. math:: P(t) - L^2 F(t)^K < 0 \quad \forall t \in [0, T_i],

which is decided exactly (Bernstein coefficients with bisection, exact Sturm count as the last
resort, :mod:`avp_opt.bounds`). Multiplying through by :math:`F^K` needs no lower bound on the
thrust: :math:`P \ge 0`, so the strict inequality itself proves :math:`F > 0`. This module
therefore does **not** rely on the thrust check having run first.

Notation and flatness (Z-Y-X construction of conventions.md, paper eq. "R_des")
-------------------------------------------------------------------------------
:math:`n = \lVert\mathbf f\rVert` (m/s^2), :math:`\mathbf b_3 = \mathbf f/n`,
:math:`\mathbf c = \mathbf b_{2,des} = (-\sin\psi, \cos\psi, 0)`,
:math:`\mathbf x_c = \mathbf c\times\mathbf e_3 = (\cos\psi, \sin\psi, 0)`,
:math:`\mathbf b_1 = \mathbf c\times\mathbf b_3/\rho` with :math:`\rho = \lVert\mathbf c\times
\mathbf b_3\rVert`, :math:`\mathbf b_2 = \mathbf b_3\times\mathbf b_1`,
:math:`\dot{\mathbf R} = \mathbf R\hat{\boldsymbol\Omega}`, :math:`\tau = m n`.
:math:`\mathbf j, \mathbf s` are jerk and snap. In the orthonormal frame
:math:`(\mathbf x_c, \mathbf c, \mathbf e_3)`,
:math:`\mathbf b_3 = \xi\mathbf x_c + \kappa\mathbf c + b_{3z}\mathbf e_3` and
:math:`\rho^2 = 1 - \kappa^2 = \xi^2 + b_{3z}^2`; with Euler angles :math:`\rho = \cos\phi`
(roll), :math:`\kappa = -\sin\phi`, :math:`b_{3z} = \cos\theta\cos\phi`. Consequently
:math:`|\kappa|/\rho = |\tan\phi|`, :math:`|\xi|/\rho \le 1` and :math:`|b_{3z}|/\rho \le 1`.

Exact flatness relations (derived here, all verified against the chain-rule closed form
:func:`dynamic_quantities` and against finite differences of :math:`\mathbf R(t)` in the tests):

* :math:`\dot\tau = m\,\mathbf b_3\cdot\mathbf j`; :math:`\dot n = \mathbf b_3\cdot\mathbf j`.
* :math:`\dot{\mathbf b}_3 = \mathbf j_\perp/n = \omega_2\mathbf b_1 - \omega_1\mathbf b_2`
  with :math:`\mathbf j_\perp = \mathbf j - (\mathbf b_3\cdot\mathbf j)\mathbf b_3`, so
  :math:`\omega_1 = -\mathbf b_2\cdot\mathbf j/n`, :math:`\omega_2 = \mathbf b_1\cdot\mathbf j/n`
  (eq. "w12b12 def", :math:`m/\tau = 1/n`) and

  .. math:: W := \omega_1^2 + \omega_2^2 = \frac{\lVert\mathbf j_\perp\rVert^2}{n^2}
            = \frac{F\,\lVert\mathbf j\rVert^2 - (\mathbf f\cdot\mathbf j)^2}{F^2}
            \le \frac{\lVert\mathbf j\rVert^2}{F}.

* Differentiating :math:`\mathbf b_1\cdot\mathbf c = 0` once, with
  :math:`\dot{\mathbf b}_1 = \omega_3\mathbf b_2 - \omega_2\mathbf b_3`,
  :math:`\dot{\mathbf c} = -\dot\psi\,\mathbf x_c`, :math:`\mathbf b_2\cdot\mathbf c = \rho`,
  :math:`\mathbf b_1\cdot\mathbf x_c = b_{3z}/\rho`:

  .. math:: \omega_3 = \frac{\kappa}{\rho}\,\omega_2 + \frac{b_{3z}}{\rho^2}\,\dot\psi
            = -\tan\phi\,\omega_2 + \frac{\cos\theta}{\cos\phi}\dot\psi ,

  which is the paper's eq. "omega_3orig def" (correct).
* Differentiating twice (:math:`\ddot{\mathbf c} = -\ddot\psi\,\mathbf x_c - \dot\psi^2\mathbf c`,
  :math:`\mathbf b_2\cdot\mathbf x_c = -\kappa\xi/\rho`):

  .. math:: \dot\omega_3 = \frac{\kappa}{\rho}\dot\omega_2 - \frac{\kappa}{\rho}\omega_1\omega_3
            - \omega_1\omega_2 - 2\dot\psi\,\omega_3\frac{\kappa\xi}{\rho^2}
            - 2\dot\psi\,\omega_2\frac{\xi}{\rho} + \ddot\psi\,\frac{b_{3z}}{\rho^2}.

* Differentiating :math:`\omega_{1,2}`:
  :math:`(\dot\omega_1, \dot\omega_2) = \frac1n(-\mathbf b_2\cdot\mathbf s, \mathbf b_1\cdot
  \mathbf s) - \frac{2\dot n}{n}(\omega_1, \omega_2) + \omega_3(\omega_2, -\omega_1)`; mapped to
  the world vector :math:`x_2\mathbf b_1 - x_1\mathbf b_2` (an isometry of the body 1-2 plane)
  this is :math:`\mathbf s_\perp/n - 2\dot n\,\mathbf j_\perp/n^2 - \omega_3\,\mathbf b_3\times
  \mathbf j_\perp/n`.

Roll precondition (eq. "roll_limit")
------------------------------------
The construction is singular at :math:`\rho = 0` (:math:`\mathbf b_{2,des}\parallel\mathbf b_3`,
roll :math:`\pm 90` deg). The rate bounds below use a constant :math:`\sigma` with
:math:`\rho(t) > \sigma` on the segment; write :math:`\alpha = \sqrt{1-\sigma^2}/\sigma
\ge |\tan\phi|`. :math:`\sigma^2` is picked per segment (0.99, 0.9 or 0.5 times the smallest
sampled :math:`\rho^2`, rounded down to a short dyadic rational) and the precondition is
**proved** exactly, never assumed: :math:`\rho^2 F = f_z^2 + (\mathbf x_c\cdot\mathbf f)^2`
involves :math:`\cos\psi, \sin\psi`, so on a time piece the yaw polynomial is enclosed in
:math:`[\psi_-, \psi_+]` (its Bernstein coefficients), a dyadic :math:`\psi_0` near the middle is
chosen, :math:`\mathbf w \approx (\cos\psi_0, \sin\psi_0)` is computed by the Taylor series in
rationals with a rigorous remainder :math:`\epsilon`, and
:math:`\lVert\mathbf x_c(\psi(t)) - \mathbf w\rVert \le E = \max|\psi - \psi_0| + 2\epsilon`
(chord :math:`\le` arc). From :math:`(A+B)^2 \ge (1-\lambda)A^2 - (1/\lambda - 1)B^2`,
:math:`0 < \lambda \le 1/2`,

.. math:: f_z^2 + (1-\lambda)(\mathbf w\cdot\mathbf f_h)^2 - (1/\lambda - 1)E^2
          \lVert\mathbf f_h\rVert^2 - \sigma^2 F > 0

is a polynomial sufficient condition for :math:`\rho^2 > \sigma^2`; pieces are bisected (new
yaw enclosure) until it is proved, or the check reports ``satisfied=False``. The paper instead
*assumes* :math:`|\phi| \le \pi/4`, i.e. :math:`\sigma^2 = 1/2`.

The bounds implemented
----------------------
With :math:`\beta = |\dot\psi|/\sigma` (from :math:`|b_{3z}|/\rho^2 \le 1/\rho`), all terms
below are of the form :math:`c\sqrt{p(t)}/n^k`, :math:`p` an exact polynomial. A sum of such
terms is squared with Cauchy-Schwarz, :math:`(\sum_i x_i)^2 \le (\sum_i w_i)\sum_i x_i^2/w_i`,
for any positive rational weights (chosen from samples so that the inequality is nearly tight at
the worst time); this keeps everything polynomial.

1. Thrust rate, eq. "thrust_rate_bound" (true): :math:`\dot\tau^2 = m^2(\mathbf b_3\cdot
   \mathbf j)^2 \le m^2\lVert\mathbf j\rVert^2`.
2. Body rate: :math:`|\omega_3| \le \alpha|\omega_2| + \beta`, and the worst split of
   :math:`W` between :math:`\omega_1, \omega_2` puts it all on :math:`\omega_2`:

   .. math:: \lVert\boldsymbol\Omega\rVert^2 \le W + (\alpha\sqrt W + \beta)^2,
             \quad W \text{ exact as above}.

3. Angular acceleration: the world form of :math:`(\dot\omega_1, \dot\omega_2)` is
   :math:`\mathbf X/n - \omega_3\,\mathbf b_3\times\mathbf j_\perp/n` with
   :math:`\mathbf X = \mathbf s_\perp - 2\dot n\,\mathbf j_\perp/n` (kept whole: its two parts
   largely cancel on real trajectories), and exactly

   .. math:: \frac{\lVert\mathbf X\rVert^2}{n^2} = \frac{Z}{F^4},\quad
             Z = F^2\big(F\lVert\mathbf s\rVert^2 - (\mathbf f\cdot\mathbf s)^2\big)
             - 4F(\mathbf f\cdot\mathbf j)\big(F\,\mathbf s\cdot\mathbf j
             - (\mathbf f\cdot\mathbf s)(\mathbf f\cdot\mathbf j)\big)
             + 4(\mathbf f\cdot\mathbf j)^2\big(F\lVert\mathbf j\rVert^2
             - (\mathbf f\cdot\mathbf j)^2\big).

   With :math:`|\omega_3|\sqrt W \le \alpha W + \beta\sqrt W`:

   .. math:: \lVert(\dot\omega_1, \dot\omega_2)\rVert \le A :=
             \frac{\lVert\mathbf X\rVert}{n} + \alpha W + \beta\sqrt W .

   In the :math:`\dot\omega_3` formula, :math:`|\kappa|/\rho \le \alpha`,
   :math:`|\xi|/\rho \le 1`, :math:`|b_{3z}|/\rho^2 \le 1/\sigma`,
   :math:`|\omega_1\omega_2| \le W/2`, :math:`|\omega_{1,2}| \le \sqrt W` and
   :math:`1 + \alpha^2 = 1/\sigma^2` give :math:`|\dot\omega_3| \le \alpha A + R` with

   .. math:: R = \frac{W}{2\sigma^2}
             + \Big(\frac{\alpha}{\sigma} + \frac{2}{\sigma^2}\Big)|\dot\psi|\sqrt W
             + \frac{2\alpha}{\sigma}\dot\psi^2 + \frac{|\ddot\psi|}{\sigma},

   and, the worst case putting all of :math:`A` on :math:`\dot\omega_2`,
   :math:`\lVert\dot{\boldsymbol\Omega}\rVert^2 \le A^2 + (\alpha A + R)^2`.
4. Moments, eq. "moment_det" :math:`\mathbf M = \mathbf J\dot{\boldsymbol\Omega} +
   \boldsymbol\Omega\times\mathbf J\boldsymbol\Omega`, :math:`\mathbf J = \mathrm{diag}(J_1, J_2,
   J_3)`: :math:`\lVert\mathbf J\dot{\boldsymbol\Omega}\rVert^2 \le J_{12}^2 A^2 +
   J_3^2(\alpha A + R)^2` (:math:`J_{12} = \max(J_1, J_2)`). Since
   :math:`\boldsymbol\Omega\times\mathbf J\boldsymbol\Omega = ((J_3-J_2)\omega_2\omega_3,
   (J_1-J_3)\omega_3\omega_1, (J_2-J_1)\omega_1\omega_2)`,

   .. math:: \lVert\boldsymbol\Omega\times\mathbf J\boldsymbol\Omega\rVert \le
             D_3|\omega_3|\sqrt W + \tfrac12|J_2 - J_1|W \le C :=
             \big(D_3\alpha + \tfrac12|J_2 - J_1|\big)W + D_3\beta\sqrt W,

   :math:`D_3 = \max(|J_3-J_2|, |J_3-J_1|)`; and
   :math:`\lVert\mathbf M\rVert^2 \le (\lVert\mathbf J\dot{\boldsymbol\Omega}\rVert + C)^2 \le
   \lVert\mathbf J\dot{\boldsymbol\Omega}\rVert^2/\theta + C^2/(1-\theta)` for any
   :math:`0 < \theta < 1` (chosen from samples).

   (The simpler constant bound :math:`\lVert\boldsymbol\Omega\times\mathbf J\boldsymbol\Omega
   \rVert \le \tfrac12(J_{max} - J_{min})\lVert\boldsymbol\Omega\rVert^2` is also true and sharp,
   because :math:`\boldsymbol\Omega\times\mathbf J\boldsymbol\Omega = \boldsymbol\Omega\times
   (\mathbf J - \bar J\mathbf I)\boldsymbol\Omega` for :math:`\bar J = (J_{max}+J_{min})/2`;
   :math:`(J_{max} - J_{min})\lVert\boldsymbol\Omega\rVert^2` is true but twice too loose. For
   :math:`J_1 = J_2` (the usual quadrotor) :math:`C` is never larger, by AM-GM on
   :math:`D_3|\omega_3|\sqrt W`; for :math:`J_1 \ne J_2` either may be smaller. :math:`C` also
   avoids an :math:`\omega_3^2`, i.e. :math:`\dot\psi^4`, term.)

Degrees: for a degree-9 spline the checked polynomials :math:`P - L^2F^K` have degree 12
(thrust rate), 44 (body rate) and 88 (angular acceleration, moment); 28, 56, 56 with constant
yaw. Floats are never used to evaluate these expanded polynomials (they cancel
catastrophically): reports and the choice of weights use the vector formulas term by term.

What is wrong in the paper's appendix
-------------------------------------
* eq. "w12 bound" :math:`\omega_1^2+\omega_2^2 \le 2(m/\tau)\lVert\mathbf j\rVert^2` is not
  dimensionally consistent (rad^2/s^2 against m/s^4); the true bound is
  :math:`\lVert\mathbf j\rVert^2/n^2`, and the printed one fails whenever :math:`n < 1/2` m/s^2
  with jerk normal to the thrust (near free fall: :math:`n = 0.2`, :math:`\mathbf j \perp
  \mathbf b_3` gives :math:`W = 25\lVert\mathbf j\rVert^2` against
  :math:`10\lVert\mathbf j\rVert^2`).
* eq. "w3_2_ref" :math:`\omega_3^2 \le \frac12(\dot\psi\cos\theta - \omega_2\sin\phi)^2` has
  the factor upside down: :math:`\omega_3^2 = (\cdot)^2/\cos^2\phi \ge (\cdot)^2`, and
  :math:`|\phi| \le \pi/4` gives the factor 2. It fails for every :math:`\omega_3 \ne 0`; so do
  eqs. "w3_bound" and "omega_bound" (pure yaw spin at hover, :math:`\dot\psi = 10` rad/s:
  :math:`\lVert\boldsymbol\Omega\rVert^2 = 100` against :math:`52.5`). Their
  :math:`|x| \le 0.1x^2 + 2.5` is true but unit dependent.
* eq. "second order translational" is correct; in the solved form the :math:`\omega_3` term's
  first row has the wrong sign (:math:`+\omega_3\omega_2` is right, norms are unaffected).
  eq. "w12_dot" again has :math:`m/\tau` for :math:`(m/\tau)^2`, and its terms
  :math:`4 m\dot\tau\lVert\mathbf j\rVert^2/\tau^2` and
  :math:`m\omega_3\lVert\mathbf j\rVert^2/\tau` are unsquared and signed (negative when
  :math:`\dot\tau < 0` or :math:`\omega_3 < 0`).
* eq. "omega_3dotorig def" drops :math:`\dot\phi` in :math:`\omega_3\dot\phi\tan\phi` (it writes
  :math:`\omega_3\tan\phi`, rad/s added to rad/s^2). eq. "omega_3dot bound" uses
  :math:`\sqrt2/2` where dividing by :math:`\cos\phi \ge \sqrt2/2` gives :math:`\sqrt2`, and adds
  :math:`|\omega_3|`; it fails e.g. at hover with :math:`\dot\psi = 0`, :math:`\ddot\psi = 1`
  rad/s^2: :math:`\dot\omega_3 = 1 > 0.707`.
* eq. "omega_bound_dot" adds the bound :math:`F` of a squared quantity to the square
  :math:`G^2` (consistent), but :math:`F` and :math:`G` are the flawed bounds above.
* In "Moments", :math:`\mathbf J = \mathrm{diag}(I_{xx}^2, \ldots)` squares the inertias;
  eq. "cross_bound" is a componentwise vector inequality with signed entries
  :math:`I_{zz} - I_{yy}` (a negative entry flips it) built on the flawed :math:`\omega` bounds;
  eq. "moment_bound" adds :math:`\mathbf J H` with :math:`H` a bound on the *squared* angular
  velocity (eq. "omega_bound", not even the acceleration) to an unsquared :math:`K`. None of these
  is a valid bound as printed; the bounds of this module are derived above instead.

Entry points: :func:`check_dynamics` (the exact check), :func:`dynamic_quantities` (the true
quantities, closed form, for reports and tests) and :func:`bound_polynomial` (the bound itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from numpy.polynomial import polynomial as npoly

from .bounds import bernstein_coefficients, check_upper_bound, poly_eval_exact
from .scenario import G, Vehicle
from .trajectory import Trajectory

__all__ = [
    "QUANTITIES",
    "DynamicLimits",
    "DynamicCheck",
    "BoundPolynomial",
    "check_dynamics",
    "dynamic_quantities",
    "bound_polynomial",
]

QUANTITIES = ("thrust_rate", "body_rate", "angular_accel", "moment")
"""Names of the checked quantities, in the order :func:`check_dynamics` reports them."""

_SIGMA_FACTORS = (0.99, 0.9, 0.5)
_ROLL_DEPTH = 8  # bisection depth of the roll-precondition proof
_PIECES = 160  # Bernstein evaluations before the exact Sturm fallback

Poly = list[Fraction]


# --------------------------------------------------------------------------------------------
# public data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DynamicLimits:
    """Limits on the derived dynamic quantities; ``None`` means "not checked".

    Attributes
    ----------
    thrust_rate_max : float or None
        Largest :math:`|\\dot\\tau|`, N/s.
    body_rate_max : float or None
        Largest :math:`\\lVert\\boldsymbol\\Omega\\rVert`, rad/s.
    angular_accel_max : float or None
        Largest :math:`\\lVert\\dot{\\boldsymbol\\Omega}\\rVert`, rad/s^2.
    moment_max : float or None
        Largest :math:`\\lVert\\mathbf M\\rVert`, N m.
    """

    thrust_rate_max: float | None = None
    body_rate_max: float | None = None
    angular_accel_max: float | None = None
    moment_max: float | None = None

    def items(self) -> list[tuple[str, float]]:
        """``(quantity, limit)`` for every limit that is set, in :data:`QUANTITIES` order.

        Raises
        ------
        ValueError
            If a set limit is not a finite positive number.
        """
        out = []
        for name, value in zip(
            QUANTITIES,
            (self.thrust_rate_max, self.body_rate_max, self.angular_accel_max, self.moment_max),
            strict=True,
        ):
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} limit must be a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} limit must be finite and > 0, got {value!r}")
            out.append((name, float(value)))
        return out


@dataclass(frozen=True)
class DynamicCheck:
    """Outcome of one quantity's check on one segment.

    Attributes
    ----------
    quantity : str
        ``"thrust_rate"`` (N/s), ``"body_rate"`` (rad/s), ``"angular_accel"`` (rad/s^2) or
        ``"moment"`` (N m).
    segment : int
        Segment index.
    satisfied : bool
        True iff it was PROVED exactly that the quantity stays strictly below ``limit`` on the
        whole closed segment (a sufficient condition: False may be conservative).
    limit : float
        The limit, in the quantity's unit.
    sampled_max : float
        Largest true value on the sampling grid (closed-form flatness, floats; reports only).
    bound_max : float
        Largest value of the polynomial bound on the same grid (``>= sampled_max``).
    detail : str
        ``"proved"``, ``"limit exceeded"`` (the sampled true value reaches the limit),
        ``"bound exceeds limit"`` (the true value may be below, the bound is not) or
        ``"roll precondition not proved"``.
    """

    quantity: str
    segment: int
    satisfied: bool
    limit: float
    sampled_max: float
    bound_max: float
    detail: str = ""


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
# exact polynomial helpers (ascending Fraction coefficients)
# --------------------------------------------------------------------------------------------


def _trim(a: Poly) -> Poly:
    while len(a) > 1 and a[-1] == 0:
        a.pop()
    return a


def _add(*ps: Poly) -> Poly:
    out = [Fraction(0)] * max(len(p) for p in ps)
    for p in ps:
        for k, c in enumerate(p):
            out[k] += c
    return _trim(out)


def _scale(p: Poly, c: Fraction) -> Poly:
    return _trim([c * x for x in p])


def _mul(a: Poly, b: Poly) -> Poly:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return _trim(out)


def _pow(p: Poly, k: int) -> Poly:
    out: Poly = [Fraction(1)]
    for _ in range(k):
        out = _mul(out, p)
    return out


def _der(p: Poly, order: int = 1) -> Poly:
    for _ in range(order):
        p = [k * p[k] for k in range(1, len(p))] or [Fraction(0)]
    return _trim(list(p))


def _dot(u: list[Poly], v: list[Poly]) -> Poly:
    return _add(*(_mul(a, b) for a, b in zip(u, v, strict=True)))


def _is_zero(p: Poly | tuple[Fraction, ...]) -> bool:
    return all(c == 0 for c in p)


def _floats(p: Poly | tuple[Fraction, ...]) -> np.ndarray:
    return np.array([float(c) for c in p], dtype=float)


def _dyadic(x: float, bits: int = 12, up: bool = False) -> Fraction:
    """A positive dyadic rational with ``bits`` mantissa bits, rounded down (or up)."""
    m, e = math.frexp(x)
    q = (math.ceil if up else math.floor)(m * (1 << bits))
    return Fraction(q) * Fraction(2) ** (e - bits)


# --------------------------------------------------------------------------------------------
# exact decisions
# --------------------------------------------------------------------------------------------


def _prove_negative(
    h: Poly,
    lo: Fraction,
    hi: Fraction,
    pieces: int = _PIECES,
    exact_fallback: bool = True,
    hint: Fraction | None = None,
) -> bool:
    """Prove :math:`h(t) < 0` on the closed ``[lo, hi]`` exactly; False if not proved.

    An exact value :math:`h \\ge 0` at ``hint`` or at the worst float sample disproves at once;
    then Bernstein coefficients on a bisection tree (each piece proved by the convex-hull
    property, an exact end-point value >= 0 disproves), then, if ``pieces`` evaluations did not
    settle it, the exact Sturm decision of :func:`avp_opt.bounds.check_upper_bound` on the whole
    interval (or False if ``exact_fallback`` is off).
    """
    if _is_zero(h):
        return False
    if hint is not None and poly_eval_exact(h, min(max(hint, lo), hi)) >= 0:
        return False
    ts = np.linspace(float(lo), float(hi), 65)
    with np.errstate(all="ignore"):
        vals = npoly.polyval(ts, _floats(h))
    if np.any(np.isfinite(vals)) and np.nanmax(vals) >= 0:
        t = min(max(Fraction(float(ts[int(np.nanargmax(vals))])), lo), hi)
        if poly_eval_exact(h, t) >= 0:
            return False
    stack = [(lo, hi)]
    used = 0
    while stack:
        if used >= pieces:
            if not exact_fallback:
                return False
            return check_upper_bound(h, 0, lo, hi).satisfied
        a, b = stack.pop()
        beta = bernstein_coefficients(h, a, b)
        used += 1
        if beta[0] >= 0 or beta[-1] >= 0:
            return False
        if max(beta) < 0:
            continue
        mid = (a + b) / 2
        stack.extend([(mid, b), (a, mid)])
    return True


def _cos_sin(x: Fraction) -> tuple[Fraction, Fraction, Fraction]:
    """Rationals ``c, s`` and ``err`` with ``|cos x - c| <= err`` and ``|sin x - s| <= err``.

    Taylor polynomials of degree ``K`` with the Lagrange remainder ``|x|^(K+1)/(K+1)!`` (every
    derivative of cos and sin is bounded by 1), ``K`` the first degree where it is below
    2^-62; then rounding down to a 2^-62 grid (error below 2^-62 more).
    """
    c = s = Fraction(0)
    term = Fraction(1)  # x^k / k!
    tol = Fraction(1, 1 << 62)
    k = 0
    while True:
        sign = 1 if k % 4 in (0, 1) else -1
        if k % 2 == 0:
            c += sign * term
        else:
            s += sign * term
        term = term * x / (k + 1)
        k += 1
        rem = abs(term)  # |x|^(K+1) / (K+1)! with K = k - 1
        if rem <= tol:
            break
    grid = 1 << 62
    c_r = Fraction(math.floor(c * grid), grid)
    s_r = Fraction(math.floor(s * grid), grid)
    return c_r, s_r, rem + Fraction(1, grid)


# --------------------------------------------------------------------------------------------
# per-segment exact data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Segment:
    T: Fraction
    f: list[Poly]
    j: list[Poly]
    s: list[Poly]
    psi: Poly
    dpsi: Poly
    ddpsi: Poly
    F: Poly  # |f|^2
    JJ: Poly  # |j|^2
    FJ: Poly  # f.j = n ndot
    Jp: Poly  # F |j|^2 - (f.j)^2 = F^2 W
    Xn: Poly  # F^4 |X|^2 / n^2, X = s_perp - 2 ndot j_perp / n
    Fh: Poly  # fx^2 + fy^2
    coeffs: np.ndarray  # float coefficients (4, N+1)

    def base(self, name: str) -> Poly:
        """Exact base polynomial ``name`` (one of :data:`_BASES`)."""
        if name == "dp2":
            return _mul(self.dpsi, self.dpsi)
        if name == "ddp2":
            return _mul(self.ddpsi, self.ddpsi)
        return {"JJ": self.JJ, "Jp": self.Jp, "Xn": self.Xn}[name]


def _segment(traj: Trajectory, seg: int) -> _Segment:
    c = [[Fraction(float(v)) for v in traj.coeffs[seg, axis]] for axis in range(4)]
    pos = [_trim(list(p)) for p in c[:3]]
    f = [_der(p, 2) for p in pos]
    f[2] = _add(f[2], [Fraction(G)])
    j = [_der(p, 3) for p in pos]
    s = [_der(p, 4) for p in pos]
    F = _dot(f, f)
    JJ = _dot(j, j)
    fj = _dot(f, j)
    fs = _dot(f, s)
    jp = _add(_mul(F, JJ), _scale(_mul(fj, fj), Fraction(-1)))
    # F^3 |X|^2 = F^2 (F|s|^2 - (f.s)^2) - 4 F (f.j) (F s.j - (f.s)(f.j)) + 4 (f.j)^2 Jp
    xn = _add(
        _mul(_mul(F, F), _add(_mul(F, _dot(s, s)), _scale(_mul(fs, fs), Fraction(-1)))),
        _scale(
            _mul(_mul(F, fj), _add(_mul(F, _dot(s, j)), _scale(_mul(fs, fj), Fraction(-1)))),
            Fraction(-4),
        ),
        _scale(_mul(_mul(fj, fj), jp), Fraction(4)),
    )
    return _Segment(
        T=Fraction(float(traj.durations[seg])),
        f=f,
        j=j,
        s=s,
        psi=_trim(list(c[3])),
        dpsi=_der(c[3], 1),
        ddpsi=_der(c[3], 2),
        F=F,
        JJ=JJ,
        FJ=fj,
        Jp=jp,
        Xn=xn,
        Fh=_add(_mul(f[0], f[0]), _mul(f[1], f[1])),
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


# --------------------------------------------------------------------------------------------
# roll precondition
# --------------------------------------------------------------------------------------------


def _roll_condition(sg: _Segment, sigma2: Fraction, lo: Fraction, hi: Fraction) -> Poly:
    """A polynomial whose positivity on ``[lo, hi]`` implies :math:`\\rho^2 > \\sigma^2` there
    (module notes, "Roll precondition")."""
    beta = bernstein_coefficients(sg.psi, lo, hi)
    pmin, pmax = min(beta), max(beta)
    x0 = Fraction(round((pmin + pmax) / 2 * (1 << 30)), 1 << 30)
    cw, sw, err = _cos_sin(x0)
    e = max(pmax - x0, x0 - pmin) + 2 * err
    wf = _add(_scale(sg.f[0], cw), _scale(sg.f[1], sw))
    fz2 = _mul(sg.f[2], sg.f[2])
    if e == 0:
        return _add(fz2, _mul(wf, wf), _scale(sg.F, -sigma2))
    lam = min(Fraction(1, 2), e)
    return _add(
        fz2,
        _scale(_mul(wf, wf), 1 - lam),
        _scale(sg.Fh, -(1 / lam - 1) * e * e),
        _scale(sg.F, -sigma2),
    )


def _prove_roll(sg: _Segment, sigma2: Fraction, lo: Fraction, hi: Fraction, depth: int) -> bool:
    cond = _roll_condition(sg, sigma2, lo, hi)
    if _prove_negative(_scale(cond, Fraction(-1)), lo, hi, pieces=24, exact_fallback=False):
        return True
    if depth <= 0:
        return False
    mid = (lo + hi) / 2
    return _prove_roll(sg, sigma2, lo, mid, depth - 1) and _prove_roll(
        sg, sigma2, mid, hi, depth - 1
    )


def _choose_sigma2(sg: _Segment, rho2_min: float) -> tuple[Fraction | None, bool]:
    """The largest candidate :math:`\\sigma^2` for which :math:`\\rho^2 > \\sigma^2` is proved,
    or the smallest candidate and False."""
    if not (math.isfinite(rho2_min) and rho2_min > 0):
        return None, False
    cands = [_dyadic(fac * min(rho2_min, 1.0)) for fac in _SIGMA_FACTORS]
    for s2 in cands:
        if _prove_roll(sg, s2, Fraction(0), sg.T, _ROLL_DEPTH):
            return s2, True
    return cands[-1], False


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
                    if c2 != 0 and not any(_is_zero(base[f]) for f in fac)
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
    fpow = [_pow(sg.F, i) for i in range(big_k + 1)]
    products: dict[tuple[str, ...], Poly] = {}
    parts: list[Poly] = [[Fraction(0)]]
    for g, ws in zip(groups, weights, strict=True):
        wsum = sum(ws, Fraction(0))
        for tm, w in zip(g, ws, strict=True):
            if tm.factors not in products:
                prod: Poly = [Fraction(1)]
                for name in tm.factors:
                    prod = _mul(prod, base[name])
                products[tm.factors] = prod
            num = _mul(products[tm.factors], fpow[big_k - tm.k])
            parts.append(_scale(num, wsum * tm.c2 / w))
    return BoundPolynomial(
        quantity=quantity,
        segment=seg,
        duration=float(sg.T),
        numerator=tuple(_add(*parts)),
        power=big_k,
        thrust_sq=tuple(sg.F),
        sigma2=sigma2,
        roll_proved=roll_proved,
        groups=tuple(tuple(g) for g in groups),
        weights=tuple(tuple(w) for w in weights),
        coeffs=sg.coeffs,
    )


# --------------------------------------------------------------------------------------------
# closed-form flatness (floats)
# --------------------------------------------------------------------------------------------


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

    def dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.sum(u * v, axis=-1, keepdims=True)

    with np.errstate(divide="ignore", invalid="ignore"):
        f = a + np.array([0.0, 0.0, G])
        n = np.linalg.norm(f, axis=-1, keepdims=True)
        b3 = f / n
        nd = dot(b3, j)
        b3d = (j - nd * b3) / n
        ndd = dot(b3d, j) + dot(b3, s)
        b3dd = (s - ndd * b3 - 2 * nd * b3d) / n
        cp, sp = np.cos(psi)[:, None], np.sin(psi)[:, None]
        zero = np.zeros_like(cp)
        c = np.concatenate([-sp, cp, zero], axis=-1)  # b2_des
        xc = np.concatenate([cp, sp, zero], axis=-1)  # c x e3
        cd = -dpsi[:, None] * xc
        cdd = -ddpsi[:, None] * xc - dpsi[:, None] ** 2 * c
        u = np.cross(c, b3)
        ud = np.cross(cd, b3) + np.cross(c, b3d)
        udd = np.cross(cdd, b3) + 2 * np.cross(cd, b3d) + np.cross(c, b3dd)
        rho = np.linalg.norm(u, axis=-1, keepdims=True)
        b1 = u / rho
        rhod = dot(b1, ud)
        b1d = (ud - rhod * b1) / rho
        rhodd = dot(b1d, ud) + dot(b1, udd)
        b1dd = (udd - rhodd * b1 - 2 * rhod * b1d) / rho
        b2 = np.cross(b3, b1)
        b2d = np.cross(b3d, b1) + np.cross(b3, b1d)
        b2dd = np.cross(b3dd, b1) + 2 * np.cross(b3d, b1d) + np.cross(b3, b1dd)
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
        mom = omd * jd + np.cross(om, om * jd)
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


# --------------------------------------------------------------------------------------------
# public checks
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
            h = _add(list(bp.numerator), _scale(_pow(list(bp.thrust_sq), bp.power), -lim2))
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
