"""Piecewise-polynomial flat-output trajectories and the JSON exchange format.

The exchange format is ``avp_opt.trajectory/1`` of conventions.md: monomial coefficients in each
segment's local time in seconds (paper eq. "poly spline"), axes x, y, z, yaw (m, m, m, rad),
``coeffs[axis][k]`` multiplying ``t**k``.

Every producer (the planner, the NLPs, the C library's binding) gives its trajectory the
:class:`~avp_opt.scenario.Scenario` it was planned for and its ``solver`` block; the blocks that
follow from the scenario (``vehicle``, ``target``, ``metrics``) are computed when a document is
written and ``meta`` lacks them (:meth:`Trajectory.to_dict`), never in the replanning loop.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from .documents import check_document, read_json
from .errors import ScenarioError, finite_number
from .metrics import compute_metrics
from .scenario import Scenario

__all__ = ["SCHEMA", "Trajectory", "load_trajectory", "scenario_blocks"]

SCHEMA = "avp_opt.trajectory/1"
AXES = ("x", "y", "z", "yaw")
REQUIRED = ("t0", "segments", "vehicle", "target", "solver", "metrics")
"""Top-level keys every ``avp_opt.trajectory/1`` document has (conventions.md)."""


def scenario_blocks(scenario: Scenario) -> dict[str, Any]:
    """The ``vehicle`` (kg, N) and ``target`` (m, unit axes, deg) blocks of a scenario, as the
    planner writes them; a moving pad's adds ``velocity`` (m/s) and ``yaw_rate_deg`` (deg/s)."""
    pad = scenario.pad
    v = scenario.vehicle
    target: dict[str, Any] = {
        "position": [float(x) for x in scenario.target.position],
        "normal": pad.normal.tolist(),
        "upslope": pad.upslope.tolist(),
        "lateral": pad.lateral.tolist(),
        "inclination_deg": scenario.target.inclination_deg,
        "standoff": scenario.perch.standoff,
    }
    if scenario.moving:  # conventions.md's optional keys: position and axes are those at t0
        target["velocity"] = [float(x) for x in scenario.target.velocity]
        target["yaw_rate_deg"] = float(scenario.target.yaw_rate_deg)
    return {
        "vehicle": {"mass": v.mass, "thrust_min": v.thrust_min, "thrust_max": v.thrust_max},
        "target": target,
    }


