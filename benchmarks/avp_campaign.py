"""AVP against one-shot over seeds and distances on a 90-degree pad (issue "closed-loop AVP").

``python -m benchmarks.avp_campaign [--quick] [--seeds N] [--detection analytic|rendered]``
prints, per distance and mode: success rate, mean and RMS in-plane interception error, mean
anticipation RMSE, mean visibility, and the planner's latency. ``--quick`` runs 2 seeds (the
tests call it), the full run 10, each at 1.5, 3.5 and 7.5 m, analytic detection by default.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avp_opt.avp import AvpSettings, EpisodeResult, run_episode
from avp_opt.scenario import scenario_from_flags

__all__ = ["CampaignRow", "run", "main"]


@dataclass(frozen=True)
class CampaignRow:
    """Aggregates over the seeds of one distance and mode."""

    distance: float
    mode: str
    episodes: int
    success_rate: float
    interception_mean_m: float
    """Mean in-plane distance of the contact point from the pad centre, m."""
    interception_rms: dict[str, float]
    """RMS of the lateral and up-slope interception errors, m."""
    anticipation_rmse: dict[str, float]
    """Mean over episodes of the per-axis anticipation RMSE, m (AVP only)."""
    visibility_time: float
    latency_p50_ms: float
    statuses: dict[str, int]


def _row(distance: float, mode: str, results: list[EpisodeResult]) -> CampaignRow:
    ie = np.array(
        [[r.interception_error["lateral"], r.interception_error["upslope"]] for r in results]
    )
    an = np.array([[r.anticipation_rmse[a] for a in "xyz"] for r in results])
    statuses: dict[str, int] = {}
    for r in results:
        statuses[r.exit_status.value] = statuses.get(r.exit_status.value, 0) + 1
    with np.errstate(all="ignore"):
        anm = np.nanmean(an, axis=0) if np.isfinite(an).any() else np.full(3, np.nan)
    return CampaignRow(
        distance=distance,
        mode=mode,
        episodes=len(results),
        success_rate=float(np.mean([r.success for r in results])),
        interception_mean_m=float(np.mean(np.hypot(ie[:, 0], ie[:, 1]))),
        interception_rms={
            "lateral": float(np.sqrt(np.mean(ie[:, 0] ** 2))),
            "upslope": float(np.sqrt(np.mean(ie[:, 1] ** 2))),
        },
        anticipation_rmse={a: float(v) for a, v in zip("xyz", anm, strict=True)},
        visibility_time=float(np.nanmean([r.visibility["time"] for r in results])),
        latency_p50_ms=float(np.nanmedian([r.plan_latency_ms["p50"] for r in results])),
        statuses=statuses,
    )


def run(
    distances: Sequence[float],
    seeds: Sequence[int],
    detection: str = "analytic",
    modes: Sequence[str] = ("oneshot", "avp"),
    noise: float | None = None,
    progress: bool = False,
) -> list[CampaignRow]:
    """Fly every (distance, mode, seed) episode and aggregate per (distance, mode); ``noise``
    is the estimate noise of :meth:`EstimatorNoise.scaled`, default the VIO-like one."""
    from avp_opt.sim.estimator import EstimatorNoise

    rows = []
    jobs = [(d, m) for d in distances for m in modes]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs) * len(seeds), desc="episodes", file=sys.stderr)
    for d, m in jobs:
        scenario = scenario_from_flags(distance=d, incline_deg=90.0)
        settings = AvpSettings(mode=m, detection=detection, keep_frames=0)
        if noise is not None:
            settings = dataclasses.replace(settings, noise=EstimatorNoise.scaled(noise))
        results = []
        for seed in seeds:
            results.append(run_episode(scenario, settings, seed=seed))
            if bar is not None:
                bar.update()
        rows.append(_row(d, m, results))
    if bar is not None:
        bar.close()
    return rows


def table(rows: Sequence[CampaignRow]) -> str:
    """The printed table."""
    head = (
        f"{'dist':>5} {'mode':>8} {'n':>3} {'success':>8} {'|e| mean':>9} {'lat rms':>8} "
        f"{'up rms':>8} {'anti x':>8} {'anti z':>8} {'vis':>5} {'p50 ms':>7}  statuses"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"{r.distance:5.1f} {r.mode:>8} {r.episodes:3d} {100 * r.success_rate:7.0f}% "
            f"{r.interception_mean_m:9.4f} {r.interception_rms['lateral']:8.4f} "
            f"{r.interception_rms['upslope']:8.4f} {r.anticipation_rmse['x']:8.4f} "
            f"{r.anticipation_rmse['z']:8.4f} {100 * r.visibility_time:4.0f}% "
            f"{r.latency_p50_ms:7.1f}  {r.statuses}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.avp_campaign", description=__doc__)
    p.add_argument("--quick", action="store_true", help="2 seeds (for the tests)")
    p.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    p.add_argument("--detection", choices=("analytic", "rendered"), default="analytic")
    p.add_argument(
        "--noise", type=float, help="state-estimate noise std (m, m/s); default VIO-like"
    )
    args = p.parse_args(argv)
    distances = (1.5, 3.5, 7.5)
    seeds = range(2 if args.quick else args.seeds)
    rows = run(distances, list(seeds), args.detection, noise=args.noise, progress=not args.quick)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
