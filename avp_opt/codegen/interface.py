"""The C library's interface, specified once: its status and reason codes, the fields of
``avp_replan_input``, ``avp_replan_output`` and ``avp_workspace``, and the QP data function's
parameter vector ``p``.

Everything that used to be written by hand in several places is generated from these tables:

* ``avp_interface.h`` (:func:`header`): the codes, the three structs, the input's field table
  (``avp_input_field``), and the offset of each
  parameter in ``p`` (``AVP_P_<NAME>``), with ``AVP_P_SIZE`` checked against the generated CasADi
  function's ``AVP_NP`` at compile time;
* ``avp_interface.c`` (:func:`source`): ``avp_status_name``, ``avp_reason_name``, the table
  ``avp_input_fields`` of the input's members by name (what ``example.c`` reads a request file
  with), and ``avp_i_set_params``, which packs an input (and the loop's duration, linearisation
  plan and offset) into ``p``;
* the CasADi parameter vector of :func:`avp_opt.codegen.symbolic_qp.qp_data_function`
  (:func:`parameter_sizes`);
* the ctypes mirror of :class:`avp_opt.codegen.binding.CReplanner` (:func:`ctypes_struct`) and
  its status of each Python outcome (:data:`STATUS_OF_ERROR`).

A field's ``count`` is a C expression of ``avp_config.h``'s macros (``AVP_SEGMENTS``,
``AVP_COEFFS``, ...); :func:`count_of` evaluates it for a layout in Python. Adding an input is
one row of :data:`INPUT_FIELDS` (and, if the QP reads it, of :data:`PARAMETERS`).
"""

from __future__ import annotations

import ctypes
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import AvpError, CodegenError, InfeasibleError, ScenarioError, SolverError

__all__ = [
    "INPUT_FIELDS",
    "OUTPUT_FIELDS",
    "PARAMETERS",
    "REASONS",
    "STATUSES",
    "STATUS_OF_ERROR",
    "WORKSPACE_FIELDS",
    "CField",
    "Code",
    "count_of",
    "ctypes_struct",
    "header",
    "parameter_sizes",
    "source",
]


@dataclass(frozen=True)
class CField:
    """One member of a generated struct."""

    name: str
    ctype: str
    """``"double"`` or ``"int"``."""
    count: str
    """Elements: ``"1"`` for a scalar, else a C expression of ``avp_config.h`` macros."""
    doc: str
    """Meaning and units (the struct member's comment)."""


@dataclass(frozen=True)
class Code:
    """A status or reason code: its macro, value and description."""

    macro: str
    value: int
    text: str
    doc: str = ""


STATUSES: tuple[Code, ...] = (
    Code("AVP_OK", 0, "ok", "a trajectory whose constraints and thrust bounds hold"),
    Code("AVP_BAD_INPUT", 1, "bad input", "ScenarioError: NaN, out of range, start behind the pad"),
    Code("AVP_INFEASIBLE", 2, "infeasible", "InfeasibleError: no trajectory meets the request"),
    Code("AVP_SOLVER_FAILED", 3, "solver failed", "SolverError: the QP solver failed"),
)
"""``avp_replan``'s return value (``out->status``), each the counterpart of a Python exception."""

STATUS_OF_ERROR: dict[type[AvpError] | None, int] = {
    None: 0,
    ScenarioError: 1,
    InfeasibleError: 2,
    SolverError: 3,
}
"""C status code of each Python outcome (:data:`STATUSES`)."""

REASONS: tuple[Code, ...] = (
    Code("AVP_REASON_NONE", 0, "none"),
    Code("AVP_REASON_NOT_FINITE", 1, "an input is NaN or infinite"),
    Code("AVP_REASON_RANGE", 2, "an input is out of range", "see avp_replan_input"),
    Code(
        "AVP_REASON_START_BEHIND_PAD",
        3,
        "the start is not 0.05 m in front of the pad plane",
    ),
    Code("AVP_REASON_MOTORS_TOO_WEAK", 4, "thrust_max does not exceed the weight", "m g"),
    Code(
        "AVP_REASON_TOUCHDOWN_THRUST",
        5,
        "the touchdown thrust m alpha is outside the limits",
    ),
    Code("AVP_REASON_QP_INFEASIBLE", 6, "the perching QP is infeasible", "the FoV-free QP"),
    Code("AVP_REASON_BOUNDS", 7, "thrust bounds violated after the last time extension"),
    Code("AVP_REASON_QP_FAILED", 8, "the QP solver failed", "stopped or off its rows"),
)
"""``out->reason``: why a call did not return ``AVP_OK``."""

