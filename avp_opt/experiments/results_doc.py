"""``docs/results.md`` as a build product: every experiment run, and one generated document.

::

    python -m avp_opt.experiments.results_doc --out docs/results.md [--quick] [--only NAME ...]
    make results                      # the same, into docs/, full settings

Runs the experiments of :data:`~avp_opt.experiments.EXPERIMENT_NAMES` (or those of ``--only``)
with their full settings (``--quick``: the quick ones) and seed 0, writes each one's
``NAME.csv``, ``NAME.md`` and ``NAME.png`` next to the document (:func:`write_outputs`), and then
the document: a generated header (the git commit, ``-dirty`` when the tree has changes outside
the output folder; the date; the machine: CPU model, cores, Python, numpy and CasADi versions,
the OpenBLAS core type from ``threadpoolctl``; the wall time of each experiment) and every
``NAME.md`` as a section, unedited but for its heading (``## `NAME`: title``). Nothing in it is
written by hand: a conclusion that is not in an experiment's own paragraph is not in the document.

``--render`` runs nothing and rewrites the document from that record and the ``NAME.md`` files
(after a change of the document's layout; its header then names the machine of those runs).

A campaign can take an hour, so ``--only NAME ... --update`` reruns those experiments alone and
keeps the others' sections: the record of every run (its commit, date, command, wall time)
is kept in ``results.json`` beside the document (:data:`MANIFEST`), each run's commit and date
appear in the experiment table, and the update is refused (:class:`ResultsUpdateError`) when
the kept runs were made on another machine (CPU, cores, Python, numpy or CasADi differ) or
with the other settings (quick against full). A document written before the record existed
is adopted from its own generated header (:func:`runs_from_document`).
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..machine import machine_info
from . import EXPERIMENT_NAMES, get_experiment
from .base import RunConfig, markdown, write_outputs
from .closed_loop import EpisodeTask, episode_settings
from .executor import make_executor

__all__ = [
    "MANIFEST",
    "SEED",
    "ExperimentRun",
    "ResultsUpdateError",
    "build",
    "git_commit",
    "main",
    "render",
    "runs_from_document",
]

SEED = 0
"""The seed of every run of the document."""

TITLE = "# The paper's experiments, reproduced"

MANIFEST = "results.json"
"""The record of the document's runs, beside it (format 1: ``machine``, ``quick``, ``runs``)."""

_COMPARED = ("CPU", "cores", "Python", "numpy", "CasADi")
"""The machine fields that must agree for ``--update`` to keep another run's section (the
load average and the BLAS libraries loaded at the time are not part of the machine)."""


class ResultsUpdateError(ValueError):
    """``--update`` cannot keep the document's other runs (another machine or settings, or
    no record of them)."""


@dataclass(frozen=True)
class ExperimentRun:
    """One experiment of the document: its name, title, the paper's table or figure, its
    ``NAME.md`` text, the files written (by kind), the wall time of the run, s, and the
    commit, date (UTC) and command that produced it."""

    name: str
    title: str
    paper_ref: str
    text: str
    files: dict[str, Path]
    wall_time_s: float
    commit: str = ""
    date: str = ""
    command: str = ""


