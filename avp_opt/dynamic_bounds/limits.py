"""The checked quantities and the public data: :class:`DynamicLimits` (the limits) and
:class:`DynamicCheck` (the outcome of one check)."""

from __future__ import annotations

import math
from dataclasses import dataclass

QUANTITIES = ("thrust_rate", "body_rate", "angular_accel", "moment")
"""Names of the checked quantities, in the order :func:`check_dynamics` reports them."""


@dataclass(frozen=True)
class DynamicLimits:
    """Limits on the derived dynamic quantities; ``None`` means "not checked".

    Attributes
    ----------
    thrust_rate_max : float or None
        Largest :math:`|\\dot\\tau|`, N/s.
    body_rate_max : float or None
        Largest :math:`\\lVert\\boldsymbol\\Omega\\rVert`, rad/s.
    angular_accel_max : float or None
        Largest :math:`\\lVert\\dot{\\boldsymbol\\Omega}\\rVert`, rad/s^2.
    moment_max : float or None
        Largest :math:`\\lVert\\mathbf M\\rVert`, N m.
    """

    thrust_rate_max: float | None = None
    body_rate_max: float | None = None
    angular_accel_max: float | None = None
    moment_max: float | None = None

    def items(self) -> list[tuple[str, float]]:
        """``(quantity, limit)`` for every limit that is set, in :data:`QUANTITIES` order.

        Raises
        ------
        ValueError
            If a set limit is not a finite positive number.
        """
        out = []
        for name, value in zip(
            QUANTITIES,
            (self.thrust_rate_max, self.body_rate_max, self.angular_accel_max, self.moment_max),
            strict=True,
        ):
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} limit must be a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} limit must be finite and > 0, got {value!r}")
            out.append((name, float(value)))
        return out


@dataclass(frozen=True)
class DynamicCheck:
    """Outcome of one quantity's check on one segment.

    Attributes
    ----------
    quantity : str
        ``"thrust_rate"`` (N/s), ``"body_rate"`` (rad/s), ``"angular_accel"`` (rad/s^2) or
        ``"moment"`` (N m).
    segment : int
        Segment index.
    satisfied : bool
        True iff it was PROVED exactly that the quantity stays strictly below ``limit`` on the
        whole closed segment (a sufficient condition: False may be conservative).
    limit : float
        The limit, in the quantity's unit.
    sampled_max : float
        Largest true value on the sampling grid (closed-form flatness, floats; reports only).
    bound_max : float
        Largest value of the polynomial bound on the same grid (``>= sampled_max``).
    detail : str
        ``"proved"``, ``"limit exceeded"`` (the sampled true value reaches the limit),
        ``"bound exceeds limit"`` (the true value may be below, the bound is not) or
        ``"roll precondition not proved"``.
    """

    quantity: str
    segment: int
    satisfied: bool
    limit: float
    sampled_max: float
    bound_max: float
    detail: str = ""
