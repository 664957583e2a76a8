"""Closed-loop simulation: the rigid-body model (eq. "model"), the geometric controller
(eq. "control"), the noisy state estimate, and the front camera with its tag detectors."""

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
    RenderedDetector,
    calibrate_error_model,
    make_detector,
)
from .dynamics import DEFAULT_DT, QuadrotorDynamics, QuadState, hat, orthonormalize, vee
from .estimator import EstimatorNoise, StateEstimator
from .tag_render import render_frame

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
