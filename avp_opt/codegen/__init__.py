"""C code export of the replanning step (``avp-opt export``).

:func:`export_c` writes a self-contained C library (libc and libm only) from the same CasADi
models as the Python path; :func:`build_c` builds it; :class:`CReplanner` calls it from Python
and :func:`python_replan` runs the Python planner on the same request, for comparisons.
"""

from .binding import CReplanner, CResult, PythonResult, python_replan
from .export import ExportResult, build_c, export_c, write_input_file
from .interface import INPUT_FIELDS
from .layout import ReplanLayout, layout_of, reference_scenario

__all__ = [
    "INPUT_FIELDS",
    "CReplanner",
    "CResult",
    "ExportResult",
    "PythonResult",
    "ReplanLayout",
    "build_c",
    "export_c",
    "layout_of",
    "python_replan",
    "reference_scenario",
    "write_input_file",
]
