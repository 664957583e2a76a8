"""The free-final-time objective, one copy for every path that chooses the duration.

``J = S + w_T T``: the snap cost ``S`` of eq. "cost integral" (``int |d^j x/dt^j|^2 + w_psi
(d^j psi/dt^j)^2 dt``, ``j = planner.cost_derivative``) plus the duration ``T`` (s) weighted by
``w_T`` (pure time optimality leaves the snap unbounded). The free-time NLPs
(:func:`~avp_opt.formulations.nlp.build_coefficient_nlp`,
:func:`~avp_opt.formulations.nlp.build_discrete_nlp` with ``free_time=True``) minimise it over
the coefficients and ``T`` together, with the fixed weight :data:`TIME_WEIGHT`. The QP path's
duration search on a moving pad (:mod:`avp_opt.duration_search`) minimises the same form over
``T``, one FoV-free plan per duration, within the same bounds (:func:`free_time_bounds`), but
calibrates its own weight instead: ``w_T = -dS/dT`` at the static guess on the request with the
pad at rest, the static duration rule's marginal price (a fixed 100 per second puts its optimum
on the upper bound, a slow approach).
"""

from __future__ import annotations

__all__ = ["TIME_WEIGHT", "free_time_bounds"]

TIME_WEIGHT = 100.0
"""``w_T``, in the snap cost's units per second (m^2 s^-8 with the snap, ``cost_derivative``
4). Against the snap costs of the paper's cases (about 2e4 at 1.8 s on the 3.5 m wall, falling
about as ``T^-2.5`` beyond 3 s) it is small: their free-time optimum lies at the upper bound of
:func:`free_time_bounds`, a slow approach (``docs/compare_3p5m``, ``coef-nlp-strict-free-time``).
The NLPs keep it (the comparison's figures depend on it); the QP duration search on a moving pad
(:mod:`avp_opt.duration_search`) does not use it: it calibrates its weight on the static problem
(6.6e4 per second on the 3.5 m wall), since this one would put its optimum on the bound too."""


def free_time_bounds(t_k: float, duration: float) -> tuple[float, float]:
    """Default ``(T_min, T_max)`` of a free final time around the guess ``duration`` (s), for a
    pre-impact window ``t_k`` (s): ``(max(4 t_k, T/3), 3 T)``."""
    return max(4.0 * t_k, duration / 3.0), 3.0 * duration
