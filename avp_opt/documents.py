"""The JSON documents of conventions.md (``avp_opt.trajectory/1``, ``avp_opt.episode/1``): reading
a file and checking a document's header, with one readable :class:`ScenarioError` line each."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import ScenarioError

__all__ = ["read_json", "check_document"]


def read_json(path: str | Path, what: str) -> Any:
    """The parsed JSON file at ``path``; a missing or unreadable file, a folder or invalid JSON
    is a :class:`ScenarioError` naming ``what`` the file should be (``"trajectory"``)."""
    p = Path(path)
    try:
        return json.loads(p.read_text("utf-8"))
    except FileNotFoundError as e:
        raise ScenarioError(f"{what} file not found: {p}") from e
    except IsADirectoryError as e:
        raise ScenarioError(f"{p} is a folder, not a JSON {what} file") from e
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ScenarioError(f"{p} is not a readable JSON {what} file: {e}") from e


def check_document(
    doc: Any, source: str, schema: str, required: Sequence[str], what: str
) -> Mapping[str, Any]:
    """``doc`` when it is a JSON object of ``schema`` holding every ``required`` key, else a
    :class:`ScenarioError` saying which of the three it is not (``what``: ``"trajectory"``)."""
    if not isinstance(doc, Mapping):
        raise ScenarioError(
            f"{source}: a {what} document must be a JSON object, got {type(doc).__name__}"
        )
    if doc.get("schema") != schema:
        raise ScenarioError(f"{source}: schema must be '{schema}', got {doc.get('schema')!r}")
    missing = [k for k in required if k not in doc]
    if missing:
        raise ScenarioError(
            f"{source}: missing required keys {missing} (required: {', '.join(required)})"
        )
    return doc
