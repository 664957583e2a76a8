"""Call an exported, built C library from Python (ctypes), and the Python path it reproduces.

Used by the tests, the benchmark and the notebook to compare the generated code with
:func:`avp_opt.planner.plan` on the same requests.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AvpError, CodegenError, InfeasibleError, ScenarioError, SolverError
from ..planner import PlanResult, at_static_duration, plan
from ..scenario import Scenario
from ..solvers import SolverOptions
from ..spline_layout import CoefficientLayout
from ..trajectory import Trajectory
from .interface import INPUT_FIELDS, OUTPUT_FIELDS, STATUS_OF_ERROR, ctypes_struct
from .layout import input_values, reference_scenario

REFERENCE_OPTIONS = SolverOptions(
    eps_abs=1e-13, eps_rel=0.0, max_iter=1000, max_inner_iter=1000, check_duality_gap=True
)
"""ProxSuite tolerances of the Python reference: tighter than the planner's defaults, so that a
comparison at 1e-6 measures the C code and not the reference's stopping point. (At
``eps_abs = 1e-11`` it stopped up to 1.4e-6 (relative) from the minimum on which DAQP and the C
library agree to 1e-10; at 1e-13 and no relative tolerance, within 2e-9 on the cases measured,
for two or three more iterations.)"""

__all__ = [
    "REFERENCE_OPTIONS",
    "STATUS_OF_ERROR",
    "CReplanner",
    "CResult",
    "PythonResult",
    "python_replan",
    "replan_request",
    "status_of",
]


@dataclass(frozen=True)
class CResult:
    """One call of ``avp_replan``."""

    status: int
    reason: int
    reason_text: str
    trajectory: Trajectory | None
    extensions: int
    fov_passes: int
    qp_iterations: int
    cost: float
    sqp_iterations: int = 0
    """Formulation sqp: SQP iterations after the first linearisation (0 for qp)."""
    sqp_converged: bool = False
    """Formulation sqp: a KKT point of the exact-cone NLP was reached (False for qp)."""
    fov_violation: float = 0.0
    """Formulation sqp: sum over the FoV points of ``max(0, target_k - h_k)``, m."""


@dataclass(frozen=True)
class PythonResult:
    """The Python path's outcome on the same request: its status code and plan or error."""

    status: int
    result: PlanResult | None
    error: AvpError | None


def _config(directory: Path) -> dict[str, float]:
    text = (directory / "avp_config.h").read_text()
    return {m[1]: float(m[2]) for m in re.finditer(r"#define (AVP_\w+) ([-0-9.e+]+)", text)}


