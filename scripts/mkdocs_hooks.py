"""mkdocs hook (mkdocs.yml, ``hooks``): the API reference's public names, from ``__all__``.

A line ``<!-- public-api: PACKAGE -->`` in a page becomes mkdocstrings directives: the
package's docstring, then one entry per name of its ``__all__``, headed by the public name
(``stylize.Renderer``) and documented from wherever the object is defined now. The packages
load some of their names lazily (PEP 562), which the docs' static analysis cannot follow, so
the hook imports the package and asks each object for its module (a constant, which cannot
say, is looked up in the package's ``_EXPORTS``, its table of lazy names). A name of
``__all__`` that is a module (``stylize.base`` lists its modules) shows that module's
docstring alone, as does a package without ``__all__``.

:class:`SphinxRoles` (mkdocs.yml, the python handler's ``extensions``) turns the docstrings'
Sphinx roles, ``:func:`name```, into code spans, which Markdown renders, and their examples
(an ``Example:`` line, then doctest blocks, which Markdown would read as quotes) into a bold
label and ``pycon`` code blocks, without the ``# doctest:`` directives (a line not run keeps
its ``# not run: REASON``).
"""

from __future__ import annotations

import importlib
import inspect
import re

import griffe

_MARKER = re.compile(r"^<!-- public-api: ([\w.]+) -->$", re.MULTILINE)
_ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|obj|exc|const):`[~.]*([^`]+)`")
_DIRECTIVE = re.compile(r"\s*#\s*doctest:[^\n'\"]*$")  # doctest's own pattern, at a line's end


def fence_examples(text: str) -> str:
    """``text`` with each doctest block (a ``>>>`` line up to the next blank line, as doctest
    and reST read it) fenced as ``pycon`` at its own indentation, directives dropped, and
    the ``Example:`` line before them in bold."""
    lines, out, index = text.split("\n"), [], 0
    while index < len(lines):
        line = lines[index]
        if not line.lstrip().startswith(">>>"):
            out.append(line.replace("Example:", "**Example:**") if line.strip() == "Example:"
                       else line)
            index += 1
            continue
        indent = line[: len(line) - len(line.lstrip())]
        out.append(f"{indent}```pycon")
        while index < len(lines) and lines[index].strip():
            out.append(_DIRECTIVE.sub("", lines[index]))
            index += 1
        out.append(f"{indent}```")
    return "\n".join(out)


class SphinxRoles(griffe.Extension):
    """Docstrings' ``:role:`target``` as ```target```, their examples as code blocks."""

    def on_instance(self, *, obj, **_) -> None:
        if obj.docstring is not None:
            obj.docstring.value = fence_examples(_ROLE.sub(r"`\1`", obj.docstring.value))


def _value(package, name: str):
    """``package.name``, importing it first where it is a submodule not loaded yet."""
    try:
        return getattr(package, name)
    except AttributeError:
        return importlib.import_module(f"{package.__name__}.{name}")


def _target(package, name: str) -> str:
    """The dotted path mkdocstrings can load for ``package.name``."""
    value = _value(package, name)
    if inspect.ismodule(value):
        return value.__name__
    module = getattr(value, "__module__", None)
    qualname = getattr(value, "__qualname__", None)
    if (inspect.isclass(value) or inspect.isfunction(value)) and module and qualname:
        return f"{module}.{qualname}"
    lazy = getattr(package, "_EXPORTS", {})  # a constant loaded on first use: {name: module}
    if name in lazy:
        return f"{package.__name__}.{lazy[name]}.{name}"
    return f"{package.__name__}.{name}"  # a constant the package imports statically


def _directives(name: str) -> str:
    package = importlib.import_module(name)
    lines = [f"::: {name}", "    options:", "      members: false",
             "      show_root_heading: true", ""]
    for public in getattr(package, "__all__", []):
        if public.startswith("_"):
            continue
        lines += [f"::: {_target(package, public)}", "    options:",
                  f'      heading: "{name}.{public}"', f'      toc_label: "{public}"',
                  "      heading_level: 3"]
        if inspect.ismodule(_value(package, public)):
            lines.append("      members: false")
        lines.append("")
    return "\n".join(lines)


def on_page_markdown(markdown: str, **_) -> str:
    return _MARKER.sub(lambda match: _directives(match.group(1)), markdown)
