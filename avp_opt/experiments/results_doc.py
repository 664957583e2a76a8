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
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from . import EXPERIMENT_NAMES, get_experiment
from .base import RunConfig, markdown, write_outputs
from .executor import make_executor

__all__ = [
    "SEED",
    "ExperimentRun",
    "build",
    "cpu_model",
    "git_commit",
    "machine_info",
    "main",
    "render",
]

SEED = 0
"""The seed of every run of the document."""

TITLE = "# The paper's experiments, reproduced"


@dataclass(frozen=True)
class ExperimentRun:
    """One experiment of the document: its name, title, the paper's table or figure, its
    ``NAME.md`` text, the files written (by kind) and the wall time of the run, s."""

    name: str
    title: str
    paper_ref: str
    text: str
    files: dict[str, Path]
    wall_time_s: float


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


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (``model name``, or ``Processor`` /
    ``Hardware`` on ARM), else ``platform.processor()``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Processor", "Hardware") and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _version(module: str) -> str:
    try:
        mod = __import__(module)
    except ImportError:
        return "not installed"
    return str(getattr(mod, "__version__", "unknown"))


def _blas() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl missing)"
    import numpy  # noqa: F401  (loads its BLAS, so that threadpoolctl sees it)

    libs = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    if not libs:
        return "none found"
    out = []
    for info in libs:
        name = str(info.get("internal_api", "blas"))
        if name == "openblas":
            name = "OpenBLAS"
        extra = [
            f"core type {info.get('architecture', 'unknown')}",
            f"threading layer {info.get('threading_layer', 'unknown')}",
            f"{info.get('num_threads', '?')} threads by default",
        ]
        out.append(f"{name} {info.get('version', '')} ({', '.join(extra)})")
    return "; ".join(out)


def machine_info() -> dict[str, str]:
    """The machine's description for the header, by field (CPU, cores, OS, Python, numpy,
    CasADi, BLAS)."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    cores = f"{os.cpu_count()}" + (f" ({usable} usable by this process)" if usable else "")
    try:
        load = "load average {:.2f} / {:.2f} / {:.2f} at start".format(*os.getloadavg())
    except (OSError, AttributeError):
        load = "load average unknown"
    return {
        "CPU": cpu_model(),
        "cores": f"{cores}; {load}",
        "OS": platform.platform(),
        "Python": platform.python_version(),
        "numpy": _version("numpy"),
        "CasADi": _version("casadi"),
        "BLAS": _blas(),
    }


def _closed_loop_backend() -> str:
    from .closed_loop import EpisodeTask, episode_settings

    task = EpisodeTask(distance=3.5, mode="avp", detection="rendered", seed=SEED)
    return str(episode_settings(task).solver)


def _section(run: ExperimentRun) -> str:
    """``NAME.md`` with its first heading ``# title`` turned into ``## `NAME`: title``."""
    first, _, rest = run.text.partition("\n")
    if first.startswith("# "):
        first = f"## `{run.name}`: {first[2:]}"
    else:  # not the heading :func:`markdown` writes: keep the text whole under our own
        rest = run.text
        first = f"## `{run.name}`: {run.title}\n"
    return f"{first}\n{rest}".rstrip() + "\n"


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
) -> str:
    """The document's text from the runs and the header fields."""
    mode = "quick settings, not the full runs" if quick else "full settings"
    lines = [
        TITLE,
        "",
        "<!-- Generated by `python -m avp_opt.experiments.results_doc` (`make results`); do not "
        "edit by hand: run it again. -->",
        "",
        f"Each section below is the `NAME.md` written by `avp-opt experiment NAME` ({mode}; "
        f"seed {SEED}), unedited but for its heading: the settings, our numbers beside the "
        "paper's (with the trial count and a 95 % confidence interval where trials repeat) and "
        "the experiment's own paragraph on where we agree with the paper and where and why we "
        "differ. Each run's table and figure are next to this file (`NAME.csv`, `NAME.png`).",
        "",
        "| field | value |",
        "|---|---|",
        f"| commit | `{commit}` |",
        f"| generated | {date} |",
        f"| command | `{command}` |",
    ]
    lines += [f"| {key} | {value} |" for key, value in machine.items()]
    lines += [
        f"| executor | {executor} |",
        f"| replanning backend of the closed-loop runs | {loop_backend} |",
        "",
        "| experiment | paper | wall time | files |",
        "|---|---|---|---|",
    ]
    for run in runs:
        files = ", ".join(
            f"[{p.name}]({p.name})" for kind, p in run.files.items() if kind in ("csv", "png")
        )
        lines.append(
            f"| `{run.name}`: {run.title} | {run.paper_ref} | {_seconds(run.wall_time_s)} "
            f"| {files} |"
        )
    total = sum(r.wall_time_s for r in runs)
    lines += [f"| total | | {_seconds(total)} | |", ""]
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
) -> Path:
    """Run ``names`` (default: every experiment, in :data:`EXPERIMENT_NAMES`' order), write
    their files into ``out``'s folder and the document to ``out``; returns ``out``."""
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
    executor = make_executor(workers=workers)
    config = RunConfig(quick=quick, seed=SEED, executor=executor)
    runs = []
    for name in chosen:
        exp = get_experiment(name)
        print(f"{name}: running", file=sys.stderr, flush=True)
        start = time.perf_counter()
        result = exp.run(config)
        wall = time.perf_counter() - start
        files = write_outputs(result, folder)
        if result.figure is not None:
            plt.close(result.figure)
        runs.append(
            ExperimentRun(
                name=name,
                title=result.title,
                paper_ref=result.paper_ref,
                text=markdown(result),
                files=files,
                wall_time_s=wall,
            )
        )
        print(f"{name}: {_seconds(wall)}", file=sys.stderr, flush=True)
    text = render(
        runs,
        commit=commit,
        date=date,
        machine=machine,
        quick=quick,
        executor=executor.name,
        command=command or "python -m avp_opt.experiments.results_doc",
        loop_backend=_closed_loop_backend(),
    )
    folder.mkdir(parents=True, exist_ok=True)
    doc.write_text(text)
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
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error("--workers must be at least 1")
    given = list(sys.argv[1:] if argv is None else argv)
    command = shlex.join(["python", "-m", "avp_opt.experiments.results_doc", *given])
    build(args.out, args.only, quick=args.quick, workers=args.workers, command=command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
