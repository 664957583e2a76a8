"""Closed-loop simulation: the rigid-body model (eq. "model") and the geometric controller
(eq. "control")."""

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
from .dynamics import DEFAULT_DT, QuadrotorDynamics, QuadState, hat, orthonormalize, vee

__all__ = [
    "DEFAULT_DT",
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
