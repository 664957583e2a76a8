"""What the exported C library fixes at export time, and what it takes at run time.

A replanning step on a flight computer has fixed sizes: the polynomial degree ``N``, the number
of segments ``S`` and of FoV points ``n_p``, and the perching conditions that shape the QP's rows
are those of the scenario the library is exported from (:class:`ReplanLayout`). Everything the
AVP loop changes between calls is a run-time input (the fields of the generated
``avp_replan_input`` struct, :data:`avp_opt.codegen.interface.INPUT_FIELDS`):

* the start state (the anticipated state of eq. "anti"): position to snap, yaw to its second
  derivative;
* the pad pose: centre, inclination and azimuth (the estimate of the tag, paper section
  "Active Visual Perching");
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

import numpy as np

from ..errors import CodegenError
from ..scenario import Scenario
from ..spline_layout import CoefficientLayout

__all__ = ["REFERENCE_SOLVER", "ReplanLayout", "layout_of", "reference_scenario"]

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
