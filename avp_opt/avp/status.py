"""How a closed-loop episode ended."""

from __future__ import annotations

from enum import Enum

__all__ = ["ExitStatus"]


class ExitStatus(str, Enum):
    """The end of an episode: always one of these, never an exception."""

    CONTACT = "contact"
    """The vehicle's centre reached the pad plane (success is judged separately)."""
    TIMEOUT = "timeout"
    """No contact within ``timeout_after_s`` of the planned touchdown."""
    DIVERGED = "diverged"
    """The state left the physical range (non-finite, too far, too fast)."""
    NO_DETECTION = "no_detection"
    """The tag was never detected at the start: nothing to plan towards."""
    PLANNING_FAILED = "planning_failed"
    """The first plan failed (infeasible request or solver failure)."""
