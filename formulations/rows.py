"""What a constraint row is, as data: its group, equality or inequality, and where it acts.

Every row of a :class:`~avp_opt.formulations.problem.QPData` carries a :class:`RowSpec`. The
readers of a problem (the coefficient NLP, the C export, the elastic analysis, the reports) ask
its fields; the text label ``"group[k]:detail"`` (:attr:`RowSpec.label`) is for people and for
error messages, and nothing parses it back. This module imports nothing of the package.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RowSpec"]


@dataclass(frozen=True)
class RowSpec:
    """One constraint row.

    Attributes
    ----------
    group : the constraint family: ``start``, ``continuity``, ``touchdown``,
        ``impact_velocity``, ``attitude_window``, ``fov``, ``trust_region``, ... (the
        planner's groups are listed in :mod:`avp_opt.formulations.qp`).
    detail : what the row holds within its group (``"d2.x"``, ``"cone"``, ...): text for the
        label, never read back.
    equality : declared an equality (``l = u``) by its builder.
    index : the instance of an indexed family: the FoV point ``k`` of ``fov[k]`` and
        ``trust_region[k]``; ``None`` for the others.
    order : the time-derivative order the row constrains (0 position, 2 acceleration, ...).
    axis : 0, 1, 2, 3 for x, y, z, yaw where the row acts on one axis.
    sample : the sample the row is written at (an attitude-window sample, an inner break).
    """

    group: str
    detail: str = ""
    equality: bool = False
    index: int | None = None
    order: int | None = None
    axis: int | None = None
    sample: int | None = None

    @property
    def key(self) -> str:
        """The group instance the elastic analysis and the reports count by: ``fov[3]`` for an
        indexed family, else :attr:`group`."""
        return self.group if self.index is None else f"{self.group}[{self.index}]"

    @property
    def label(self) -> str:
        """``"key:detail"``, e.g. ``"fov[3]:cone"`` or ``"start:d2.x"``."""
        return f"{self.key}:{self.detail}"