INPUT_FIELDS: tuple[CField, ...] = (
    CField("position", "double", "3", "start position, m (world frame, z up)"),
    CField("velocity", "double", "3", "start velocity, m/s (world frame)"),
    CField("acceleration", "double", "3", "start acceleration, m/s^2"),
    CField("jerk", "double", "3", "start jerk, m/s^3"),
    CField("snap", "double", "3", "start snap, m/s^4"),
    CField("yaw", "double", "3", "start yaw, yaw rate, yaw acceleration: rad, rad/s, rad/s^2"),
    CField("pad_position", "double", "3", "pad centre s at this plan's start, m"),
    CField("pad_inclination", "double", "1", "theta in [0, pi/2], rad (0 floor, pi/2 wall)"),
    CField("pad_azimuth", "double", "1", "phi of the horizontal approach direction d, rad"),
    CField(
        "pad_velocity",
        "double",
        "3",
        "pad velocity, m/s (world frame, constant; 0 0 0: a static pad): planned in the pad's "
        "frame, the impact velocity relative to the pad, the plan returned in the world frame",
    ),
    CField("duration", "double", "1", "total duration T, s (>= perch t_k); <= 0: initial guess"),
    CField("previous_durations", "double", "AVP_SEGMENTS", "previous plan's segments, s"),
    CField(
        "previous_coeffs",
        "double",
        "AVP_COEFFS",
        "previous plan, [segment][axis x,y,z,yaw][power], seconds basis",
    ),
    CField(
        "previous_offset",
        "double",
        "1",
        "time since the previous plan's start at which this plan starts, s",
    ),
    CField("has_previous", "int", "1", "1: linearise the FoV around the previous plan; 0: first"),
    CField("mass", "double", "1", "vehicle mass, kg, > 0"),
    CField("thrust_min", "double", "1", "smallest thrust tau_min, N, >= 0"),
    CField("thrust_max", "double", "1", "largest thrust tau_max, N, > thrust_min"),
)
"""``avp_replan_input``: everything the AVP loop changes between calls, in this order (a
scenario's values: :func:`avp_opt.codegen.layout.input_values`). A translating pad
(``pad_velocity``) is planned in its frame, as :func:`avp_opt.planner.plan` does: the QP sees
the start velocity minus the pad velocity (:func:`avp_opt.codegen.symbolic_qp.qp_data_function`),
the previous plan moved into that frame (``avp_replan.c``), and the answer moved back,
``x(t) + v (t - t0)``."""

OUTPUT_FIELDS: tuple[CField, ...] = (
    CField("status", "int", "1", "AVP_OK, AVP_BAD_INPUT, AVP_INFEASIBLE, AVP_SOLVER_FAILED"),
    CField("reason", "int", "1", "AVP_REASON_*"),
    CField("durations", "double", "AVP_SEGMENTS", "segment durations, s"),
    CField("coeffs", "double", "AVP_COEFFS", "[segment][axis][power], local time in s, ascending"),
    CField("duration", "double", "1", "total, s"),
    CField("extensions", "int", "1", 'time extensions used (Algorithm "GBC")'),
    CField("fov_passes", "int", "1", "FoV passes imposed; 0 when off or dropped"),
    CField("qp_iterations", "int", "1", "active-set changes of the last QP"),
    CField("cost", "double", "1", '1/2 z\'Pz of eq. "cost integral"'),
    CField("failed_segment", "int", "1", "AVP_REASON_BOUNDS: first segment that failed"),
    CField("sqp_iterations", "int", "1", "sqp: iterations after the first linearisation; qp: 0"),
    CField(
        "sqp_converged",
        "int",
        "1",
        "sqp: 1 when the step and fov_violation fell below tolerance (a KKT point of the "
        "exact-cone NLP); qp: 0",
    ),
    CField(
        "fov_violation",
        "double",
        "1",
        "sqp: sum of max(0, target_k - h_k) over the FoV points on the returned plan, m",
    ),
)
"""``avp_replan_output``."""

