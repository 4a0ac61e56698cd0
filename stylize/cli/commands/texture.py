"""``stylize texture``: render a preset as a flat texture (albedo, height and slopes)."""

from __future__ import annotations

import argparse
import os
import sys

from ...base.progress import Progress
from ...io.files import FileUse
from ._common import (
    add_overwrite_argument,
    add_set_argument,
    check_output,
    check_writes,
    cli_preset,
    preset_read,
)


def register(subparsers) -> None:
    subparsers.add_parser(
        "texture", help="render a preset to an image",
        description="Render a spot-noise preset over a uv window. .exr holds float32 channels "
                    "R, G, B, height, dhdu, dhdv (linear); .png/.tif/.jpg the sRGB albedo.",
        add_arguments=_add_arguments,
    )


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ...engine.model import FILTERS, PARAMETERIZATIONS  # numpy: only when this command is used

    p.add_argument("preset", metavar="PRESET", help="bundled name (see `stylize presets`) or "
                                                    "a JSON file")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    p.add_argument("--size", help="N or WxH (default 1024, or the preset's)")
    p.add_argument("--uv", help="U0,V0,U1,V1 (default 0,0,1,1, or the preset's)")
    p.add_argument("--filter", choices=FILTERS, help="analytic (default) or none")
    p.add_argument("--seed", type=int, help="replace the preset's seed")
    add_set_argument(p)
    p.add_argument("--normal", metavar="FILE",
                   help="also write the tangent-space normal map (bump from the preset)")
    p.add_argument("--bits", type=int, choices=(8, 16), default=8,
                   help="bits per channel for PNG and TIFF (default 8)")
    p.add_argument("--parameterization", choices=PARAMETERIZATIONS, default="covariance",
                   help="kernel form: the paper's covariance form, or Pavie et al.'s "
                        "homogeneous baseline (unfiltered only)")
    add_overwrite_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ...engine.renderer import Renderer
    from ...texture.jobs import texture_job

    job = texture_job(cli_preset(args), size=args.size, uv=args.uv, filter=args.filter,
                      parameterization=args.parameterization)
    out = check_output(args.output)
    normal_out = check_output(args.normal) if args.normal else None
    check_writes(args, preset_read(args.preset),
                 [FileUse(out, "-o"), *([FileUse(normal_out, "--normal")] if normal_out else [])])
    # Rendered and written in bands of rows: memory stays one band's at any output size.
    with Renderer() as renderer, Progress("texture", 1, quiet=args.quiet) as bar:
        job.write(renderer, out, normal_out, bits=args.bits,
                  progress=None if args.quiet else bar)
    if not args.quiet:
        print(f"wrote {os.fspath(out)} ({job.size[0]}x{job.size[1]}, {job.filter})",
              file=sys.stderr)
    return 0
