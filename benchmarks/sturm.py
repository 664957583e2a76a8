"""Latency of the global thrust bound check (paper eq. "global constraint", Algorithm "GBC").

Plans the 90-degree wall at 1.5, 3.5 and 7.5 m and times, on each planned trajectory,
:func:`avp_opt.thrust_bounds.check_thrust` as the planner calls it (float prefilter with a
rigorous rounding-error bound, exact fallback) against the exact-only path
(``float_prefilter=False``: exact rational ``H``, exact Bernstein / Sturm). Prints the median and
p99 (ms) of each, their ratio, and which method decided the bounds (e.g. ``bernstein-float``);
``--json F`` writes them. Both paths must reach the same decisions (checked).

    python -m benchmarks.sturm [--quick] [--json F]
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from avp_opt.planner import plan
from avp_opt.scenario import scenario_from_flags
from avp_opt.thrust_bounds import ThrustCheck, check_thrust
from avp_opt.timing import median_p99, timed

FULL = {"runs": 2000, "exact_runs": 200}
QUICK = {"runs": 20, "exact_runs": 5}
DISTANCES = (1.5, 3.5, 7.5)


def _timed(call: Callable[[], object], runs: int) -> tuple[float, float]:
    """Median and p99 (ms) of ``runs`` calls."""
    return median_p99(timed(call, runs)[0])


def _methods(checks: list[ThrustCheck]) -> str:
    count = Counter(m for c in checks for m in (c.upper.method, c.lower.method))
    return ", ".join(f"{k} x{v}" for k, v in sorted(count.items()))


def run(cfg: dict[str, int]) -> dict[str, dict[str, float | str]]:
    """The figures: ``{"<distance> m <path>": {"median_ms", "p99_ms", "methods",
    "vs_exact"}}`` with ``path`` ``fast`` (the planner's call) or ``exact`` (exact only);
    ``vs_exact`` is the ratio of the median to the exact-only one on the same trajectory."""
    results: dict[str, dict[str, float | str]] = {}
    for d in DISTANCES:
        sc = scenario_from_flags(distance=d, incline_deg=90)
        traj = plan(sc).trajectory
        fast = check_thrust(traj, sc.vehicle)
        exact = check_thrust(traj, sc.vehicle, float_prefilter=False)
        for f, e in zip(fast, exact, strict=True):
            if (f.upper.satisfied, f.lower.satisfied) != (e.upper.satisfied, e.lower.satisfied):
                raise RuntimeError(f"fast and exact thrust checks disagree at {d} m: {f} {e}")
        paths = {
            "fast": (functools.partial(check_thrust, traj, sc.vehicle), cfg["runs"], fast),
            "exact": (
                functools.partial(check_thrust, traj, sc.vehicle, float_prefilter=False),
                cfg["exact_runs"],
                exact,
            ),
        }
        for name, (call, runs, checks) in paths.items():
            med, p99 = _timed(call, runs)
            results[f"{d:g} m {name}"] = {
                "median_ms": med,
                "p99_ms": p99,
                "methods": _methods(checks),
            }
        ref = float(results[f"{d:g} m exact"]["median_ms"])
        for name in paths:
            key = f"{d:g} m {name}"
            results[key]["vs_exact"] = float(results[key]["median_ms"]) / ref
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few runs (seconds)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    res = run(QUICK if args.quick else FULL)
    print(f"{'trajectory / path':18s} {'median ms':>10s} {'p99 ms':>10s} {'/ exact':>8s}  methods")
    for key, v in res.items():
        print(
            f"{key:18s} {v['median_ms']:10.4f} {v['p99_ms']:10.4f} {v['vs_exact']:8.3f}  "
            f"{v['methods']}"
        )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
