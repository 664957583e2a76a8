"""Griffe extension (``mkdocs.yml``): our docstrings' reStructuredText idioms in Markdown.

The package's docstrings follow the numpy layout with two habits that griffe's numpy parser and
Markdown read otherwise:

* a parameter written ``name : what it is, with units`` on one line: griffe would take the
  description for the type. It becomes ``name`` with the description indented under it, unless
  the text after the colon is a bare type (``float``, ``str | None``, ``np.ndarray``).
* Sphinx roles, ``:class:`~avp_opt.metrics.TrajectoryMetrics``` or ``:func:`plan```: they become
  code spans of the name as Sphinx would show it (the last component after ``~``).
* a literal block announced by ``::`` at the end of a line: the indented block is already a
  Markdown code block, so the ``::`` becomes ``:`` (a line of ``::`` alone goes).

Nothing else changes: the source stays readable with ``help()`` as it is.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|data|mod|obj|exc|const):`(~?)([^`]+)`")
SECTIONS = ("Parameters", "Other Parameters", "Attributes", "Raises", "Warns", "Yields")
ONE_LINE = re.compile(r"^(\s*)(\*{0,2}[A-Za-z_][\w, *]*?) : (.+)$")
BARE_TYPE = re.compile(r"^[\w.\[\]]+(?:(?:, | \| )[\w.\[\]]+)*$")
"""A type as the docstrings write one: names, dots and brackets, joined by ``, `` or `` | ``."""


def _role(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    shown = target.rsplit(".", 1)[-1] if tilde else target
    return f"`{shown}`"


def convert(text: str) -> str:
    """``text`` with its roles as code spans and its one-line parameters split (module doc)."""
    text = ROLE.sub(_role, text)
    text = re.sub(r"^[ \t]*::[ \t]*$\n?", "", text, flags=re.M)
    text = re.sub(r"(\S)::[ \t]*$", r"\1:", text, flags=re.M)
    lines = text.split("\n")
    out: list[str] = []
    section = ""
    for i, line in enumerate(lines):
        underline = i + 1 < len(lines) and re.fullmatch(r"\s*-{3,}\s*", lines[i + 1]) is not None
        if underline:
            section = line.strip()
        elif section in SECTIONS:
            m = ONE_LINE.match(line)
            if m and not BARE_TYPE.match(m.group(3)):
                indent, name, description = m.groups()
                out.append(f"{indent}{name}")
                out.append(f"{indent}    {description}")
                continue
        out.append(line)
    return "\n".join(out)


class MarkdownDocstrings(griffe.Extension):
    """Rewrite every docstring with :func:`convert` before griffe parses it."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
