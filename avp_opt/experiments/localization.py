"""Figure "target localization" (fig:target_localization): tag localisation error against
distance at several pad inclinations, from the rendered camera and the real AprilTag detector.

The paper flies the quadrotor level with the tag and backs away horizontally, comparing the
AprilTag pose with motion capture at several inclines; it reports that the error "increases
exponentially" with distance (its figure carries no numbers). We reproduce the procedure in the
simulator: for each inclination and distance ``d`` the body hovers level, facing the pad along the
approach direction, its camera centre at ``s - d c_W`` (the geometry of
:func:`avp_opt.sim.detection.calibration_samples`), with a random pose jitter per frame (std
2 cm per axis and 1 deg per rotation axis, so that the tag falls on different sub-pixel phases).
Each frame is rendered by :func:`avp_opt.sim.tag_render.render_frame` (sensor noise 2 grey
levels, its own seed, no motion blur) and detected by pupil-apriltags with the simulator's
settings (:class:`avp_opt.sim.apriltag_detector.RenderedDetector`); the visibility rule of the
simulator is not applied, the detector alone decides.

Per frame, with ``p_c``, ``R_wc`` the camera pose and ``t`` the detector's tag centre in the
camera frame: the position error ``e = p_c + R_wc t - s`` (m, world), its component along the
line of sight from the camera to the tag (the optical axis up to the jitter; negative: estimated
too close), the norm of the rest, and the angle between the estimated and the true pad normal.
Rows: one per (tag size, inclination, distance) with the detection rate and the mean errors with
Student-t 95 % intervals over the detected frames. Besides the scenario's 0.3 m tag, a 0.5 m tag
facing the camera at 1 m and 7.5 m is measured for the reading notes' anchor numbers (about 1 mm
at 1 m and about 10 cm along the optical axis at 7.5 m, measured with a 0.5 m tag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..scenario import Scenario
from ..sim.apriltag_detector import RenderedDetector
from ..sim.tag_render import render_frame
from .base import Comparison, Experiment, ExperimentOutput, RunConfig
from .executor import task_seeds
from .stats import mean_ci, wilson_ci

__all__ = [
    "EXPERIMENT",
    "CellSpec",
    "FrameResult",
    "Growth",
    "cell_scenario",
    "frame_pose",
    "growth",
    "localise_cell",
    "run",
]

INCLINATIONS_DEG = (90.0, 60.0, 30.0)
DISTANCES = (1.0, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5)
QUICK_DISTANCES = (1.0, 3.5, 7.5)
ANCHOR_TAG_SIZE = 0.5
"""Tag side of the reading notes' anchor measurements, m."""
ANCHOR_DISTANCES = (1.0, 7.5)
POSITION_JITTER = 0.02
"""Std of the body position jitter per axis, m."""
ATTITUDE_JITTER = math.radians(1.0)
"""Std of the body attitude jitter per rotation axis, rad."""
NOISE_STD = 2.0
"""Sensor noise, grey levels."""


@dataclass(frozen=True)
class CellSpec:
    """One cell of the figure: pad inclination (deg), camera-to-tag distance (m), tag side (m),
    frames and the cell's seed (pose jitter and the frames' noise seeds derive from it)."""

    inclination_deg: float
    distance: float
    tag_size: float
    trials: int
    seed: int


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One rendered and detected frame.

    Attributes
    ----------
    x, R : numpy.ndarray
        True body position (m, shape (3,)) and body to world rotation (shape (3, 3)).
    noise_seed : int
        Seed of the frame's sensor noise (``numpy.random.default_rng(noise_seed)``).
    pose_t, pose_R : numpy.ndarray or None
        The detector's tag centre (m) and tag to camera rotation (pupil-apriltags convention),
        camera frame; ``None`` when the tag was not found.
    position_error : float
        Norm of the world position error of the tag centre, m (NaN when not detected).
    axial_error : float
        Its component along the line of sight, m (negative: estimated too close).
    lateral_error : float
        Norm of its component perpendicular to the line of sight, m.
    normal_error : float
        Angle between the estimated and the true outward normal, rad.
    """

    x: np.ndarray
    R: np.ndarray
    noise_seed: int
    pose_t: np.ndarray | None
    pose_R: np.ndarray | None
    position_error: float
    axial_error: float
    lateral_error: float
    normal_error: float

    @property
    def detected(self) -> bool:
        """Whether the detector found the tag."""
        return self.pose_t is not None


def cell_scenario(spec: CellSpec) -> Scenario:
    """The default scenario with the cell's inclination and tag size."""
    sc = Scenario()
    target = replace(sc.target, inclination_deg=spec.inclination_deg, size=spec.tag_size)
    return sc.replace(target=target)


