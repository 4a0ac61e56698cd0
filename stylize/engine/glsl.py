"""GLSL source loader: one root, ``#include``, injected ``#define``s and ``#line`` markers.

Shaders live in the top-level ``shaders/`` folder, which the wheel ships as the
``stylize.shaders`` package, so one lookup through :mod:`importlib.resources` finds them in a
checkout (editable install) and in an installed wheel alike.

Core GLSL's ``#line`` takes a source-string *number*, not a file name, so the loader numbers
every file it reads and :func:`translate_log` rewrites a driver's compile log from numbers back
to file names. Mesa prints ``0:12(7): error: ...`` and NVIDIA ``0(12) : error ...``; both forms
are handled.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from importlib.abc import Traversable

# A trailing // comment is allowed: left unmatched, the line would reach the driver, whose
# "cannot include" names neither the file nor the line.
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*(//.*)?$')
_VERSION = re.compile(r"^\s*#\s*version\b")


class ShaderSourceError(Exception):
    """A shader file is missing, includes itself, or has no ``#version`` line."""


@dataclass
class ShaderSource:
    """Flattened GLSL text plus the table that maps ``#line`` source numbers to file names."""

    text: str
    files: list[str] = field(default_factory=list)

    def translate_log(self, log: str) -> str:
        return translate_log(log, self.files)


def shader_root() -> Traversable:
    """The folder holding the GLSL entry points and ``lib/``."""
    return resources.files("stylize.shaders")


def _read(root: Traversable, name: str) -> str:
    node = root
    for part in name.split("/"):
        if part in ("", ".", ".."):
            raise ShaderSourceError(f"shader path {name!r} must stay inside the shader root")
        node = node / part
    if not node.is_file():
        raise ShaderSourceError(f"shader file {name!r} not found under {root}")
    return node.read_text(encoding="utf-8")


def _format_define(key: str, value: object) -> str:
    if value is True:
        value = 1
    elif value is False:
        value = 0
    return f"#define {key} {value}".rstrip()


def load_shader(
    name: str,
    defines: dict[str, object] | None = None,
    root: Traversable | None = None,
) -> ShaderSource:
    """Read entry point ``name`` (e.g. ``"texture.frag"``) with every include resolved.

    Each file is included at most once (include guards are implicit), a cycle raises
    :class:`ShaderSourceError` naming the chain, and ``defines`` are inserted right after the
    ``#version`` line, before any included code, so libraries can test them.
    """
    root = root or shader_root()
    files: list[str] = []
    included: set[str] = set()
    out: list[str] = []

    def file_number(file_name: str) -> int:
        files.append(file_name)
        return len(files) - 1

    def emit(file_name: str, stack: tuple[str, ...]) -> None:
        if file_name in stack:
            chain = " -> ".join((*stack, file_name))
            raise ShaderSourceError(f"#include cycle: {chain}")
        if file_name in included:
            return
        included.add(file_name)
        number = file_number(file_name)
        lines = _read(root, file_name).splitlines()
        out.append(f"#line 1 {number}")
        for index, line in enumerate(lines, start=1):
            match = _INCLUDE.match(line)
            if match:
                emit(match.group(1), (*stack, file_name))
                out.append(f"#line {index + 1} {number}")
            else:
                out.append(line)

    main_lines = _read(root, name).splitlines()
    version_at = next((i for i, line in enumerate(main_lines) if _VERSION.match(line)), None)
    if version_at is None:
        raise ShaderSourceError(f"{name}: the entry point needs a #version line")
    main_number = file_number(name)
    included.add(name)
    out.extend(main_lines[: version_at + 1])
    out.extend(_format_define(k, v) for k, v in (defines or {}).items())
    out.append(f"#line {version_at + 2} {main_number}")
    for index, line in enumerate(main_lines[version_at + 1 :], start=version_at + 2):
        match = _INCLUDE.match(line)
        if match:
            emit(match.group(1), (name,))
            out.append(f"#line {index + 1} {main_number}")
        else:
            out.append(line)
    return ShaderSource("\n".join(out) + "\n", files)


_LOG_MESA = re.compile(r"^(\d+):(\d+)\((\d+)\)")
_LOG_NVIDIA = re.compile(r"^(\d+)\((\d+)\)")


def translate_log(log: str, files: list[str]) -> str:
    """Rewrite ``N:LINE(COL)`` / ``N(LINE)`` prefixes so they name ``file:LINE``."""

    def name(number: str) -> str:
        index = int(number)
        return files[index] if 0 <= index < len(files) else f"<source {index}>"

    lines = []
    for line in log.splitlines():
        mesa = _LOG_MESA.match(line)
        nvidia = _LOG_NVIDIA.match(line)
        if mesa:
            line = f"{name(mesa.group(1))}:{mesa.group(2)}:{mesa.group(3)}" + line[mesa.end() :]
        elif nvidia:
            line = f"{name(nvidia.group(1))}:{nvidia.group(2)}" + line[nvidia.end() :]
        lines.append(line)
    return "\n".join(lines)
