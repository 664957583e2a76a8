"""Tag detection for the closed-loop simulator: the pad pose in the world, seen by the camera.

Two modes share one interface, ``observe(t, x_true, R_true, Omega_true, x_est, R_est)``:

``"rendered"`` (:class:`~avp_opt.sim.apriltag_detector.RenderedDetector`)
    Renders the camera frame from the *true* body pose (:func:`avp_opt.sim.tag_render.
    render_frame`: sensor noise, motion blur) and runs the AprilTag 3 detector of
    ``pupil_apriltags`` with its pose estimate. The tag pose in the camera frame is then mapped
    to the world through the *estimated* body pose and the camera extrinsics, which is how a
    state-estimate error propagates into the pad estimate on the real vehicle.
``"analytic"`` (:class:`AnalyticDetector`)
    No image: the true tag position and normal in the camera frame, perturbed by a Gaussian
    :class:`ErrorModel` calibrated against the rendered mode (:func:`calibrate_error_model`),
    then mapped to the world through the estimated pose in the same way.

The rendered mode needs the camera extra (OpenCV and pupil-apriltags: ``pip install
'avp-opt[camera]'``) and lives in :mod:`avp_opt.sim.apriltag_detector`, imported by
:func:`make_detector` when asked for it; this module, the analytic mode and the calibration
import neither.

Visibility (both modes). The tag is observed only when its four black-square corners, projected
with the true pose, all have depth > :data:`~avp_opt.sim.tag_geometry.MIN_DEPTH`, lie inside the
image, and the shortest side of the projected quad is at least ``min_side_px``. The default,
:data:`DEFAULT_MIN_SIDE_PX` = 8 px, is where the detector finds the rendered tag about half the
time (measured: 50 % at a shortest side of about 9 px facing the pad, 8.5 px at 60 deg, 7 px at
30 deg, noise 2 grey levels); the rendered mode may still miss a tag the rules let through.

Measured with the default camera and tag (``python -m benchmarks.detection``, which also times
rendering and detection per frame): the rendered tag is found in at least half
of the frames up to about 14.5 m facing a wall, 14.5 m at 60 deg and 8.5 m at 30 deg (calibration
geometry, noise 2 grey levels). The detector's range estimate is biased short, by about 0.7 %
at 7.5 m facing a wall (its corners fall slightly outside the true ones), and a
fronto-parallel tag's normal is poorly determined (RMS 4 to 8 deg beyond 3.5 m, against about
1 deg at 60 and 30 deg).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from scipy.optimize import nnls

from ..errors import ScenarioError
from ..extras import require
from ..scenario import PadFrame, Scenario, Target
from .camera import PinholeCamera
from .tag_geometry import MIN_DEPTH, tag_corners_world

if TYPE_CHECKING:
    from .apriltag_detector import RenderedDetector

__all__ = [
    "MODES",
    "DEFAULT_MIN_SIDE_PX",
    "PadObservation",
    "ErrorModel",
    "DEFAULT_ERROR_MODEL",
    "PadDetector",
    "AnalyticDetector",
    "make_detector",
    "pad_pose_world",
    "visible_tag_corners",
    "CalibrationCell",
    "calibration_samples",
    "pooled_spreads",
    "fit_error_model",
    "calibrate_error_model",
]

MODES = ("rendered", "analytic")
"""Detection modes accepted by :func:`make_detector`."""
DEFAULT_MIN_SIDE_PX = 8.0
"""Smallest shortest side of the projected black square for a detection, px."""
_FLIP_ANGLE = math.radians(30.0)
"""Normal errors above this are pose-ambiguity flips (the mirror solution of planar PnP)."""


# -- observation and error model ---------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PadObservation:
    """One detection of the pad.

    Attributes
    ----------
    t : float
        Time of the frame, s.
    position : numpy.ndarray
        Estimated pad centre in the world frame, m, shape (3,) (mapped through the *estimated*
        body pose).
    normal : numpy.ndarray
        Estimated outward pad normal (towards the camera side), world frame, unit, shape (3,).
    distance : float
        True distance from the camera centre to the tag centre, m.
    corners_px : numpy.ndarray or None
        Tag corners in the image, px, shape (4, 2), in the detector's order (the upright
        bitmap's top-right, top-left, bottom-left, bottom-right); for the analytic mode the
        true projections in that order.
    decision_margin : float
        The detector's decoding margin; NaN in the analytic mode.
    mode : str
        ``"rendered"`` or ``"analytic"``.
    """

    t: float
    position: np.ndarray
    normal: np.ndarray
    distance: float
    corners_px: np.ndarray | None
    decision_margin: float
    mode: str


@dataclass(frozen=True)
class ErrorModel:
    """Gaussian error of the analytic mode, in the camera frame, as a function of the distance
    ``d`` (m) from the camera to the tag centre.

    The position error has standard deviation ``axial0 + axial2 d**2`` (m) along the line of
    sight (the optical axis when the tag is centred, as in the calibration) and
    ``lateral0 + lateral2 d**2`` (m) along each of the two perpendicular directions. The normal is
    tilted by a rotation about an axis perpendicular to it whose two components each have
    standard deviation ``angle0 + angle2 d**2`` (rad); the angle between the true and the
    perturbed normal then has an RMS of ``sqrt(2)`` times that. ``min_side_px`` is the visibility
    threshold on the shortest projected side of the black square (px). The range has a bias
    (m, signed along the line of sight: negative is short), the detector's systematic error,
    which the analytic mode adds and the loop's pad filter removes
    (:mod:`avp_opt.avp.pad_filter`), since weighting detections cannot: ``b(d) exp(-(psi /
    bias_width_deg)^2)``, ``b`` interpolated linearly in ``bias_table`` (``(distance m, bias m)``
    pairs, 0 at 0, beyond the last pair growing like ``d**2``), ``psi`` the angle between the
    line of sight and the pad normal: the short range is a fronto-parallel effect (measured with
    the default camera at 7.5 m: -63 mm facing the tag, -51 mm 5 deg off, -26 mm 10 deg off,
    -12 to -20 mm 20 to 45 deg off).
    """

    axial0: float
    axial2: float
    lateral0: float
    lateral2: float
    angle0: float
    angle2: float
    min_side_px: float = DEFAULT_MIN_SIDE_PX
    bias_table: tuple[tuple[float, float], ...] = ()
    bias_width_deg: float = 10.0

    def __post_init__(self) -> None:
        for name in ("axial0", "axial2", "lateral0", "lateral2", "angle0", "angle2"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ScenarioError(f"ErrorModel.{name} must be finite and >= 0, got {value}")
        table = np.asarray(self.bias_table, float).reshape(-1, 2)
        if not (np.all(np.isfinite(table)) and np.all(np.diff(table[:, 0]) > 0.0)):
            raise ScenarioError(
                "ErrorModel.bias_table must be finite (distance, bias) pairs in increasing "
                f"distance, got {self.bias_table!r}"
            )
        if table.size and table[0, 0] <= 0.0:
            raise ScenarioError("ErrorModel.bias_table distances must be positive")
        if not (math.isfinite(self.bias_width_deg) and self.bias_width_deg > 0.0):
            raise ScenarioError(
                f"ErrorModel.bias_width_deg must be positive, got {self.bias_width_deg}"
            )
        if not self.min_side_px >= 0.0:
            raise ScenarioError(f"ErrorModel.min_side_px must be >= 0, got {self.min_side_px}")

    def axial_bias(self, d: float | np.ndarray, psi_deg: float | np.ndarray = 0.0) -> Any:
        """Mean range error along the line of sight at distance ``d`` (m) and ``psi_deg`` off
        the pad normal (deg), m (negative: short)."""
        if not self.bias_table:
            return np.zeros_like(np.asarray(d, float))
        table = np.asarray(self.bias_table, float)
        dd = np.concatenate([[0.0], table[:, 0]])
        bb = np.concatenate([[0.0], table[:, 1]])
        d = np.asarray(d, float)
        b = np.where(d <= dd[-1], np.interp(d, dd, bb), bb[-1] * (d / dd[-1]) ** 2)
        return b * np.exp(-((np.asarray(psi_deg, float) / self.bias_width_deg) ** 2))

    def axial_std(self, d: float | np.ndarray) -> Any:
        """Position error std along the line of sight at distance ``d`` (m), m."""
        return self.axial0 + self.axial2 * np.square(d)

    def lateral_std(self, d: float | np.ndarray) -> Any:
        """Position error std per perpendicular direction at distance ``d`` (m), m."""
        return self.lateral0 + self.lateral2 * np.square(d)

    def angle_std(self, d: float | np.ndarray) -> Any:
        """Normal tilt std per axis at distance ``d`` (m), rad."""
        return self.angle0 + self.angle2 * np.square(d)


# Obtained with (pose jitter and noise seeded, detector single-threaded):
#     calibrate_error_model(Scenario(), distances=(1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 7.5),
#                           inclinations_deg=(90.0, 60.0, 30.0), trials=100, seed=0)
# i.e. the default camera (640x480, 70 deg) and 0.3 m tag, noise 2 grey levels, no blur, and
# the default RenderedDetector settings. Measured pooled spreads against this model (m, m, deg):
#   d = 1.0: axial 0.29e-3 (model 0.79e-3), lateral 0.081e-3 (0.107e-3), tilt 0.16 (0.29)
#   d = 3.5: axial 7.5e-3  (model 9.7e-3),  lateral 0.38e-3  (0.34e-3),  tilt 1.91 (1.13)
#   d = 7.5: axial 57e-3   (model 44e-3),   lateral 1.14e-3  (1.23e-3),  tilt 3.59 (4.42)
# The range bias, facing the tag (150 frames per distance, seed 1; 40 at 1 and 1.5 m, seed 0):
#     calibration_samples(Scenario(), (2.5, 3.5, 5.0, 7.5), (90.0, 85.0, ..., 30.0), 150, seed=1)
# mean axial error at 90 deg (mm, standard error): 1.0 m -0.06 (0.05), 1.5 m -0.27 (0.10),
# 2.5 m -2.30 (0.25), 3.5 m -7.52 (0.61), 5.0 m -29.1 (1.4), 7.5 m -62.8 (3.9); at 7.5 m
# 85 deg -50.9, 80 deg -25.7, 70 deg -11.8, 60 deg -19.6, 45 deg -17.3, 30 deg -8.3 (3.5 to 5.1).
DEFAULT_ERROR_MODEL = ErrorModel(
    axial0=0.0,
    axial2=7.892e-4,
    lateral0=8.646e-5,
    lateral2=2.039e-5,
    angle0=3.769e-3,
    angle2=1.304e-3,
    min_side_px=DEFAULT_MIN_SIDE_PX,
    bias_table=(
        (1.0, -0.06e-3),
        (1.5, -0.27e-3),
        (2.5, -2.30e-3),
        (3.5, -7.52e-3),
        (5.0, -29.1e-3),
        (7.5, -62.8e-3),
    ),
    bias_width_deg=10.0,
)
"""The calibrated error model of the default camera and tag (see the comment in the source)."""


# -- geometry shared by both modes -------------------------------------------------------------
def generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer)):
        return np.random.default_rng(rng)
    raise ScenarioError(f"rng must be a numpy Generator, an integer seed or None, got {rng!r}")


def vec3(a: Any, name: str) -> np.ndarray:
    v = np.asarray(a, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ScenarioError(f"{name} must be 3 finite numbers, got {a!r}")
    return v


def rot3(a: Any, name: str) -> np.ndarray:
    M = np.asarray(a, dtype=float)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise ScenarioError(f"{name} must be a finite 3x3 rotation, got shape {M.shape}")
    return M


# Detector corner order from the bitmap's TL, TR, BR, BL (tag_corners_world's order).
DETECTOR_ORDER = (1, 0, 3, 2)


def visible_tag_corners(
    cam: PinholeCamera,
    target: Target,
    pad: PadFrame,
    x: np.ndarray,
    R: np.ndarray,
    min_side_px: float = DEFAULT_MIN_SIDE_PX,
) -> np.ndarray | None:
    """Projected tag corners if the visibility rules hold, else ``None``.

    Parameters
    ----------
    cam : PinholeCamera
        The camera.
    target : Target
        The pad (its position and tag size).
    pad : PadFrame
        The pad axes.
    x, R : numpy.ndarray
        Body pose (m; body to world rotation).
    min_side_px : float
        Smallest allowed shortest side of the projected black square, px.

    Returns
    -------
    numpy.ndarray or None
        Corners (px, shape (4, 2)) in the detector's order (upright bitmap's top-right, top-left,
        bottom-left, bottom-right) when all have depth > MIN_DEPTH, lie in the image and the
        shortest side is >= ``min_side_px``.
    """
    corners = tag_corners_world(np.asarray(target.position), pad, target.size)
    uv, depth = cam.project(corners, x, R)
    if not bool(np.all(depth > MIN_DEPTH)) or not bool(np.all(cam.in_image(uv))):
        return None
    sides = np.linalg.norm(uv - np.roll(uv, 1, axis=0), axis=1)
    if float(sides.min()) < min_side_px:
        return None
    return uv[list(DETECTOR_ORDER)]


def pad_pose_world(
    cam: PinholeCamera,
    R_cam_tag: np.ndarray,
    t_cam_tag: np.ndarray,
    x_est: np.ndarray,
    R_est: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The pad centre and outward normal in the world from a tag pose in the camera frame.

    Parameters
    ----------
    cam : PinholeCamera
        The camera (extrinsics: tilt and offset).
    R_cam_tag : numpy.ndarray
        Tag to camera rotation in pupil-apriltags' convention (``pose_R``: columns are the tag's
        ``x`` (bitmap left), ``y`` (bitmap up), ``z`` (into the tag) in the camera frame).
    t_cam_tag : numpy.ndarray
        Tag centre in the camera frame (``pose_t``), m.
    x_est, R_est : numpy.ndarray
        The *estimated* body pose: position (m) and body to world rotation.

    Returns
    -------
    position : numpy.ndarray
        Pad centre in the world, m, shape (3,).
    normal : numpy.ndarray
        Outward pad normal in the world (towards the camera side), unit, shape (3,).
    """
    R_wc, p_c = cam.pose_world(x_est, R_est)
    t = np.asarray(t_cam_tag, dtype=float).reshape(3)
    z_tag = np.asarray(R_cam_tag, dtype=float).reshape(3, 3)[:, 2]
    normal = -(R_wc @ z_tag)
    return p_c + R_wc @ t, normal / np.linalg.norm(normal)


