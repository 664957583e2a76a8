"""The replanning step's latency on a moving pad, in one process (issue 21's p99 target).

``python -m benchmarks.moving_pad_latency [--quick] [--seeds N] [--detection analytic|rendered]``
flies AVP episodes one after the other in this process (nothing else of ours running: the
``moving-pad`` experiment's figure comes from two workers sharing two cores with the renderer)
onto a pad moving at 2 m/s across and along the approach, and the same cells with the pad at
rest, and prints the wall-clock latency of every replanning step (anticipation, aim, plan and
checks: :attr:`~avp_opt.avp.PlanRecord.latency_s`): median, p99 and max per cell and pooled,
against the 33.3 ms period. ``--quick``: one analytic episode per cell on the 3.5 m wall.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from avp_opt.avp import run_episode
from avp_opt.experiments.closed_loop import EpisodeTask, episode_settings, scenario_for
from avp_opt.machine import machine_info

__all__ = ["PERIOD_MS", "latencies", "main"]

PERIOD_MS = 1e3 / 30.0
"""The replanning period, ms."""
CELLS = ((3.5, 90.0), (7.5, 90.0), (3.5, 60.0))
MOTIONS = (("static", 0.0), ("lateral", 2.0), ("toward", 2.0))


def latencies(task: EpisodeTask) -> np.ndarray:
    """The replanning latencies of one episode of ``task``, ms (the first plan, made while
    hovering, left out)."""
    res = run_episode(scenario_for(task), episode_settings(task), seed=task.seed)
    return np.array([1e3 * p.latency_s for p in res.plans[1:]], float)


def _row(name: str, lat: np.ndarray) -> str:
    if lat.size == 0:
        return f"{name:34s} no replans"
    med, p99, mx = np.median(lat), np.percentile(lat, 99), lat.max()
    mark = "within" if p99 <= PERIOD_MS else "beyond"
    return f"{name:34s} {lat.size:5d} {med:8.1f} {p99:8.1f} {mx:8.1f}  p99 {mark} the period"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one analytic episode per cell, 3.5 m")
    ap.add_argument("--seeds", type=int, default=2, help="episodes per cell (default 2)")
    ap.add_argument("--detection", choices=("analytic", "rendered"), default="rendered")
    args = ap.parse_args(argv)
    cells = CELLS[:1] if args.quick else CELLS
    seeds = 1 if args.quick else args.seeds
    detection = "analytic" if args.quick else args.detection
    info = machine_info()
    print(f"machine: {info['CPU']}, {info['cores']}, Python {info['Python']}")
    print(f"{'cell':34s} {'steps':>5s} {'median':>8s} {'p99':>8s} {'max':>8s}  (ms)")
    pooled: dict[str, list[np.ndarray]] = {"static": [], "moving": []}
    for d, inc in cells:
        for motion, speed in MOTIONS:
            direction = "lateral" if motion == "static" else motion
            lat = np.concatenate(
                [
                    latencies(
                        EpisodeTask(
                            d,
                            "avp",
                            detection,
                            seed,
                            incline_deg=inc,
                            pad_speed=speed,
                            pad_direction=direction,
                        )
                    )
                    for seed in range(seeds)
                ]
            )
            pooled["static" if motion == "static" else "moving"].append(lat)
            label = f"{d:g} m {inc:g} deg, " + (
                "pad at rest" if motion == "static" else f"{motion} {speed:g} m/s"
            )
            print(_row(label, lat), flush=True)
    for name, parts in pooled.items():
        print(_row(f"pooled, pad {name}", np.concatenate(parts)))
    print(f"load {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
