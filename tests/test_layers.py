"""The package's import graph, read from the source with :mod:`ast`: every ``import``
statement counts, those inside functions and under ``if TYPE_CHECKING`` included.

- No import circle between the modules of :mod:`stylize`, however many modules it passes.
- A name with a leading underscore stays inside its package: no module imports one from a
  module of another package.
- What one package takes from another is documented: each function or class imported across
  packages has a docstring.
- Each package's ``__init__`` declares its public names (``__all__``), and every one of them
  is there: an attribute of the package (loaded on first use, where the package does that) or
  one of its modules.
- No source file is longer than :data:`MAX_LINES`: a longer one is split by what its parts
  do. The tests are not held to it (a test file follows the feature it checks).

The layers themselves (which package may import which) are ``[tool.importlinter]``'s
contracts in pyproject.toml, which ``lint-imports`` checks.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "stylize"
MAX_LINES = 450
SOURCE_FOLDERS = ("stylize", "shaders", "app", "scripts", "benchmarks", "samples")
SOURCE_SUFFIXES = (".py", ".js", ".glsl", ".frag", ".vert", ".comp")


@dataclass(frozen=True)
class Imported:
    """One name an import statement takes: ``source`` is the module it comes from (a
    submodule imported by name is its own source, with ``name`` empty)."""

    importer: str
    source: str
    name: str
    line: int


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))
            if "__pycache__" not in p.parts}


def _package_of(module: str) -> str:
    """The package a module belongs to (a package's ``__init__`` belongs to itself)."""
    if _modules()[module].name == "__init__.py":
        return module
    return module.rpartition(".")[0]


def _known(name: str) -> str | None:
    """``name`` or the nearest enclosing module of :mod:`stylize`, if any."""
    while name and name not in _modules():
        name = name.rpartition(".")[0]
    return name or None


@cache
def _imports() -> tuple[Imported, ...]:
    found = []
    for module, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    source = _known(alias.name)
                    if source:
                        found.append(Imported(module, source, "", node.lineno))
            elif isinstance(node, ast.ImportFrom):
                base = _package_of(module)
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                parent = (f"{base}.{node.module}" if node.module else base) if node.level \
                    else node.module
                if _known(parent) is None:
                    continue
                for alias in node.names:
                    submodule = f"{parent}.{alias.name}"
                    if submodule in _modules():
                        found.append(Imported(module, submodule, "", node.lineno))
                    else:
                        found.append(Imported(module, _known(parent), alias.name, node.lineno))
    return tuple(found)


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {module: set() for module in _modules()}
    for imported in _imports():
        if imported.source != imported.importer:
            graph[imported.importer].add(imported.source)
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return circles


def test_the_graph_is_read():
    graph = _graph()
    assert "stylize.engine.model" in graph["stylize.engine.renderer"]
    assert "stylize.engine.renderer" in graph["stylize.photo.pipeline"]


def test_no_module_imports_itself_back():
    assert _circles(_graph()) == []


def test_the_circle_finder_finds_circles():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _across_packages():
    return [i for i in _imports()
            if i.name and _package_of(i.importer) != _package_of(i.source)]


def test_private_names_stay_in_their_package():
    taken = [f"{i.importer}:{i.line} takes {i.name} from {i.source}"
             for i in _across_packages() if i.name.startswith("_") and not i.name.endswith("__")]
    assert taken == []


@cache
def _definitions(module: str) -> dict[str, ast.AST]:
    tree = ast.parse(_modules()[module].read_text("utf-8"))
    return {node.name: node for node in tree.body
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)}


def test_what_is_shared_between_packages_is_documented():
    undocumented = sorted({f"{i.source}.{i.name}" for i in _across_packages()
                           if i.name in _definitions(i.source)
                           and ast.get_docstring(_definitions(i.source)[i.name]) is None})
    assert undocumented == []


def _packages() -> list[str]:
    return sorted(module for module, path in _modules().items() if path.name == "__init__.py")


def test_every_package_declares_its_public_names():
    undeclared = [package for package in _packages()
                  if "__all__" not in {target.id for node in ast.parse(
                      _modules()[package].read_text("utf-8")).body
                      if isinstance(node, ast.Assign) for target in node.targets
                      if isinstance(target, ast.Name)}]
    assert undeclared == []


@pytest.mark.parametrize("package", _packages())
def test_every_public_name_of_a_package_is_there(package):
    module = importlib.import_module(package)
    missing = [name for name in module.__all__
               if not hasattr(module, name)
               and importlib.util.find_spec(f"{package}.{name}") is None]
    assert missing == []
    assert len(set(module.__all__)) == len(module.__all__)


def _source_files():
    for folder in SOURCE_FOLDERS:
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in SOURCE_SUFFIXES and "__pycache__" not in path.parts \
                    and path.is_file() and not path.is_symlink():
                yield path


def test_the_source_files_are_found():
    names = {path.relative_to(ROOT).as_posix() for path in _source_files()}
    assert {"stylize/engine/renderer.py", "shaders/lib/lcsn.glsl", "shaders/mesh.frag",
            "app/app.js"} <= names


def test_no_source_file_is_over_the_line_limit():
    long = []
    for path in _source_files():
        with path.open("rb") as file:
            count = sum(1 for _ in file)
        if count > MAX_LINES:
            long.append(f"{path.relative_to(ROOT)}: {count} lines")
    assert long == []
