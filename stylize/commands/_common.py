"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import StylizeError
from ..images import WRITE_FORMATS
from ..model import apply_overrides, load_preset_data


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override a preset value; dotted keys (kernel.0.angle=0.5), "
                             "JSON values; repeatable")


def preset_data(spec: str, overrides: list[str], seed: int | None = None) -> dict:
    """Preset JSON with ``--set`` assignments and ``--seed`` applied (not yet validated)."""
    data = load_preset_data(spec)
    if overrides:
        data = apply_overrides(data, overrides)
    if seed is not None:
        data["seed"] = seed
    return data


def check_output(path: str) -> Path:
    """Fail before any work when an output path cannot be written."""
    out = Path(path)
    if out.suffix.lower() not in WRITE_FORMATS:
        raise StylizeError(f"{path}: unsupported output format {out.suffix or '(none)'} "
                           f"(use {', '.join(sorted(WRITE_FORMATS))})")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise StylizeError(f"{path}: the folder {folder} does not exist")
    if out.is_dir():
        raise StylizeError(f"{path}: is a folder")
    import os

    if not os.access(folder, os.W_OK):
        raise StylizeError(f"{path}: the folder {folder} is not writable")
    return out
