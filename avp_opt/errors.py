"""Exception hierarchy of avp-opt.

Every failure the library can explain is one of these types; the CLI turns them into one line on
stderr and an exit code (:data:`EXIT_CODES`). Messages say what is wrong and how to fix it.
"""

from __future__ import annotations

import math

__all__ = [
    "AvpError",
    "ScenarioError",
    "InfeasibleError",
    "SolverError",
    "SolverNotFound",
    "UnknownSolverError",
    "CodegenError",
    "MissingDependency",
    "EXIT_CODES",
    "finite_number",
]


class AvpError(Exception):
    """Base class of every error raised by avp-opt."""


class ScenarioError(AvpError, ValueError):
    """The scenario (file, flags or dataclass fields) is malformed or out of the supported range."""


class InfeasibleError(AvpError):
    """No trajectory meets the request: e.g. motors too weak to hover, or a bound still violated
    after the last time extension. ``details`` holds machine-readable figures."""

    def __init__(self, message: str, details: dict[str, object] | None = None) -> None:
        super().__init__(message)
        self.details: dict[str, object] = dict(details or {})


class SolverError(AvpError):
    """A QP backend failed (iteration limit, numerical trouble, inaccurate answer)."""


class SolverNotFound(SolverError):
    """The requested backend is unknown or its Python package is not installed."""


class UnknownSolverError(ScenarioError, SolverNotFound):
    """A scenario names a QP backend that is not registered (``planner.solver`` or
    ``planner.fallback``): bad input found at load time, so both a :class:`ScenarioError` and a
    :class:`SolverNotFound`; the message lists the registered backends."""


class CodegenError(AvpError):
    """C code generation or compilation failed."""


class MissingDependency(AvpError, ImportError):
    """A feature needs a package of an optional extra that is not installed; the message names
    the extra to install (``pip install 'avp-opt[camera]'``) and, where there is one, the
    alternative that works without it."""


EXIT_CODES: dict[type[AvpError], int] = {
    ScenarioError: 2,
    SolverNotFound: 2,
    InfeasibleError: 3,
    SolverError: 4,
    CodegenError: 5,
    MissingDependency: 6,
}
"""CLI exit code per error type: 2 bad input, 3 no trajectory can meet the request, 4 solver
failure, 5 code generation failure, 6 an optional extra is not installed."""


def finite_number(value: object, what: str) -> float:
    """``value`` as a finite float, or a :class:`ScenarioError` naming ``what`` (a bool, a
    non-number or an integer beyond the float range is refused too): the one number check of
    the scenario and trajectory loaders."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{what} must be a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise ScenarioError(f"{what} must be a finite number, got {value!r}")
    return x
