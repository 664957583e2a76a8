"""The rendered detection mode: the camera frame rendered from the true pose, the AprilTag 3
detector of ``pupil_apriltags`` run on it (:class:`RenderedDetector`, the ``"rendered"`` mode of
:func:`avp_opt.sim.detection.make_detector`). Needs the camera extra: ``pip install
'avp-opt[camera]'``.

The pupil-apriltags pose convention (checked by the tests). ``pose_R``, ``pose_t`` map tag
coordinates to camera coordinates (OpenCV camera frame), ``pose_t`` is the tag centre. The tag
frame of pupil-apriltags 1.0.4 (AprilTag 3.1) is *not* the "x right, y down" frame of the later
AprilTag documentation: its object points are ``(-h, h), (h, h), (h, -h), (-h, -h)`` for the
detection's corners 0..3, and those corners come out as the upright bitmap's top-right,
top-left, bottom-left, bottom-right. So tag ``x`` points to the bitmap's *left*, ``y`` to its
*top*, and ``z`` *into* the tag (away from the camera). For our pad (:mod:`.tag_render`) the tag
axes in the world are therefore ``R_world_cam pose_R = [l | u | -n]``: the outward normal is
``-pose_R[:, 2]``. Image coordinates of the corners use the continuous convention of
:mod:`.camera` (pixel centres at half-integers), so ``(cx, cy) = (w/2, h/2)`` is passed unchanged.

Detector settings. ``quad_decimate = 1`` (full-resolution quads: decimating by 2 loses the 30 deg
pad beyond about 5 m with the default camera -- detection rate 0.7 at 5 m, about 0.5 at 6.5 to
7.5 m -- for a small saving of time), ``quad_sigma = 0`` (a segmentation blur of 0.8 px doubles
the range bias at 7.5 m), ``refine_edges = 1`` (without it the range error at 5 m triples),
``decode_sharpening = 0.25``, ``nthreads = 1`` (deterministic; parallelise across runs instead).
Two work-arounds of pupil-apriltags 1.0.4: its constructor truncates ``decode_sharpening`` to an
integer (0.25 becomes 0), so we write the field after construction; and it does not expose
``min_white_black_diff``, the contrast below which a tile is not segmented. With the default of
5 grey levels, sensor noise on the uniform background makes every tile a candidate and the
detection is many times slower; we set it to ``10 noise_std`` (at least 5, at most 60; 20 for
the default noise), which gives the same detections at a fraction of the cost
(``python -m benchmarks.detection`` times a frame). The field is
reached through the library's C struct; its layout is verified against the library's defaults
first, and the setting is skipped with a warning if it does not match. In nearly fronto-parallel
views the C library may print "Error, more than one new minima found." on stderr (its pose
ambiguity solver); it is harmless.
"""

from __future__ import annotations

import ctypes
import logging
import math
from typing import Any

import numpy as np
import pupil_apriltags

from ..errors import ScenarioError
from ..scenario import Scenario
from .detection import (
    DEFAULT_MIN_SIDE_PX,
    DetectorBase,
    PadObservation,
    pad_pose_world,
)
from .tag_geometry import DEFAULT_EXPOSURE_S
from .tag_render import render_frame

__all__ = ["RenderedDetector"]

logger = logging.getLogger(__name__)


# -- rendered mode -----------------------------------------------------------------------------
class _QuadThreshParams(ctypes.Structure):
    """``struct apriltag_quad_thresh_params`` of AprilTag 3.1."""

    _fields_ = [
        ("min_cluster_pixels", ctypes.c_int),
        ("max_nmaxima", ctypes.c_int),
        ("critical_rad", ctypes.c_float),
        ("cos_critical_rad", ctypes.c_float),
        ("max_line_fit_mse", ctypes.c_float),
        ("min_white_black_diff", ctypes.c_int),
        ("deglitch", ctypes.c_int),
    ]


