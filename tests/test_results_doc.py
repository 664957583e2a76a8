"""docs/results.md as a build product (avp_opt.experiments.results_doc), on one cheap experiment."""

from __future__ import annotations

import platform
import re
from pathlib import Path

import casadi
import numpy as np
import pytest

from avp_opt.experiments.results_doc import _git, git_commit, main


def test_results_doc_writes_header_and_section(tmp_path: Path) -> None:
    doc = tmp_path / "docs" / "results.md"
    assert main(["--out", str(doc), "--quick", "--only", "fov-velocity", "--workers", "1"]) == 0
    text = doc.read_text()
    # the experiment's files sit next to the document
    for ext in ("csv", "md", "png"):
        assert (doc.parent / f"fov-velocity.{ext}").is_file()
    # generated header: commit, date, machine, wall time
    assert text.startswith("# The paper's experiments, reproduced\n")
    commit = re.search(r"^\| commit \| `([^`]+)` \|$", text, re.M)
    assert commit is not None
    assert re.fullmatch(r"[0-9a-f]{4,40}(-dirty)?|unknown \(not a git checkout\)", commit[1])
    assert re.search(r"^\| generated \| \d{4}-\d\d-\d\d \d\d:\d\d UTC \|$", text, re.M)
    assert re.search(r"^\| CPU \| .+ \|$", text, re.M)
    assert re.search(r"^\| cores \| \d+", text, re.M)
    assert f"| Python | {platform.python_version()} |" in text
    assert f"| numpy | {np.__version__} |" in text
    assert f"| CasADi | {casadi.__version__} |" in text
    assert re.search(r"^\| BLAS \| .+ \|$", text, re.M)
    assert "quick settings" in text
    row = re.search(
        r"^\| `fov-velocity`: .* \| (\d+(\.\d)?) s \| .*fov-velocity\.png.* \|$", text, re.M
    )
    assert row is not None and float(row[1]) > 0
    # the section is NAME.md unedited but for its heading
    md = (doc.parent / "fov-velocity.md").read_text()
    first, _, rest = md.partition("\n")
    assert first.startswith("# ")
    assert f"## `fov-velocity`: {first[2:]}\n" in text
    assert rest.strip() in text
    assert "In short" not in text


def test_git_commit_outside_a_checkout(tmp_path: Path) -> None:
    if _git(["rev-parse", "--show-toplevel"], tmp_path) is not None:
        pytest.skip("the temporary folder is inside a git checkout")
    assert git_commit(tmp_path) == "unknown (not a git checkout)"
