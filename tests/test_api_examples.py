"""The API reference's examples: every public name has one, and every one runs.

The public names are those docs/api.md shows: each name of the ``__all__`` of each package
it has a ``<!-- public-api: PACKAGE -->`` line for, found as scripts/mkdocs_hooks.py finds
them (a module named in ``__all__`` is shown by its docstring, a constant by the docstring
under its assignment, which griffe reads as the docs do). Each docstring has an ``Example:``
line followed by doctest examples (``>>>``), at most :data:`MAX_EXAMPLE_LINES` lines of code
besides its imports.

The examples run with :mod:`doctest` (``ELLIPSIS`` on), their output compared with what the
docstring shows, each in an empty temporary folder holding a link to the repository's
``samples`` (so ``samples/photos/chelsea.png`` reads as from the repository's root, and what
an example writes goes nowhere else). Their globals are only ``renderer``, this session's
:class:`~stylize.engine.renderer.Renderer` (the ``renderer`` fixture, made once, so each
example renders without making a GL context of its own): everything else an example uses it
imports. A line that cannot run here carries ``# not run: REASON  # doctest: +SKIP``; the
reason is checked to be there.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

griffe = pytest.importorskip("griffe")  # the docs builder's reader (the dev extra)

ROOT = Path(__file__).resolve().parent.parent
MAX_EXAMPLE_LINES = 8  # code lines (>>> and ...) of one example, imports aside: read at once
FLAGS = doctest.ELLIPSIS
_HEADING = re.compile(r"^[ \t]*Example:[ \t]*$", re.MULTILINE)
_REASON = re.compile(r"#\s*not run:\s*(\S.{6,}\S)\s*#\s*doctest:")


def _hooks():
    spec = importlib.util.spec_from_file_location("mkdocs_hooks",
                                                  ROOT / "scripts" / "mkdocs_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def api_packages() -> list[str]:
    return re.findall(r"^<!-- public-api: ([\w.]+) -->$",
                      (ROOT / "docs" / "api.md").read_text("utf-8"), re.MULTILINE)


def public_names() -> dict[str, str]:
    """{public name: the dotted path the docs load it from}, for every name the page shows."""
    hooks, names = _hooks(), {}
    for package_name in api_packages():
        package = importlib.import_module(package_name)
        for name in getattr(package, "__all__", []):
            if not name.startswith("_"):
                names[f"{package_name}.{name}"] = hooks._target(package, name)
    return names


@dataclass(frozen=True)
class Documented:
    path: str  # where the docs load it from
    text: str  # the docstring, as griffe reads it ("" when there is none)
    file: str  # relative to the repository
    line: int  # of the docstring's first line

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"

    @property
    def example_line(self) -> int:
        """doctest's ``lineno`` for :func:`examples`' examples: it reports an example's
        line as this + the example's line in the text after the heading + 1."""
        heading = _HEADING.search(self.text)
        return self.line - 1 + (self.text[:heading.end()].count("\n") if heading else 0)


@cache
def _loader():
    loader = griffe.GriffeLoader(search_paths=[str(ROOT)])
    loader.load("stylize")
    loader.resolve_aliases(implicit=False, external=False)
    return loader


def documented(path: str) -> Documented:
    found = _loader().modules_collection[path]
    docstring = found.docstring
    if docstring is None:
        return Documented(path, "", str(Path(found.filepath).relative_to(ROOT)), 1)
    filepath = Path(docstring.parent.filepath).relative_to(ROOT)
    return Documented(path, docstring.value, str(filepath), docstring.lineno)


def examples(text: str) -> list[doctest.Example]:
    """The doctest examples after the ``Example:`` line ([] without one)."""
    heading = _HEADING.search(text)
    if heading is None:
        return []
    return doctest.DocTestParser().get_examples(text[heading.end():])


PUBLIC = public_names()
# One case per docstring: a name shown twice (stylize.Renderer, stylize.engine.Renderer) is
# one object with one example, named as the page first shows it.
CASES = {path: name for name, path in reversed(PUBLIC.items())}
SLOW = {"stylize.mesh.SpotNoiseRenderer"}  # pyrender and trimesh take 3 s to import


def test_the_public_names_are_found():
    assert api_packages()[0] == "stylize"
    assert PUBLIC["stylize.Renderer"] == "stylize.engine.renderer.Renderer"
    assert PUBLIC["stylize.base.errors"] == "stylize.base.errors"  # a module of __all__
    assert len(PUBLIC) >= 60


def test_every_public_name_has_an_example():
    missing = [f"{name} ({documented(path).where})" for name, path in PUBLIC.items()
               if not examples(documented(path).text)]
    assert missing == []


def test_every_example_is_short_and_each_line_not_run_says_why():
    long, unexplained = [], []
    for path, name in CASES.items():
        found = examples(documented(path).text)
        lines = sum(example.source.count("\n") for example in found
                    if not example.source.startswith(("import ", "from ")))
        if lines > MAX_EXAMPLE_LINES:
            long.append(f"{name}: {lines} lines")
        unexplained += [f"{name}: {example.source.strip()}" for example in found
                        if example.options.get(doctest.SKIP) and not _REASON.search(
                            example.source)]
    assert long == []
    assert unexplained == []


def test_the_checks_find_what_they_look_for():
    assert examples("Text, no example.\n\n>>> 1 + 1\n2\n") == []  # no heading: none
    found = examples("Example:\n\n>>> run()  # doctest: +SKIP\n"
                     ">>> run()  # not run: a Ray cluster  # doctest: +SKIP\n")
    assert [bool(example.options.get(doctest.SKIP)) for example in found] == [True, True]
    assert [bool(_REASON.search(example.source)) for example in found] == [False, True]


def test_the_docs_show_examples_as_code():
    fenced = _hooks().fence_examples(
        "Text.\n\nExample:\n\n>>> 1 + 1\n2\n>>> run()  # not run: a long run  # doctest: +SKIP"
        "\n\nMore.")
    assert fenced == ("Text.\n\n**Example:**\n\n```pycon\n>>> 1 + 1\n2\n"
                      ">>> run()  # not run: a long run\n```\n\nMore.")


@pytest.mark.parametrize("path", [
    pytest.param(path, id=CASES[path], marks=[pytest.mark.slow] if CASES[path] in SLOW else [])
    for path in sorted(CASES)])
def test_the_example_runs(path, request, tmp_path, monkeypatch):
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    monkeypatch.chdir(tmp_path)
    doc = documented(path)
    found = examples(doc.text)
    assert found, f"{CASES[path]}: no example"
    globs = {"__name__": "example"}
    if any("renderer" in example.source for example in found):
        globs["renderer"] = request.getfixturevalue("renderer")
    test = doctest.DocTest(found, globs, CASES[path], doc.file, doc.example_line, doc.text)
    report: list[str] = []
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    result = runner.run(test, out=report.append, clear_globs=True)
    assert result.failed == 0, f"{doc.where}\n" + "".join(report)