class CReplanner:
    """The built library in ``directory`` (``build_c`` first)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        so = self.directory / "libavp_replan.so"
        if not so.exists():
            raise CodegenError(f"{so} does not exist: build the export first (make)")
        cfg = _config(self.directory)
        self.segments = int(cfg["AVP_SEGMENTS"])
        self.formulation = "sqp" if int(cfg.get("AVP_SQP", 0)) else "qp"
        self.degree = int(cfg["AVP_DEGREE"])
        n = int(cfg["AVP_COEFFS"])
        S = self.segments
        macros = {"AVP_SEGMENTS": S, "AVP_COEFFS": n}
        Input = ctypes_struct("Input", INPUT_FIELDS, macros)
        Output = ctypes_struct("Output", OUTPUT_FIELDS, macros)
        self._Input, self._Output = Input, Output
        self._lib = ctypes.CDLL(str(so))
        self._lib.avp_workspace_size.restype = ctypes.c_size_t
        self._lib.avp_reason_name.restype = ctypes.c_char_p
        self._lib.avp_replan.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._work = ctypes.create_string_buffer(int(self._lib.avp_workspace_size()))

    def request(
        self,
        scenario: Scenario,
        previous: Trajectory | None = None,
        previous_offset: float = 0.0,
    ) -> ctypes.Structure:
        """The ``avp_replan_input`` of a scenario (start, pad pose and velocity, duration,
        vehicle: :func:`~avp_opt.codegen.layout.input_values`) and previous plan (world frame);
        ``previous_offset`` is the new plan's start on ``previous``'s clock minus its ``t0``, s.

        Raises
        ------
        ScenarioError
            A rotating pad (``target.yaw_rate_deg`` nonzero).
        CodegenError
            A previous plan of another shape than this library's.
        """
        if previous is not None:
            shape = CoefficientLayout(self.segments, self.degree).shape
            if previous.coeffs.shape != shape:
                raise CodegenError(
                    f"the previous plan has shape {previous.coeffs.shape}; this library takes "
                    f"{shape}"
                )
        inp = self._Input()
        for name, values in input_values(scenario, previous, previous_offset).items():
            member = getattr(inp, name)
            if isinstance(member, (int, float)):
                setattr(inp, name, type(member)(values[0]))
            else:
                member[:] = values
        return inp

    def call(self, inp: ctypes.Structure) -> ctypes.Structure:
        """One raw call of ``avp_replan`` on a request from :meth:`request`."""
        out = self._Output()
        self._lib.avp_replan(ctypes.byref(inp), ctypes.byref(out), self._work)
        return out

    def replan(
        self,
        scenario: Scenario,
        previous: Trajectory | None = None,
        previous_offset: float = 0.0,
        t0: float = 0.0,
    ) -> CResult:
        """Plan with the C library; the trajectory starts at ``t0`` (s). It carries ``scenario``
        and a ``solver`` block (the library's formulation, its QP iterations and the wall time
        of the call, s), so that its file has every block of ``avp_opt.trajectory/1`` (the
        metrics are computed when it is written)."""
        inp = self.request(scenario, previous, previous_offset)
        tic = time.perf_counter()
        out = self.call(inp)
        elapsed = time.perf_counter() - tic
        traj = None
        if out.status == 0:
            solver = {
                "name": "c-library",
                "formulation": self.formulation,
                "status": "solved",
                "solve_time_s": elapsed,
                "iterations": int(out.qp_iterations),
            }
            traj = Trajectory(
                durations=np.array(out.durations[:]),
                coeffs=CoefficientLayout(self.segments, self.degree).blocks(out.coeffs[:]),
                t0=float(t0),
                meta={"solver": solver},
                scenario=scenario,
            )
        return CResult(
            status=int(out.status),
            reason=int(out.reason),
            reason_text=self._lib.avp_reason_name(out.reason).decode(),
            trajectory=traj,
            extensions=int(out.extensions),
            fov_passes=int(out.fov_passes),
            qp_iterations=int(out.qp_iterations),
            cost=float(out.cost),
            sqp_iterations=int(out.sqp_iterations),
            sqp_converged=bool(out.sqp_converged),
            fov_violation=float(out.fov_violation),
        )


def replan_request(scenario: Scenario, previous: Trajectory, t: float) -> Scenario:
    """The request of a replan at absolute time ``t`` on ``previous``: the start state is
    ``previous``'s flat state there (position to snap, yaw to its second derivative) and the
    duration the time left to its touchdown. A translating pad has moved: its centre is
    ``target.position + v (t - previous.t0)`` (``target.position`` being its centre at
    ``previous``'s start, m; ``v = target.velocity``, m/s), its velocity unchanged."""
    pos, vel, acc, jerk, snap = (previous.evaluate(t, k) for k in range(5))

    def vec(v: np.ndarray) -> tuple[float, float, float]:
        return (float(v[0]), float(v[1]), float(v[2]))

    start = dataclasses.replace(
        scenario.start,
        position=vec(pos),
        velocity=vec(vel),
        acceleration=vec(acc),
        jerk=vec(jerk),
        snap=vec(snap),
        yaw_deg=float(np.degrees(pos[3])),
        yaw_rate_deg=float(np.degrees(vel[3])),
        yaw_accel_deg=float(np.degrees(acc[3])),
    )
    planner = dataclasses.replace(scenario.planner, duration=previous.t_final - t)
    target = scenario.target
    if scenario.moving:
        target = dataclasses.replace(target, position=vec(scenario.pad_centre_at(t - previous.t0)))
    return scenario.replace(start=start, planner=planner, target=target)


def python_replan(
    scenario: Scenario, previous: Trajectory | None = None, t0: float = 0.0
) -> PythonResult:
    """:func:`avp_opt.planner.plan` on the scenario the C library reproduces
    (:func:`avp_opt.codegen.layout.reference_scenario`), with its outcome as a C status code.
    A translating pad goes the planner's way (planned in the pad's frame, returned in the
    world's), as in the C library; ``previous`` is a world-frame plan, ``t0`` the new plan's
    start on its clock, s. The C library does not search a moving pad's touchdown time: when
    ``planner.duration`` is ``None`` it starts from the static guess
    (:func:`~avp_opt.planner.initial_duration`, then time extensions), so the reference is
    planned at that duration too."""
    ref = at_static_duration(reference_scenario(scenario))
    try:
        result = plan(ref, options=REFERENCE_OPTIONS, previous=previous, t0=t0)
    except AvpError as e:
        code = status_of(e)
        if code is None:
            raise
        return PythonResult(code, None, e)
    return PythonResult(0, result, None)


def status_of(error: AvpError) -> int | None:
    """The C status code of a Python error (:data:`STATUS_OF_ERROR`; a subclass maps like its
    base), ``None`` for an error the C library has no code for."""
    for kind in (ScenarioError, InfeasibleError, SolverError):
        if isinstance(error, kind):
            return STATUS_OF_ERROR[kind]
    return None