WORKSPACE_FIELDS: tuple[CField, ...] = (
    CField("arg_p", "double", "AVP_NP", "parameters of avp_qp_data (PARAMETERS)"),
    CField("h", "double", "AVP_COEFFS * AVP_COEFFS", "QP Hessian, dense"),
    CField("a", "double", "AVP_ROWS * AVP_COEFFS", "QP rows, dense"),
    CField("lba", "double", "AVP_ROWS", "row lower bounds"),
    CField("uba", "double", "AVP_ROWS", "row upper bounds"),
    CField("z", "double", "AVP_COEFFS", "QP solution"),
    CField("base", "double", "AVP_COEFFS", "FoV-free plan, then the plan to keep"),
    CField("trial", "double", "AVP_COEFFS", "SQP trial point"),
    CField("dir", "double", "AVP_COEFFS", "SQP step"),
    CField("trial_lam", "double", "AVP_ROWS - AVP_EQ_ROWS + 1", "multipliers at the trial"),
    CField("soc_shift", "double", "AVP_FOV_POINTS + 1", "second-order correction of the targets"),
    CField("lam", "double", "AVP_ROWS - AVP_EQ_ROWS + 1", "multipliers of the inequality rows"),
    CField("margin", "double", "AVP_FOV_POINTS + 1", "cone margin h0 per FoV point, m"),
    CField("target", "double", "AVP_FOV_POINTS + 1", "FoV row targets, m"),
    CField("fixed_targets", "double", "AVP_FOV_POINTS + 1", "targets when fixed by the caller"),
    CField("grad", "double", "7 * AVP_FOV_POINTS + 1", "gradient of h in xi per FoV point"),
    CField("curv", "double", "49 * AVP_FOV_POINTS + 1", "Hessian of h in xi per FoV point"),
    CField("mult", "double", "AVP_FOV_POINTS + 1", "cone multipliers at the SQP iterate"),
    CField("b", "double", "AVP_COEFFS * AVP_COEFFS", "the SQP's QP Hessian"),
    CField("gq", "double", "AVP_COEFFS", "the SQP's QP gradient"),
    CField(
        "nsp", "double", "6 * AVP_COEFFS * AVP_COEFFS + 2 * AVP_COEFFS", "the SQP's saddle test"
    ),
    CField("lin_d", "double", "AVP_SEGMENTS", "durations of the plan the FoV is linearised at"),
    CField("lin_c", "double", "AVP_COEFFS", "coefficients of that plan"),
    CField("qp_work", "double", "AVP_QP_WORK", "the dual active-set solver's workspace"),
    CField("cas_w", "double", "AVP_CASADI_W + 1", "CasADi work vector"),
    CField("cas_res", "double", "AVP_CASADI_NNZ + 1", "CasADi outputs"),
    CField("cas_iw", "int", "AVP_CASADI_IW + 1", "CasADi integer work vector"),
)
"""``avp_workspace``: every buffer of a call, owned by the caller (no allocation, reentrant)."""

PARAMETERS: tuple[tuple[str, str | None], ...] = (
    ("position", None),
    ("velocity", None),
    ("acceleration", None),
    ("jerk", None),
    ("snap", None),
    ("yaw", None),
    ("pad_position", None),
    ("pad_inclination", None),
    ("pad_azimuth", None),
    ("pad_velocity", None),
    ("duration", "T"),
    ("previous_durations", "prev_d"),
    ("previous_coeffs", "prev_c"),
    ("previous_offset", "offset"),
)
"""The QP data function's parameter vector ``p``, in order: input fields, each copied from the
input, or from the argument of ``avp_i_set_params`` named here (the loop's duration after time
extensions, the plan the FoV is linearised around, and its offset)."""

_INPUTS = {f.name: f for f in INPUT_FIELDS}
_NAME = re.compile(r"[A-Z_][A-Z0-9_]*")


def count_of(count: str, macros: Mapping[str, int]) -> int:
    """The value of a field's ``count`` expression with ``macros`` (e.g. ``AVP_SEGMENTS``);
    a :class:`CodegenError` names a macro the mapping lacks."""
    names = set(_NAME.findall(count))
    missing = sorted(names - set(macros))
    if missing:
        raise CodegenError(f"internal: the count {count!r} needs {', '.join(missing)}")
    if not re.fullmatch(r"[A-Z0-9_ +*()-]+", count):
        raise CodegenError(f"internal: the count {count!r} is not a C integer expression")
    return int(eval(count, {"__builtins__": {}}, dict(macros)))  # an integer expression, checked


def parameter_sizes(segments: int, coeffs: int) -> list[int]:
    """Sizes of the parts of ``p`` (:data:`PARAMETERS`) for ``segments`` and ``coeffs``."""
    macros = {"AVP_SEGMENTS": segments, "AVP_COEFFS": coeffs}
    return [count_of(_INPUTS[name].count, macros) for name, _ in PARAMETERS]


def _member(f: CField) -> str:
    dims = "" if f.count == "1" else f"[{f.count}]"
    return f"    {f.ctype} {f.name}{dims};  /* {f.doc} */"


def _codes(codes: tuple[Code, ...]) -> list[str]:
    out = []
    for c in codes:
        doc = f"{c.text}{': ' + c.doc if c.doc else ''}"
        out.append(f"#define {c.macro} {c.value}  /* {doc} */")
    return out


def _struct(name: str, fields: tuple[CField, ...]) -> list[str]:
    return ["typedef struct {", *[_member(f) for f in fields], f"}} {name};", ""]


