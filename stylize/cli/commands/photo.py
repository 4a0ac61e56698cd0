"""``stylize photo``: stylize photographs with a photo preset (paper Figs. 7 and 9).

One input: OUTPUT is a file. Several inputs or a folder: OUTPUT is a folder (made if missing),
each result named after its input; a bad file is reported and skipped, and the exit status is
1 when anything failed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ...base.errors import StylizeError, cli_message
from ...base.progress import Progress
from ...io.files import FileUse
from ._common import (
    add_cluster_arguments,
    add_overwrite_argument,
    add_set_argument,
    check_cluster_options,
    check_output,
    check_writes,
    preset_read,
)

if TYPE_CHECKING:
    from ...engine.model import Preset
    from ...engine.renderer import Renderer
    from ...photo.jobs import Control, PhotoFile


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
    # The help spells out stylize.photo.jobs's DEFAULT_PHOTO_PRESET and FIG7_MAPPING (a test
    # checks them) instead of importing that module, which loads numpy, OpenCV and
    # OpenImageIO: every command builds this parser. Without --preset, run() asks the core.
    p.add_argument("--preset",
                   help="photo preset name or JSON file (default painterly; "
                        "see `stylize presets`)")
    p.add_argument("--control", metavar="IMAGE",
                   help="your own control image, stretched over the output")
    p.add_argument("--map", dest="mapping", metavar="PARAM=CHANNEL,...",
                   help="what the control image drives: rotation, scale, density, "
                        "randomness, jitter = R, G, B, A, L or 1-G "
                        "(default rotation=B,density=G,randomness=A, the paper's Fig. 7)")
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
    p.add_argument("--memory", metavar="SIZE",
                   help="refuse, before decoding it, a photo whose job would need more memory "
                        "than SIZE (e.g. 1G, 512M; default no limit)")
    add_overwrite_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    cluster = add_cluster_arguments(p, "", "spread the batch over a Ray cluster's workers", "",
                                    "results")
    cluster.add_argument("--resume", action="store_true",
                         help="skip the files OUTPUT's manifest (.stylize-manifest.jsonl) "
                              "records done with the same parameters")
    p.set_defaults(run=run)


def _control(args) -> Control | None:
    from ...photo.jobs import read_control

    if not args.control:
        if args.mapping:
            raise StylizeError("--map needs --control IMAGE")
        return None
    return read_control(args.control, args.mapping)


def _stylize(renderer: Renderer, job: PhotoFile, preset: Preset, args,
             control: Control | None, progress) -> str:
    from ...photo.jobs import stylize_photo_file

    return stylize_photo_file(renderer, job, preset, size=args.size, bits=args.bits,
                              control=control, progress=progress, memory=args.memory)


def run(args: argparse.Namespace) -> int:
    from ...base.fields import parse_memory, requested
    from ...engine.model import parse_size
    from ...engine.presets import parse_assignment
    from ...engine.renderer import Renderer
    from ...photo import photo_preset_names
    from ...photo.jobs import default_photo_preset, photo_preset, plan_photo_files

    check_cluster_options(args, ("workers", "gather", "resume"))
    if args.preset is None:
        args.preset = default_photo_preset()
    preset = photo_preset(args.preset, [parse_assignment(t) for t in args.overrides],
                          seed=args.seed)
    if args.size:
        requested("size", parse_size, args.size)
    if args.memory is not None:
        args.memory = requested("memory", parse_memory, args.memory)
    control = _control(args)
    jobs, batch = plan_photo_files(args.inputs, args.output, args.extension, check_output)
    check_writes(args, _reads(args, jobs), _writes(jobs, batch))
    if "photo" not in preset.extra and not args.quiet:
        print(f"stylize: note: {args.preset} has no \"photo\" section; photo presets: "
              f"{', '.join(photo_preset_names())}", file=sys.stderr)
    if args.ray is not None:
        from ...cluster.photo import run_photo_cluster

        return run_photo_cluster(args, jobs, batch, preset, control)
    with Renderer() as renderer:
        if not batch:
            with Progress("photo", 1, quiet=args.quiet) as bar:
                done = _stylize(renderer, jobs[0], preset, args, control,
                                    None if args.quiet else bar)
            if not args.quiet:
                print(f"wrote {os.fspath(jobs[0].target)} ({done})", file=sys.stderr)
            return 0
        failed = _run_batch(renderer, jobs, preset, args, control)
    if not args.quiet:
        summary = f"wrote {len(jobs) - failed} of {len(jobs)} images to {args.output}"
        print(summary + (f"; {failed} failed" if failed else ""), file=sys.stderr)
    return 1 if failed else 0


def _reads(args, jobs: list[PhotoFile]) -> list[FileUse]:
    """What the run reads: the preset and control image first, then job by job its input."""
    reads = preset_read(args.preset, "the --preset file")
    if args.control:
        reads.append(FileUse(Path(args.control), "the --control image"))
    return reads + [FileUse(job.source, "the input", step) for step, job in enumerate(jobs)]


def _writes(jobs: list[PhotoFile], batch: bool) -> list[FileUse]:
    """What the run writes: each job's output once its input has been read."""
    return [FileUse(job.target, f"the output of {job.source}" if batch else "-o", step)
            for step, job in enumerate(jobs)]


def _run_batch(renderer: Renderer, jobs: list[PhotoFile], preset: Preset, args,
               control: Control | None) -> int:
    """Stylize every job; a bad input is reported and skipped. Returns how many failed."""
    failed = 0
    with Progress("photo", len(jobs), quiet=args.quiet) as bar:
        for index, job in enumerate(jobs, start=1):
            try:
                _stylize(renderer, job, preset, args, control, None)
            except StylizeError as exc:
                failed += 1
                bar.write(f"stylize: error: {cli_message(exc)} (skipped)")
            if not args.quiet:
                bar.update(index)
    return failed
