"""MkDocs hook (``mkdocs.yml``: ``hooks``): the docs build runs the public API's examples.

Before the site is built, every doctest in the docstrings of :mod:`avp_opt` and of the names it
exports, and every ``python`` block of ``README.md`` and of the guide pages (``docs/guide``),
runs in a fresh temporary folder holding a copy of ``examples/`` (the examples write files
there and read the example scenarios). A failing example, or an entry point of
:data:`DOCUMENTED` without one, fails the build with every failure listed: no page shows an
example that does not work.

The guide's figures are drawn by the build too, by the CLI commands of :data:`FIGURES` (the
pages name them): the demo plan, one closed-loop episode's plots and its interactive page. They
are added to the site under ``figures/`` and are not committed. The results pages' figures are
the committed ones (``make results``): no campaign is rerun.
"""

from __future__ import annotations

import contextlib
import doctest
import io
import logging
import os
import re
import shutil
import tempfile
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

log = logging.getLogger("mkdocs.hooks.examples")

DOCUMENTED = (
    "plan",
    "run_episode",
    "run_compare",
    "export_c",
    "load_scenario",
    "scenario_from_flags",
    "view_figure",
    "write_view",
)
"""The entry points that must carry an example (issue 22: one public API, each with one)."""

FIGURES: tuple[tuple[tuple[str, ...], dict[str, str]], ...] = (
    (
        (
            "plan",
            "--distance",
            "3.5",
            "--incline",
            "90",
            "--out",
            "traj.json",
            "--plot",
            "plan.png",
        ),
        {"plan.png": "figures/plan.png"},
    ),
    (
        (
            "simulate",
            "--distance",
            "3.5",
            "--incline",
            "60",
            "--seed",
            "1",
            "--detection",
            "analytic",
            "--json",
            "episode.json",
            "--plots",
            "episode",
        ),
        {
            "episode/path3d.png": "figures/episode_path3d.png",
            "episode/inputs.png": "figures/episode_inputs.png",
        },
    ),
    (
        ("view", "episode.json", "--out", "episode.html"),
        {"episode.html": "figures/episode.html"},
    ),
)
"""``(avp-opt arguments, {file it writes: where the site shows it})``, run in this order in one
temporary folder (the viewer reads the episode the simulation wrote)."""

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE | doctest.IGNORE_EXCEPTION_DETAIL


def api_doctests() -> list[doctest.DocTest]:
    """The doctests of the package docstring and of every exported function and class."""
    import avp_opt

    finder = doctest.DocTestFinder(recurse=False)
    tests = finder.find(avp_opt, "avp_opt")
    for name in avp_opt.__all__:
        obj = getattr(avp_opt, name)
        if callable(obj):
            tests.extend(t for t in finder.find(obj, f"avp_opt.{name}") if t.examples)
    missing = [n for n in DOCUMENTED if not any(t.name == f"avp_opt.{n}" for t in tests)]
    if missing:
        raise PluginError(f"no example in the docstring of: {', '.join(missing)}")
    return tests


@contextlib.contextmanager
def _inside_temporary_folder(prefix: str) -> Iterator[Path]:
    """Work in a fresh temporary folder (the current directory while inside), removed after."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix=prefix) as folder:
        os.chdir(folder)
        try:
            yield Path(folder)
        finally:
            os.chdir(cwd)


def readme_blocks(readme: Path) -> list[str]:
    """The fenced ``python`` blocks of ``readme``, in order."""
    return re.findall(r"^```python\n(.*?)^```", readme.read_text(encoding="utf-8"), re.M | re.S)


def run_examples(pages: list[Path], examples: Path | None = None) -> tuple[int, list[str]]:
    """Run :func:`api_doctests` and the :func:`readme_blocks` of ``pages`` in a temporary folder
    (with a copy of the ``examples`` folder when given); ``(examples run, failure reports)``."""
    failures: list[str] = []
    count = 0
    blocks = [(page, block) for page in pages for block in readme_blocks(page)]
    with _inside_temporary_folder("avp-docs-") as folder:
        if examples is not None:
            shutil.copytree(examples, folder / examples.name)
        for test in api_doctests():
            report: list[str] = []
            runner = doctest.DocTestRunner(optionflags=FLAGS)
            result = runner.run(test, out=report.append)
            count += result.attempted
            if result.failed:
                failures.append("".join(report))
        for page, block in blocks:
            count += 1
            try:
                with contextlib.redirect_stdout(io.StringIO()):
                    exec(compile(block, f"{page.name}, a python block", "exec"), {})
            except Exception:
                failures.append(traceback.format_exc())
    return count, failures


def draw_figures() -> dict[str, bytes]:
    """Run the commands of :data:`FIGURES` in a temporary folder; ``{site path: content}``.

    Raises
    ------
    PluginError
        A command exits with a non-zero code or does not write its file.
    """
    from avp_opt.cli import main

    out: dict[str, bytes] = {}
    with _inside_temporary_folder("avp-figures-"):
        for args, files in FIGURES:
            with contextlib.redirect_stdout(io.StringIO()):
                code = main(list(args))
            command = "avp-opt " + " ".join(args)
            if code != 0:
                raise PluginError(f"{command}: exit code {code}")
            for written, shown in files.items():
                if not Path(written).is_file():
                    raise PluginError(f"{command} did not write {written}")
                out[shown] = Path(written).read_bytes()
    return out


def on_files(files: Any, config: Any) -> Any:
    """MkDocs event: add the figures of :data:`FIGURES` to the site."""
    from mkdocs.structure.files import File

    start = time.perf_counter()
    for path, content in draw_figures().items():
        files.append(File.generated(config, path, content=content))
    log.info("drew the guide's figures in %.1f s", time.perf_counter() - start)
    return files


def on_pre_build(config: Any) -> None:
    """MkDocs event: run the examples; raise :class:`PluginError` when one fails."""
    start = time.perf_counter()
    root = Path(config.config_file_path).parent
    pages = [root / "README.md", *sorted((root / "docs" / "guide").glob("*.md"))]
    count, failures = run_examples(pages, root / "examples")
    if failures:
        raise PluginError("API examples failed:\n" + "\n".join(failures))
    log.info("ran %d API examples in %.1f s", count, time.perf_counter() - start)
