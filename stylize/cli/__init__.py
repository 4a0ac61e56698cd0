"""The ``stylize`` command line, the top layer: :func:`main` (:mod:`.command_line`) parses the
arguments and runs a sub-command, each a module of :mod:`.commands`.

The name below loads on first use (PEP 562): importing this package loads no command.
"""

from importlib import import_module


def __getattr__(name: str):
    if name == "main":
        return getattr(import_module(".command_line", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["main"]
