"""One replanning step of the AVP loop, on its own: what the 30 Hz loop of
:func:`avp_opt.avp.run_episode` runs each time it replans, and what ``benchmarks/replan.py`` times.

The step (paper section "Active Visual Perching"):

1. anticipate the flat state at the switch time ``t_ex`` from the estimate at ``t_rp`` and the
   plan being flown (eq. "anti", :func:`~avp_opt.avp.anticipation.anticipate`);
2. aim at the pad estimate (:class:`~avp_opt.avp.pad_filter.PadEstimate`, every detection
   fused), the touchdown planned a margin behind its plane
   (:func:`~avp_opt.avp.pad_filter.touchdown_aim`), with the time left to the planned touchdown;
3. plan (:func:`avp_opt.planner.plan`): the FoV step continued from the plan being flown at the
   anticipated times (``"scp"``: a few SCvx subproblems from that plan projected onto the new
   request; ``"passes"``: the rows of eq. "FoV linear" re-linearised around it), every QP
   re-checked,
   the exact thrust check (Algorithm "GBC") and the time extensions; the reports that decide
   nothing are left out (``diagnostics=False``);
4. reject a plan whose sampled body rate exceeds ``settings.max_body_rate``.

A step whose request is invalid (steps 1-2 give a scenario that fails validation) or whose plan
fails with a typed error is a failed attempt, never an exception: the loop keeps its plan.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..errors import AvpError
from ..models import body_rate_function, evaluate_many
from ..planner import PlanResult, initial_duration, plan
from ..scenario import Scenario
from ..trajectory import Trajectory
from .anticipation import AnticipatedState, anticipate
from .pad_filter import PadEstimate, TouchdownAim, touchdown_aim
from .settings import AvpSettings

__all__ = [
    "PlanAttempt",
    "ReplanInputs",
    "ReplanStep",
    "aim",
    "loop_request",
    "peak_body_rate",
    "plan_attempt",
    "replan_step",
]


def loop_request(scenario: Scenario, settings: AvpSettings, replan: bool = False) -> Scenario:
    """``scenario`` with the loop's solver, FoV fallback and dynamic check, and the standoff
    that aims the contact patch at the pad centre (``settings.contact_offset``, m); a
    ``replan`` also gets
    the loop's SCP budget (``settings.fov_iterations``, ``settings.fov_spacing``)."""
    pl = scenario.planner
    solver = settings.solver or pl.solver
    perch = dataclasses.replace(scenario.perch, standoff=settings.contact_offset)
    planner = dataclasses.replace(
        pl,
        solver=solver,
        fallback=tuple(b for b in pl.fallback if b != solver),
        fov_fallback=settings.fov_fallback,
        dynamic_check=settings.dynamic_check,
    )
    if replan:
        planner = dataclasses.replace(
            planner,
            fov_iterations=settings.fov_iterations,
            fov_spacing=settings.fov_spacing,
            max_extensions=settings.replan_extensions,
        )
    return scenario.replace(planner=planner, perch=perch)


def aim(
    scenario: Scenario,
    settings: AvpSettings,
    pad: PadEstimate,
    current: Trajectory | None = None,
    t_plan: float | None = None,
) -> TouchdownAim:
    """The target a plan of the loop aims at for the pad estimate ``pad``
    (:func:`~avp_opt.avp.pad_filter.touchdown_aim` with the loop's margin settings, the estimate
    predicted to the planned touchdown: that of ``current``, the plan being flown, or for a first
    plan the planner's duration from the last detection); the touchdown velocity and
    acceleration of ``current`` place the crossing (the perch conditions fix the velocity along
    the normal and up the slope, not across: a plan that turns to keep the tag in view may
    touch down moving sideways), without it those of the perch conditions. ``t_plan`` (s) is
    the start of the plan the aim is for: a moving pad's estimate is predicted to it (default the
    last detection's time)."""
    v = a = None
    if current is not None:  # its touchdown velocity: the lateral part is free (a FoV turn)
        v = np.asarray(current.evaluate(current.t_final, 1), float)[:3]
        a = np.asarray(current.evaluate(current.t_final, 2), float)[:3]
    # the margin covers the estimate's drift until the planned touchdown
    if current is not None:
        t_td = current.t_final
    else:  # the first plan's duration, from the estimate (the scenario's target is the truth)
        t_td = pad.t + initial_duration(scenario.replace(target=pad.target(scenario.target)))
    return touchdown_aim(
        pad,
        scenario.target,
        scenario.perch,
        settings.touchdown_sigmas,
        settings.touchdown_depth_min,
        settings.touchdown_depth_max,
        velocity=v,
        acceleration=a,
        t_touchdown=t_td,
        crossing=settings.touchdown_crossing,
        v_in_max=settings.touchdown_speed_max,
        t_plan=t_plan,
    )


@dataclass(frozen=True)
class PlanAttempt:
    """A plan of the loop: the result, or ``None`` and the reason (``error``), and the wall-clock
    time it took, s."""

    result: PlanResult | None
    error: str
    latency_s: float


