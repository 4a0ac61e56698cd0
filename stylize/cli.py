"""``stylize`` command line. Each sub-command lives in :mod:`stylize.commands` as a module with
``register(subparsers)``; this file finds them, parses, and maps errors to exit statuses:
0 success, 1 partial failure (batch work), 2 bad input (one line on stderr).

Every command builds the whole parser, so a command module imports only argparse and light
modules at its top, and the rest in ``run``. A sub-command whose options quote values that
live in heavy modules (the mesh and benchmark defaults) passes
``add_parser(..., add_arguments=function)``: the function adds them when that sub-command is
parsed or its help shown, and never for another command.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.machinery
import os
import sys

from . import __version__, commands
from .commands._common import cli_message
from .errors import StylizeError


class ArgumentParser(argparse.ArgumentParser):
    def __init__(self, *args, add_arguments=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._add_arguments = add_arguments

    def _complete(self) -> None:
        add, self._add_arguments = self._add_arguments, None
        if add is not None:
            add(self)

    # The entries through which a parser is used: parsing (sub-commands too), help, usage.
    def parse_known_args(self, args=None, namespace=None):
        self._complete()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self._complete()
        return super().format_usage()

    def format_help(self) -> str:
        self._complete()
        return super().format_help()

    def error(self, message: str):
        self.exit(2, f"stylize: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="stylize",
        description="Filtered local spot noise: textures, photographs, meshes, live frames.",
    )
    parser.add_argument("--version", action="version", version=f"stylize {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=ArgumentParser)
    for name in command_names():
        importlib.import_module(f"{commands.__name__}.{name}").register(subparsers)
    return parser


def command_names() -> list[str]:
    """The public modules of :mod:`stylize.commands`, sorted. Listed here rather than by
    ``pkgutil.iter_modules``, which loads :mod:`inspect` on every run of every command."""
    suffixes = sorted(importlib.machinery.all_suffixes(), key=len, reverse=True)
    names = set()
    for folder in commands.__path__:
        for entry in os.listdir(folder):
            suffix = next((s for s in suffixes if entry.endswith(s)), None)
            name = entry[: -len(suffix)] if suffix else ""
            if name.isidentifier() and not name.startswith("_"):
                names.add(name)
    return sorted(names)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args) or 0)
    except StylizeError as exc:
        print(f"stylize: error: {cli_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stylize: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
