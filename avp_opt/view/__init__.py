"""The interactive viewer: one self-contained HTML page (plotly) of a closed-loop episode or of a
planned trajectory (``avp-opt view``).

An episode file (``avp_opt.episode/1`` with its log, ``avp-opt simulate --json``) shows the flown
path, the pad, ``b3`` arrows, the camera's view pyramid, the flown plans with a time slider, the
detection timeline, the thrust and the body rate (:mod:`avp_opt.view.episode`); a trajectory file
(``avp_opt.trajectory/1``, ``avp-opt plan --out``) the planned path, the pad, ``b3`` arrows, the
camera along the path, the thrust against the vehicle's limits and the body rate
(:mod:`avp_opt.view.trajectory`). The file's ``schema`` chooses. In a notebook the returned figure
displays itself::

    from avp_opt.view import view_figure
    view_figure("episode.json")            # or an EpisodeResult, or a Trajectory
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import plotly.graph_objects as go

from ..avp.episode_file import SCHEMA as EPISODE_SCHEMA
from ..avp.episode_file import EpisodeFile, episode_from_dict
from ..avp.result import EpisodeResult
from ..documents import read_json
from ..errors import ScenarioError
from ..scenario import Scenario, load_scenario
from ..trajectory import SCHEMA as TRAJECTORY_SCHEMA
from ..trajectory import Trajectory
from .episode import episode_figure
from .trajectory import trajectory_figure

__all__ = ["view_figure", "write_view", "load_view_source", "ViewSource"]

ViewSource = str | Path | Mapping[str, Any] | EpisodeResult | EpisodeFile | Trajectory
"""What :func:`view_figure` shows: a file's path, a parsed document, or the object itself."""


def _document(doc: Any, source: str) -> EpisodeFile | Trajectory:
    """An episode or a trajectory, as the document's ``schema`` says."""
    schema = doc.get("schema") if isinstance(doc, Mapping) else None
    if schema == EPISODE_SCHEMA:
        return episode_from_dict(doc, source)
    if schema == TRAJECTORY_SCHEMA:
        return Trajectory.from_dict(doc, source)
    if not isinstance(doc, Mapping):
        raise ScenarioError(
            f"{source}: expected a JSON object with a 'schema', got {type(doc).__name__}"
        )
    raise ScenarioError(
        f"{source}: schema must be '{EPISODE_SCHEMA}' (avp-opt simulate --json) or "
        f"'{TRAJECTORY_SCHEMA}' (avp-opt plan --out), got {schema!r}"
    )


def load_view_source(path: str | Path) -> EpisodeFile | Trajectory:
    """Read an episode or a trajectory file, as its ``schema`` says.

    Raises
    ------
    ScenarioError
        A missing or unreadable file, invalid JSON, another schema, or a malformed document.
    """
    return _document(read_json(path, "episode or trajectory"), str(path))


def view_figure(source: ViewSource, scenario: Scenario | str | Path | None = None) -> go.Figure:
    """The interactive figure of an episode or a trajectory.

    Parameters
    ----------
    source : str, Path, Mapping, EpisodeResult, EpisodeFile or Trajectory
        An ``avp_opt.episode/1`` or ``avp_opt.trajectory/1`` JSON file or parsed document, a
        finished episode (its log at 50 Hz) or a trajectory.
    scenario : Scenario or path of a scenario TOML file, optional
        Supplies what the file does not hold: for an episode file without its pad and camera
        blocks (the log's own win), the pad, camera and vehicle limits; for a trajectory, the
        camera, the tag's size, the body-rate limit and the attitude window (its ``target``
        and ``vehicle`` blocks win).

    Returns
    -------
    plotly.graph_objects.Figure
        3-D axes in m at one scale on every axis (``aspectmode="data"``), times in s, thrust
        in N, body rates in deg/s. It displays itself in Jupyter;
        :func:`write_view` writes it as a page.

    Raises
    ------
    ScenarioError
        An unreadable or malformed file, another schema, or an episode without its log.

    Examples
    --------
    >>> import avp_opt
    >>> result = avp_opt.plan(avp_opt.scenario_from_flags(distance=3.5, incline_deg=60.0))
    >>> fig = avp_opt.view_figure(result.trajectory)  # in a notebook, the cell shows it
    >>> scene = fig.layout.scene
    >>> scene.aspectmode  # one scale on every axis: the swoop is not squashed
    'data'
    """
    sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    item: EpisodeFile | Trajectory
    if isinstance(source, (str, Path)):
        item = load_view_source(source)
    elif isinstance(source, EpisodeResult):
        item = episode_from_dict(source.as_dict(log=True), "<EpisodeResult>")
    elif isinstance(source, (EpisodeFile, Trajectory)):
        item = source
    else:
        item = _document(source, "<document>")
    if isinstance(item, Trajectory):
        return trajectory_figure(item, sc)
    return episode_figure(item, sc)


def write_view(
    source: ViewSource, out_html: str | Path, scenario: Scenario | str | Path | None = None
) -> Path:
    """Write :func:`view_figure` as one self-contained HTML page (plotly.js inlined: it works
    offline); parent folders are created. Returns the page's path.

    Raises
    ------
    ScenarioError
        As :func:`view_figure`.
    OSError
        The page cannot be written.

    Examples
    --------
    >>> import avp_opt
    >>> scenario = avp_opt.scenario_from_flags(distance=3.5)
    >>> episode = avp_opt.run_episode(scenario, avp_opt.AvpSettings(detection="analytic"))
    >>> page = avp_opt.write_view(episode, "episode.html")
    >>> "<script src=" in page.read_text()  # plotly.js is inlined: the page works offline
    False
    """
    fig = view_figure(source, scenario)
    out = Path(out_html)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.write_html(
        out, include_plotlyjs=True, full_html=True, auto_play=False, config={"displaylogo": False}
    )
    return out
