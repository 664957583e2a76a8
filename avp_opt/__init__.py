"""avp-opt: Active Visual Perching for quadrotors (Mao, Nogar, Kroninger, Loianno, IEEE T-RO)."""

from .errors import (
    AvpError,
    CodegenError,
    InfeasibleError,
    ScenarioError,
    SolverError,
    SolverNotFound,
)
from .scenario import Scenario, load_scenario, scenario_from_flags
from .trajectory import Trajectory, load_trajectory

__version__ = "0.1.0"

__all__ = [
    "AvpError",
    "CodegenError",
    "InfeasibleError",
    "ScenarioError",
    "SolverError",
    "SolverNotFound",
    "Scenario",
    "load_scenario",
    "scenario_from_flags",
    "Trajectory",
    "load_trajectory",
    "__version__",
]
