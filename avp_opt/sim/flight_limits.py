r"""The actuator and rate limits of the simulated 250 g quadrotor: :data:`FLIGHT_LIMITS` and
:func:`with_flight_limits`.

The planner's default :class:`~avp_opt.scenario.Vehicle` leaves the body rate and the moments
unchecked (a scenario file that omits them keeps that meaning for ``avp-opt plan``). A real
vehicle cannot follow such plans: in ``make demo``'s episode the FoV-aware plan asked for a
moment of 0.33 N m, most of it about the yaw axis. The closed loop therefore flies a vehicle
with the limits below by default (:attr:`avp_opt.avp.settings.AvpSettings.flight_limits`):
the simulator saturates the moment and the commanded body rate at them, and every replan is
asked to respect them (sampled check, ``planner.dynamic_check = "sampled"``). A scenario's own
``[vehicle]`` values override each default.

The figures, for the default vehicle (0.25 kg, :math:`J = \mathrm{diag}(6, 6, 11)\cdot
10^{-4}` kg m^2, four rotors of :math:`f_{max} = \tau_{max}/4 = 1.75` N):

* **Rotor distance** :math:`\ell = 0.1` m from the centre, X frame: four motors of about 25 g at
  :math:`\ell` give :math:`J_{xx} \approx 4 \cdot 0.025 \cdot \ell^2/2 = 5\cdot 10^{-4}` kg m^2,
  most of the default :math:`J_{xx}`.
* **Roll and pitch moment** :math:`(\ell/\sqrt2)\,\min(\tau, 4 f_{max} - \tau)` at the total
  thrust :math:`\tau` (two rotors at zero, two carrying the thrust); at the hover thrust
  :math:`mg = 2.45` N that is 0.173 N m: ``moment_max`` = 0.17 N m (the norm, as the planner's
  appendix bound checks it).
* **Yaw moment** :math:`c\,\min(\tau, 4 f_{max} - \tau)` with the rotor's torque-to-thrust
  ratio :math:`c`. The Crazyflie 2.0's identified ratio is :math:`c = 5.96\cdot 10^{-3}` m on
  46 mm propellers (J. Förster, *System Identification of the Crazyflie 2.0 Nano Quadrocopter*,
  ETH Zürich, 2015); scaled with the propeller radius (:math:`c \propto R` at equal blade
  coefficients) to the 4-inch propellers of a 250 g vehicle, :math:`c \approx 0.013` m, and
  :math:`c\,mg = 0.032` N m: ``yaw_moment_max`` = 0.03 N m, a fifth of the roll authority.
* **Body rate** 15 rad/s (860 deg/s): the paper's platform flew perches at up to 750 deg/s
  (13.1 rad/s, Abstract); the limit leaves it 15 % above that. The controller clips its rate
  command :math:`\boldsymbol\Omega_c` to it, as a flight controller limits its rate set point.

Not modelled (noticed, left to a motor-level model): the thrust dependence of the authority (at
the touchdown thrust :math:`m\alpha = 1` N the roll authority is 0.07 N m and the yaw authority
0.013 N m), the coupling of the axes through the four rotor limits, and motor time constants.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..scenario import Scenario, Vehicle

__all__ = ["FLIGHT_LIMITS", "FlightLimits", "with_flight_limits", "flight_scenario"]


@dataclass(frozen=True)
class FlightLimits:
    """Default limits of the simulated vehicle (module docstring for the figures)."""

    moment_max: float = 0.17
    """Largest ``|M|``, N m (roll and pitch authority at the hover thrust)."""
    yaw_moment_max: float = 0.03
    """Largest ``|M_3|``, N m (rotor drag torque at the hover thrust)."""
    body_rate_max: float = 15.0
    """Largest commanded ``|Omega|``, rad/s."""


FLIGHT_LIMITS = FlightLimits()
"""The limits the closed loop flies with by default."""


def with_flight_limits(vehicle: Vehicle, limits: FlightLimits = FLIGHT_LIMITS) -> Vehicle:
    """``vehicle`` with every one of ``limits`` that it leaves unset (``None``) filled in; a
    value the vehicle sets is kept."""
    fill = {
        name: getattr(limits, name)
        for name in ("moment_max", "yaw_moment_max", "body_rate_max")
        if getattr(vehicle, name) is None
    }
    return dataclasses.replace(vehicle, **fill) if fill else vehicle


def flight_scenario(scenario: Scenario, limits: FlightLimits = FLIGHT_LIMITS) -> Scenario:
    """``scenario`` flown by the limited vehicle (:func:`with_flight_limits`)."""
    return scenario.replace(vehicle=with_flight_limits(scenario.vehicle, limits))
