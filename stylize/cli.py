"""``stylize`` command line. Each sub-command lives in :mod:`stylize.commands` as a module with
``register(subparsers)``; this file finds them, parses, and maps errors to exit statuses:
0 success, 1 partial failure (batch work), 2 bad input (one line on stderr)."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import __version__, commands
from .commands._common import cli_message
from .errors import StylizeError


class ArgumentParser(argparse.ArgumentParser):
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
    modules = sorted(m.name for m in pkgutil.iter_modules(commands.__path__)
                     if not m.name.startswith("_"))
    for name in modules:
        importlib.import_module(f"{commands.__name__}.{name}").register(subparsers)
    return parser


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
