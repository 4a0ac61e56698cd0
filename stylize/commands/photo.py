"""``stylize photo``: stylize photographs with a photo preset (paper Figs. 7 and 9).

One input: OUTPUT is a file. Several inputs or a folder: OUTPUT is a folder (made if missing),
each result named after its input; a bad file is reported and skipped, and the exit status is
1 when anything failed.
"""

from __future__ import annotations

import argparse
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import OpenImageIO as oiio

from ..errors import StylizeError
from ..images import WRITE_FORMATS, read_header, read_image, write_image
from ..model import Preset, parse_size, preset_from_dict
from ..photo import parse_mapping, photo_preset_names, photo_style, photo_uv, stylize_photo
from ..progress import Progress
from ..renderer import Renderer
from ._common import add_set_argument, check_output, preset_data

DEFAULT_PRESET = "painterly"
FIG7_MAPPING = "rotation=B,density=G,randomness=A"
"""The paper's Fig. 7: green drives the spreading, blue the rotation, alpha its randomness."""

# Readers OpenImageIO has that are not picture files.
_NOT_PICTURES = {"null", "term", "zfile"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "photo", help="stylize photographs",
        description="Stylize photographs with a photo preset: strokes along the photo's "
                    "structure, density from its tone, colour from its pixels. Several "
                    "inputs or a folder write into the OUTPUT folder.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="a file for one input; a folder (made if missing) for several")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help=f"photo preset name or JSON file (default {DEFAULT_PRESET}; "
                        f"see `stylize presets`)")
    p.add_argument("--control", metavar="IMAGE",
                   help="your own control image, stretched over the output")
    p.add_argument("--map", dest="mapping", metavar="PARAM=CHANNEL,...",
                   help="what the control image drives: rotation, scale, density, "
                        "randomness, jitter = R, G, B, A, L or 1-G "
                        f"(default {FIG7_MAPPING}, the paper's Fig. 7)")
    add_set_argument(p)
    p.add_argument("--seed", type=int, help="replace the preset's seed")
    p.add_argument("--size", help="output WxH (the photo's aspect ratio) or N for the longer "
                                  "side (default: the photo's size)")
    p.add_argument("--format", dest="extension", metavar="EXT",
                   help="output format in a folder (png, jpg, tif, exr, webp; default the "
                        "input's when writable, else png)")
    p.add_argument("--bits", type=int, choices=(8, 16),
                   help="bits per channel for PNG and TIFF (default 16 for 16-bit inputs, "
                        "else 8)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(run=run)


@dataclass
class Job:
    source: Path
    target: Path


def _is_picture_name(path: Path) -> bool:
    extensions = set()
    for entry in oiio.get_string_attribute("extension_list").split(";"):
        reader, _, names = entry.partition(":")
        if reader not in _NOT_PICTURES:
            extensions.update(names.split(","))
    return path.suffix.lower().lstrip(".") in extensions


def _sources(inputs: list[str]) -> tuple[list[Path], bool]:
    """Input files (folders expanded to their picture files) and whether this is a batch."""
    files: list[Path] = []
    batch = len(inputs) > 1
    for name in inputs:
        path = Path(name)
        if path.is_dir():
            batch = True
            found = sorted(p for p in path.iterdir()
                           if p.is_file() and not p.name.startswith(".") and _is_picture_name(p))
            if not found:
                raise StylizeError(f"{name}: the folder holds no image files")
            files.extend(found)
        else:
            files.append(path)
    return files, batch


def _extension(source: Path, requested: str | None) -> str:
    if requested:
        ext = "." + requested.lower().lstrip(".")
        if ext not in WRITE_FORMATS:
            raise StylizeError(f"--format: {requested} is not writable "
                               f"(use {', '.join(sorted(WRITE_FORMATS))})")
        return ext
    ext = source.suffix.lower()
    return ext if ext in WRITE_FORMATS else ".png"


def plan_jobs(inputs: list[str], output: str, extension: str | None) -> tuple[list[Job], bool]:
    """Where each input's result goes; fails (before any work) when OUTPUT cannot take it."""
    sources, batch = _sources(inputs)
    if not batch:
        if extension:
            raise StylizeError("--format applies to folders; name the OUTPUT file instead")
        return [Job(sources[0], check_output(output))], False
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise StylizeError(f"{output}: several inputs need a folder as OUTPUT, and this is "
                           f"a file")
    folder.mkdir(parents=True, exist_ok=True)
    if not os.access(folder, os.W_OK):
        raise StylizeError(f"{output}: the folder is not writable")
    jobs: list[Job] = []
    taken: set[str] = set()
    for source in sources:
        ext = _extension(source, extension)
        name = f"{source.stem}{ext}"
        if name in taken:  # a.png and a.jpg in one batch: keep both
            name = f"{source.stem}_{source.suffix.lstrip('.').lower()}{ext}"
        taken.add(name)
        jobs.append(Job(source, folder / name))
    return jobs, True


def output_size(photo_size: tuple[int, int], text: str | None, where: str) -> tuple[int, int]:
    """``None``: the photo's size; ``N``: longer side N; ``WxH``: that, same aspect ratio."""
    width, height = photo_size
    if not text:
        return width, height
    if "x" not in text.lower():
        factor = parse_size(text, "--size")[0] / max(width, height)
        return max(1, round(width * factor)), max(1, round(height * factor))
    size = parse_size(text, "--size")
    # Rounding moves either side by under a pixel: accept WxH when one side implies the other
    # to within a pixel.
    if (abs(size[0] * height / width - size[1]) > 1.0
            and abs(size[1] * width / height - size[0]) > 1.0):
        raise StylizeError(f"--size {text}: {where} is {width}x{height}; keep its aspect ratio "
                           f"or give only the longer side (--size {max(size)})")
    return size


def _bits(source: Path, requested: int | None) -> int:
    if requested:
        return requested
    return 16 if read_header(source).format.basetype == oiio.UINT16 else 8


def _params(preset: Preset, size, source: Path, control: str | None, mapping: str | None):
    params = preset.to_dict()
    params.update(size=list(size), uv=list(photo_uv(*size)), filter=preset.filter or "analytic")
    record = {"input": source.name}
    if control:
        record.update(control=Path(control).name, map=mapping)
    params.setdefault("photo", {})["source"] = record
    return params


@contextmanager
def _native_stderr_dropped():
    """libpng and libjpeg print their own complaints on the process's stderr while a damaged
    file is decoded; OpenImageIO hands the same error back, reported in one line, so their
    copies are dropped (file descriptor 2 points to /dev/null meanwhile)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _read(path, raw: bool = False):
    with _native_stderr_dropped():
        return read_image(path, raw=raw)


@dataclass
class Control:
    """The user's control image (values as stored) and what its channels drive."""

    pixels: object
    mapping: dict[str, str]
    text: str


def _control(args) -> Control | None:
    if not args.control:
        if args.mapping:
            raise StylizeError("--map needs --control IMAGE")
        return None
    pixels = _read(args.control, raw=True).pixels
    mapping = parse_mapping(args.mapping or FIG7_MAPPING)
    if not args.mapping and pixels.shape[2] not in (2, 4):
        mapping.pop("randomness")  # Fig. 7's alpha channel is optional
    text = ",".join(f"{name}={channel}" for name, channel in mapping.items())
    return Control(pixels, mapping, text)


def _stylize_one(renderer: Renderer, job: Job, preset: Preset, args, control: Control | None,
                 progress) -> str:
    rgb = _read(job.source).rgb()
    size = output_size((rgb.shape[1], rgb.shape[0]), args.size, str(job.source))
    result = stylize_photo(renderer, rgb, preset,
                           control=control.pixels if control else None,
                           mapping=control.mapping if control else None,
                           size=size, progress=progress)
    params = _params(preset, size, job.source, args.control, control.text if control else None)
    write_image(job.target, result, ["R", "G", "B"], params, bits=_bits(job.source, args.bits))
    return f"{size[0]}x{size[1]}"


def run(args: argparse.Namespace) -> int:
    preset = preset_from_dict(preset_data(args.preset, args.overrides, args.seed),
                              name=Path(args.preset).stem)
    photo_style(preset)  # a bad "photo" section fails here, before any file is touched
    if args.size:
        parse_size(args.size, "--size")
    control = _control(args)
    jobs, batch = plan_jobs(args.inputs, args.output, args.extension)
    if "photo" not in preset.extra and not args.quiet:
        print(f"stylize: note: {args.preset} has no \"photo\" section; photo presets: "
              f"{', '.join(photo_preset_names())}", file=sys.stderr)
    with Renderer() as renderer:
        if not batch:
            with Progress("photo", 1) as bar:
                done = _stylize_one(renderer, jobs[0], preset, args, control,
                                    None if args.quiet else bar)
            if not args.quiet:
                print(f"wrote {os.fspath(jobs[0].target)} ({done})", file=sys.stderr)
            return 0
        failed = _run_batch(renderer, jobs, preset, args, control)
    if not args.quiet:
        summary = f"wrote {len(jobs) - failed} of {len(jobs)} images to {args.output}"
        print(summary + (f"; {failed} failed" if failed else ""), file=sys.stderr)
    return 1 if failed else 0


def _run_batch(renderer: Renderer, jobs: list[Job], preset: Preset, args,
               control: Control | None) -> int:
    """Stylize every job; a bad input is reported and skipped. Returns how many failed."""
    failed = 0
    with Progress("photo", len(jobs)) as bar:
        for index, job in enumerate(jobs, start=1):
            try:
                _stylize_one(renderer, job, preset, args, control, None)
            except StylizeError as exc:
                failed += 1
                # Start a fresh line when the bar is drawn on this one.
                lead = "\n" if bar.enabled and not args.quiet else ""
                print(f"{lead}stylize: error: {exc} (skipped)", file=sys.stderr)
            if not args.quiet:
                bar.update(index)
    return failed
