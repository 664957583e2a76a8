"""What every experiment returns and how it is written (``NAME.csv``, ``NAME.md``, ``NAME.png``).

An experiment is a function of a :class:`RunConfig` (quick or full, trials, seed, executor) that
returns an :class:`ExperimentOutput`: the rows of its table, the comparison with the paper's
numbers (ours beside theirs, the trial count and a confidence interval where trials repeat), one
paragraph on where and why we agree or differ, and a figure. :func:`write_outputs` writes the
three files; nothing is tuned towards the paper's values, disagreements are reported.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .executor import Executor, LocalExecutor

__all__ = ["Comparison", "Experiment", "ExperimentOutput", "RunConfig", "write_outputs"]


@dataclass(frozen=True)
class RunConfig:
    """How to run: ``quick`` (seconds, what the tests call), ``trials`` per cell (``None``: the
    experiment's default for the mode), ``seed`` (all randomness derives from it), the executor."""

    quick: bool = False
    trials: int | None = None
    seed: int = 0
    executor: Executor = field(default_factory=lambda: LocalExecutor(1))

    def trials_or(self, full: int, quick: int) -> int:
        """``trials`` when given, else ``quick`` or ``full`` by mode."""
        if self.trials is not None:
            return int(self.trials)
        return quick if self.quick else full


@dataclass(frozen=True)
class Comparison:
    """One quantity, ours beside the paper's.

    ``ours`` and ``paper`` are numbers or short texts; ``ci`` the 95 % interval of ours,
    ``(low, high)``, when trials repeat; ``trials`` how many; ``note`` why they differ."""

    quantity: str
    ours: float | str
    paper: float | str | None
    unit: str = ""
    ci: tuple[float, float] | None = None
    trials: int | None = None
    note: str = ""


@dataclass
class ExperimentOutput:
    """The result of one run: table rows (``NAME.csv``), the paper comparison and a paragraph
    (``NAME.md``), a matplotlib figure (``NAME.png``) and the settings used."""

    name: str
    title: str
    paper_ref: str
    rows: list[dict[str, Any]]
    comparisons: list[Comparison]
    summary: str
    figure: Any = None
    settings: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """A registered experiment: name (the CLI's), title, the paper's table or figure, and its
    run function."""

    name: str
    title: str
    paper_ref: str
    run: Callable[[RunConfig], ExperimentOutput]


def _fmt(x: object) -> str:
    if isinstance(x, float):
        if not math.isfinite(x):
            return "n/a"
        return f"{x:.4g}"
    return "n/a" if x is None else str(x)


def markdown(out: ExperimentOutput) -> str:
    """The ``NAME.md`` text: title, settings, the comparison table and the paragraph."""
    lines = [f"# {out.title}", "", f"Paper: {out.paper_ref}.", ""]
    if out.settings:
        lines += ["Settings: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in out.settings.items()), ""]
    lines += [
        "| quantity | ours | 95 % CI | trials | paper | note |",
        "|---|---|---|---|---|---|",
    ]
    for c in out.comparisons:
        unit = f" {c.unit}" if c.unit else ""
        ci = f"{_fmt(c.ci[0])} .. {_fmt(c.ci[1])}" if c.ci else ""
        lines.append(
            f"| {c.quantity} | {_fmt(c.ours)}{unit} | {ci} | {_fmt(c.trials) if c.trials else ''} "
            f"| {_fmt(c.paper)}{unit if c.paper is not None else ''} | {c.note} |"
        )
    lines += ["", out.summary.strip(), ""]
    return "\n".join(lines)


def write_outputs(out: ExperimentOutput, directory: str | Path) -> dict[str, Path]:
    """Write ``NAME.csv``, ``NAME.md`` and (when there is a figure) ``NAME.png`` into
    ``directory`` (created); returns the paths by kind."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = {"csv": d / f"{out.name}.csv", "md": d / f"{out.name}.md"}
    columns: list[str] = []
    for row in out.rows:
        columns += [k for k in row if k not in columns]
    with paths["csv"].open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        for row in out.rows:
            writer.writerow({k: row.get(k, "") for k in columns})
    paths["md"].write_text(markdown(out))
    if out.figure is not None:
        paths["png"] = d / f"{out.name}.png"
        out.figure.savefig(paths["png"], dpi=120, bbox_inches="tight")
    return paths
