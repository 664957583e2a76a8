"""Closed-loop simulation: the rigid-body model (eq. "model"), the geometric controller
(eq. "control"), the noisy state estimate, and the front camera with its tag detectors."""

from ..extras import require
from .camera import PinholeCamera
from .controller import (
    ControlOutput,
    FlatReference,
    Gains,
    GeometricController,
    TrackingResult,
    flatness_feedforward,
    reference_at,
    simulate_tracking,
)
from .detection import (
    DEFAULT_ERROR_MODEL,
    AnalyticDetector,
    ErrorModel,
    PadDetector,
    PadObservation,
    calibrate_error_model,
    make_detector,
)
from .dynamics import DEFAULT_DT, QuadrotorDynamics, QuadState, hat, orthonormalize, vee
from .estimator import EstimatorNoise, StateEstimator

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_ERROR_MODEL",
    "AnalyticDetector",
    "ErrorModel",
    "EstimatorNoise",
    "PadDetector",
    "PadObservation",
    "PinholeCamera",
    "RenderedDetector",
    "StateEstimator",
    "calibrate_error_model",
    "make_detector",
    "render_frame",
    "ControlOutput",
    "FlatReference",
    "Gains",
    "GeometricController",
    "QuadState",
    "QuadrotorDynamics",
    "TrackingResult",
    "flatness_feedforward",
    "hat",
    "orthonormalize",
    "reference_at",
    "simulate_tracking",
    "vee",
]

# The camera stack (OpenCV, pupil-apriltags) is an extra: these names load it on first use.
_CAMERA = {
    "RenderedDetector": "avp_opt.sim.apriltag_detector",
    "render_frame": "avp_opt.sim.tag_render",
}


def __getattr__(name: str) -> object:
    if name in _CAMERA:
        return getattr(require(_CAMERA[name], f"avp_opt.sim.{name}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