def header() -> str:
    """``avp_interface.h``: codes, structs and parameter offsets (module docstring)."""
    lines = [
        "/* Generated by avp-opt export from avp_opt/codegen/interface.py: the interface of the",
        " * replanning library (codes, structs, parameter offsets). Do not edit. */",
        "#ifndef AVP_INTERFACE_H",
        "#define AVP_INTERFACE_H",
        "",
        "#include <stddef.h>",
        "",
        '#include "avp_config.h"',
        "",
        "/* Status codes (avp_replan's return value and out->status). */",
        *_codes(STATUSES),
        "",
        "/* Reasons (avp_replan_output.reason). */",
        *_codes(REASONS),
        "",
        *_struct("avp_replan_input", INPUT_FIELDS),
        *_struct("avp_replan_output", OUTPUT_FIELDS),
        *_struct("avp_workspace", WORKSPACE_FIELDS),
        "/* The members of avp_replan_input by name, in order (for readers of request files such",
        " * as example.c; avp_input_fields in avp_interface.c). */",
        "typedef struct {",
        "    const char *name;",
        "    size_t offset; /* offsetof(avp_replan_input, <name>) */",
        "    int count;     /* elements */",
        "    int is_int;    /* 1: int members, 0: double */",
        "} avp_input_field;",
        f"#define AVP_INPUT_FIELD_COUNT {len(INPUT_FIELDS)}",
        "extern const avp_input_field avp_input_fields[AVP_INPUT_FIELD_COUNT];",
        "",
        "/* Offsets of the QP data function's parameters in avp_workspace.arg_p. */",
    ]
    offset = "0"
    for name, _ in PARAMETERS:
        lines.append(f"#define AVP_P_{name.upper()} ({offset})")
        count = _INPUTS[name].count
        offset = f"AVP_P_{name.upper()} + {count if count.isdigit() else '(' + count + ')'}"
    lines += [
        f"#define AVP_P_SIZE ({offset})",
        "typedef char avp_p_size_matches_np[AVP_P_SIZE == AVP_NP ? 1 : -1];",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _set_params() -> list[str]:
    out = [
        "void avp_i_set_params(avp_workspace *ws, const avp_replan_input *in, double T,",
        "                      const double *prev_d, const double *prev_c, double offset) {",
        "    double *p = ws->arg_p;",
        "    int i;",
    ]
    for name, arg in PARAMETERS:
        f = _INPUTS[name]
        src = arg if arg is not None else f"in->{name}"
        at = f"AVP_P_{name.upper()}"
        if f.count == "1":
            out.append(f"    p[{at}] = {src};")
        else:
            out.append(f"    for (i = 0; i < {f.count}; ++i) p[{at} + i] = {src}[i];")
    out += ["}", ""]
    return out


def _field_table() -> list[str]:
    rows = [
        f'    {{"{f.name}", offsetof(avp_replan_input, {f.name}), {f.count}, '
        f"{int(f.ctype == 'int')}}},"
        for f in INPUT_FIELDS
    ]
    return [
        "const avp_input_field avp_input_fields[AVP_INPUT_FIELD_COUNT] = {",
        *rows,
        "};",
        "",
    ]


def _names(function: str, what: str, codes: tuple[Code, ...]) -> list[str]:
    return [
        f"const char *{function}(int {what}) {{",
        f"    switch ({what}) {{",
        *[f'    case {c.macro}: return "{c.text}";' for c in codes],
        f'    default: return "unknown {what}";',
        "    }",
        "}",
        "",
    ]


def source() -> str:
    """``avp_interface.c``: code names, the input fields by name and the parameter packing
    (module docstring)."""
    lines = [
        "/* Generated by avp-opt export from avp_opt/codegen/interface.py. Do not edit. */",
        '#include "avp_internal.h"',
        "",
        *_names("avp_status_name", "status", STATUSES),
        *_names("avp_reason_name", "reason", REASONS),
        *_field_table(),
        *_set_params(),
    ]
    return "\n".join(lines)


_CTYPES: dict[str, type[ctypes.c_double] | type[ctypes.c_int]] = {
    "double": ctypes.c_double,
    "int": ctypes.c_int,
}


def ctypes_struct(
    name: str, fields: tuple[CField, ...], macros: Mapping[str, int]
) -> type[ctypes.Structure]:
    """A ``ctypes.Structure`` with ``fields``' layout, array sizes from ``macros``."""
    members: list[tuple[str, Any]] = []
    for f in fields:
        base = _CTYPES[f.ctype]
        members.append((f.name, base if f.count == "1" else base * count_of(f.count, macros)))
    return type(name, (ctypes.Structure,), {"_fields_": members})
