"""What the sub-commands share: the ``--set`` option, the one preset resolution of the
command line, output-path checks. (The wording of errors for a terminal is
:func:`stylize.base.errors.cli_message`.)"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from ...base.errors import StylizeError
from ...io.files import FileUse, check_file_uses

if TYPE_CHECKING:
    from ...engine.model import Preset


def whole_number(minimum: int):
    """An argparse ``type`` for whole numbers of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {minimum} or more, not {value}")
        return value

    return parse


def add_cluster_arguments(parser: argparse.ArgumentParser, note: str, spread: str,
                          workers_more: str, what: str) -> argparse._ArgumentGroup:
    """``--ray``, ``--workers`` and ``--gather`` in an "on a Ray cluster" group, which is
    returned for a command's own cluster options: ``note`` ends the group's description,
    ``spread`` says what the workers share out, ``workers_more`` ends ``--workers``' help and
    ``what`` names what ``--gather`` brings back."""
    cluster = parser.add_argument_group(
        "on a Ray cluster", "needs the cluster extra: pip install 'stylize[cluster]'" + note)
    cluster.add_argument("--ray", nargs="?", const="auto", metavar="ADDRESS",
                         help=f"{spread}: auto (the default) joins RAY_ADDRESS's cluster or "
                              "starts one on this machine; an address joins that cluster")
    cluster.add_argument("--workers", type=whole_number(1), metavar="N",
                         help="workers, each with its own renderer (default one per GPU, "
                              f"else one per two CPU cores){workers_more}")
    cluster.add_argument("--gather", action="store_true",
                         help=f"workers send {what} back and this process writes them "
                              "(default: the workers write them where OUTPUT says, which "
                              "they must share)")
    return cluster


def check_cluster_options(args: argparse.Namespace, flags: tuple[str, ...]) -> None:
    """The cluster options (``flags``, as argparse names them) need ``--ray``, and ``--ray``
    needs Ray: one line and status 2 before any work otherwise."""
    if getattr(args, "ray", None) is None:
        for flag in flags:
            if getattr(args, flag, None) not in (None, False):
                raise StylizeError(f"--{flag.replace('_', '-')} needs --ray")
        return
    from ...cluster.photo import import_ray

    import_ray()


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override a preset value; dotted keys (kernel.0.angle=0.5), "
                             "JSON values; repeatable")


def add_overwrite_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--overwrite", action="store_true",
                        help="let an output replace a file this run reads (an input, a "
                             "control image, a preset file) once that file has been read; "
                             "one still to be read is never replaced. Without it such a run "
                             "is refused; other existing files are replaced as always")


def preset_read(spec: str | None, role: str = "the preset file") -> list[FileUse]:
    """The preset file ``spec`` names, as a file this run reads (none for a bundled name)."""
    from ...engine.presets import bundled_preset_names

    if not spec or spec in bundled_preset_names() or not os.path.isfile(spec):
        return []
    return [FileUse(Path(spec), role)]


def check_writes(args: argparse.Namespace, reads: list[FileUse],
                 writes: list[FileUse]) -> None:
    """Refuse before any work a run whose outputs collide with each other or with its
    inputs (:func:`stylize.io.files.check_file_uses`), as ``--overwrite`` allows."""
    check_file_uses(reads, writes, overwrite=getattr(args, "overwrite", False))


def cli_preset(args: argparse.Namespace, spec: str | None = None, **options) -> Preset:
    """The preset named by ``spec`` (default ``args.preset``: a bundled name or a JSON file)
    with the ``--set`` assignments and ``--seed`` of ``args``; ``options`` as
    :func:`stylize.engine.presets.resolve_preset_data` (``sections``, ``defaults``)."""
    from ...engine.presets import parse_assignment, resolve_preset

    overrides = [parse_assignment(text) for text in getattr(args, "overrides", [])]
    return resolve_preset(spec or args.preset, overrides, seed=getattr(args, "seed", None),
                          **options)


def check_output(path: str) -> Path:
    """Fail before any work when an output path cannot be written."""
    from ...io.images import WRITE_FORMATS  # numpy and OpenImageIO: not while the parser is built

    out = Path(path)
    if out.suffix.lower() not in WRITE_FORMATS:
        raise StylizeError(f"{path}: unsupported output format {out.suffix or '(none)'} "
                           f"(use {', '.join(sorted(WRITE_FORMATS))})")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise StylizeError(f"{path}: the folder {folder} does not exist")
    if out.is_dir():
        raise StylizeError(f"{path}: is a folder")
    if not os.access(folder, os.W_OK):
        raise StylizeError(f"{path}: the folder {folder} is not writable")
    return out
