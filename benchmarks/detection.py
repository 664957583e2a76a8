"""Tag detection in the simulator: localisation error against distance for both modes.

Calibration geometry of :func:`avp_opt.sim.detection.calibration_samples`: the body hovers
level, facing the pad along the approach direction, camera level with the tag centre, with a
small random jitter of the pose; sensor noise 2 grey levels, no motion blur, the default camera
(640x480, 70 deg horizontal FoV) and 0.3 m tag. For each pad inclination (90, 60, 30 deg) and
distance we print the detection rate, the RMS position error, the mean error along the line of
sight (the detector's range bias) and the RMS normal error, for the rendered and the analytic
mode; then the median time of a rendered frame (render alone, and render + detection), the
largest distance at which the rendered tag is found in at least half of the frames, and the
calibration fit against :data:`avp_opt.sim.detection.DEFAULT_ERROR_MODEL`.

    python -m benchmarks.detection [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from avp_opt.scenario import Scenario
from avp_opt.sim.apriltag_detector import RenderedDetector
from avp_opt.sim.detection import (
    DEFAULT_ERROR_MODEL,
    CalibrationCell,
    ErrorModel,
    calibration_samples,
    fit_error_model,
    pooled_spreads,
)

INCLINATIONS = (90.0, 60.0, 30.0)
DISTANCES = (1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 7.5, 9.0)
QUICK_DISTANCES = (1.5, 3.5, 7.5)
RANGE_SWEEP = tuple(float(d) for d in np.arange(7.5, 16.01, 0.5))
QUICK_RANGE_SWEEP = (7.5, 9.0, 10.5, 12.0, 13.5, 15.0)


@dataclass
class Row:
    """Errors of one mode at one inclination and distance."""

    mode: str
    inclination_deg: float
    distance: float
    rate: float
    position_rms: float
    """RMS of the position error's norm, m (flips included)."""
    axial_bias: float
    """Mean error along the line of sight, m (negative: estimated too close)."""
    normal_rms: float
    """RMS angle between the estimated and the true normal, rad (flips included)."""
    flips: int


@dataclass
class Report:
    rows: list[Row]
    render_ms: float
    frame_ms: float
    max_distance: dict[float, float]
    """Per inclination, the largest swept distance with a detection rate >= 0.5, m (NaN: none)."""
    fitted: ErrorModel
    calibration_call: str
    fit_spreads: dict[float, tuple[float, float, float]]
    """Measured pooled spreads of the calibration run, per distance (m, m, rad)."""


def _row(mode: str, cell: CalibrationCell) -> Row:
    n = cell.axial.size
    if n == 0:
        nan = math.nan
        return Row(mode, cell.inclination_deg, cell.distance, 0.0, nan, nan, nan, 0)
    err2 = cell.axial**2 + np.sum(cell.lateral**2, axis=1)
    return Row(
        mode=mode,
        inclination_deg=cell.inclination_deg,
        distance=cell.distance,
        rate=cell.detection_rate,
        position_rms=float(np.sqrt(np.mean(err2))),
        axial_bias=float(np.mean(cell.axial)),
        normal_rms=float(np.sqrt(np.mean(cell.angle**2))),
        flips=int(cell.flips.sum()),
    )


