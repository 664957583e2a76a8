"""The touchdown time on a moving pad: a 1-D search over the total duration (issue 21).

On a static pad the duration is the paper's: the guess of
:func:`~avp_opt.planner.initial_duration` (a bang-bang time over the straight distance) and the
time extensions of Algorithm "GBC". On a translating pad that guess is blind to the relative
motion: in the pad's frame (:meth:`~avp_opt.scenario.Scenario.in_pad_frame`) a pad coming
towards the start at 2 m/s is a vehicle starting with 2 m/s towards it, one moving across is a
vehicle starting with a sideways velocity. When the planner chooses the duration
(``planner.duration`` is ``None``; the closed loop's replans set it and keep it), the total
duration ``T`` of a moving pad's plan is therefore chosen by minimising the free-final-time
objective of the NLPs (:mod:`avp_opt.formulations.nlp`, ``free_time=True``),

.. math:: J(T) = S(T) + w_T\\, T_f(T),

where ``S(T)`` is the snap cost (eq. "cost integral": ``int |d^j x/dt^j|^2 + w_psi
(d^j psi/dt^j)^2 dt`` over the flight, ``j = planner.cost_derivative``; the ``cost`` of the
trajectory's ``planner`` block) of the plan made with ``planner.duration = T``, and ``T_f`` its
duration, ``T`` plus the time extensions that plan needed. Each evaluation is a whole
:func:`~avp_opt.planner.plan` of the pad-frame request: the FoV step of ``planner.fov_method``,
the fallback chain and its re-checks, the touchdown checks, the exact thrust check (eq. "global
constraint") and the dynamic limits with their time extensions; the accepted answer is one of
them, unchanged, so it passes every check a plan passes. A duration whose plan raises
:class:`~avp_opt.errors.InfeasibleError` or :class:`~avp_opt.errors.SolverError` (an
infeasible QP, a bound still violated after the last extension, no backend's answer passing
the re-checks) counts as ``J = +inf``; a missing backend
(:class:`~avp_opt.errors.SolverNotFound`) or a bad request is raised at once, as every duration
would fail alike.

The weight and the bounds are the free-time NLPs' (one copy,
:data:`~avp_opt.formulations.free_time.TIME_WEIGHT` and
:func:`~avp_opt.formulations.free_time.free_time_bounds`), so that the QP path and the NLPs
minimise the same objective over the same durations: ``w_T`` in the snap cost's units per
second, ``T`` in ``[max(4 t_k, T0/3), 3 T0]`` around the static guess ``T0``. With the default
``w_T`` that minimum lies at the upper bound on the paper's 3.5 m wall, static or moving (the
snap cost falls faster than ``w_T`` per second up to about 8 s), as the free-time NLP's does
(``docs/compare_3p5m``). The view is not in ``J``: the plan at each ``T`` keeps the tag in view
as its FoV method does; the SCP's view penalty is weighed against the FoV-free snap cost of
that same ``T``, a scale that changes with ``T``, so it is left out of the comparison across
durations, as in the coefficient NLP with the QP's FoV rows (``coef-nlp-free-time``).

The search (:func:`minimise_duration`): from ``T0``, a step of ``T0/4`` up and, when that does
not descend, down; steps growing by the golden ratio while ``J`` descends, clipped to the
bounds, give a bracket ``a < b < c`` with ``J(b) <= J(a), J(c)``; golden-section steps then
shrink it until ``b`` is within ``tolerance`` of both ends. A descent that reaches a bound
stops there when ``J`` one ``tolerance`` inside is no lower (a minimum on the bound), and
brackets the inside otherwise. The answer is the evaluated duration of least ``J``; for a
unimodal ``J`` it lies within ``tolerance`` of the minimiser on the bounds; otherwise it is a
local minimum (with the SCP's FoV step, whose plan at each ``T`` is a stationary point of a
non-convex problem, ``J`` need not be unimodal). The plan at ``T0``
is the static planner's own, so the answer is never worse than it by ``J``. Every evaluation
is recorded (:class:`DurationSearch`, and the ``duration_search`` entry of the trajectory's
``planner`` block).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import InfeasibleError, ScenarioError, SolverError, SolverNotFound
from .formulations.free_time import TIME_WEIGHT, free_time_bounds
from .scenario import Scenario

if TYPE_CHECKING:  # the planner calls this module (plan_at): no import of it at run time
    from .planner import PlanResult

__all__ = [
    "DEFAULT_TOLERANCE",
    "MAX_EVALUATIONS",
    "DurationEvaluation",
    "DurationSearch",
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

_GOLD = 0.5 * (1.0 + math.sqrt(5.0))
_INNER = 2.0 - _GOLD  # 0.382: the golden section of the larger side of a bracket


@dataclass(frozen=True)
class DurationEvaluation:
    """One plan of the search.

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
class DurationSearch:
    """The answer of :func:`search_duration`: the chosen plan (``result``, in the frame of the
    scenario searched), every evaluation in the order made, the static guess ``T0`` (s), the
    bounds (s), the weight ``w_T`` (snap cost units per second), the tolerance (s) and the
    search's wall time (s)."""

    result: PlanResult
    evaluations: tuple[DurationEvaluation, ...]
    guess_s: float
    bounds_s: tuple[float, float]
    time_weight: float
    tolerance_s: float
    elapsed_s: float

    @property
    def chosen(self) -> DurationEvaluation:
        """The evaluation of least ``J`` (the first of equals): that of :attr:`result`."""
        return min(self.evaluations, key=lambda e: e.objective)

    @property
    def guess(self) -> DurationEvaluation:
        """The evaluation at the static guess ``T0``: the plan the static planner makes."""
        return next(e for e in self.evaluations if e.requested_s == self.guess_s)

    @property
    def at_bound(self) -> str | None:
        """``"lower"`` or ``"upper"`` when the chosen duration is a bound, else ``None``."""
        lo, hi = self.bounds_s
        T = self.chosen.requested_s
        return "lower" if T == lo else "upper" if T == hi else None

    def as_dict(self) -> dict[str, Any]:
        """The record kept in the trajectory's ``planner`` block (JSON-ready)."""
        return {
            "objective": "snap_cost + time_weight * duration_s",
            "time_weight": self.time_weight,
            "guess_s": self.guess_s,
            "bounds_s": list(self.bounds_s),
            "tolerance_s": self.tolerance_s,
            "chosen_s": self.chosen.requested_s,
            "at_bound": self.at_bound,
            "elapsed_s": self.elapsed_s,
            "evaluations": [e.as_dict() for e in self.evaluations],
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


def search_duration(
    scenario: Scenario,
    plan_at: Callable[[Scenario], PlanResult],
    guess: float,
    *,
    time_weight: float = TIME_WEIGHT,
    tolerance: float = DEFAULT_TOLERANCE,
    bounds: tuple[float, float] | None = None,
) -> DurationSearch:
    """Choose the total duration of ``scenario``'s plan by minimising ``J(T) = S(T) + w_T T_f``
    (module docstring) and return the plan at the chosen duration with the record.

    ``plan_at(sc)`` makes the plan of ``sc``, which is ``scenario`` with ``planner.duration``
    set to the duration evaluated (:func:`~avp_opt.planner.plan` passes ``plan`` itself with its
    other arguments, on the pad-frame request of a moving pad). ``guess``: the static guess
    ``T0``, s (:func:`~avp_opt.planner.initial_duration`), where the search starts.
    ``time_weight``: ``w_T``, in the snap cost's units per second (default the free-time NLPs',
    :data:`~avp_opt.formulations.free_time.TIME_WEIGHT`); ``tolerance``: on the requested
    duration, s; ``bounds``: of the requested duration, s (default
    :func:`~avp_opt.formulations.free_time.free_time_bounds` around ``guess``). The chosen
    plan's trajectory carries the record as ``meta["planner"]["duration_search"]``
    (:meth:`DurationSearch.as_dict`).

    Raises
    ------
    ScenarioError
        ``planner.duration`` is set (the duration is the caller's), or a bad ``time_weight``,
        ``tolerance``, ``guess`` or ``bounds``.
    InfeasibleError, SolverError
        No evaluated duration could be planned: the error of the plan at ``guess``, the static
        planner's (e.g. motors too weak to hover, which every duration raises at once).
    SolverNotFound
        A backend of the chain is not available.
    """
    if scenario.planner.duration is not None:
        raise ScenarioError(
            f"planner.duration = {scenario.planner.duration:g} s is set: the duration is the "
            "caller's and is not searched; omit it to let the planner choose"
        )
    if not (math.isfinite(time_weight) and time_weight >= 0.0):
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
    results: dict[float, PlanResult] = {}
    evaluations: list[DurationEvaluation] = []
    errors: dict[float, Exception] = {}

    def J(T: float) -> float:
        sc = scenario.replace(planner=dataclasses.replace(scenario.planner, duration=T))
        try:
            res = plan_at(sc)
        except SolverNotFound:
            raise
        except (InfeasibleError, SolverError) as e:
            errors[T] = e
            nan = math.nan
            evaluations.append(DurationEvaluation(T, nan, nan, math.inf, -1, str(e)))
            return math.inf
        cost = float(res.trajectory.meta["planner"]["cost"])
        dur = float(res.trajectory.duration)
        ev = DurationEvaluation(T, dur, cost, cost + time_weight * dur, res.extensions)
        results[T] = res
        evaluations.append(ev)
        return ev.objective

    tic = time.perf_counter()
    chosen = minimise_duration(J, guess, (lo, hi), tolerance)
    elapsed = time.perf_counter() - tic
    if chosen not in results:  # nothing could be planned: the static planner's error
        raise errors[guess]
    found = DurationSearch(
        results[chosen], tuple(evaluations), guess, (lo, hi), float(time_weight), tolerance, elapsed
    )
    found.result.trajectory.meta["planner"]["duration_search"] = found.as_dict()
    return found
