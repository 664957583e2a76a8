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

from .check import check_dynamics
from .construction import BoundPolynomial, bound_polynomial
from .limits import QUANTITIES, SAMPLED_QUANTITIES, DynamicCheck, DynamicLimits
from .quantities import dynamic_quantities
from .rationals import _cos_sin as _cos_sin
from .roll import _prove_roll as _prove_roll
from .sampled import SAMPLE_STEP_S, check_limits, sample_dynamics
from .segment import _segment as _segment

__all__ = [
    "QUANTITIES",
    "SAMPLED_QUANTITIES",
    "SAMPLE_STEP_S",
    "check_limits",
    "sample_dynamics",
    "DynamicLimits",
    "DynamicCheck",
    "BoundPolynomial",
    "check_dynamics",
    "dynamic_quantities",
    "bound_polynomial",
]