def _set_min_white_black_diff(detector: pupil_apriltags.Detector, value: int) -> bool:
    """Write ``qtp.min_white_black_diff`` of the C detector after checking the struct layout
    against the library defaults; ``False`` (and a warning) if the layout does not match."""
    try:
        base = type(detector.tag_detector_ptr.contents)
        full = type(
            "_FullDetector",
            (ctypes.Structure,),
            {"_fields_": [*base._fields_, ("qtp", _QuadThreshParams)]},
        )
        qtp: Any = ctypes.cast(detector.tag_detector_ptr, ctypes.POINTER(full)).contents.qtp
        ok = (
            qtp.min_cluster_pixels == 5
            and qtp.max_nmaxima == 10
            and abs(qtp.cos_critical_rad - math.cos(math.radians(10.0))) < 1e-6
            and qtp.min_white_black_diff == 5
        )
    except (AttributeError, TypeError, ValueError) as e:  # pragma: no cover - other versions
        logger.warning("cannot reach the AprilTag threshold parameters (%s); keeping defaults", e)
        return False
    if not ok:  # pragma: no cover - another library version
        logger.warning(
            "unexpected AprilTag detector layout; min_white_black_diff left at its default "
            "(detection is slower on noisy frames)"
        )
        return False
    qtp.min_white_black_diff = int(value)
    return True


class _Detector(pupil_apriltags.Detector):
    """``pupil_apriltags.Detector`` freed in the right order.

    pupil-apriltags 1.0.4 destroys the tag families *before* the detector, whose destructor then
    reads the freed families (``apriltag_detector_clear_families``): a use-after-free that
    corrupts the heap whenever a detector is garbage-collected (pupil-labs/apriltags#65, open).
    Our test suite aborted on it ("Fatal Python error: Aborted" inside numpy, in 3 of 7 runs)
    once enough detectors were created and collected. Here the detector goes first, as in the
    upstream example, and the original ``__del__`` then finds nothing left to free.
    """

    def __del__(self) -> None:
        ptr = getattr(self, "tag_detector_ptr", None)
        if ptr is None:
            return
        self.libc.apriltag_detector_destroy.restype = None
        self.libc.apriltag_detector_destroy(ptr)
        setattr(self, "tag_detector_ptr", None)  # noqa: B010 - keep the parent's attribute type
        families: dict[str, Any] = getattr(self, "tag_families", {})
        for family, tf in families.items():
            destroy = getattr(self.libc, f"{family}_destroy")
            destroy.restype = None
            destroy(tf)
        setattr(self, "tag_families", {})  # noqa: B010


