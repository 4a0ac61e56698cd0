"""``stylize mesh``: shade a mesh (file or built-in) with filtered spot-noise albedo and normals."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import StylizeError
from ..model import apply_overrides, preset_from_dict
from ..progress import Progress
from ._common import add_set_argument, check_output, preset_data

DEFAULT_PRESET = "hive"
MESH_FILTER_REACH = 4.0
"""Meshes' default ``filter_reach`` (the largest the model allows; presets default to 1.5)."""
BACKGROUND = (0.02, 0.02, 0.02)
"""Linear grey behind the mesh in colour outputs (sRGB 0.15: silhouettes stay visible)."""


def add_mesh_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments ``mesh`` and ``compare`` share: what to render and how to light it."""
    from ..mesh.geometry import BUILTIN_SHAPES

    parser.add_argument("mesh", metavar="MESH",
                        help=f"a .glb/.gltf/.obj/.ply file or a built-in: "
                             f"{', '.join(BUILTIN_SHAPES)}")
    parser.add_argument("-o", "--output", required=True, metavar="OUT")
    parser.add_argument("--preset", default=DEFAULT_PRESET,
                        help=f"bundled name (see `stylize presets`) or a JSON file "
                             f"(default {DEFAULT_PRESET})")
    parser.add_argument("--size", help="N or WxH (default 640x480, or the preset's mesh.size)")
    parser.add_argument("--camera",
                        help="front (default), grazing (along the plane toward its horizon), "
                             "or AZ,EL,DIST: degrees, degrees, bounding-sphere radii")
    parser.add_argument("--light", metavar="AZ,EL[,I]",
                        help="directional light, degrees relative to the camera (0 = from "
                             "behind it, 180 = from ahead), intensity (default 3)")
    parser.add_argument("--bump", type=float, help="bump strength α of paper Eq. 9 "
                                                   "(default: the preset's)")
    parser.add_argument("--uv-scale", type=float, help="multiply the mesh's UVs (default 1)")
    parser.add_argument("--roughness", type=float,
                        help="Beckmann roughness of the base material (default 0.3)")
    parser.add_argument("--bake-size", type=int, default=2048, metavar="N",
                        help="mipmap: side of the baked textures (default 2048)")
    parser.add_argument("--seed", type=int, help="replace the preset's seed")
    add_set_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def register(subparsers) -> None:
    from ..mesh.settings import MESH_FILTERS, SHADES

    p = subparsers.add_parser(
        "mesh", help="shade a mesh with filtered spot-noise albedo and normals",
        description="Render a mesh with the spot noise mapped by its UVs. .png/.tif/.jpg hold "
                    "sRGB colour (normals as 0.5 + 0.5 n); .exr holds linear R, G, B and "
                    "coverage A (normals: world x, y, z).",
    )
    add_mesh_arguments(p)
    p.add_argument("--filter", choices=MESH_FILTERS,
                   help="analytic (default): the footprint filter; none: one point sample; "
                        "mipmap: a 2048² bake, hardware mipmaps and 16x anisotropy")
    p.add_argument("--spp", type=int, metavar="N",
                   help="the reference instead: N stratified point samples per pixel, "
                        "Gaussian pixel filter σ = 0.5 pixel")
    p.add_argument("--shade", choices=SHADES,
                   help="lit (default), albedo (unlit) or normals (world-space, as colour)")
    p.add_argument("--no-slope-variance", dest="slope_variance", action="store_const",
                   const=False, default=None,
                   help="analytic: shade with the filtered mean slopes only, as the paper "
                        "(default: the slope variance a pixel hides widens the highlight)")
    p.set_defaults(run=run)


def load_inputs(args, defaults: dict | None = None):
    """(preset, settings, scene) from the shared arguments; user errors raise StylizeError.

    ``defaults`` replaces built-in settings defaults (:func:`stylize.mesh.settings.resolve`).
    """
    from ..limits import MAX_SIDE
    from ..mesh.scene import load_scene
    from ..mesh.settings import resolve

    if not 16 <= args.bake_size <= MAX_SIDE:
        raise StylizeError(f"--bake-size: {args.bake_size} is out of range (16 to {MAX_SIDE})")
    # An empty `mesh` section first, so `--set mesh.camera=grazing` works on any preset.
    data = preset_data(args.preset, [])
    data.setdefault("mesh", {})
    data = apply_overrides(data, args.overrides)
    if args.seed is not None:
        data["seed"] = args.seed
    if args.bump is not None:
        data["bump"] = args.bump
    # Grazing footprints span many cells: evaluate them exactly as far as the engine allows
    # unless the preset says otherwise (lcsn.glsl's far field takes over beyond).
    data.setdefault("filter_reach", MESH_FILTER_REACH)
    preset = preset_from_dict(data, name=Path(args.preset).stem)
    cli = {key: getattr(args, key, None) for key in (
        "size", "camera", "light", "filter", "spp", "shade", "uv_scale", "roughness",
        "slope_variance")}
    settings = resolve(preset, cli, defaults)
    scene = load_scene(args.mesh, settings.camera, settings.light)
    if scene.mesh.uv_source == "box" and not args.quiet:
        print(f"stylize: {args.mesh} has no UVs: using box-projected UVs (seams where the "
              f"dominant axis changes)", file=sys.stderr)
    return preset, settings, scene


def output_params(preset, settings) -> dict:
    """Preset JSON with the render settings in its ``mesh`` section (``stylize info`` prints
    it back as a preset that repeats the render)."""
    params = preset.to_dict()
    params["mesh"] = settings.to_dict()
    return params


def run(args: argparse.Namespace) -> int:
    from ..images import srgb_decode, write_image
    from ..mesh.shading import MeshRenderer
    from ..renderer import Renderer

    out = check_output(args.output)
    preset, settings, scene = load_inputs(args)
    params = output_params(preset, settings)
    passes = settings.spp or 1
    with Renderer() as renderer, MeshRenderer(renderer, args.bake_size) as meshes, \
            Progress("mesh", passes) as bar:
        result = meshes.render(scene, preset, settings.size, filter=settings.filter,
                               spp=settings.spp, shading=settings.shading,
                               progress=None if args.quiet else bar)
    pixels = result.image(settings.shade, background=BACKGROUND)
    if out.suffix.lower() == ".exr":
        write_image(out, np.dstack([pixels, result.coverage[..., None]]), ["R", "G", "B", "A"],
                    params)
    elif settings.shade == "normals":
        # 0.5 + 0.5 n, stored without the sRGB curve: data, not colour (as `texture --normal`).
        covered = result.coverage[..., None] > 0
        write_image(out, srgb_decode(covered * (0.5 + 0.5 * pixels)), ["R", "G", "B"], params)
    else:
        write_image(out, pixels, ["R", "G", "B"], params)
    if not args.quiet:
        mode = f"reference, {settings.spp} spp" if settings.spp else settings.filter
        print(f"wrote {os.fspath(out)} ({settings.size[0]}x{settings.size[1]}, {scene.name}, "
              f"{settings.camera}, {mode}, {settings.shade}, {result.seconds:.2f} s)",
              file=sys.stderr)
    return 0

