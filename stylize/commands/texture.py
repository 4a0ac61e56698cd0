"""``stylize texture``: render a preset as a flat texture (albedo, height and slopes)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..images import write_image
from ..model import FILTERS, parse_filter, parse_size, parse_uv, preset_from_dict
from ..progress import Progress
from ..renderer import PARAMETERIZATIONS, Renderer
from ._common import add_set_argument, check_output, preset_data

DEFAULT_SIZE = 1024
DEFAULT_UV = (0.0, 0.0, 1.0, 1.0)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "texture", help="render a preset to an image",
        description="Render a spot-noise preset over a uv window. .exr holds float32 channels "
                    "R, G, B, height, dhdu, dhdv (linear); .png/.tif/.jpg the sRGB albedo.",
    )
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
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(run=run)


def render_settings(preset, args) -> tuple[tuple[int, int], tuple, str]:
    size = parse_size(args.size, "--size") if args.size else (preset.size or (DEFAULT_SIZE,) * 2)
    uv = parse_uv(args.uv, "--uv") if args.uv else (preset.uv or DEFAULT_UV)
    filter_ = parse_filter(args.filter, "--filter") if args.filter else (preset.filter or
                                                                         "analytic")
    return size, uv, filter_


def run(args: argparse.Namespace) -> int:
    preset = preset_from_dict(preset_data(args.preset, args.overrides, args.seed),
                              name=Path(args.preset).stem)
    size, uv, filter_ = render_settings(preset, args)
    out = check_output(args.output)
    normal_out = check_output(args.normal) if args.normal else None
    params = preset.to_dict()
    params.update(size=list(size), uv=list(uv), filter=filter_)
    with Renderer() as renderer, Progress("texture", 1, force=False) as bar:
        result = renderer.render_texture(preset, size=size, uv=uv, filter=filter_,
                                         parameterization=args.parameterization,
                                         progress=None if args.quiet else bar)
    if out.suffix.lower() == ".exr":
        pixels, names = result.channels()
        write_image(out, pixels, names, params)
    else:
        write_image(out, result.albedo, ["R", "G", "B"], params, bits=args.bits)
    if normal_out is not None:
        normals = result.normals(preset.bump)
        if normal_out.suffix.lower() == ".exr":
            write_image(normal_out, normals, ["X", "Y", "Z"], params)
        else:
            # Encoded as 0.5 + 0.5 n, stored without the sRGB curve (data, not colour).
            write_image(normal_out, _linear_for_srgb(0.5 + 0.5 * normals), ["R", "G", "B"],
                        params, bits=args.bits)
    if not args.quiet:
        print(f"wrote {os.fspath(out)} ({size[0]}x{size[1]}, {filter_})", file=sys.stderr)
    return 0


def _linear_for_srgb(values):
    """Values that, once sRGB-encoded by the writer, store ``values`` unchanged."""
    from ..images import srgb_decode

    return srgb_decode(values)