def _git(args: Sequence[str], cwd: Path) -> str | None:
    try:
        res = subprocess.run(
            ["git", "--no-optional-locks", *args],
            cwd=cwd,
            capture_output=True,
            text=True,
            check=False,
            timeout=30,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


def git_commit(source: Path | None = None, exclude: Path | None = None) -> str:
    """``git rev-parse --short HEAD`` of the checkout holding ``source`` (default: this package),
    with ``-dirty`` when ``git status`` shows changes (untracked files included) outside
    ``exclude`` (the output folder, which the build itself rewrites); ``"unknown (not a git
    checkout)"`` without git or a checkout."""
    where = Path(source) if source is not None else Path(__file__).resolve().parent
    head = _git(["rev-parse", "--short", "HEAD"], where)
    top = _git(["rev-parse", "--show-toplevel"], where)
    if not head or not top:
        return "unknown (not a git checkout)"
    spec = ["--", "."]
    if exclude is not None:
        try:
            rel = Path(exclude).resolve().relative_to(Path(top).resolve())
        except ValueError:
            rel = None
        if rel is not None and rel.parts:  # the checkout's root itself: nothing excluded
            spec.append(f":(exclude){rel.as_posix()}")
    status = _git(["status", "--porcelain", *spec], Path(top))
    if status is None:
        return f"{head} (tree state unknown)"
    return f"{head}-dirty" if status else head


def _closed_loop_backend() -> str:
    task = EpisodeTask(distance=3.5, mode="avp", detection="rendered", seed=SEED)
    return str(episode_settings(task).solver)


def _section(run: ExperimentRun) -> str:
    """``NAME.md`` with its first heading ``# title`` turned into ``## `NAME`: title``, and its
    figure ``NAME.png`` shown below it when the run wrote one."""
    first, _, rest = run.text.partition("\n")
    if first.startswith("# "):
        first = f"## `{run.name}`: {first[2:]}"
    else:  # not the heading :func:`markdown` writes: keep the text whole under our own
        rest = run.text
        first = f"## `{run.name}`: {run.title}\n"
    figure = run.files.get("png")
    shown = f"\n\n![`{run.name}`: {run.title}]({figure.name})" if figure is not None else ""
    return f"{first}\n{rest}".rstrip() + shown + "\n"


def _comparable(machine: dict[str, str]) -> dict[str, str]:
    out = {k: machine.get(k, "") for k in _COMPARED}
    out["cores"] = out["cores"].split(";")[0].strip()
    return out


def _files(name: str, folder: Path) -> dict[str, Path]:
    return {
        kind: folder / f"{name}.{kind}"
        for kind in ("csv", "md", "png")
        if (folder / f"{name}.{kind}").is_file()
    }


def runs_from_document(text: str, folder: Path) -> tuple[list[ExperimentRun], dict[str, str], bool]:
    """The runs, machine and settings (``quick``) of a document that this module generated
    before :data:`MANIFEST` existed, read from its header (commit, date, command, machine
    fields and the experiment table) and the ``NAME.md`` files in ``folder``."""
    fields = dict(re.findall(r"^\| ([^|`]+?) \| (.+?) \|$", text, re.M))
    commit = fields.get("commit", "").strip("`")
    date = fields.get("generated", "")
    command = fields.get("command", "").strip("`")
    if not commit or not date:
        raise ResultsUpdateError("the document has no generated header to keep its runs from")
    machine = {k: fields[k] for k in _COMPARED if k in fields}
    runs = []
    for name, paper_ref, wall in re.findall(
        r"^\| `([a-z-]+)`: .*? \| (.*?) \| ([0-9.]+) s \| .* \|$", text, re.M
    ):
        md = folder / f"{name}.md"
        if not md.is_file():
            raise ResultsUpdateError(f"{md} is missing: run {name} again")
        body = md.read_text()
        runs.append(
            ExperimentRun(
                name=name,
                title=body.partition("\n")[0].removeprefix("# "),
                paper_ref=paper_ref,
                text=body,
                files=_files(name, folder),
                wall_time_s=float(wall),
                commit=commit,
                date=date,
                command=command,
            )
        )
    return runs, machine, "quick settings" in text


def _read_manifest(doc: Path) -> tuple[list[ExperimentRun], dict[str, str], bool]:
    folder = doc.parent
    path = folder / MANIFEST
    if not path.is_file():
        if not doc.is_file():
            raise ResultsUpdateError(f"{doc} does not exist: nothing to update")
        return runs_from_document(doc.read_text(), folder)
    data = json.loads(path.read_text())
    runs = []
    for r in data["runs"]:
        md = folder / f"{r['name']}.md"
        if not md.is_file():
            raise ResultsUpdateError(f"{md} is missing: run {r['name']} again")
        runs.append(
            ExperimentRun(
                name=r["name"],
                title=r["title"],
                paper_ref=r["paper_ref"],
                text=md.read_text(),
                files=_files(r["name"], folder),
                wall_time_s=float(r["wall_time_s"]),
                commit=r["commit"],
                date=r["date"],
                command=r["command"],
            )
        )
    return runs, dict(data["machine"]), bool(data["quick"])


def _write_manifest(
    doc: Path, runs: Sequence[ExperimentRun], machine: dict[str, str], quick: bool
) -> None:
    data = {
        "format": 1,
        "quick": quick,
        "machine": machine,
        "runs": [
            {
                "name": r.name,
                "title": r.title,
                "paper_ref": r.paper_ref,
                "wall_time_s": round(r.wall_time_s, 1),
                "commit": r.commit,
                "date": r.date,
                "command": r.command,
            }
            for r in runs
        ],
    }
    (doc.parent / MANIFEST).write_text(json.dumps(data, indent=1) + "\n")


def _seconds(t: float) -> str:
    return f"{t:.1f} s" if t < 10 else f"{t:.0f} s"


def render(
    runs: Sequence[ExperimentRun],
    *,
    commit: str,
    date: str,
    machine: dict[str, str],
    quick: bool,
    executor: str,
    command: str,
    loop_backend: str,
    kept: Sequence[str] = (),
) -> str:
    """The document's text from the runs and the header fields (``commit``, ``date`` and
    ``command`` are those of this build; a run made by an earlier build, named in ``kept``,
    names its own)."""
    mode = "quick settings, not the full runs" if quick else "full settings"
    commits = {r.commit or commit for r in runs}
    lines = [
        TITLE,
        "",
        "<!-- Generated by `python -m avp_opt.experiments.results_doc` (`make results`); do not "
        "edit by hand: run it again. -->",
        "",
        f"Each section below is the `NAME.md` written by `avp-opt experiment NAME` ({mode}; "
        f"seed {SEED}), unedited but for its heading, with its figure below it: the settings, our "
        "numbers beside the paper's (with the trial count and a 95 % confidence interval where "
        "trials repeat) and the experiment's own paragraph on where we agree with the paper and "
        "where and why we differ. Each run's table and figure are next to this file "
        "(`NAME.csv`, `NAME.png`).",
        "",
    ]
    if kept and len(kept) == len(runs):
        lines += [
            f"This build reran none of the {len(runs)} experiments (`--render`): it rewrote the "
            "document from the runs of earlier builds, each with the commit and date of its own "
            "run (table below; `results.json` records their commands); the machine below is "
            "theirs.",
            "",
        ]
    elif kept:
        lines += [
            f"This build reran {len(runs) - len(kept)} of the {len(runs)} experiments "
            "(`--update`); the others are kept from earlier builds on the same machine, each "
            "with the commit and date of its own run (table below; `results.json` records "
            "their commands).",
            "",
        ]
    lines += [
        "| field | value |",
        "|---|---|",
        f"| commit | `{commit}`"
        + (" (this build; each experiment's own below)" if len(commits) > 1 else "")
        + " |",
        f"| generated | {date} |",
        f"| command | `{command}` |",
    ]
    lines += [f"| {key} | {value} |" for key, value in machine.items()]
    lines += [
        f"| executor | {executor} |",
        f"| replanning backend of the closed-loop runs | {loop_backend} |",
        "",
        "| experiment | paper | run | wall time | files |",
        "|---|---|---|---|---|",
    ]
    for run in runs:
        files = ", ".join(
            f"[{p.name}]({p.name})" for kind, p in run.files.items() if kind in ("csv", "png")
        )
        lines.append(
            f"| `{run.name}`: {run.title} | {run.paper_ref} "
            f"| `{run.commit or commit}`, {run.date or date} | {_seconds(run.wall_time_s)} "
            f"| {files} |"
        )
    total = sum(r.wall_time_s for r in runs)
    lines += [f"| total | | | {_seconds(total)} | |", ""]
    for run in runs:
        lines += ["", _section(run)]
    return "\n".join(lines).rstrip() + "\n"


def build(
    out: str | Path,
    names: Sequence[str] | None = None,
    *,
    quick: bool = False,
    workers: int | None = None,
    command: str | None = None,
    update: bool = False,
    render_only: bool = False,
) -> Path:
    """Run ``names`` (default: every experiment, in :data:`EXPERIMENT_NAMES`' order), write
    their files into ``out``'s folder and the document to ``out``; returns ``out``. With
    ``update``, the document's other experiments are kept (module docstring); raises
    :class:`ResultsUpdateError` when they cannot be. With ``render_only``, nothing runs: the
    document is rewritten from its record and the ``NAME.md`` files beside it, its header
    naming the machine of those runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    doc = Path(out)
    folder = doc.parent
    chosen = list(EXPERIMENT_NAMES) if not names else [n for n in EXPERIMENT_NAMES if n in names]
    unknown = sorted(set(names or ()) - set(EXPERIMENT_NAMES))
    if unknown:
        raise KeyError(f"unknown experiment(s) {', '.join(unknown)}")
    # Stated before anything is written: the build rewrites the output folder, not the code.
    commit = git_commit(exclude=folder)
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    machine = machine_info()
    command = command or "python -m avp_opt.experiments.results_doc"
    kept: dict[str, ExperimentRun] = {}
    if render_only:
        old_runs, old_machine, old_quick = _read_manifest(doc)
        return _write_document(
            doc,
            old_runs,
            commit=commit,
            date=date,
            machine=old_machine,
            quick=old_quick,
            executor="none (nothing rerun)",
            command=command,
            fresh=(),
        )
    if update:
        old_runs, old_machine, old_quick = _read_manifest(doc)
        if old_quick != quick:
            raise ResultsUpdateError(
                f"{doc} holds {'quick' if old_quick else 'full'} runs: update it with the same "
                "settings"
            )
        now, then = _comparable(machine), _comparable(old_machine)
        differ = [k for k in _COMPARED if now[k] != then[k]]
        if differ:
            raise ResultsUpdateError(
                f"{doc}'s runs were made with another {', '.join(differ)} "
                f"({'; '.join(f'{then[k]} there, {now[k]} here' for k in differ)}): run them all"
            )
        kept = {r.name: r for r in old_runs if r.name not in chosen}
    executor = make_executor(workers=workers)
    config = RunConfig(quick=quick, seed=SEED, executor=executor)
    fresh: dict[str, ExperimentRun] = {}
    for name in chosen:
        exp = get_experiment(name)
        print(f"{name}: running", file=sys.stderr, flush=True)
        start = time.perf_counter()
        result = exp.run(config)
        wall = time.perf_counter() - start
        files = write_outputs(result, folder)
        if result.figure is not None:
            plt.close(result.figure)
        fresh[name] = ExperimentRun(
            name=name,
            title=result.title,
            paper_ref=result.paper_ref,
            text=markdown(result),
            files=files,
            wall_time_s=wall,
            commit=commit,
            date=date,
            command=command,
        )
        print(f"{name}: {_seconds(wall)}", file=sys.stderr, flush=True)
    runs = [fresh.get(n) or kept[n] for n in EXPERIMENT_NAMES if n in fresh or n in kept]
    return _write_document(
        doc,
        runs,
        commit=commit,
        date=date,
        machine=machine,
        quick=quick,
        executor=executor.name,
        command=command,
        fresh=tuple(fresh),
    )


def _write_document(
    doc: Path,
    runs: Sequence[ExperimentRun],
    *,
    commit: str,
    date: str,
    machine: dict[str, str],
    quick: bool,
    executor: str,
    command: str,
    fresh: Sequence[str],
) -> Path:
    """Write the document of ``runs`` (those not in ``fresh`` kept from earlier builds) and its
    record; returns ``doc``."""
    text = render(
        runs,
        commit=commit,
        date=date,
        machine=machine,
        quick=quick,
        executor=executor,
        command=command,
        loop_backend=_closed_loop_backend(),
        kept=[r.name for r in runs if r.name not in fresh],
    )
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text)
    _write_manifest(doc, runs, machine, quick)
    print(f"wrote {doc}", file=sys.stderr)
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (module docstring)."""
    ap = argparse.ArgumentParser(
        prog="python -m avp_opt.experiments.results_doc",
        description="Run the experiments (full settings, seed 0) and write docs/results.md with "
        "a generated header (commit, date, machine, wall times) and each NAME.md unedited; "
        "NAME.csv, NAME.md and NAME.png go next to it.",
    )
    ap.add_argument("--out", type=Path, required=True, help="the document, e.g. docs/results.md")
    ap.add_argument("--quick", action="store_true", help="the quick settings (seconds each)")
    ap.add_argument(
        "--only",
        nargs="+",
        choices=EXPERIMENT_NAMES,
        metavar="NAME",
        help="run only these experiments: " + ", ".join(EXPERIMENT_NAMES),
    )
    ap.add_argument("--workers", type=int, help="local processes (default: the CPUs available)")
    ap.add_argument(
        "--update",
        action="store_true",
        help="with --only: keep the document's other experiments (made on this machine with "
        "the same settings) and rerun only these",
    )
    ap.add_argument(
        "--render",
        action="store_true",
        help="run nothing: rewrite the document from results.json and the NAME.md files beside "
        "it (after a change of the document's layout)",
    )
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error("--workers must be at least 1")
    if args.render and (args.only or args.update or args.quick):
        ap.error("--render runs nothing: it takes --out alone")
    if args.update and not args.only:
        ap.error("--update reruns the experiments of --only and keeps the others: name them")
    given = list(sys.argv[1:] if argv is None else argv)
    command = shlex.join(["python", "-m", "avp_opt.experiments.results_doc", *given])
    try:
        build(
            args.out,
            args.only,
            quick=args.quick,
            workers=args.workers,
            command=command,
            update=args.update,
            render_only=args.render,
        )
    except ResultsUpdateError as exc:
        print(f"results_doc: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
