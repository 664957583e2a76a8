"""Optional extras: the packages a feature needs beyond the planner's, and the error that says
which extra to install.

The planner (``pip install avp-opt``) needs the design card's packages and what its default path
uses (DAQP, and PIQP of the default fallback chain; HiGHS for the elastic LP, a dependency of
CVXPY anyway). The camera stack and the cluster executor are extras of ``pyproject.toml``
(``make demo`` and ``make test`` install them all); a module that needs one is imported only by
the feature that uses it, through :func:`require`, so that ``import avp_opt.sim.dynamics`` or a
plan never loads OpenCV.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingDependency

__all__ = ["EXTRAS", "extra_of", "require"]

EXTRAS: dict[str, tuple[str, ...]] = {
    "camera": ("cv2", "pupil_apriltags"),
    "dask": ("dask", "distributed"),
}
"""Each extra of ``pyproject.toml`` and the top-level modules it provides."""


def extra_of(module: str) -> str | None:
    """The extra that provides top-level module ``module`` (``None``: a core dependency)."""
    top = module.split(".")[0]
    return next((name for name, mods in EXTRAS.items() if top in mods), None)


def require(module: str, purpose: str, alternative: str = "") -> ModuleType:
    """Import ``module`` for ``purpose``; a package of an extra that is missing becomes a
    :class:`~avp_opt.errors.MissingDependency` naming the extra (and ``alternative``, what works
    without it). Any other import failure propagates unchanged: it is a bug, not a missing
    extra."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        extra = extra_of(e.name or "")
        if extra is None:
            raise
        hint = f"; {alternative}" if alternative else ""
        raise MissingDependency(
            f"{purpose} needs the package {e.name!r}, which is not installed: "
            f"pip install 'avp-opt[{extra}]'{hint}"
        ) from e