class RenderedDetector(DetectorBase):
    """Render the frame from the true pose and run the AprilTag detector.

    Parameters
    ----------
    scenario : Scenario
        Target (position, inclination, azimuth, tag size) and camera.
    rng : numpy.random.Generator or int or None
        Source of the sensor noise, or a seed.
    noise_std : float
        Sensor noise, grey levels.
    blur : bool
        Render the motion blur of the true body rate.
    exposure_s : float
        Exposure time, s.
    keep_frames : bool
        Store every frame as ``(t, image, corners_px or None)`` in :attr:`frames`.
    min_side_px : float
        Visibility threshold on the shortest projected side of the black square, px.
    tag_id : int
        The pad's tag id (tag36h11).
    quad_decimate, quad_sigma, refine_edges, decode_sharpening : float, float, bool, float
        AprilTag detector settings (module docstring).
    min_white_black_diff : int or None
        Smallest tile contrast the detector segments, grey levels; ``None``: ``10 noise_std``
        clipped to 5..60.
    """

    mode = "rendered"

    def __init__(
        self,
        scenario: Scenario,
        rng: np.random.Generator | int | None = None,
        *,
        noise_std: float = 2.0,
        blur: bool = True,
        exposure_s: float = DEFAULT_EXPOSURE_S,
        keep_frames: bool = False,
        min_side_px: float = DEFAULT_MIN_SIDE_PX,
        tag_id: int = 0,
        quad_decimate: float = 1.0,
        quad_sigma: float = 0.0,
        refine_edges: bool = True,
        decode_sharpening: float = 0.25,
        min_white_black_diff: int | None = None,
    ) -> None:
        super().__init__(scenario, rng, min_side_px)
        if not noise_std >= 0.0:
            raise ScenarioError(f"noise_std must be >= 0 grey levels, got {noise_std}")
        if not exposure_s >= 0.0:
            raise ScenarioError(f"exposure_s must be >= 0 s, got {exposure_s}")
        if not quad_decimate >= 1.0:
            raise ScenarioError(f"quad_decimate must be >= 1, got {quad_decimate}")
        self.noise_std = float(noise_std)
        self.blur = bool(blur)
        self.exposure_s = float(exposure_s)
        self.keep_frames = bool(keep_frames)
        self.tag_id = int(tag_id)
        self.frames: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        self._detector = _Detector(
            families="tag36h11",
            nthreads=1,
            quad_decimate=float(quad_decimate),
            quad_sigma=float(quad_sigma),
            refine_edges=int(bool(refine_edges)),
            decode_sharpening=float(decode_sharpening),
        )
        # pupil-apriltags 1.0.4 truncates decode_sharpening to an int: write the double field.
        self._detector.tag_detector_ptr.contents.decode_sharpening = float(decode_sharpening)
        if min_white_black_diff is None:
            min_white_black_diff = int(np.clip(round(10.0 * self.noise_std), 5, 60))
        self.threshold_tuned = _set_min_white_black_diff(self._detector, int(min_white_black_diff))
        """Whether ``min_white_black_diff`` could be set (module docstring)."""

    def render(
        self, x_true: np.ndarray, R_true: np.ndarray, Omega_true: np.ndarray | None
    ) -> np.ndarray:
        """The camera frame (``uint8``, ``(h, w)``) seen from the true pose; draws noise from
        :attr:`rng`."""
        return render_frame(
            self.camera,
            self.s,
            self.pad,
            self.target.size,
            x_true,
            R_true,
            omega=Omega_true,
            rng=self.rng,
            noise_std=self.noise_std,
            blur=self.blur,
            exposure_s=self.exposure_s,
            tag_id=self.tag_id,
        )

    def detect(self, image: np.ndarray) -> Any | None:
        """The pupil-apriltags detection of the pad's tag in ``image`` (largest decision margin
        if several), with its pose; ``None`` if absent."""
        dets = self._detector.detect(
            image,
            estimate_tag_pose=True,
            camera_params=self.camera.params,
            tag_size=float(self.target.size),
        )
        mine = [d for d in dets if int(d.tag_id) == self.tag_id]
        if not mine:
            return None
        return max(mine, key=lambda d: float(d.decision_margin))

    def observe(
        self,
        t: float,
        x_true: np.ndarray,
        R_true: np.ndarray,
        Omega_true: np.ndarray,
        x_est: np.ndarray | None = None,
        R_est: np.ndarray | None = None,
    ) -> PadObservation | None:
        """Render, detect, and map the tag pose to the world with the estimated pose.

        Parameters
        ----------
        t : float
            Time, s (a translating tag is rendered where it is then: :meth:`move_to`).
        x_true, R_true, Omega_true : numpy.ndarray
            True body position (m), rotation (body to world) and body rate (rad/s, body frame):
            they make the image.
        x_est, R_est : numpy.ndarray, optional
            Estimated body position and rotation: they map the detection to the world; default
            the true pose.

        Returns
        -------
        PadObservation or None
            ``None`` when the visibility rules fail (behind, outside the image, too small) or
            the detector finds no tag.
        """
        xt, Rt, xe, Re = self._poses(x_true, R_true, x_est, R_est)
        self.move_to(t)
        image = self.render(xt, Rt, np.asarray(Omega_true, dtype=float).reshape(3))
        detection = self.detect(image) if self._visible(xt, Rt) is not None else None
        corners = None if detection is None else np.asarray(detection.corners, dtype=float)
        if self.keep_frames:
            self.frames.append((float(t), image, corners))
        if detection is None:
            return None
        position, normal = pad_pose_world(self.camera, detection.pose_R, detection.pose_t, xe, Re)
        return PadObservation(
            t=float(t),
            position=position,
            normal=normal,
            distance=self._distance(xt, Rt),
            corners_px=corners,
            decision_margin=float(detection.decision_margin),
            mode=self.mode,
        )
