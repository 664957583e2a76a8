"""Active Visual Perching: anticipation (eq. "anti"), 30 Hz replanning towards the fused tag
detections, the one-shot baseline, and the closed-loop episode that measures both."""

from .anticipation import AnticipatedState, anticipate
from .episode import initial_state, run_episode
from .episode_file import EpisodeFile, load_episode
from .pad_estimate import target_from_observation
from .pad_filter import PadEstimate, PadFilter, TouchdownAim, touchdown_aim
from .result import EpisodeLog, EpisodeResult, PlanRecord
from .settings import DETECTION_MODES, MODES, AvpSettings, SuccessCriteria
from .status import ExitStatus
from .step import ReplanInputs, ReplanStep, replan_step

__all__ = [
    "DETECTION_MODES",
    "MODES",
    "AnticipatedState",
    "AvpSettings",
    "EpisodeFile",
    "EpisodeLog",
    "EpisodeResult",
    "ExitStatus",
    "PadEstimate",
    "PadFilter",
    "PlanRecord",
    "ReplanInputs",
    "ReplanStep",
    "SuccessCriteria",
    "TouchdownAim",
    "anticipate",
    "initial_state",
    "load_episode",
    "replan_step",
    "run_episode",
    "target_from_observation",
    "touchdown_aim",
]