class PadDetector(Protocol):
    """What the simulator needs from a detector."""

    mode: str

    def observe(
        self,
        t: float,
        x_true: np.ndarray,
        R_true: np.ndarray,
        Omega_true: np.ndarray,
        x_est: np.ndarray | None = None,
        R_est: np.ndarray | None = None,
    ) -> PadObservation | None: ...


class DetectorBase:
    """Scenario geometry and the shared visibility rule."""

    mode = ""

    def __init__(
        self, scenario: Scenario, rng: np.random.Generator | int | None, min_side_px: float
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"expected a Scenario, got {type(scenario).__name__}")
        if not (math.isfinite(min_side_px) and min_side_px >= 0.0):
            raise ScenarioError(f"min_side_px must be >= 0, got {min_side_px}")
        self.scenario = scenario
        self.camera = PinholeCamera.from_scenario(scenario.camera)
        self.pad = scenario.pad
        self.target = scenario.target
        self.s = np.asarray(scenario.target.position, dtype=float)
        self.rng = generator(rng)
        self.min_side_px = float(min_side_px)
        scenario.require_translating_pad()  # a translating tag is placed per frame (move_to)

    def move_to(self, t: float) -> None:
        """Place a translating tag where it is at time ``t`` (s): its centre
        ``target.position + target.velocity t``
        (:meth:`~avp_opt.scenario.Scenario.pad_centre_at`); a static tag stays. The image
        blur of the tag's own motion is not rendered (only that of the body rate)."""
        if self.scenario.moving:
            self.s = self.scenario.pad_centre_at(t)
            pos = (float(self.s[0]), float(self.s[1]), float(self.s[2]))
            self.target = replace(self.scenario.target, position=pos)

    def _poses(
        self,
        x_true: Any,
        R_true: Any,
        x_est: Any,
        R_est: Any,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        xt, Rt = vec3(x_true, "x_true"), rot3(R_true, "R_true")
        xe = xt if x_est is None else vec3(x_est, "x_est")
        Re = Rt if R_est is None else rot3(R_est, "R_est")
        return xt, Rt, xe, Re

    def _visible(self, x: np.ndarray, R: np.ndarray) -> np.ndarray | None:
        return visible_tag_corners(self.camera, self.target, self.pad, x, R, self.min_side_px)

    def _distance(self, x: np.ndarray, R: np.ndarray) -> float:
        _, p_c = self.camera.pose_world(x, R)
        return float(np.linalg.norm(self.s - p_c))


# -- analytic mode -----------------------------------------------------------------------------
def _perpendicular_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit vector ``a`` to an orthonormal basis."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


class AnalyticDetector(DetectorBase):
    """Tag pose from the truth plus a calibrated Gaussian error; no image.

    Parameters
    ----------
    scenario : Scenario
        Target and camera.
    rng : numpy.random.Generator or int or None
        Source of the errors, or a seed.
    error_model : ErrorModel
        Error coefficients and the ``min_side_px`` visibility threshold.
    """

    mode = "analytic"

    def __init__(
        self,
        scenario: Scenario,
        rng: np.random.Generator | int | None = None,
        error_model: ErrorModel = DEFAULT_ERROR_MODEL,
    ) -> None:
        if not isinstance(error_model, ErrorModel):
            raise ScenarioError(f"error_model must be an ErrorModel, got {error_model!r}")
        super().__init__(scenario, rng, error_model.min_side_px)
        self.error_model = error_model

    def observe(
        self,
        t: float,
        x_true: np.ndarray,
        R_true: np.ndarray,
        Omega_true: np.ndarray,
        x_est: np.ndarray | None = None,
        R_est: np.ndarray | None = None,
    ) -> PadObservation | None:
        """The perturbed tag pose, mapped to the world with the estimated pose.

        Same parameters and visibility rules as :meth:`RenderedDetector.observe`; ``Omega_true``
        is not used (no motion blur). Draws five standard normals per observation.
        """
        xt, Rt, xe, Re = self._poses(x_true, R_true, x_est, R_est)
        self.move_to(t)
        corners = self._visible(xt, Rt)
        if corners is None:
            return None
        R_wc, p_c = self.camera.pose_world(xt, Rt)
        p_cam = R_wc.T @ (self.s - p_c)
        d = float(np.linalg.norm(p_cam))
        los = p_cam / d
        e1, e2 = _perpendicular_basis(los)
        z = self.rng.standard_normal(5)
        m = self.error_model
        n_w = np.asarray(self.pad.normal, dtype=float)
        psi = math.degrees(math.acos(min(1.0, abs(float((R_wc @ los) @ n_w)))))
        p_meas = (
            p_cam
            + (float(m.axial_bias(d, psi)) + float(m.axial_std(d)) * z[0]) * los
            + float(m.lateral_std(d)) * (z[1] * e1 + z[2] * e2)
        )
        n_cam = R_wc.T @ np.asarray(self.pad.normal, dtype=float)
        t1, t2 = _perpendicular_basis(n_cam)
        w = float(m.angle_std(d)) * (z[3] * t1 + z[4] * t2)  # rotation vector, perpendicular
        angle = float(np.linalg.norm(w))
        if angle > 0.0:
            n_cam = math.cos(angle) * n_cam + math.sin(angle) * np.cross(w / angle, n_cam)
        R_wc_est, p_c_est = self.camera.pose_world(xe, Re)
        normal = R_wc_est @ n_cam
        return PadObservation(
            t=float(t),
            position=p_c_est + R_wc_est @ p_meas,
            normal=normal / np.linalg.norm(normal),
            distance=d,
            corners_px=corners,
            decision_margin=math.nan,
            mode=self.mode,
        )


def make_detector(
    scenario: Scenario,
    mode: str = "rendered",
    rng: np.random.Generator | int | None = None,
    **kwargs: Any,
) -> RenderedDetector | AnalyticDetector:
    """A detector of the given mode; ``kwargs`` go to its constructor.

    Raises
    ------
    ScenarioError
        Unknown mode.
    MissingDependency
        The rendered mode without the camera extra.
    """
    if mode == "rendered":
        module = require(
            "avp_opt.sim.apriltag_detector",
            "the rendered detection mode",
            "the analytic mode (--detection analytic) works without it",
        )
        detector: RenderedDetector = module.RenderedDetector(scenario, rng, **kwargs)
        return detector
    if mode == "analytic":
        return AnalyticDetector(scenario, rng, **kwargs)
    raise ScenarioError(f"unknown detection mode {mode!r}; known modes: " + ", ".join(MODES))


# -- calibration -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CalibrationCell:
    """Rendered-mode errors at one inclination and distance (true pose used for the mapping).

    Attributes
    ----------
    inclination_deg : float
        Pad inclination, deg.
    distance : float
        Nominal camera-to-tag distance, m.
    trials : int
        Frames rendered.
    axial, lateral, angle : numpy.ndarray
        Per detection: the position error along the line of sight (m); the two perpendicular
        components (m, shape (n, 2)); the angle between estimated and true normal (rad).
    frame_s : numpy.ndarray
        Render + detection time per frame, s.
    """

    inclination_deg: float
    distance: float
    trials: int
    axial: np.ndarray
    lateral: np.ndarray
    angle: np.ndarray
    frame_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def flips(self) -> np.ndarray:
        """Detections whose normal is off by more than 30 deg: pose-ambiguity flips."""
        return np.asarray(self.angle > _FLIP_ANGLE)

    @property
    def detection_rate(self) -> float:
        """Detections per frame."""
        return float(self.angle.size) / max(1, self.trials)

    def spreads(self) -> tuple[float, float, float]:
        """:func:`pooled_spreads` of this cell alone."""
        return pooled_spreads([self])


def pooled_spreads(cells: Sequence[CalibrationCell]) -> tuple[float, float, float]:
    """RMS errors of the pooled detections of ``cells``, pose-ambiguity flips excluded.

    Returns
    -------
    tuple of float
        ``(axial, lateral per axis, normal tilt per axis)`` in m, m, rad; NaN without samples.
        The RMS includes the detector's bias since the error model is zero-mean; the tilt per
        axis is the RMS normal angle over ``sqrt(2)`` (:class:`ErrorModel`).
    """
    keep = [~c.flips for c in cells]
    ax = np.concatenate([c.axial[k] for c, k in zip(cells, keep, strict=True)])
    if ax.size == 0:
        return (math.nan, math.nan, math.nan)
    lat = np.concatenate([c.lateral[k] for c, k in zip(cells, keep, strict=True)])
    ang = np.concatenate([c.angle[k] for c, k in zip(cells, keep, strict=True)])
    return (
        float(np.sqrt(np.mean(ax**2))),
        float(np.sqrt(np.mean(lat**2))),
        float(np.sqrt(np.mean(ang**2) / 2.0)),
    )


def _yaw(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _small_rotation(w: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_rotvec(w).as_matrix())


def calibration_samples(
    scenario: Scenario,
    distances: Sequence[float],
    inclinations_deg: Sequence[float],
    trials: int,
    seed: int = 0,
    mode: str = "rendered",
    position_jitter: float = 0.02,
    attitude_jitter: float = math.radians(1.0),
    **detector_kwargs: Any,
) -> list[CalibrationCell]:
    """Errors of a detection mode in the calibration geometry.

    For each inclination (the scenario's target with that inclination, same centre and azimuth)
    and distance ``d``, the body hovers level with yaw = azimuth and the camera centre at
    ``s - d c_W`` (``c_W`` the optical axis in the world): the camera looks at the tag centre
    along the approach direction, level with it for an untilted camera. Each trial adds a random
    position jitter (std ``position_jitter`` m per axis) and attitude jitter (rotation vector std
    ``attitude_jitter`` rad per axis) so that the tag falls on different sub-pixel phases, renders
    with noise (no blur: the body rate is zero), detects, and records the errors in the camera
    frame against the truth (``x_est = x_true``).

    Parameters
    ----------
    scenario : Scenario
        Camera and target (the inclination is replaced by each of ``inclinations_deg``).
    distances : sequence of float
        Camera-to-tag distances, m.
    inclinations_deg : sequence of float
        Pad inclinations, deg.
    trials : int
        Frames per (inclination, distance).
    seed : int
        Seed of the jitter and of the detector's noise.
    mode : str
        ``"rendered"`` (the calibration itself) or ``"analytic"`` (to check a model).
    position_jitter, attitude_jitter : float
        Jitter std, m and rad.
    **detector_kwargs
        Passed to :func:`make_detector` (``blur`` defaults to False in the rendered mode).

    Returns
    -------
    list of CalibrationCell
        One cell per (inclination, distance), inclinations outermost.
    """
    import time

    if trials < 1:
        raise ScenarioError(f"trials must be >= 1, got {trials}")
    rng = np.random.default_rng(seed)
    cells: list[CalibrationCell] = []
    for incl in inclinations_deg:
        target = replace(scenario.target, inclination_deg=float(incl))
        sc = scenario.replace(target=target)
        kwargs = {"blur": False, **detector_kwargs} if mode == "rendered" else detector_kwargs
        det = make_detector(sc, mode, rng, **kwargs)
        cam = det.camera
        R0 = _yaw(math.radians(target.azimuth_deg))
        c_w = R0 @ cam.R_body_cam[:, 2]
        for d in distances:
            ax: list[float] = []
            lat: list[np.ndarray] = []
            ang: list[float] = []
            times: list[float] = []
            for _ in range(trials):
                R = R0 @ _small_rotation(rng.normal(0.0, attitude_jitter, 3))
                x = det.s - float(d) * c_w - R @ cam.offset + rng.normal(0.0, position_jitter, 3)
                t0 = time.perf_counter()
                obs = det.observe(0.0, x, R, np.zeros(3))
                times.append(time.perf_counter() - t0)
                if obs is None:
                    continue
                R_wc, p_c = cam.pose_world(x, R)
                p_true = R_wc.T @ (det.s - p_c)
                e = R_wc.T @ (obs.position - det.s)
                los = p_true / np.linalg.norm(p_true)
                e1, e2 = _perpendicular_basis(los)
                ax.append(float(e @ los))
                lat.append(np.array([e @ e1, e @ e2]))
                cosang = float(np.clip(obs.normal @ det.pad.normal, -1.0, 1.0))
                ang.append(math.acos(cosang))
            cells.append(
                CalibrationCell(
                    inclination_deg=float(incl),
                    distance=float(d),
                    trials=int(trials),
                    axial=np.asarray(ax),
                    lateral=np.asarray(lat).reshape(-1, 2),
                    angle=np.asarray(ang),
                    frame_s=np.asarray(times),
                )
            )
    return cells


def _fit_quadratic(d: np.ndarray, std: np.ndarray) -> tuple[float, float]:
    """Non-negative ``(c0, c2)`` of ``c0 + c2 d**2 = std`` by least squares, each row weighted by
    ``1/sqrt(std)``."""
    w = 1.0 / np.sqrt(np.maximum(std, 1e-12))
    A = np.column_stack([np.ones_like(d), d**2]) * w[:, None]
    coef, _ = nnls(A, std * w)
    return float(coef[0]), float(coef[1])


def fit_error_model(
    cells: Sequence[CalibrationCell],
    min_detections: int = 5,
    min_side_px: float = DEFAULT_MIN_SIDE_PX,
) -> ErrorModel:
    """Fit the :class:`ErrorModel` to calibration cells.

    The cells of each nominal distance with at least ``min_detections`` non-flipped detections
    are pooled over the inclinations (:func:`pooled_spreads`), which gives one spread per
    distance and quantity. The coefficients of ``c0 + c2 d**2`` are the non-negative
    least-squares fit of those spreads, each distance weighted by ``1/sqrt(spread)``: between an
    absolute fit (dominated by the longest range) and a relative one (dominated by the many
    short-range points). The detector's range error grows faster than ``d**2`` (about
    ``d**2.7`` for the default camera, its range bias growing with distance), so no ``d**2``
    law fits everywhere; this weighting keeps the model within about a factor 3 of the
    measured spreads from 1 m to 7.5 m (over at short range, slightly under at the longest).
    The fronto-parallel range bias of each distance (``bias_table``) is the least-squares fit
    of the cells' mean axial errors by ``b exp(-(psi / bias_width_deg)^2)``, ``psi = 90 deg -
    inclination``; the spreads include the bias (conservative).

    Raises
    ------
    ScenarioError
        Fewer than two usable distances.
    """
    by_distance: dict[float, list[CalibrationCell]] = {}
    for c in cells:
        if int((~c.flips).sum()) >= min_detections:
            by_distance.setdefault(c.distance, []).append(c)
    if len(by_distance) < 2:
        raise ScenarioError(
            f"calibration needs at least two distances with {min_detections} detections, "
            f"got {len(by_distance)}"
        )
    d = np.array(sorted(by_distance))
    spreads = np.array([pooled_spreads(by_distance[k]) for k in d])
    # the fronto-parallel range bias per distance: the least-squares b of mean_j = b g_j over
    # the cells of that distance, g_j = exp(-(psi_j / width)^2) with psi_j = 90 deg - the
    # inclination (the calibration's camera looks horizontally at the pad centre)
    width = ErrorModel.bias_width_deg
    table = []
    for k in d:
        num = den = 0.0
        for c in by_distance[k]:
            ax = c.axial[~c.flips]
            g = math.exp(-(((90.0 - c.inclination_deg) / width) ** 2))
            num += g * float(np.sum(ax))
            den += g * g * ax.size
        table.append((float(k), num / den if den > 1e-12 else 0.0))
    a0, a2 = _fit_quadratic(d, spreads[:, 0])
    l0, l2 = _fit_quadratic(d, spreads[:, 1])
    g0, g2 = _fit_quadratic(d, spreads[:, 2])
    return ErrorModel(a0, a2, l0, l2, g0, g2, min_side_px=min_side_px, bias_table=tuple(table))


def calibrate_error_model(
    scenario: Scenario,
    distances: Sequence[float] = (1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 7.5),
    inclinations_deg: Sequence[float] = (90.0, 60.0, 30.0),
    trials: int = 60,
    seed: int = 0,
    **detector_kwargs: Any,
) -> ErrorModel:
    """Calibrate the analytic error model against the rendered detector.

    Runs :func:`calibration_samples` (geometry and jitter documented there; ``detector_kwargs``
    go to :class:`~avp_opt.sim.apriltag_detector.RenderedDetector`) and :func:`fit_error_model`.
    The returned model's ``min_side_px`` is the rendered detector's.
    """
    cells = calibration_samples(
        scenario, distances, inclinations_deg, trials, seed, **detector_kwargs
    )
    min_side = float(detector_kwargs.get("min_side_px", DEFAULT_MIN_SIDE_PX))
    return fit_error_model(cells, min_side_px=min_side)