def frame_pose(
    det: RenderedDetector, distance: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A jittered level pose facing the pad with the camera ``distance`` (m) from the tag centre;
    draws six normals from ``rng``. Returns the body position (m) and rotation."""
    psi = math.radians(det.target.azimuth_deg)
    R0 = Rotation.from_euler("z", psi).as_matrix()
    R = R0 @ Rotation.from_rotvec(rng.normal(0.0, ATTITUDE_JITTER, 3)).as_matrix()
    c_w = R0 @ det.camera.R_body_cam[:, 2]
    x = det.s - distance * c_w - R @ det.camera.offset + rng.normal(0.0, POSITION_JITTER, 3)
    return x, R


def _frame(det: RenderedDetector, x: np.ndarray, R: np.ndarray, noise_seed: int) -> FrameResult:
    image = render_frame(
        det.camera,
        det.s,
        det.pad,
        det.target.size,
        x,
        R,
        rng=np.random.default_rng(noise_seed),
        noise_std=NOISE_STD,
        blur=False,
    )
    found = det.detect(image)
    if found is None:
        nan = math.nan
        return FrameResult(x, R, noise_seed, None, None, nan, nan, nan, nan)
    R_wc, p_c = det.camera.pose_world(x, R)
    t = np.asarray(found.pose_t, dtype=float).reshape(3)
    pose_R = np.asarray(found.pose_R, dtype=float).reshape(3, 3)
    err = p_c + R_wc @ t - det.s
    los = (det.s - p_c) / np.linalg.norm(det.s - p_c)
    axial = float(err @ los)
    normal = -(R_wc @ pose_R[:, 2])
    cos_n = float(np.clip(normal @ det.pad.normal / np.linalg.norm(normal), -1.0, 1.0))
    return FrameResult(
        x=x,
        R=R,
        noise_seed=noise_seed,
        pose_t=t,
        pose_R=pose_R,
        position_error=float(np.linalg.norm(err)),
        axial_error=axial,
        lateral_error=float(np.linalg.norm(err - axial * los)),
        normal_error=math.acos(cos_n),
    )


def localise_cell(spec: CellSpec) -> list[FrameResult]:
    """Render and detect ``spec.trials`` frames of one cell (module level: executor task)."""
    det = RenderedDetector(cell_scenario(spec), None, noise_std=NOISE_STD, blur=False)
    rng = np.random.default_rng(spec.seed)
    frames = []
    for _ in range(spec.trials):
        x, R = frame_pose(det, spec.distance, rng)
        frames.append(_frame(det, x, R, int(rng.integers(2**32))))
    return frames


def _row(spec: CellSpec, frames: list[FrameResult]) -> dict[str, Any]:
    ok = [f for f in frames if f.detected]
    rate, rate_lo, rate_hi = wilson_ci(len(ok), len(frames))
    pos = mean_ci([f.position_error for f in ok])
    ax = mean_ci([f.axial_error for f in ok])
    lat = mean_ci([f.lateral_error for f in ok])
    ang = np.array([f.normal_error for f in ok])
    return {
        "tag_size_m": spec.tag_size,
        "inclination_deg": spec.inclination_deg,
        "distance_m": spec.distance,
        "frames": len(frames),
        "detections": len(ok),
        "detection_rate": rate,
        "rate_ci_low": rate_lo,
        "rate_ci_high": rate_hi,
        "position_error_mm": 1e3 * pos[0],
        "position_ci_low_mm": 1e3 * pos[1],
        "position_ci_high_mm": 1e3 * pos[2],
        "axial_error_mm": 1e3 * ax[0],
        "axial_ci_low_mm": 1e3 * ax[1],
        "axial_ci_high_mm": 1e3 * ax[2],
        "axial_rms_mm": 1e3 * float(np.sqrt(np.mean([f.axial_error**2 for f in ok])))
        if ok
        else math.nan,
        "lateral_error_mm": 1e3 * lat[0],
        "lateral_ci_low_mm": 1e3 * lat[1],
        "lateral_ci_high_mm": 1e3 * lat[2],
        "normal_rms_deg": math.degrees(float(np.sqrt(np.mean(ang**2)))) if ok else math.nan,
        "flips": int(np.sum(ang > math.radians(30.0))),
    }


@dataclass(frozen=True)
class Growth:
    """How the mean position error ``E(d)`` of one inclination grows with the distance ``d``:
    least-squares fits in log space of the power law ``log E = a + b log d`` (``exponent`` b)
    and of the exponential ``log E = a + k d`` (``rate`` k, 1/m), each with its R^2, and
    whether ``E`` increases from each distance to the next."""

    exponent: float
    exponent_r2: float
    rate: float
    rate_r2: float
    monotone: bool


def growth(rows: list[dict[str, Any]], tag_size: float) -> dict[float, Growth]:
    """:class:`Growth` per inclination, from the rows of ``tag_size`` (m) with detections;
    inclinations with fewer than three such distances are left out."""
    fits: dict[float, Growth] = {}
    for incl in sorted({r["inclination_deg"] for r in rows}, reverse=True):
        cells = sorted(
            (
                r
                for r in rows
                if r["inclination_deg"] == incl
                and r["tag_size_m"] == tag_size
                and math.isfinite(r["position_error_mm"])
            ),
            key=lambda r: r["distance_m"],
        )
        if len(cells) < 3:
            continue
        d = np.array([r["distance_m"] for r in cells])
        y = np.log([r["position_error_mm"] for r in cells])
        fit = []
        for xs in (np.log(d), d):
            coef = np.polyfit(xs, y, 1)
            resid = y - np.polyval(coef, xs)
            fit += [float(coef[0]), float(1.0 - resid @ resid / np.sum((y - y.mean()) ** 2))]
        fits[incl] = Growth(fit[0], fit[1], fit[2], fit[3], bool(np.all(np.diff(y) > 0.0)))
    return fits


def _figure(rows: list[dict[str, Any]]) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for incl in INCLINATIONS_DEG:
        for size, style in ((Scenario().target.size, "o-"), (ANCHOR_TAG_SIZE, "s")):
            r = [
                x
                for x in rows
                if x["inclination_deg"] == incl and x["tag_size_m"] == size and x["detections"]
            ]
            if not r:
                continue
            d = np.array([x["distance_m"] for x in r])
            for ax, key in ((axes[0], "position"), (axes[1], "lateral")):
                m = np.array([x[f"{key}_error_mm"] for x in r])
                lo = np.array([x[f"{key}_ci_low_mm"] for x in r])
                hi = np.array([x[f"{key}_ci_high_mm"] for x in r])
                bars = np.nan_to_num(np.vstack([m - np.maximum(lo, 1e-3), hi - m]))
                ax.errorbar(
                    d,
                    m,
                    yerr=bars,
                    fmt=style,
                    mfc="none" if size == ANCHOR_TAG_SIZE else None,
                    capsize=3,
                    label=f"{incl:g} deg, {size:g} m tag",
                )
    axes[0].set(
        ylabel="mean position error (mm)", title="tag centre (mostly along the line of sight)"
    )
    axes[1].set(ylabel="mean lateral error (mm)", title="perpendicular to the line of sight")
    for ax in axes:
        ax.set(xlabel="camera to tag distance (m)", yscale="log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("AprilTag localisation error against distance (rendered frames, 95 % CI)")
    fig.tight_layout()
    return fig


def _cell(rows: list[dict[str, Any]], size: float, incl: float, d: float) -> dict[str, Any]:
    return next(
        r
        for r in rows
        if r["tag_size_m"] == size and r["inclination_deg"] == incl and r["distance_m"] == d
    )


def _comparisons(rows: list[dict[str, Any]], fits: dict[float, Growth]) -> list[Comparison]:
    size = Scenario().target.size
    near, far = min(r["distance_m"] for r in rows), max(r["distance_m"] for r in rows)
    out = []
    for incl in INCLINATIONS_DEG:
        for d in (near, far):
            r = _cell(rows, size, incl, d)
            out.append(
                Comparison(
                    f"position error, {incl:g} deg, {d:g} m, {size:g} m tag",
                    r["position_error_mm"],
                    None,
                    "mm",
                    (r["position_ci_low_mm"], r["position_ci_high_mm"]),
                    r["detections"],
                    f"detection rate {r['detection_rate']:.2f}; the paper's figure has no numbers",
                )
            )
    for d, key, paper in ((1.0, "position", "~1"), (7.5, "axial", "~100 (size)")):
        r = _cell(rows, ANCHOR_TAG_SIZE, 90.0, d)
        out.append(
            Comparison(
                f"{key} error, 90 deg, {d:g} m, {ANCHOR_TAG_SIZE:g} m tag",
                r[f"{key}_error_mm"],
                paper,
                "mm",
                (r[f"{key}_ci_low_mm"], r[f"{key}_ci_high_mm"]),
                r["detections"],
                "paper column: the reading notes' anchor (0.5 m tag, another renderer)",
            )
        )
    for incl, g in fits.items():
        out.append(
            Comparison(
                f"growth of the position error with distance, {incl:g} deg",
                f"d^{g.exponent:.2f} (R2 {g.exponent_r2:.3f}), exp({g.rate:.2f}/m d) "
                f"(R2 {g.rate_r2:.3f}), {'monotone' if g.monotone else 'not monotone'}",
                "increases exponentially",
                note=f"log-space least squares, {size:g} m tag",
            )
        )
    return out


def _summary(rows: list[dict[str, Any]], fits: dict[float, Growth]) -> str:
    size = Scenario().target.size
    far = max(r["distance_m"] for r in rows)
    power = [i for i, g in fits.items() if g.exponent_r2 >= g.rate_r2]
    monotone = [i for i, g in fits.items() if g.monotone]
    exps = ", ".join(f"{g.exponent:.1f} at {i:g} deg" for i, g in fits.items())
    wall = _cell(rows, size, 90.0, far)
    anchor_near = _cell(rows, ANCHOR_TAG_SIZE, 90.0, 1.0)
    anchor_far = _cell(rows, ANCHOR_TAG_SIZE, 90.0, 7.5)
    return (
        "We agree with the paper on the shape: the rendered AprilTag's error grows steeply "
        f"with distance (monotone at {len(monotone)} of {len(fits)} inclinations; log-space "
        f"fits give d^b with b = {exps}), which is what motivates replanning. We differ on "
        "the word: a power law fits better than an exponential at "
        f"{len(power)} of {len(fits)} inclinations, as expected of a pinhole camera whose "
        "range error grows like d^2 over the tag's apparent size and faster once the tag spans "
        "few pixels; 'exponentially' in the paper reads as 'steeply'. The paper's figure "
        "carries no numbers and does not state the tag size or camera, so magnitudes cannot "
        f"be compared; with the scenario's {size:g} m tag and 640x480 70 deg camera the "
        f"wall error at {far:g} m is {wall['position_error_mm']:.0f} mm, almost all along the "
        f"line of sight (bias {wall['axial_error_mm']:.0f} mm: the detector places the tag "
        f"too {'close' if wall['axial_error_mm'] < 0 else 'far'}). Against the reading "
        "notes' anchors (0.5 m tag, facing) we measure "
        f"{anchor_near['position_error_mm']:.2f} mm at 1 m (notes: about 1 mm) and "
        f"{anchor_far['axial_error_mm']:.0f} mm along the line of sight at 7.5 m (notes: "
        f"about 10 cm): {100.0 / abs(anchor_far['axial_error_mm']):.1f} times smaller at "
        f"range and {1.0 / anchor_near['position_error_mm']:.0f} times smaller at 1 m, where "
        "our mildly noisy, anti-aliased synthetic frames and full-resolution quads are kinder "
        "than their renderer (and far kinder than a real lens, motion blur and lighting). "
        + (
            f"Inclined pads are localised better than the wall at {far:g} m because a "
            "fronto-parallel tag's pose is ill-conditioned (its normal error is largest at "
            "90 deg, and so is the range bias)."
            if all(
                _cell(rows, size, i, far)["position_error_mm"] < wall["position_error_mm"]
                for i in INCLINATIONS_DEG
                if i != 90.0
            )
            else f"At {far:g} m the wall is not the worst-localised pad."
        )
    )


def run(config: RunConfig) -> ExperimentOutput:
    """Figure "target localization": one executor task per (tag size, inclination, distance),
    each seeded by :func:`~avp_opt.experiments.executor.task_seeds`; default 100 frames per
    cell (6 quick)."""
    trials = config.trials_or(100, 6)
    size = Scenario().target.size
    distances = QUICK_DISTANCES if config.quick else DISTANCES
    cells = [(size, i, d) for i in INCLINATIONS_DEG for d in distances]
    cells += [(ANCHOR_TAG_SIZE, 90.0, d) for d in ANCHOR_DISTANCES]
    seeds = task_seeds(config.seed, len(cells))
    specs = [
        CellSpec(incl, d, s, trials, seed) for (s, incl, d), seed in zip(cells, seeds, strict=True)
    ]
    results = config.executor.map(localise_cell, specs, desc="localization")
    rows = [_row(spec, frames) for spec, frames in zip(specs, results, strict=True)]
    fits = growth(rows, size)
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=_comparisons(rows, fits),
        summary=_summary(rows, fits),
        figure=_figure(rows),
        settings={
            "frames per cell": trials,
            "camera": "640x480 px, 70 deg horizontal FoV, untilted, level with the tag",
            "tag": f"tag36h11, {size:g} m (anchor cells {ANCHOR_TAG_SIZE:g} m)",
            "pose jitter": f"{1e3 * POSITION_JITTER:g} mm, {math.degrees(ATTITUDE_JITTER):g} deg",
            "sensor noise": f"{NOISE_STD:g} grey levels, no motion blur",
            "detector": "pupil-apriltags, RenderedDetector settings (quad_decimate 1)",
            "seed": config.seed,
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="localization",
    title="Target localisation error against distance (rendered frames, AprilTag detector)",
    paper_ref='figure "target localization" (fig:target_localization)',
    run=run,
)
