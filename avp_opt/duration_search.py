"""The touchdown time on a moving pad: a 1-D search over the total duration (issue 21).

On a static pad the duration is the paper's: the guess ``T0`` of
:func:`~avp_opt.planner.initial_duration` (a bang-bang time over the straight distance) and the
time extensions of Algorithm "GBC". On a translating pad that guess is blind to the relative
motion: in the pad's frame (:meth:`~avp_opt.scenario.Scenario.in_pad_frame`) a pad coming
towards the start at 2 m/s is a vehicle starting with 2 m/s towards it, one moving across is a
vehicle starting with a sideways velocity. When the planner chooses the duration
(``planner.duration`` is ``None``; the closed loop's replans set it and keep it), the total
duration ``T`` of a moving pad's plan is therefore chosen by minimising

.. math:: J(T) = S_{free}(T) + w_T\\, T_f(T),

where ``S_free(T)`` is the snap cost (eq. "cost integral": ``int |d^j x/dt^j|^2 + w_psi
(d^j psi/dt^j)^2 dt`` over the flight, ``j = planner.cost_derivative``; the ``cost`` of the
trajectory's ``planner`` block) of the pad-frame plan made with ``planner.duration = T`` and
``planner.fov = False``, and ``T_f`` its duration, ``T`` plus the time extensions that plan
needed. Each evaluation is a :func:`~avp_opt.planner.plan` without the FoV step: the QP with
the fallback chain and its re-checks, the touchdown checks, the exact thrust check (eq. "global
constraint") and the dynamic limits with their time extensions, a few milliseconds. A duration
whose plan raises :class:`~avp_opt.errors.InfeasibleError` or
:class:`~avp_opt.errors.SolverError` (an infeasible QP, a bound still violated after the last
extension, no backend's answer passing the re-checks) counts as ``J = +inf``; a missing backend
(:class:`~avp_opt.errors.SolverNotFound`) or a bad request is raised at once, as every duration
would fail alike.

The answer is then ONE full :func:`~avp_opt.planner.plan` at the chosen ``T`` with the
request's own settings (its FoV step, e.g. the elastic SCP, and its own time extensions), so
it passes every check a plan passes. The view is not in ``J``: the SCP's view penalty is
weighed against the FoV-free snap cost of one ``T``, a scale that changes with ``T``, so it is
left out of the comparison across durations (as in the coefficient NLP with the QP's FoV rows,
``coef-nlp-free-time``), and leaving the FoV step out of the evaluations makes the search a
matter of milliseconds instead of a full SCP per duration. When that final plan fails
(``InfeasibleError`` or ``SolverError``: the FoV step can fail where the FoV-free QP does not),
the full plan at the static guess ``T0`` is the answer, and the record says so; when that
fails too, its error is raised.

The weight ``w_T`` (snap cost units per second), unless the caller gives one, is calibrated on
the same request with the pad at rest (the world-frame request with ``target.velocity = 0``:
the static problem the paper's planner solves):

.. math:: w_T = -\\frac{d S_{free}}{d T}\\Big|_{T_0},

by a central difference with ``delta = 0.02 T0`` (two more FoV-free plans; when one of them
fails, or ``T0 - delta`` lies below the lower bound, a one-sided difference with the plan at
``T0``; when the derivative is not negative, or no difference can be formed, ``w_T = 0`` and
the record says why). Meaning: ``w_T`` is the marginal snap cost per second that the static
planner's duration rule accepts at its own choice ``T0``. For a pad at rest ``J'(T0) = 0``,
so the search returns the static guess ``T0`` (to the tolerance); on a moving pad it trades
snap against time at the same price, so the static rule's choice is kept where the pad is
still and changed only by the relative motion. The free-time NLPs' fixed weight
(:data:`~avp_opt.formulations.free_time.TIME_WEIGHT`, 100 per second) is not used here: against
the snap costs of the paper's cases it puts the optimum on the upper bound ``3 T0`` (5.4 s on
the 3.5 m wall, a slow approach). The bounds are the NLPs'
(:func:`~avp_opt.formulations.free_time.free_time_bounds`): ``T`` in ``[max(4 t_k, T0/3),
3 T0]``.

The search (:func:`minimise_duration`): from ``T0``, a step of ``T0/4`` up and, when that does
not descend, down; steps growing by the golden ratio while ``J`` descends, clipped to the
bounds, give a bracket ``a < b < c`` with ``J(b) <= J(a), J(c)``; golden-section steps then
shrink it until ``b`` is within ``tolerance`` of both ends. A descent that reaches a bound
stops there when ``J`` one ``tolerance`` inside is no lower (a minimum on the bound), and
brackets the inside otherwise. The chosen duration is the evaluated one of least ``J``; for a
unimodal ``J`` it lies within ``tolerance`` of the minimiser on the bounds; otherwise it is a
local minimum. The FoV-free plan at ``T0`` is the static planner's own duration, so the choice
is never worse than it by ``J``. The weight and how it was obtained, every evaluation (the
calibration's and the search's), and the final plan are recorded (:class:`DurationSearch`, and
the ``duration_search`` entry of the trajectory's ``planner`` block).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from .errors import InfeasibleError, ScenarioError, SolverError, SolverNotFound
from .formulations.free_time import free_time_bounds
from .scenario import Scenario

if TYPE_CHECKING:  # the planner calls this module (plan_at): no import of it at run time
    from .planner import PlanResult

__all__ = [
    "CALIBRATION_STEP",
    "DEFAULT_TOLERANCE",
    "MAX_EVALUATIONS",
    "DurationEvaluation",
    "DurationSearch",
    "PlanAt",
    "WeightCalibration",
    "calibrate_time_weight",
    "minimise_duration",
    "search_duration",
]

DEFAULT_TOLERANCE = 0.02
"""Tolerance of the search on the requested duration, s: the answer lies within it of the
minimiser of a unimodal ``J`` (twice the default sampling step of the attitude window,
``perch.dt = 0.01 s``; near its minimum ``J`` is flat, so the cost of that error is small)."""

MAX_EVALUATIONS = 60
"""Most plans one search makes (a guard: a unimodal search over ``[T0/3, 3 T0]`` to
:data:`DEFAULT_TOLERANCE` takes about 10 to 20)."""

CALIBRATION_STEP = 0.02
"""The step of the difference that calibrates ``w_T``, as a fraction of ``T0``
(``delta = 0.02 T0``, 0.036 s on the 3.5 m wall)."""

log = logging.getLogger(__name__)

_GOLD = 0.5 * (1.0 + math.sqrt(5.0))
_INNER = 2.0 - _GOLD  # 0.382: the golden section of the larger side of a bracket


class PlanAt(Protocol):
    """``plan_at(sc, diagnostics=...)``: the plan of ``sc`` (:func:`~avp_opt.planner.plan`
    itself, or the planner's closure with its other arguments). The search passes
    ``diagnostics=False`` for its FoV-free evaluations and ``True`` for the final plan."""

    def __call__(self, scenario: Scenario, /, *, diagnostics: bool) -> PlanResult: ...


@dataclass(frozen=True)
class DurationEvaluation:
    """One FoV-free plan of the search or of the weight's calibration.

    ``requested_s`` is the ``planner.duration`` given (s), ``duration_s`` the plan's duration
    after its time extensions (s), ``snap_cost`` its cost (eq. "cost integral", the snap
    cost's units), ``objective`` ``J = snap_cost + w_T duration_s``; for a duration whose plan
    failed, ``objective`` is ``inf``, the others NaN, and ``error`` the failure's message."""

    requested_s: float
    duration_s: float
    snap_cost: float
    objective: float
    extensions: int
    error: str | None = None

    @property
    def feasible(self) -> bool:
        """The plan at this duration succeeded."""
        return self.error is None

    def weighted(self, time_weight: float) -> DurationEvaluation:
        """The same plan with ``objective = snap_cost + time_weight duration_s``."""
        if not self.feasible:
            return self
        return dataclasses.replace(self, objective=self.snap_cost + time_weight * self.duration_s)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: NaN and infinite figures as ``None``."""
        return {
            "requested_s": self.requested_s,
            "duration_s": _finite(self.duration_s),
            "snap_cost": _finite(self.snap_cost),
            "objective": _finite(self.objective),
            "extensions": self.extensions,
            "error": self.error,
        }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class WeightCalibration:
    """How ``w_T`` was obtained (module docstring).

    ``source``: ``"given"`` (the caller's ``time_weight``) or ``"calibrated"``; for a
    calibrated weight, ``delta_s`` the difference's step (s), ``difference`` ``"central"``,
    ``"forward"``, ``"backward"`` or ``None`` (none could be formed), ``derivative``
    ``dS_free/dT`` at ``T0`` (snap cost units per second; NaN without a difference),
    ``evaluations`` the FoV-free plans of the request with the pad at rest (``objective``
    with the weight found: ``J`` of the static problem), ``note`` why ``w_T = 0`` when it
    is."""

    time_weight: float
    source: str
    delta_s: float = math.nan
    difference: str | None = None
    derivative: float = math.nan
    evaluations: tuple[DurationEvaluation, ...] = ()
    note: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: NaN figures as ``None``."""
        out: dict[str, Any] = {"source": self.source, "time_weight": self.time_weight}
        if self.source == "calibrated":
            out.update(
                rule="time_weight = -dS_free/dT at guess_s, FoV-free plans, pad at rest",
                delta_s=_finite(self.delta_s),
                difference=self.difference,
                derivative=_finite(self.derivative),
                evaluations=[e.as_dict() for e in self.evaluations],
                note=self.note,
            )
        return out


@dataclass(frozen=True)
class DurationSearch:
    """The answer of :func:`search_duration`: the final plan (``result``, in the frame of the
    scenario searched: the full plan at :attr:`final_requested_s`), the FoV-free evaluations
    of the search in the order made, the static guess ``T0`` (s), the bounds (s), the weight
    and its calibration, the tolerance (s), the search's wall time without the final plan and
    the final plan's (s), the chosen duration and the final plan's requested one (s), and
    ``fallback``: ``None``, or the error of the full plan at the
    chosen duration when the answer is the full plan at ``T0`` instead."""

    result: PlanResult
    evaluations: tuple[DurationEvaluation, ...]
    guess_s: float
    bounds_s: tuple[float, float]
    calibration: WeightCalibration
    tolerance_s: float
    search_s: float
    final_plan_s: float
    chosen_s: float
    final_requested_s: float
    fallback: str | None = None

    @property
    def time_weight(self) -> float:
        """``w_T``, snap cost units per second."""
        return self.calibration.time_weight

    @property
    def chosen(self) -> DurationEvaluation:
        """The evaluation at the chosen duration :attr:`chosen_s`, that of least ``J``."""
        return next(e for e in self.evaluations if e.requested_s == self.chosen_s)

    @property
    def guess(self) -> DurationEvaluation:
        """The evaluation at the static guess ``T0``: the static planner's duration."""
        return next(e for e in self.evaluations if e.requested_s == self.guess_s)

    @property
    def at_bound(self) -> str | None:
        """``"lower"`` or ``"upper"`` when the chosen duration is a bound, else ``None``."""
        lo, hi = self.bounds_s
        T = self.chosen.requested_s
        return "lower" if T == lo else "upper" if T == hi else None

    @property
    def elapsed_s(self) -> float:
        """The whole search's wall time, s: calibration, evaluations and final plan(s)."""
        return self.search_s + self.final_plan_s

    def as_dict(self) -> dict[str, Any]:
        """The record kept in the trajectory's ``planner`` block (JSON-ready)."""
        res = self.result
        return {
            "objective": "snap_cost + time_weight * duration_s, FoV-free plans",
            "time_weight": self.time_weight,
            "time_weight_source": self.calibration.source,
            "calibration": self.calibration.as_dict(),
            "guess_s": self.guess_s,
            "bounds_s": list(self.bounds_s),
            "tolerance_s": self.tolerance_s,
            "chosen_s": self.chosen_s,
            "at_bound": self.at_bound,
            "evaluations": [e.as_dict() for e in self.evaluations],
            "final": {
                "requested_s": self.final_requested_s,
                "duration_s": float(res.trajectory.duration),
                "extensions": res.extensions,
                "snap_cost": float(res.trajectory.meta["planner"]["cost"]),
                "fallback": self.fallback,
            },
            "search_s": self.search_s,
            "final_plan_s": self.final_plan_s,
            "elapsed_s": self.elapsed_s,
        }


def minimise_duration(
    J: Callable[[float], float],
    guess: float,
    bounds: tuple[float, float],
    tolerance: float = DEFAULT_TOLERANCE,
    max_evaluations: int = MAX_EVALUATIONS,
) -> float:
    """Minimise ``J`` (may be ``inf``) over ``bounds = (lo, hi)`` from ``guess`` by bracketing
    and golden-section steps (module docstring); return the evaluated argument of least ``J``.

    ``J`` is called once per distinct argument (the calls are memoised here), at most
    ``max_evaluations`` times; the search stops early at that limit with the best so far.

    Raises
    ------
    ValueError
        ``lo <= guess <= hi`` does not hold, or ``tolerance`` is not positive.
    """
    lo, hi = (float(b) for b in bounds)
    x0 = float(guess)
    if not (0.0 < lo <= x0 <= hi and math.isfinite(hi)):
        raise ValueError(f"need 0 < lo <= guess <= hi, got {lo}, {x0}, {hi}")
    if not tolerance > 0.0:
        raise ValueError(f"the tolerance must be positive, got {tolerance}")
    seen: dict[float, float] = {}

    class _Limit(Exception):
        pass

    def f(x: float) -> float:
        x = min(max(float(x), lo), hi)
        if x not in seen:
            if len(seen) >= max_evaluations:
                raise _Limit
            seen[x] = float(J(x))
        return seen[x]

    def best() -> float:
        return min(seen, key=lambda x: (seen[x], abs(x - x0)))

    try:
        a, b, c = _bracket(f, x0, 0.25 * x0, lo, hi, tolerance)
        while max(b - a, c - b) > tolerance:
            x = b + _INNER * (c - b) if c - b > b - a else b - _INNER * (b - a)
            if f(x) < f(b):
                a, b, c = (b, x, c) if x > b else (a, x, b)
            else:
                a, b, c = (a, b, x) if x > b else (x, b, c)
    except (_Limit, _OnBound):
        pass
    return best()


class _OnBound(Exception):
    """The descent ended on a bound: the minimum over the bounds is there."""


def _bracket(
    f: Callable[[float], float], x0: float, step: float, lo: float, hi: float, tol: float
) -> tuple[float, float, float]:
    """``a < b < c`` with ``f(b) <= f(a), f(c)``, from ``x0`` (module docstring); raises
    :class:`_OnBound` when the minimum over ``[lo, hi]`` is a bound (or nothing is finite)."""
    f0 = f(x0)
    sides = [(limit, _towards(x0 + sign * step, x0, limit)) for limit, sign in ((hi, 1), (lo, -1))]
    sides = [(limit, q) for limit, q in sides if q != x0]  # up first, then down
    for limit, q in sides:
        if f(q) < f0:
            return _ordered(*_descend(f, x0, q, limit, tol))
    if math.isinf(f0):  # the guess and its neighbours fail: walk out to a finite J
        for limit, q in sides:
            p = x0
            while math.isinf(f(q)) and q != limit:
                p, q = q, _towards(q + _GOLD * (q - p), x0, limit)
            if f(q) < f0:
                return _ordered(*_descend(f, p, q, limit, tol))
        raise _OnBound
    if x0 in (lo, hi):  # the guess is a bound and lower than the point next to it
        nearest = max(x0 - step, lo) if x0 == hi else min(x0 + step, hi)
        return _ordered(*_on_limit(f, nearest, x0, tol))
    return max(x0 - step, lo), x0, min(x0 + step, hi)


def _descend(
    f: Callable[[float], float], p: float, q: float, limit: float, tol: float
) -> tuple[float, float, float]:
    """From ``p`` through ``q`` (``f(q) < f(p)``) towards ``limit``, steps growing by the
    golden ratio while ``f`` descends: ``(p, q, r)`` with ``f(q) <= f(p), f(r)``, in the
    direction of travel; at ``limit`` still descending, :func:`_on_limit`."""
    while q != limit:
        r = _towards(q + _GOLD * (q - p), p, limit)
        if not f(r) < f(q):
            return p, q, r
        p, q = q, r
    return _on_limit(f, p, limit, tol)


def _on_limit(
    f: Callable[[float], float], p: float, limit: float, tol: float
) -> tuple[float, float, float]:
    """``f(limit) <= f(p)`` with ``limit`` a bound: :class:`_OnBound` when ``f`` one ``tol``
    inside is no lower than at the bound, else the bracket ``(p, limit -+ tol, limit)``."""
    inside = limit - tol if limit > p else limit + tol
    if (inside - p) * (limit - p) <= 0.0 or not f(inside) < f(limit):
        raise _OnBound
    return p, inside, limit


def _towards(x: float, start: float, limit: float) -> float:
    """``x``, travelling from ``start`` towards ``limit``, clipped so as not to pass it."""
    return min(x, limit) if limit >= start else max(x, limit)


def _ordered(a: float, b: float, c: float) -> tuple[float, float, float]:
    return (a, b, c) if a < c else (c, b, a)


def _evaluate(
    plan_at: PlanAt, scenario: Scenario, T: float, time_weight: float
) -> DurationEvaluation:
    """The FoV-free plan of ``scenario`` at the requested duration ``T`` (s), as an
    evaluation of ``J`` with ``time_weight``; a failure (``InfeasibleError``, ``SolverError``)
    is ``J = inf``, a missing backend is raised."""
    pl = dataclasses.replace(scenario.planner, fov=False, duration=float(T))
    try:
        res = plan_at(scenario.replace(planner=pl), diagnostics=False)
    except SolverNotFound:
        raise
    except (InfeasibleError, SolverError) as e:
        nan = math.nan
        return DurationEvaluation(float(T), nan, nan, math.inf, -1, str(e))
    cost = float(res.trajectory.meta["planner"]["cost"])
    dur = float(res.trajectory.duration)
    return DurationEvaluation(float(T), dur, cost, cost + time_weight * dur, res.extensions)


def calibrate_time_weight(
    at_rest: Scenario,
    plan_at: PlanAt,
    guess: float,
    bounds: tuple[float, float],
) -> WeightCalibration:
    """``w_T = -dS_free/dT`` at ``guess`` (``T0``, s) on ``at_rest``, the request with the pad
    at rest, by the differences of the module docstring over FoV-free plans (requested
    durations within ``bounds``, s); ``w_T = 0`` with a ``note`` when the derivative is not
    negative or no difference can be formed."""
    lo, hi = bounds
    delta = CALIBRATION_STEP * guess
    made: dict[float, DurationEvaluation] = {}

    def at(T: float) -> DurationEvaluation | None:
        if not lo <= T <= hi:
            return None
        if T not in made:
            made[T] = _evaluate(plan_at, at_rest, T, 0.0)
        return made[T] if made[T].feasible else None

    def slope(a: DurationEvaluation, b: DurationEvaluation) -> float:
        return (b.snap_cost - a.snap_cost) / (b.requested_s - a.requested_s)

    down, up = at(guess - delta), at(guess + delta)
    difference: str | None
    if down is not None and up is not None:
        difference, derivative = "central", slope(down, up)
    else:
        mid = at(guess)
        if mid is not None and up is not None:
            difference, derivative = "forward", slope(mid, up)
        elif mid is not None and down is not None:
            difference, derivative = "backward", slope(down, mid)
        else:
            difference, derivative = None, math.nan
    note = None
    if difference is None:
        failed = "; ".join(f"{T:.4g} s: {e.error}" for T, e in made.items() if not e.feasible)
        note = f"no difference could be formed (FoV-free plans at rest failed: {failed}): w_T = 0"
    elif not derivative < 0.0:
        note = (
            f"dS_free/dT = {derivative:.6g} >= 0 at T0 = {guess:.4g} s ({difference} "
            "difference): w_T = 0, the search minimises the snap cost alone"
        )
    weight = 0.0 if note is not None else -derivative
    if note is not None:
        log.warning("duration search: %s", note)
    return WeightCalibration(
        weight,
        "calibrated",
        delta,
        difference,
        derivative,
        tuple(e.weighted(weight) for e in made.values()),
        note,
    )


def search_duration(
    scenario: Scenario,
    plan_at: PlanAt,
    guess: float,
    *,
    time_weight: float | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    bounds: tuple[float, float] | None = None,
    at_rest: Scenario | None = None,
) -> DurationSearch:
    """Choose the total duration of ``scenario``'s plan by minimising ``J(T) = S_free(T) +
    w_T T_f`` over FoV-free plans, then make the full plan at the chosen duration (module
    docstring); return it with the record.

    ``plan_at(sc, diagnostics=...)`` makes the plan of ``sc`` (:class:`PlanAt`;
    :func:`~avp_opt.planner.plan` passes ``plan`` itself with its other arguments, on the
    pad-frame request of a moving pad): ``sc`` is ``scenario`` with ``planner.duration`` set
    and, for the evaluations, ``planner.fov = False``. ``guess``: the static guess ``T0``, s
    (:func:`~avp_opt.planner.initial_duration`), where the search starts and where the weight
    is calibrated. ``time_weight``: ``w_T``, in the snap cost's units per second; ``None``
    (default) calibrates it on ``at_rest`` (:func:`calibrate_time_weight`), the request with
    the pad at rest (default ``scenario`` with ``target.velocity`` zero: ``scenario`` itself
    when static; :func:`~avp_opt.planner.plan` passes the world-frame request with the pad's
    velocity zeroed). ``tolerance``: on the requested duration, s; ``bounds``: of the
    requested duration, s (default :func:`~avp_opt.formulations.free_time.free_time_bounds`
    around ``guess``). The final plan's trajectory carries the record as
    ``meta["planner"]["duration_search"]`` (:meth:`DurationSearch.as_dict`).

    Raises
    ------
    ScenarioError
        ``planner.duration`` is set (the duration is the caller's), or a bad ``time_weight``,
        ``tolerance``, ``guess`` or ``bounds``.
    InfeasibleError, SolverError
        The full plan at the chosen duration failed and so did the one at ``guess`` (its
        error: the static planner's, e.g. motors too weak to hover).
    SolverNotFound
        A backend of the chain is not available.
    """
    if scenario.planner.duration is not None:
        raise ScenarioError(
            f"planner.duration = {scenario.planner.duration:g} s is set: the duration is the "
            "caller's and is not searched; omit it to let the planner choose"
        )
    if time_weight is not None and not (math.isfinite(time_weight) and time_weight >= 0.0):
        raise ScenarioError(f"time_weight must be finite and >= 0, got {time_weight}")
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ScenarioError(f"tolerance must be a positive number of seconds, got {tolerance}")
    guess = float(guess)
    lo, hi = free_time_bounds(scenario.perch.t_k, guess) if bounds is None else bounds
    lo, hi = float(lo), float(hi)
    if not (scenario.perch.t_k < lo <= guess <= hi and math.isfinite(hi)):
        raise ScenarioError(
            f"the duration bounds must satisfy t_k = {scenario.perch.t_k:g} s < lo <= "
            f"guess = {guess:.3f} s <= hi, got ({lo}, {hi})"
        )
    tic = time.perf_counter()
    if time_weight is None:
        if at_rest is None:
            still = dataclasses.replace(scenario.target, velocity=(0.0, 0.0, 0.0))
            at_rest = scenario.replace(target=still)
        calibration = calibrate_time_weight(at_rest, plan_at, guess, (lo, hi))
    else:
        calibration = WeightCalibration(float(time_weight), "given")
    weight = calibration.time_weight
    evaluations: list[DurationEvaluation] = []

    def J(T: float) -> float:
        evaluations.append(_evaluate(plan_at, scenario, T, weight))
        return evaluations[-1].objective

    chosen = minimise_duration(J, guess, (lo, hi), tolerance)
    search_s = time.perf_counter() - tic

    def full(T: float) -> PlanResult:
        pl = dataclasses.replace(scenario.planner, duration=T)
        return plan_at(scenario.replace(planner=pl), diagnostics=True)

    tic = time.perf_counter()
    final, fallback = chosen, None
    try:
        result = full(chosen)
    except SolverNotFound:
        raise
    except (InfeasibleError, SolverError) as e:
        if chosen == guess:
            raise
        fallback = (
            f"the full plan at the chosen {chosen:.4g} s failed ({type(e).__name__}: {e}); "
            f"the answer is the full plan at the static guess {guess:.4g} s"
        )
        log.warning("duration search: %s", fallback)
        final = guess
        result = full(guess)  # its error, if any, is the static planner's: raised
    found = DurationSearch(
        result,
        tuple(evaluations),
        guess,
        (lo, hi),
        calibration,
        tolerance,
        search_s,
        time.perf_counter() - tic,
        chosen,
        final,
        fallback,
    )
    result.trajectory.meta["planner"]["duration_search"] = found.as_dict()
    return found
