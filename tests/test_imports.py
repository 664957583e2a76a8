"""The import structure of the package, read statically from the source (no module is imported).

Every ``.py`` under ``avp_opt/``, ``formulations/`` and ``solvers/`` is one node, named as it is
installed (``formulations/kkt.py`` is ``avp_opt.formulations.kkt``, a package's ``__init__.py`` the
package's name). An edge ``a -> b`` is an ``import`` in ``a`` that loads ``b``, relative imports
resolved; ``from pkg import name`` loads ``pkg.name`` when that is a module, else ``pkg``.

Package ``__init__`` nodes: importing ``avp_opt.x.y`` first runs the ``__init__`` of ``avp_opt.x``,
so an edge to ``avp_opt.x.y`` also counts as one to ``avp_opt.x`` -- except when the importer lies
inside ``avp_opt.x`` itself: by then that ``__init__`` is already running (Python initialises the
parents of a module first), so the implied edge is no import at all. An explicit ``from . import
name`` of a module's own package is still an edge. Hence a package ``__init__`` re-exporting its
submodules is no cycle, while ``scenario -> solvers -> formulations (__init__) -> qp -> scenario``
is one, as it is at run time.

Imports under ``if TYPE_CHECKING:`` are skipped (they never run). Imports inside a function (or a
method) are *function-level*; every other import runs when the module loads and is
*module-level*.

What is asserted:

(a) the module-level graph has no cycle;
(b) no function imports a module of ours (an import placed in a function to dodge a cycle hides
    the cycle instead of removing it; optional third-party packages may still be imported in a
    function, through :func:`avp_opt.extras.require` or where they are only needed there);
(c) the neutral QP layer (:data:`NEUTRAL`) imports nothing of ours but :mod:`avp_opt.errors` and
    its own modules, so the perching formulation and the backends can both import it; and the
    ``avp_opt.formulations`` package (which runs whenever the layer loads) imports only the layer.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {
    "avp_opt": "avp_opt",
    "formulations": "avp_opt.formulations",
    "solvers": "avp_opt.solvers",
}
"""Source folder -> the package it installs as (pyproject.toml, ``package-dir``)."""

NEUTRAL = frozenset(
    {
        "avp_opt.formulations.problem",
        "avp_opt.formulations.solution",
        "avp_opt.formulations.kkt",
        "avp_opt.formulations.lp",
        "avp_opt.formulations.reduce",
        "avp_opt.formulations.rows",
    }
)
"""The neutral QP layer: problem and its row specifications, solution and status, KKT residuals
and Farkas certificates, the LP of the elastic analysis, the equality reduction."""

ALLOWED_FROM_NEUTRAL = NEUTRAL | {"avp_opt.errors", "avp_opt.formulations"}


@dataclass(frozen=True)
class Import:
    """One import statement's effect: ``source`` loads ``target`` (at ``line``)."""

    source: str
    target: str
    line: int
    function_level: bool


def module_files() -> dict[str, Path]:
    """Installed module name -> source file, for every module of the package."""
    out = {}
    for folder, package in SOURCES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([package, *parts])] = path
    return out


def _is_package(name: str, files: dict[str, Path]) -> bool:
    return files[name].name == "__init__.py"


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _statements(
    body: list[ast.stmt], in_function: bool
) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool]]:
    """The import statements of ``body`` and whether each runs inside a function."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, in_function
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield from _statements(node.body, True)
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _statements(node.orelse, in_function)
        else:
            for field in ("body", "orelse", "finalbody", "handlers", "cases"):
                block = getattr(node, field, None)
                if isinstance(block, list):
                    stmts = [s for s in block if isinstance(s, ast.stmt)]
                    for sub in block:  # except handlers and match cases hold statements
                        if isinstance(sub, (ast.ExceptHandler, ast.match_case)):
                            stmts.extend(sub.body)
                    yield from _statements(stmts, in_function)


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def imports_of(name: str, files: dict[str, Path]) -> list[Import]:
    """The imports of module ``name`` that load modules of ours (module docstring)."""
    tree = ast.parse(files[name].read_text(encoding="utf-8"), str(files[name]))
    package = name if _is_package(name, files) else name.rpartition(".")[0]
    out = []
    for node, in_function in _statements(tree.body, False):
        explicit: list[str] = []
        if isinstance(node, ast.Import):
            explicit = [alias.name for alias in node.names]
        else:
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                explicit.append(sub if sub in files else module)
        for target in dict.fromkeys(explicit):
            if target not in files:
                continue  # not ours (numpy, casadi, ...)
            implied = [a for a in _ancestors(target) if a not in _ancestors(name) and a != name]
            for t in [*implied, target]:
                if t != name:
                    out.append(Import(name, t, node.lineno, in_function))
    return out


def all_imports() -> list[Import]:
    files = module_files()
    return [imp for name in files for imp in imports_of(name, files)]


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_graph_sees_every_module_and_resolves_relative_imports() -> None:
    files = module_files()
    assert "avp_opt.formulations.qp" in files and "avp_opt.solvers" in files
    targets = {(i.source, i.target) for i in all_imports()}
    assert ("avp_opt.formulations.qp", "avp_opt.scenario") in targets
    assert ("avp_opt.formulations.nlp.solve", "avp_opt.formulations.nlp.problem") in targets


def test_no_import_cycle_between_modules() -> None:
    edges: dict[str, set[str]] = {}
    for imp in all_imports():
        if not imp.function_level:
            edges.setdefault(imp.source, set()).add(imp.target)
    assert cycles(edges) == []


def test_no_function_imports_a_module_of_ours() -> None:
    found = sorted(
        f"{i.source}:{i.line} imports {i.target}" for i in all_imports() if i.function_level
    )
    assert found == []


def test_the_neutral_layer_imports_only_itself_and_the_errors() -> None:
    files = module_files()
    assert NEUTRAL <= set(files)
    found = sorted(
        f"{i.source}:{i.line} imports {i.target}"
        for i in all_imports()
        if i.source in NEUTRAL and i.target not in ALLOWED_FROM_NEUTRAL
    )
    assert found == []


def test_the_formulations_package_loads_only_the_neutral_layer() -> None:
    """Every user of the layer runs ``avp_opt.formulations/__init__``: it may import the layer
    only, or loading ``QPData`` would load the perching formulation (and its scenario)."""
    found = sorted(
        i.target
        for i in all_imports()
        if i.source == "avp_opt.formulations" and i.target not in ALLOWED_FROM_NEUTRAL
    )
    assert found == []
