"""avp-opt: Active Visual Perching for quadrotors (Mao, Nogar, Kroninger, Loianno, IEEE T-RO).

The public API is what this package exports; everything else is reached through its module.

- Scenarios: :class:`Scenario` and its sections, :func:`load_scenario` (a TOML file),
  :func:`scenario_from_flags` (the pad placed relative to the start, as the CLI flags do).
- Planning: :func:`plan` (the perception-aware QP with exact bound checks),
  :class:`PlanResult`, :func:`summary`, :class:`Trajectory` and :func:`load_trajectory` (the
  ``avp_opt.trajectory/1`` file).
- Closed loop: :func:`run_episode` (Active Visual Perching or one-shot, with the rendered
  camera), :class:`AvpSettings`, :class:`EpisodeResult`.
- Comparison and export: :func:`run_compare` (the QP against the nonlinear formulations),
  :class:`CompareSettings`; :func:`export_c` (the replanning step as a C99 library).
- Viewer: :func:`view_figure` (an interactive plotly figure of an episode or a trajectory) and
  :func:`write_view` (the same as one self-contained HTML page, ``avp-opt view``).
- Errors: :class:`AvpError` and its subclasses, one per exit code of the CLI.

Examples
--------
>>> import avp_opt
>>> scenario = avp_opt.scenario_from_flags(distance=3.5, incline_deg=60.0)
>>> result = avp_opt.plan(scenario)
>>> result.trajectory.save("traj.json")
>>> len(avp_opt.load_trajectory("traj.json").durations)  # segments
2
"""

from .avp import AvpSettings, EpisodeResult, run_episode
from .codegen import ExportResult, export_c
from .compare import CompareReport, CompareSettings, run_compare
from .errors import (
    AvpError,
    CodegenError,
    InfeasibleError,
    ScenarioError,
    SolverError,
    SolverNotFound,
)
from .planner import PlanResult, plan, summary
from .scenario import (
    Camera,
    Perch,
    PlannerSettings,
    Scenario,
    Start,
    Target,
    Vehicle,
    load_scenario,
    scenario_from_flags,
)
from .trajectory import Trajectory, load_trajectory
from .view import view_figure, write_view

__version__ = "0.1.0"

__all__ = [
    # scenarios
    "Scenario",
    "Target",
    "Start",
    "Perch",
    "Vehicle",
    "Camera",
    "PlannerSettings",
    "load_scenario",
    "scenario_from_flags",
    # planning
    "plan",
    "summary",
    "PlanResult",
    "Trajectory",
    "load_trajectory",
    # closed loop
    "run_episode",
    "AvpSettings",
    "EpisodeResult",
    # comparison and export
    "run_compare",
    "CompareSettings",
    "CompareReport",
    "export_c",
    "ExportResult",
    # looking at it
    "view_figure",
    "write_view",
    # errors
    "AvpError",
    "CodegenError",
    "InfeasibleError",
    "ScenarioError",
    "SolverError",
    "SolverNotFound",
    "__version__",
]
