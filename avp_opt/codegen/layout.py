"""What the exported C library fixes at export time, and what it takes at run time.

A replanning step on a flight computer has fixed sizes: the polynomial degree ``N``, the number
of segments ``S`` and of FoV points ``n_p``, and the perching conditions that shape the QP's rows
are those of the scenario the library is exported from (:class:`ReplanLayout`). Everything the
AVP loop changes between calls is a run-time input (the fields of the generated
``avp_replan_input`` struct, :data:`avp_opt.codegen.interface.INPUT_FIELDS`):

* the start state (the anticipated state of eq. "anti"): position to snap, yaw to its second
  derivative;
* the pad pose: centre, inclination and azimuth (the estimate of the tag, paper section
  "Active Visual Perching"), and the velocity of a translating pad (m/s, world frame,
  constant; zero for a static pad): the step plans in the pad's frame as
  :func:`avp_opt.planner.plan` does (the start velocity relative to the pad, the pad at rest at
  its centre at the plan's start, the impact velocity relative to it) and returns the plan in
  the world frame. A rotating pad (``target.yaw_rate_deg``) is refused
  (:meth:`~avp_opt.scenario.Scenario.require_translating_pad`), as by the planner;
* the total duration ``T`` (a replan keeps the remaining time of the plan it replaces);
* the previous plan, to linearise the FoV constraint around (eq. "FoV linear"), and the time
  since its start at which the new plan starts;
* the vehicle's mass and thrust limits (checked by Algorithm "GBC", and free to change with the
  battery).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CodegenError
from ..scenario import Scenario
from ..spline_layout import CoefficientLayout
from .interface import INPUT_FIELDS

if TYPE_CHECKING:
    from ..trajectory import Trajectory

__all__ = [
    "REFERENCE_SOLVER",
    "ReplanLayout",
    "input_values",
    "layout_of",
    "reference_scenario",
]

REFERENCE_SOLVER = "proxsuite"
"""QP backend of the Python reference the C library is compared with (:func:`reference_scenario`,
:mod:`avp_opt.codegen.sqp_reference`), on purpose not the planner's default
(:data:`avp_opt.solvers.DEFAULT_SOLVER`, DAQP): the C library's solver is a dual active set
(Goldfarb-Idnani) like DAQP, so a reference of that family could share its failure modes, while
ProxSuite's proximal augmented Lagrangian is another method; its tolerances
(:data:`avp_opt.codegen.binding.REFERENCE_OPTIONS`, with ProxSuite's inner-iteration and
duality-gap settings) are tightened so that a comparison at 1e-6 measures the C code."""


@dataclass(frozen=True)
class ReplanLayout:
    """The export-time constants of one C library (from a scenario)."""

    degree: int
    segments: int
    fov_points: int
    fov: bool
    fov_passes: int
    fov_policy: str
    window_samples: int
    max_extensions: int
    extension_s: float
    has_v_in: bool
    has_v_slope: bool

    @property
    def coefficients(self) -> CoefficientLayout:
        """Where each coefficient sits in ``coeffs`` (the planner's layout)."""
        return CoefficientLayout(self.segments, self.degree)

    @property
    def coeffs(self) -> int:
        """Number of QP variables, ``S * 4 * (N + 1)``."""
        return self.coefficients.n


def layout_of(scenario: Scenario) -> ReplanLayout:
    """The layout of ``scenario``, or :class:`CodegenError` when it asks for something the C
    library does not implement (the appendix's optional dynamic limits)."""
    v = scenario.vehicle
    extra = [
        name
        for name, val in (
            ("thrust_rate_max", v.thrust_rate_max),
            ("body_rate_max", v.body_rate_max),
            ("angular_accel_max", v.angular_accel_max),
            ("moment_max", v.moment_max),
            ("yaw_moment_max", v.yaw_moment_max),
        )
        if val is not None
    ]
    if extra:
        raise CodegenError(
            f"the C library checks the thrust bounds only; the scenario sets vehicle "
            f"{', '.join(extra)}: remove them to export (the Python planner checks them)"
        )
    pl, p = scenario.planner, scenario.perch
    return ReplanLayout(
        degree=pl.degree,
        segments=pl.segments,
        fov_points=pl.fov_points if pl.fov else 0,
        fov=bool(pl.fov and pl.fov_points > 0),
        fov_passes=pl.fov_passes,
        fov_policy=pl.fov_policy,
        window_samples=math.ceil(p.t_k / p.dt - 1e-9),
        max_extensions=pl.max_extensions,
        extension_s=pl.extension_s,
        has_v_in=p.v_in is not None,
        has_v_slope=p.v_slope is not None,
    )


def reference_scenario(scenario: Scenario) -> Scenario:
    """The scenario whose Python plan the C library reproduces: the paper's FoV passes
    (``fov_method = "passes"``: the C library implements them, not the SCP), the FoV fallback
    "drop-all" (the C library does not carry the elastic LP), and the backend
    :data:`REFERENCE_SOLVER` alone (no fallback); a touchdown offset ``perch.aim`` moves the
    target instead (the C library has none)."""
    pl = dataclasses.replace(
        scenario.planner,
        fov_method="passes",
        fov_fallback="drop-all",
        solver=REFERENCE_SOLVER,
        fallback=(),
    )
    aim = np.asarray(scenario.perch.aim, float)
    if not np.any(aim):
        return scenario.replace(planner=pl)
    # the C library has no touchdown offset: the target moves by it (its FoV then looks there)
    s = np.asarray(scenario.target.position, float) + aim
    target = dataclasses.replace(scenario.target, position=(float(s[0]), float(s[1]), float(s[2])))
    perch = dataclasses.replace(scenario.perch, aim=(0.0, 0.0, 0.0))
    return scenario.replace(planner=pl, target=target, perch=perch)


def input_values(
    scenario: Scenario,
    previous: Trajectory | None = None,
    previous_offset: float = 0.0,
    duration: float | None = None,
) -> dict[str, list[float]]:
    """The ``avp_replan_input`` of a request, field by field in the order of
    :data:`~avp_opt.codegen.interface.INPUT_FIELDS` (SI units, angles in rad): the start state
    (position to snap, world frame; yaw, its rate and acceleration), the pad's centre,
    inclination, azimuth and velocity (m/s, world frame), the duration (``duration``, else
    ``planner.duration``, else 0: the library's guess), the vehicle's mass and thrust limits, and,
    when ``previous`` (a :class:`~avp_opt.trajectory.Trajectory`, world frame) is given, its
    durations, coefficients and ``previous_offset`` (the new plan's start on its clock minus its
    ``t0``, s) with ``has_previous`` 1; without it the ``previous_*`` fields are absent (zero in
    the struct). The ctypes binding and the request file of ``example.c`` are both filled from it.

    Raises
    ------
    ScenarioError
        A rotating pad (:meth:`~avp_opt.scenario.Scenario.require_translating_pad`).
    """
    scenario.require_translating_pad()
    st, tg, v = scenario.start, scenario.target, scenario.vehicle
    T = scenario.planner.duration if duration is None else duration
    values: dict[str, list[float]] = {
        "position": list(st.position),
        "velocity": list(st.velocity),
        "acceleration": list(st.acceleration),
        "jerk": list(st.jerk),
        "snap": list(st.snap),
        "yaw": [math.radians(x) for x in (st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg)],
        "pad_position": list(tg.position),
        "pad_inclination": [math.radians(tg.inclination_deg)],
        "pad_azimuth": [math.radians(tg.azimuth_deg)],
        "pad_velocity": list(tg.velocity),
        "duration": [0.0 if T is None else T],
        "mass": [v.mass],
        "thrust_min": [v.thrust_min],
        "thrust_max": [v.thrust_max],
    }
    if previous is not None:
        values["previous_durations"] = list(previous.durations)
        values["previous_coeffs"] = list(np.ravel(previous.coeffs))
        values["previous_offset"] = [previous_offset]
        values["has_previous"] = [1]
    order = [f.name for f in INPUT_FIELDS]
    unknown = set(values) - set(order)
    if unknown:
        raise CodegenError(f"internal: {sorted(unknown)} are not fields of avp_replan_input")
    return {k: [float(x) for x in values[k]] for k in order if k in values}