def peak_body_rate(traj: Trajectory, scenario: Scenario, samples: int = 120) -> float:
    """Largest ``|Omega|`` of the flatness map over ``samples`` times of ``traj``, rad/s."""
    t = np.linspace(traj.t0, traj.t_final, samples)
    pos, vel = traj.evaluate(t, 0), traj.evaluate(t, 1)
    acc, jerk = traj.evaluate(t, 2), traj.evaluate(t, 3)
    (omega,) = evaluate_many(body_rate_function(), acc[:, :3], jerk[:, :3], pos[:, 3], vel[:, 3])
    return float(np.max(np.linalg.norm(omega, axis=1)))


def plan_attempt(
    request: Scenario, settings: AvpSettings, t_ex: float, previous: Trajectory | None
) -> PlanAttempt:
    """Plan ``request`` from ``t_ex`` (s) around ``previous`` (``None``: the first plan); a
    typed planner error or a replan over ``settings.max_body_rate`` becomes ``error`` (a
    returned trajectory is finite: :class:`~avp_opt.trajectory.Trajectory` refuses anything
    else, and the planner re-checks every answer)."""
    t0 = time.perf_counter()
    err = ""
    result: PlanResult | None = None
    try:
        result = plan(request, previous=previous, t0=t_ex, diagnostics=False)
    except AvpError as e:
        err = f"{type(e).__name__}: {e}"
    if result is not None and previous is not None:
        peak = peak_body_rate(result.trajectory, request)
        if peak > settings.max_body_rate:
            err = (
                f"replan rejected: its body rate reaches {peak:.1f} rad/s "
                f"(max_body_rate {settings.max_body_rate:g} rad/s)"
            )
            result = None
    return PlanAttempt(result, err, time.perf_counter() - t0)


@dataclass(frozen=True)
class ReplanInputs:
    """Everything a replanning step reads (see :func:`replan_step` for the fields)."""

    scenario: Scenario
    current: Trajectory
    t_rp: float
    t_ex: float
    x_est: np.ndarray
    v_est: np.ndarray
    pad: PadEstimate

    def run(self, settings: AvpSettings) -> ReplanStep:
        """The step on these inputs (again, e.g. with another backend in ``settings``)."""
        return replan_step(
            self.scenario,
            settings,
            self.current,
            self.t_rp,
            self.t_ex,
            self.x_est,
            self.v_est,
            self.pad,
        )


@dataclass(frozen=True)
class ReplanStep:
    """A replanning step: its inputs, the anticipated start (eq. "anti"), the request it
    planned (the episode's scenario itself when the request could not be built: see
    :func:`replan_step`), the aim (``None`` then too) and the attempt (its ``latency_s`` is the
    whole step's, anticipation included)."""

    inputs: ReplanInputs
    anticipated: AnticipatedState
    request: Scenario
    attempt: PlanAttempt
    aim: TouchdownAim | None = None


def replan_step(
    scenario: Scenario,
    settings: AvpSettings,
    current: Trajectory,
    t_rp: float,
    t_ex: float,
    x_est: np.ndarray,
    v_est: np.ndarray,
    pad: PadEstimate,
) -> ReplanStep:
    """The step of the module docstring.

    Parameters
    ----------
    scenario : the episode's scenario (its target is only the prior of the pad estimate).
    settings : the loop's settings (solver, FoV fallback, contact offset, body-rate check).
    current : the plan being flown (absolute time).
    t_rp, t_ex : replanning time and anticipated switch time, s.
    x_est, v_est : estimated position (m) and velocity (m/s) at ``t_rp``.
    pad : the pad estimate (the detections fused so far).

    A request that cannot be built (a typed :class:`~avp_opt.errors.AvpError` from the pad
    estimate or the scenario's validation, e.g. an anticipated start behind the estimated pad
    plane under large estimate noise) is a failed attempt, like a typed planner error in
    :func:`plan_attempt`: ``attempt.error`` starts with "invalid replanning request" and
    ``request`` is then ``scenario`` itself (nothing was planned). Never raises an
    :class:`~avp_opt.errors.AvpError`.
    """
    tic = time.perf_counter()
    ant = anticipate(current, t_rp, t_ex, x_est, v_est)
    where: TouchdownAim | None = None
    try:
        where = aim(scenario, settings, pad, current, t_ex)
        pl = dataclasses.replace(scenario.planner, duration=current.t_final - t_ex)
        perch = where.perch(scenario.perch)
        request = loop_request(
            scenario.replace(target=where.target, start=ant.start(), planner=pl, perch=perch),
            settings,
            replan=True,
        )
    except AvpError as e:
        # e.g. a noisy estimate anticipating a start behind the estimated pad plane: no request
        # to plan, a failed attempt (the loop keeps the plan it flies)
        request = scenario
        where = None
        attempt = PlanAttempt(None, f"invalid replanning request: {type(e).__name__}: {e}", 0.0)
    else:
        attempt = plan_attempt(request, settings, t_ex, current)
    attempt = dataclasses.replace(attempt, latency_s=time.perf_counter() - tic)
    inputs = ReplanInputs(
        scenario,
        current,
        float(t_rp),
        float(t_ex),
        np.array(x_est, float),
        np.array(v_est, float),
        pad,
    )
    return ReplanStep(inputs, ant, request, attempt, where)
