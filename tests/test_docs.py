"""The documentation's own machinery: the public API, the docs hooks, the README's shape.

The docs build (``make docs``, run by ``make test``) executes the examples; these tests check what
decides whether that build means anything: that every public name exists and the entry points
carry examples, that the docstring rewrite does what its module says, and that the README stays
the short page it is meant to be.
"""

from __future__ import annotations

import doctest
import inspect
from pathlib import Path

import pytest

import avp_opt
from avp_opt.avp import run_episode
from avp_opt.codegen import export_c
from avp_opt.compare import run_compare
from avp_opt.planner import plan
from avp_opt.scenario import load_scenario, scenario_from_flags

ROOT = Path(__file__).resolve().parents[1]

docs_hooks = pytest.importorskip("tools.docs_hooks", reason="the docs extra (mkdocs) is needed")
griffe_docstrings = pytest.importorskip("tools.griffe_docstrings", reason="the docs extra")


def test_the_top_level_names_are_the_entry_points_themselves() -> None:
    for name in avp_opt.__all__:
        assert hasattr(avp_opt, name), name
    assert avp_opt.plan is plan and avp_opt.run_episode is run_episode
    assert avp_opt.run_compare is run_compare and avp_opt.export_c is export_c
    assert avp_opt.load_scenario is load_scenario
    assert avp_opt.scenario_from_flags is scenario_from_flags


def test_every_entry_point_has_an_example_the_docs_build_runs() -> None:
    tests = {t.name: t for t in docs_hooks.api_doctests()}
    for name in docs_hooks.DOCUMENTED:
        test = tests[f"avp_opt.{name}"]
        # an example that calls the entry point itself, through the top level
        assert any(f"avp_opt.{name}(" in ex.source for ex in test.examples), name
        assert any(ex.want for ex in test.examples), f"{name}: nothing is checked"


def test_a_failing_example_is_reported(tmp_path, monkeypatch) -> None:
    """The runner reports a wrong expected output (the build would fail), and passes a right one."""

    def good() -> None:
        """>>> 1 + 1
        2
        """

    def bad() -> None:
        """>>> 1 + 1
        3
        """

    finder = doctest.DocTestFinder(recurse=False)
    monkeypatch.setattr(
        docs_hooks,
        "api_doctests",
        lambda: finder.find(good, "good") + finder.find(bad, "bad"),
    )
    readme = tmp_path / "README.md"
    readme.write_text("x\n```python\nopen('made.txt', 'w').write('1')\n```\n")
    count, failures = docs_hooks.run_examples([readme])
    assert count == 3 and len(failures) == 1 and "bad" in failures[0]
    assert not (Path.cwd() / "made.txt").exists()  # the examples ran in a temporary folder
    readme.write_text("```python\nraise ValueError('boom')\n```\n")
    page = tmp_path / "page.md"
    page.write_text("```python\nopen('examples/x.toml').read()\n```\n")
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "x.toml").write_text("")
    monkeypatch.setattr(docs_hooks, "api_doctests", lambda: [])
    count, failures = docs_hooks.run_examples([readme, page], tmp_path / "examples")
    assert count == 2 and len(failures) == 1 and "boom" in failures[0]


def test_one_line_parameters_are_split_and_bare_types_kept() -> None:
    text = inspect.cleandoc(
        """Summary with :class:`~avp_opt.metrics.TrajectoryMetrics` and :func:`plan`.

        Parameters
        ----------
        scenario : the request, m.
        t0 : float
            start time, s.

        Notes
        -----
        ratio : not a parameter here. The model::

            dx/dt = v

        ::

            x = 1
        """
    )
    out = griffe_docstrings.convert(text).split("\n")
    assert out[0] == "Summary with `TrajectoryMetrics` and `plan`."
    i = out.index("scenario")
    assert out[i + 1] == "    the request, m."
    assert "t0 : float" in out  # a bare type stays the type
    assert "ratio : not a parameter here. The model:" in out  # only parameter sections change
    assert "::" not in "\n".join(out) and "    dx/dt = v" in out and "    x = 1" in out


def test_the_readme_is_short_and_its_python_example_is_what_the_docs_build_runs() -> None:
    readme = ROOT / "README.md"
    assert len(readme.read_text(encoding="utf-8").splitlines()) <= 250
    blocks = docs_hooks.readme_blocks(readme)
    assert len(blocks) == 1 and "avp_opt.plan(" in blocks[0]
    assert len(blocks[0].strip().splitlines()) <= 12


def test_every_page_the_readme_links_exists() -> None:
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert links
    for link in links:
        assert (ROOT / link).exists(), link


def test_the_guide_shows_exactly_the_figures_the_build_draws_and_names_their_commands() -> None:
    import re

    drawn = {shown for _, files in docs_hooks.FIGURES for shown in files.values()}
    shown: set[str] = set()
    for page in (ROOT / "docs" / "guide").glob("*.md"):
        text = page.read_text(encoding="utf-8")
        refs = set(re.findall(r"(figures/[\w.-]+)", text))
        shown |= refs
        for args, files in docs_hooks.FIGURES:
            if refs & set(files.values()):
                # the page names the command that drew what it shows
                command = " ".join(args[: args.index("--out")] if "--out" in args else args)
                assert re.sub(r"\s+", " ", text).count("avp-opt " + command), (page.name, command)
    assert shown == drawn
