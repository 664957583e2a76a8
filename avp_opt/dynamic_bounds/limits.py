"""The checked quantities and the public data: :class:`DynamicLimits` (the limits) and
:class:`DynamicCheck` (the outcome of one check)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

QUANTITIES = ("thrust_rate", "body_rate", "angular_accel", "moment")
"""Names of the exactly checked quantities, in the order :func:`check_dynamics` reports them."""

SAMPLED_QUANTITIES = (*QUANTITIES, "yaw_moment")
"""Names of the quantities :func:`~avp_opt.dynamic_bounds.sample_dynamics` checks: those of
:data:`QUANTITIES` and the yaw moment :math:`|M_3|` (N m), which has no exact bound here."""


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
    yaw_moment_max : float or None
        Largest :math:`|M_3|`, N m: sampled only (:data:`SAMPLED_QUANTITIES`), never in
        :meth:`items`.
    """

    thrust_rate_max: float | None = None
    body_rate_max: float | None = None
    angular_accel_max: float | None = None
    moment_max: float | None = None
    yaw_moment_max: float | None = None

    @classmethod
    def of(cls, vehicle: Any) -> DynamicLimits:
        """The limits a :class:`~avp_opt.scenario.Vehicle` sets."""
        return cls(
            vehicle.thrust_rate_max,
            vehicle.body_rate_max,
            vehicle.angular_accel_max,
            vehicle.moment_max,
            vehicle.yaw_moment_max,
        )

    def any(self) -> bool:
        """True when at least one limit (sampled ones included) is set."""
        return bool(self.sampled_items())

    def sampled_items(self) -> list[tuple[str, float]]:
        """``(quantity, limit)`` for every limit that is set, in :data:`SAMPLED_QUANTITIES`
        order (raises like :meth:`items`)."""
        out = self.items()
        if self.yaw_moment_max is not None:
            out.append(("yaw_moment", _checked("yaw_moment", self.yaw_moment_max)))
        return out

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
            out.append((name, _checked(name, value)))
        return out


def _checked(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} limit must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} limit must be finite and > 0, got {value!r}")
    return float(value)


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