@dataclass(frozen=True)
class Trajectory:
    """Flat outputs ``(x, y, z, psi)`` as a polynomial spline.

    Attributes
    ----------
    durations : (S,) segment durations, s.
    coeffs : (S, 4, N+1) monomial coefficients in local time in seconds, ascending powers.
    t0 : start time, s.
    meta : the JSON's other top-level fields (vehicle, target, solver, metrics, ...).
    scenario : the request the trajectory was planned for (``None``: unknown, e.g. a loaded
        file); :meth:`to_dict` computes from it the ``vehicle``, ``target`` and ``metrics``
        blocks that ``meta`` lacks. Not part of the document, nor of equality.
    """

    durations: np.ndarray
    coeffs: np.ndarray
    t0: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)
    scenario: Scenario | None = field(default=None, repr=False, compare=False)
    _metrics: dict[str, float] | None = field(default=None, init=False, repr=False, compare=False)
    _derivatives: dict[int, np.ndarray] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _breaks: np.ndarray = field(
        default_factory=lambda: np.zeros(0), init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        try:
            d = np.asarray(self.durations, dtype=float)
            c = np.asarray(self.coeffs, dtype=float)
        except (TypeError, ValueError, OverflowError) as e:
            raise ScenarioError(
                "trajectory durations and coeffs must be numeric arrays of shapes (S,) and "
                f"(S, 4, N+1): {e}"
            ) from e
        if d.ndim != 1 or d.size == 0:
            raise ScenarioError(
                "trajectory durations must be a non-empty 1-D list of positive numbers (s), "
                f"got shape {d.shape}"
            )
        bad = np.flatnonzero(~(np.isfinite(d) & (d > 0)))
        if bad.size:
            k = int(bad[0])
            raise ScenarioError(
                f"trajectory segment {k}: duration = {d[k]!r} s must be a finite number > 0"
            )
        if c.ndim != 3 or c.shape[0] != d.size or c.shape[1] != 4 or c.shape[2] < 1:
            raise ScenarioError(
                f"trajectory coeffs must have shape (segments={d.size}, 4, N+1), got {c.shape}"
            )
        if not np.all(np.isfinite(c)):
            k = int(np.argwhere(~np.isfinite(c))[0][0])
            raise ScenarioError(f"trajectory segment {k}: coefficients must be finite numbers")
        if isinstance(self.t0, bool) or not isinstance(self.t0, numbers.Real):
            raise ScenarioError(f"trajectory t0 must be a number (s), got {self.t0!r}")
        if not math.isfinite(float(self.t0)):
            raise ScenarioError(f"trajectory t0 = {self.t0!r} s must be finite")
        with np.errstate(over="ignore"):
            breaks = self.t0 + np.concatenate(([0.0], np.cumsum(d)))
        if not np.all(np.isfinite(breaks)):
            raise ScenarioError(
                f"trajectory t0 = {self.t0:g} s plus the durations {d.tolist()} s is not finite: "
                "the durations are too large"
            )
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "coeffs", c)
        breaks.setflags(write=False)
        object.__setattr__(self, "_breaks", breaks)

    # -- time -----------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Total duration, s."""
        return float(self.durations.sum())

    @property
    def breaks(self) -> np.ndarray:
        """Segment boundaries ``t_0 .. t_f`` (absolute), s (read-only)."""
        return self._breaks

    @property
    def t_final(self) -> float:
        """Touchdown time ``t_f``, s."""
        return float(self.breaks[-1])

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self._breaks
        # np.minimum/np.maximum: the same as np.clip, without its per-call overhead
        idx = np.minimum(np.maximum(np.searchsorted(b, t, side="right") - 1, 0), b.size - 2)
        return idx, t - b[idx]

    # -- evaluation -----------------------------------------------------------------------
    def evaluate(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative of the flat outputs at absolute times ``t``.

        Returns an array of shape ``t.shape + (4,)`` (x, y, z, yaw); times outside
        ``[t0, t_f]`` are extrapolated from the first or last segment.
        """
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        idx, local = self._locate(flat)
        c = self._derivative_coeffs(order)[idx]  # (n, 4, K)
        out = c[..., -1].copy()
        for k in range(c.shape[-1] - 2, -1, -1):  # Horner, as numpy's polyval
            out *= local[:, None]
            out += c[..., k]
        return out.reshape(tt.shape + (4,))

    def _derivative_coeffs(self, order: int) -> np.ndarray:
        """``(S, 4, K)`` coefficients of the ``order``-th derivative (cached per order)."""
        if order < 0:
            raise ValueError(f"derivative order must be >= 0, got {order}")
        c = self._derivatives.get(order)
        if c is None:
            c = self.coeffs
            for _ in range(order):
                k = c.shape[-1]
                c = c[..., 1:] * np.arange(1, k) if k > 1 else np.zeros(c.shape[:-1] + (1,))
            self._derivatives[order] = c
        return c

    def sample(self, n: int = 401) -> np.ndarray:
        """``n`` equally spaced absolute times over ``[t0, t_f]``, s."""
        return np.linspace(self.t0, self.t_final, n)

    def drifted(self, velocity: Any, origin: float, scenario: Scenario | None = None) -> Trajectory:
        """The same motion seen from a frame moving at ``-velocity`` (m/s, constant): the
        position ``x(t) + velocity (t - origin)``, yaw unchanged (the Galilean change of frame
        between the world and a translating pad's frame, which coincide at ``origin``, s).
        Accelerations and every higher derivative are unchanged, so is everything the vehicle
        feels (thrust, attitude, body rates). ``meta`` is kept, but for the ``vehicle`` and
        ``target`` blocks when a ``scenario`` is given: the new one's are computed from it."""
        v = np.asarray(velocity, float).reshape(3)
        c = self.coeffs.copy()
        starts = self._breaks[:-1] - float(origin)
        c[:, :3, 0] += starts[:, None] * v[None, :]
        if c.shape[-1] > 1:
            c[:, :3, 1] += v[None, :]
        elif np.any(v):
            raise ValueError("a constant spline cannot carry a drift: raise its degree")
        derived = ("vehicle", "target") if scenario is not None else ()
        meta = {k: v for k, v in self.meta.items() if k not in derived}
        return Trajectory(
            durations=self.durations.copy(), coeffs=c, t0=self.t0, meta=meta, scenario=scenario
        )

    def segment_coeffs(self, seg: int, axis: int, order: int = 0) -> np.ndarray:
        """Monomial coefficients (local time, s) of one axis' ``order``-th derivative."""
        c = self.coeffs[seg, axis]
        return npoly.polyder(c, order) if order else c.copy()

    # -- file format ----------------------------------------------------------------------
    def metrics_block(self) -> dict[str, float]:
        """The ``metrics`` block: ``meta["metrics"]`` when the producer filled it, else the
        figures of :func:`~avp_opt.metrics.compute_metrics` on :attr:`scenario` (s, N, shares
        in [0, 1], deg, m, m/s), computed on first use and kept.

        Raises
        ------
        ScenarioError
            Neither ``meta["metrics"]`` nor a scenario to compute them from.
        """
        given = self.meta.get("metrics")
        if given is not None:
            return dict(given)
        if self._metrics is None:
            if self.scenario is None:
                raise ScenarioError(
                    "this trajectory has no 'metrics' in meta and no scenario to compute them "
                    "from: build it with Trajectory(..., scenario=the request it was planned for)"
                )
            object.__setattr__(self, "_metrics", compute_metrics(self, self.scenario).as_dict())
        assert self._metrics is not None
        return dict(self._metrics)

    def to_dict(self) -> dict[str, Any]:
        """The ``avp_opt.trajectory/1`` document (``meta`` keys merged in).

        The ``vehicle``, ``target`` and ``metrics`` blocks missing from ``meta`` are computed
        from :attr:`scenario` (:func:`scenario_blocks`, :meth:`metrics_block`); ``meta`` itself
        is left unchanged.

        Raises
        ------
        ScenarioError
            A required key (conventions.md) is in neither ``meta`` nor derivable from
            :attr:`scenario`: a document :func:`load_trajectory` would reject is never written.
        """
        doc: dict[str, Any] = {"schema": SCHEMA, "t0": float(self.t0)}
        doc["segments"] = [
            {"duration": float(d), "coeffs": [[float(v) for v in ax] for ax in c]}
            for d, c in zip(self.durations, self.coeffs, strict=True)
        ]
        for key, value in self.meta.items():
            if key not in doc:
                doc[key] = value
        if self.scenario is not None:
            for key, value in scenario_blocks(self.scenario).items():
                doc.setdefault(key, value)
            if "metrics" not in doc:
                doc["metrics"] = self.metrics_block()
        missing = [k for k in REQUIRED if k not in doc]
        if missing:
            raise ScenarioError(
                f"this trajectory lacks the required keys {missing} of '{SCHEMA}' (required: "
                f"{', '.join(REQUIRED)}): its producer must fill meta['solver'] and give the "
                "scenario it was planned for (Trajectory(..., scenario=...)) or the other blocks"
            )
        return doc

    def save(self, path: str | Path) -> None:
        """Write the JSON file (schema ``avp_opt.trajectory/1``); :meth:`to_dict` raises
        :class:`ScenarioError` before anything is written when a required key is missing."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n", "utf-8")

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], source: str = "<dict>") -> Trajectory:
        """Parse an ``avp_opt.trajectory/1`` document; extra keys land in ``meta``.

        Raises
        ------
        ScenarioError
            Not an object, wrong schema, a missing required key, or a malformed value (the
            message names the key or the segment and axis).
        """
        doc = check_document(doc, source, SCHEMA, REQUIRED, "trajectory")
        for key in ("vehicle", "target", "solver", "metrics"):
            if not isinstance(doc[key], Mapping):
                raise ScenarioError(
                    f"{source}: '{key}' must be a JSON object, got {type(doc[key]).__name__}"
                )
        t0 = finite_number(doc["t0"], f"{source}: t0")
        segs = doc["segments"]
        if not isinstance(segs, list) or not segs:
            raise ScenarioError(
                f"{source}: 'segments' must be a non-empty list of "
                '{"duration": ..., "coeffs": [[x], [y], [z], [yaw]]} objects'
            )
        durations: list[float] = []
        rows: list[list[list[float]]] = []
        for i, seg in enumerate(segs):
            where = f"{source}: segments[{i}]"
            if not isinstance(seg, Mapping) or "duration" not in seg or "coeffs" not in seg:
                raise ScenarioError(f"{where} must be an object with 'duration' and 'coeffs'")
            durations.append(finite_number(seg["duration"], f"{where}.duration"))
            axes = seg["coeffs"]
            if not isinstance(axes, list) or len(axes) != 4:
                raise ScenarioError(
                    f"{where}.coeffs must be a list of 4 axes (x, y, z, yaw), each a list of "
                    "numbers"
                )
            row = []
            for a, ax in enumerate(axes):
                if not isinstance(ax, list) or not ax:
                    raise ScenarioError(
                        f"{where}.coeffs[{a}] ({AXES[a]}) must be a non-empty list of numbers"
                    )
                row.append(
                    [finite_number(v, f"{where}.coeffs[{a}][{k}]") for k, v in enumerate(ax)]
                )
            rows.append(row)
        width = max(len(ax) for row in rows for ax in row)
        coeffs = np.zeros((len(rows), 4, width))
        for i, row in enumerate(rows):
            for a, ax in enumerate(row):
                coeffs[i, a, : len(ax)] = ax
        meta = {k: v for k, v in doc.items() if k not in ("schema", "t0", "segments")}
        return cls(durations=np.array(durations), coeffs=coeffs, t0=t0, meta=meta)


def load_trajectory(path: str | Path) -> Trajectory:
    """Read an ``avp_opt.trajectory/1`` JSON file.

    Raises
    ------
    ScenarioError
        Missing or unreadable file, invalid JSON, or any error of :meth:`Trajectory.from_dict`.
    """
    return Trajectory.from_dict(read_json(path, "trajectory"), source=str(path))
