"""docs/results.md as a build product (avp_opt.experiments.results_doc), on one cheap experiment."""

from __future__ import annotations

import json
import platform
import re
from pathlib import Path

import casadi
import numpy as np
import pytest

from avp_opt.experiments.results_doc import _git, git_commit, main, runs_from_document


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


def test_update_reruns_one_experiment_and_keeps_the_others(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = tmp_path / "results.md"
    assert main(["--out", str(doc), "--quick", "--only", "fov-velocity", "--workers", "1"]) == 0
    kept_md = (tmp_path / "fov-velocity.md").read_text()
    record = json.loads((tmp_path / "results.json").read_text())
    assert [r["name"] for r in record["runs"]] == ["fov-velocity"]
    # another experiment, added by an update: the first one's section and record stay
    args = ["--out", str(doc), "--quick", "--only", "anticipation", "--workers", "1", "--update"]
    assert main(args) == 0
    text = doc.read_text()
    record2 = json.loads((tmp_path / "results.json").read_text())
    assert [r["name"] for r in record2["runs"]] == ["fov-velocity", "anticipation"]
    assert record2["runs"][0] == record["runs"][0]
    assert kept_md.partition("\n")[2].strip() in text
    assert "## `fov-velocity`: " in text and "## `anticipation`: " in text
    assert "This build reran 1 of the 2 experiments" in text
    for r in record2["runs"]:
        assert f"| `{r['commit']}`, {r['date']} |" in text
    # the kept runs must come from this machine and these settings
    record2["machine"]["CPU"] = "a CPU that is not this one"
    (tmp_path / "results.json").write_text(json.dumps(record2))
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("results_doc: ") and "CPU" in err and "\n" not in err
    record2["machine"]["CPU"] = record["machine"]["CPU"]
    record2["quick"] = False
    (tmp_path / "results.json").write_text(json.dumps(record2))
    assert main(args) == 2
    assert "full runs" in capsys.readouterr().err


def test_update_adopts_a_document_without_a_record(tmp_path: Path) -> None:
    """A document generated before results.json existed: its runs are read from its header."""
    doc = tmp_path / "results.md"
    assert main(["--out", str(doc), "--quick", "--only", "fov-velocity", "--workers", "1"]) == 0
    (tmp_path / "results.json").unlink()
    runs, machine, quick = runs_from_document(doc.read_text(), tmp_path)
    assert quick and [r.name for r in runs] == ["fov-velocity"]
    assert runs[0].text == (tmp_path / "fov-velocity.md").read_text()
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", runs[0].date)
    assert machine["Python"] == platform.python_version()


def test_update_needs_only(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--out", "x.md", "--update"])
    assert exc.value.code == 2
    assert "--update" in capsys.readouterr().err


def test_render_reruns_nothing_and_shows_each_figure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = tmp_path / "results.md"
    assert main(["--out", str(doc), "--quick", "--only", "fov-velocity", "--workers", "1"]) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    md = (tmp_path / "fov-velocity.md").read_text()
    doc.write_text("stale\n")

    def no_run(name: str) -> None:
        raise AssertionError(f"--render ran {name}")

    monkeypatch.setattr("avp_opt.experiments.results_doc.get_experiment", no_run)
    assert main(["--out", str(doc), "--render"]) == 0
    text = doc.read_text()
    assert "This build reran none of the 1 experiments (`--render`)" in text
    assert json.loads((tmp_path / "results.json").read_text())["runs"] == record["runs"]
    run = record["runs"][0]
    assert f"| `{run['commit']}`, {run['date']} |" in text
    assert md.partition("\n")[2].strip() in text
    # the figure is shown under its section, the file beside the document
    shown = re.findall(r"^!\[`fov-velocity`: .*\]\((.+)\)$", text, re.M)
    assert shown == ["fov-velocity.png"] and (tmp_path / shown[0]).is_file()
    assert f"| CPU | {record['machine']['CPU']} |" in text
    with pytest.raises(SystemExit):
        main(["--out", str(doc), "--render", "--only", "noise"])
    assert "--render" in capsys.readouterr().err
