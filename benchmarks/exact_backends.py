"""Time of the exact path per kernel of :class:`avp_opt.exact_poly.QPoly` (python-flint against
pure-Python Fractions), measured in one run on the same trajectories.

* ``thrust <d> m``: the exact-only thrust check
  (:func:`avp_opt.thrust_bounds.check_thrust` with ``float_prefilter=False``, what
  ``python -m benchmarks.sturm`` reports as ``exact``) on the 90-degree wall plans at 1.5, 3.5
  and 7.5 m;
* ``dynamics 3.5 m``: :func:`avp_opt.dynamic_bounds.check_dynamics` of the appendix limits
  (body rate and moment of :data:`avp_opt.sim.flight_limits.FLIGHT_LIMITS`, thrust rate 20 N/s,
  angular acceleration 200 rad/s^2) on the 3.5 m plan;
* ``plan 3.5 m``: the whole :func:`avp_opt.planner.plan` of the 3.5 m wall with the flight
  limits, ``planner.dynamic_check = "exact"``.

Prints the median and p99 (ms) per kernel and the ratio to the first kernel's median;
``--json F`` writes them. Every kernel must reach the same decisions (checked: the results
are exact, so they are equal).

    python -m benchmarks.exact_backends [--quick] [--json F]
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from avp_opt.dynamic_bounds import DynamicLimits, check_dynamics
from avp_opt.exact_poly import BACKENDS, exact_backend
from avp_opt.planner import plan
from avp_opt.scenario import scenario_from_flags
from avp_opt.sim.flight_limits import FLIGHT_LIMITS, flight_scenario
from avp_opt.thrust_bounds import check_thrust
from avp_opt.timing import median_p99, timed

FULL = {"thrust_runs": 100, "dynamics_runs": 10, "plan_runs": 5}
QUICK = {"thrust_runs": 3, "dynamics_runs": 1, "plan_runs": 1}
DISTANCES = (1.5, 3.5, 7.5)
LIMITS = DynamicLimits(
    thrust_rate_max=20.0,
    body_rate_max=FLIGHT_LIMITS.body_rate_max,
    angular_accel_max=200.0,
    moment_max=FLIGHT_LIMITS.moment_max,
)
"""The appendix limits timed by ``dynamics 3.5 m``."""


def _cases(cfg: dict[str, int]) -> dict[str, tuple[Callable[[], Any], int]]:
    """``{name: (call, runs)}``; each call returns what is compared across kernels."""
    cases: dict[str, tuple[Callable[[], Any], int]] = {}
    for d in DISTANCES:
        sc = scenario_from_flags(distance=d, incline_deg=90)
        traj = plan(sc).trajectory
        call = functools.partial(check_thrust, traj, sc.vehicle, float_prefilter=False)
        cases[f"thrust {d:g} m"] = (call, cfg["thrust_runs"])
    flight = flight_scenario(scenario_from_flags(distance=3.5, incline_deg=90))
    traj = plan(flight).trajectory
    cases["dynamics 3.5 m"] = (
        functools.partial(check_dynamics, traj, flight.vehicle, LIMITS),
        cfg["dynamics_runs"],
    )

    def plan_decisions() -> Any:
        res = plan(flight)
        return res.trajectory.coeffs.tolist(), res.extensions, res.dynamic_checks

    cases["plan 3.5 m"] = (plan_decisions, cfg["plan_runs"])
    return cases


def run(cfg: dict[str, int]) -> dict[str, dict[str, float]]:
    """The figures: ``{"<case> <kernel>": {"median_ms", "p99_ms", "vs_first"}}``, ``vs_first``
    the ratio of the median to the first kernel's (:data:`avp_opt.exact_poly.BACKENDS` order)
    on the same case."""
    results: dict[str, dict[str, float]] = {}
    for case, (call, runs) in _cases(cfg).items():
        values = []
        ref = 0.0
        for name in BACKENDS:
            with exact_backend(name):
                times, value = timed(call, runs)
            values.append(value)
            med, p99 = median_p99(times)
            ref = ref or med
            results[f"{case} {name}"] = {"median_ms": med, "p99_ms": p99, "vs_first": med / ref}
        if any(v != values[0] for v in values[1:]):
            raise RuntimeError(f"the exact kernels disagree on {case}")
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one or a few runs (seconds)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    res = run(QUICK if args.quick else FULL)
    print(f"kernels: {', '.join(BACKENDS)}")
    print(f"{'case / kernel':24s} {'median ms':>11s} {'p99 ms':>11s} {'/ first':>8s}")
    for key, v in res.items():
        print(f"{key:24s} {v['median_ms']:11.3f} {v['p99_ms']:11.3f} {v['vs_first']:8.3f}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