def _render_time(scenario: Scenario, frames: int) -> float:
    det = RenderedDetector(scenario, 0, blur=False)
    x = np.asarray(scenario.target.position) - 3.5 * scenario.pad.approach
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        det.render(x, np.eye(3), np.zeros(3))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(quick: bool = False, seed: int = 0) -> Report:
    """Run the study (``quick``: 3 distances, 10 frames per cell, a 2-distance calibration)."""
    scenario = Scenario()
    distances = QUICK_DISTANCES if quick else DISTANCES
    trials = 10 if quick else 50
    rows: list[Row] = []
    frame_s: list[np.ndarray] = []
    for mode in ("rendered", "analytic"):
        cells = calibration_samples(scenario, distances, INCLINATIONS, trials, seed, mode=mode)
        rows += [_row(mode, c) for c in cells]
        if mode == "rendered":
            frame_s += [c.frame_s for c in cells]
    sweep = QUICK_RANGE_SWEEP if quick else RANGE_SWEEP
    sweep_cells = calibration_samples(
        scenario, sweep, INCLINATIONS, 6 if quick else 20, seed + 1, mode="rendered"
    )
    max_distance: dict[float, float] = {}
    for incl in INCLINATIONS:
        ok = [
            c.distance for c in sweep_cells if c.inclination_deg == incl and c.detection_rate >= 0.5
        ]
        max_distance[incl] = max(ok) if ok else math.nan
    cal_distances = (3.5, 7.5) if quick else (1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 7.5)
    cal_trials, cal_seed = (10, seed + 2) if quick else (100, 0)
    # calibrate_error_model is calibration_samples followed by fit_error_model: run the two
    # steps here to print the measured spreads as well.
    cal_cells = calibration_samples(scenario, cal_distances, INCLINATIONS, cal_trials, cal_seed)
    call = (
        f"calibrate_error_model(Scenario(), distances={cal_distances}, "
        f"inclinations_deg={INCLINATIONS}, trials={cal_trials}, seed={cal_seed})"
    )
    spreads = {d: pooled_spreads([c for c in cal_cells if c.distance == d]) for d in cal_distances}
    return Report(
        rows=rows,
        render_ms=1e3 * _render_time(scenario, 10 if quick else 50),
        frame_ms=1e3 * float(np.median(np.concatenate(frame_s))),
        max_distance=max_distance,
        fitted=fit_error_model(cal_cells),
        calibration_call=call,
        fit_spreads=spreads,
    )


def _model_line(name: str, m: ErrorModel) -> str:
    return (
        f"{name:9} axial {m.axial0 * 1e3:.3g} mm + {m.axial2 * 1e3:.3g} mm/m^2 d^2, "
        f"lateral {m.lateral0 * 1e3:.3g} mm + {m.lateral2 * 1e3:.3g} mm/m^2 d^2, "
        f"tilt {math.degrees(m.angle0):.3g} deg + {math.degrees(m.angle2):.3g} deg/m^2 d^2"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 distances, 10 frames per cell")
    args = parser.parse_args(argv)
    rep = run(quick=args.quick)
    print("localisation error against distance (noise 2 grey levels, no blur, 0.3 m tag)")
    print(
        f"{'incl':>5} {'dist':>5} | {'rendered: rate':>14} {'pos mm':>8} {'bias mm':>8} "
        f"{'n deg':>6} {'flips':>5} | {'analytic: rate':>14} {'pos mm':>8} {'n deg':>6}"
    )
    by_key = {(r.mode, r.inclination_deg, r.distance): r for r in rep.rows}
    for r in rep.rows:
        if r.mode != "rendered":
            continue
        a = by_key[("analytic", r.inclination_deg, r.distance)]
        print(
            f"{r.inclination_deg:5.0f} {r.distance:5.1f} | {r.rate:14.2f} "
            f"{r.position_rms * 1e3:8.2f} {r.axial_bias * 1e3:8.2f} "
            f"{math.degrees(r.normal_rms):6.2f} {r.flips:5d} | {a.rate:14.2f} "
            f"{a.position_rms * 1e3:8.2f} {math.degrees(a.normal_rms):6.2f}"
        )
    print(
        f"\nrendered frame, median: render {rep.render_ms:.1f} ms, "
        f"render + detection {rep.frame_ms:.1f} ms (640x480, one thread)"
    )
    print(
        "largest distance with >= 50 % detections: "
        + ", ".join(f"{i:.0f} deg: {d:.1f} m" for i, d in rep.max_distance.items())
    )
    print(f"\ncalibration: {rep.calibration_call}")
    print(
        f"{'dist':>5} {'axial mm':>9} {'model':>7} {'lat mm':>7} {'model':>7} "
        f"{'tilt deg':>8} {'model':>7}"
    )
    m = DEFAULT_ERROR_MODEL
    for d, (ax, lat, tilt) in rep.fit_spreads.items():
        print(
            f"{d:5.1f} {ax * 1e3:9.2f} {m.axial_std(d) * 1e3:7.2f} {lat * 1e3:7.3f} "
            f"{m.lateral_std(d) * 1e3:7.3f} {math.degrees(tilt):8.2f} "
            f"{math.degrees(m.angle_std(d)):7.2f}"
        )
    print("(model: DEFAULT_ERROR_MODEL)")
    print(_model_line("fitted", rep.fitted))
    print(_model_line("default", DEFAULT_ERROR_MODEL))
    return 0


if __name__ == "__main__":
    sys.exit(main())
