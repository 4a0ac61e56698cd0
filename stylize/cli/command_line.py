"""``stylize`` command line. Each sub-command lives in :mod:`stylize.cli.commands` as a module with
``register(subparsers)``; this file finds them, parses, and maps errors to exit statuses:
0 success, 1 partial failure (batch work), 2 bad input (one line on stderr).

The process's edges are handled here too, each without a traceback:

* SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` in the main thread, so every ``finally``
  of the run removes its hidden temporary file (and :func:`stylize.io.files.remove_temporaries`
  whatever a signal caught between creating one and guarding it); the status is 128 + the
  signal's number, as a shell reports a program the signal ended. A second signal during
  that clean-up ends the process at once, the temporaries removed first.
* Standard output that cannot be written (a full disk) is one error line and status 2.
* A reader that closed the pipe (``stylize presets | head -1``) is no error: nothing is
  printed, standard output is pointed at /dev/null so the interpreter's last flush cannot
  fail again (the Python documentation's "Note on SIGPIPE"), and the status is 141, 128 +
  SIGPIPE, what the shell reports for a C program ended by the closed pipe, rather than
  that note's 1, which here means a batch with failures. SIGPIPE keeps Python's "ignore":
  restoring its default would kill the process on any closed socket as well.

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
import signal
import sys
import threading

from .. import __version__
from ..base.errors import StylizeError, cli_message
from ..io.files import remove_temporaries
from . import commands

STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))
BROKEN_PIPE_STATUS = 128 + getattr(signal, "SIGPIPE", 13)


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
    """The public modules of :mod:`stylize.cli.commands`, sorted. Listed here rather than by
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


class Stopped(KeyboardInterrupt):
    """A stop signal arrived: raised in the main thread wherever it was, like Ctrl-C's
    KeyboardInterrupt (code that lets that through lets this through)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return "interrupted" if self.signum == signal.SIGINT else \
            f"stopped by {signal.Signals(self.signum).name}"


class StdoutError(StylizeError):
    """Standard output refused a write (a full disk, an I/O error)."""


class _StdoutClosed(Exception):
    """Standard output is a pipe whose reader has gone: the run ends, and it is no error.
    Its own class, so that a BrokenPipeError from anything else (a socket) stays a fault."""


class _GuardedStdout:
    """``sys.stdout`` during a run: a failed write becomes :class:`StdoutError`, which names
    standard output, rather than an OSError from deep inside a command; a closed pipe
    becomes :class:`_StdoutClosed`."""

    def __init__(self, stream):
        self._stream = stream

    def _guarded(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise _StdoutClosed from None
        except OSError as exc:
            raise StdoutError(f"standard output: cannot write "
                              f"({exc.strerror or exc})") from None

    def write(self, text):
        return self._guarded(self._stream.write, text)

    def flush(self):
        return self._guarded(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _silence(stream) -> None:
    """Point ``stream``'s descriptor at /dev/null, so the interpreter's flush at exit finds
    nowhere to fail (what it still buffers is dropped)."""
    try:
        descriptor = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a real file (a test's capture): nothing flushes it at exit
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, descriptor)
    os.close(null)


def _catch_stop_signals() -> dict:
    """Make :data:`STOP_SIGNALS` raise :class:`Stopped`; the handlers replaced, to restore.
    Only the main thread may set handlers: called from another, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    stopping = []

    def stop(signum, frame):
        if stopping:  # a second signal while the first one's clean-up runs: end now
            remove_temporaries()
            os._exit(128 + signum)
        stopping.append(signum)
        raise Stopped(signum)

    return {signum: signal.signal(signum, stop) for signum in STOP_SIGNALS}


def main(argv: list[str] | None = None) -> int:
    """Run the ``stylize`` command on ``argv`` (default the process's) and return its exit
    status: 2 for a usage or input error, 128 + the signal's number when stopped.

    Example:

    >>> from stylize.cli import main
    >>> main(["presets"])
    brushed       Brushed metal: many very long, thin strokes along one direction.
    ...
    0
    >>> main(["texture", "hive", "--size", "0x8", "-o", "hive.png"])  # one line on stderr
    2
    """
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)
    handlers = _catch_stop_signals()
    try:
        return _main(argv)
    except _StdoutClosed:
        _silence(stdout)
        return BROKEN_PIPE_STATUS
    except StdoutError as exc:
        print(f"stylize: error: {exc}", file=sys.stderr)
        _silence(stdout)
        return 2
    except KeyboardInterrupt as exc:
        remove_temporaries()
        print(f"stylize: {exc if isinstance(exc, Stopped) else 'interrupted'}",
              file=sys.stderr)
        return 128 + getattr(exc, "signum", signal.SIGINT)
    finally:
        sys.stdout = stdout
        for signum, handler in handlers.items():
            signal.signal(signum, handler)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit:
        sys.stdout.flush()  # --help and --version: a failed write is reported, not lost
        raise
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        status = int(args.run(args) or 0)
        sys.stdout.flush()  # inside the guard: the write fails here, not at exit
        return status
    except StdoutError:
        raise
    except StylizeError as exc:
        print(f"stylize: error: {cli_message(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
