"""``stylize mesh``: shade a mesh (file or built-in) with filtered spot-noise albedo and normals."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ...base.progress import Progress
from ...io.files import FileUse
from ._common import (
    add_overwrite_argument,
    add_set_argument,
    check_output,
    check_writes,
    preset_read,
)

if TYPE_CHECKING:
    from ...mesh.jobs import MeshJob

_SETTINGS = ("size", "camera", "light", "filter", "spp", "shade", "uv_scale", "mapping",
             "mapping_unit", "triplanar_sharpness", "roughness", "slope_variance",
             "slope_lobe", "slope_pairs")
"""The flags that are mesh settings (``stylize.mesh.settings.KEYS``)."""


def add_mesh_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments ``mesh`` and ``compare`` share: what to render and how to light it.
    Their defaults live in the mesh modules (numpy): call it when the command is used."""
    from ...mesh.geometry import BUILTIN_SHAPES
    from ...mesh.jobs import DEFAULT_MESH_PRESET
    from ...mesh.settings import BAKE_SIZE

    parser.add_argument("mesh", metavar="MESH",
                        help=f"a .glb/.gltf/.obj/.ply file or a built-in: "
                             f"{', '.join(BUILTIN_SHAPES)}")
    parser.add_argument("-o", "--output", required=True, metavar="OUT")
    parser.add_argument("--preset", default=DEFAULT_MESH_PRESET,
                        help=f"bundled name (see `stylize presets`) or a JSON file "
                             f"(default {DEFAULT_MESH_PRESET})")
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
    parser.add_argument("--mapping", choices=("uv", "triplanar", "object"),
                        help="uv (default): the mesh's UVs; triplanar: three projections of "
                             "object space blended by the normal; object: the projection "
                             "along the normal's dominant axis (for meshes without good UVs)")
    parser.add_argument("--mapping-unit", type=float, metavar="L",
                        help="triplanar, object: the object-space length of one unit of "
                             "noise coordinates (default: the bounding-sphere radius)")
    parser.add_argument("--triplanar-sharpness", type=float, metavar="S",
                        help="triplanar: exponent of the blend weights |n_k|^S (default 4)")
    parser.add_argument("--roughness", type=float,
                        help="Beckmann roughness of the base material (default 0.3)")
    parser.add_argument("--bake-size", type=int, default=BAKE_SIZE, metavar="N",
                        help=f"mipmap: side of the baked textures (default {BAKE_SIZE})")
    parser.add_argument("--seed", type=int, help="replace the preset's seed")
    add_set_argument(parser)
    add_overwrite_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def register(subparsers) -> None:
    subparsers.add_parser(
        "mesh", help="shade a mesh with filtered spot-noise albedo and normals",
        description="Render a mesh with the spot noise mapped by its UVs. A .glb/.gltf file "
                    "is seen through its own camera and lit by its own lights when it has "
                    "them (--camera and --light replace them). .png/.tif/.jpg hold "
                    "sRGB colour (normals as 0.5 + 0.5 n); .exr holds linear R, G, B and "
                    "coverage A (normals: world x, y, z).",
        add_arguments=_add_arguments,
    )


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ...mesh.settings import MESH_FILTERS, SHADES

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
    p.add_argument("--slope-lobe", choices=("two-part", "gaussian"),
                   help="analytic: how that variance shapes the highlight: two-part "
                        "(default: on the share of the pixel the spots fill, a flat rest "
                        "beside it) or gaussian (one lobe, LEAN mapping's)")
    p.add_argument("--slope-pairs", dest="slope_pairs", action="store_const",
                   const=True, default=None,
                   help="analytic: the exact slope covariance, with the cross terms of every "
                        "pair of overlapping spots in reach (about 2x the shading time; "
                        "default: each spot's own)")
    p.set_defaults(run=run)


def cli_mesh_job(args: argparse.Namespace, defaults: dict | None = None) -> MeshJob:
    """The :class:`MeshJob` the shared arguments describe; ``defaults`` replaces built-in
    settings defaults (``compare`` starts from the grazing camera)."""
    from ...engine.presets import parse_assignment
    from ...mesh.jobs import mesh_job, mesh_preset

    preset = mesh_preset(args.preset, [parse_assignment(t) for t in args.overrides],
                         seed=args.seed, bump=args.bump)
    request = {key: getattr(args, key, None) for key in _SETTINGS}
    return mesh_job(args.mesh, preset, request, defaults, args.bake_size)


def mesh_reads(args: argparse.Namespace) -> list[FileUse]:
    """The files a mesh run reads before it writes: the mesh file and the preset file."""
    from ...mesh.geometry import BUILTIN_SHAPES

    reads = preset_read(args.preset, "the --preset file")
    if args.mesh not in BUILTIN_SHAPES and os.path.isfile(args.mesh):
        reads.append(FileUse(Path(args.mesh), "the mesh"))
    return reads


def load_scene_for(job: MeshJob, quiet: bool):
    """The job's scene; a note on stderr when the noise is laid by UVs the mesh lacks."""
    from ...mesh.scene import load_scene  # pyrender and trimesh: loaded only to render

    scene = load_scene(job.mesh, job.settings.camera, job.settings.light)
    if scene.mesh.uv_source == "box" and job.settings.shading.mapping == "uv" and not quiet:
        print(f"stylize: {job.mesh} has no UVs: using box-projected UVs (seams where the "
              f"dominant axis changes; --mapping triplanar has none)", file=sys.stderr)
    if "composite" in job.preset.extra and not quiet:
        from ...engine.composite import check_composite, has_preset_layer

        name = job.preset.name
        if has_preset_layer(check_composite(job.preset)):
            print(f"stylize: {name} is a composite texture with a spot-noise preset layer: "
                  f"meshes shade a {job.bake_size}² bake of it, mip-mapped, whatever the "
                  f"filter, and the reference point-samples its mask alone", file=sys.stderr)
        else:
            print(f"stylize: {name} is a composite texture, evaluated per pixel: the analytic "
                  f"filter weighs its layers by the joint filter at each pixel's footprint, "
                  f"none and the reference point-sample all of it (mask and exemplars), and "
                  f"mipmap shades a {job.bake_size}² bake of it", file=sys.stderr)
    return scene


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ...engine.renderer import Renderer
    from ...io.images import write_image
    from ...mesh.jobs import BACKGROUND, shaded_image
    from ...mesh.shading import MeshRenderer

    out = check_output(args.output)
    check_writes(args, mesh_reads(args), [FileUse(out, "-o")])
    job = cli_mesh_job(args)
    view, job = file_view_job(args, job)
    scene = load_scene_for(job, args.quiet)
    camera_text, params = str(job.settings.camera), job.params()
    if view is not None:
        camera_text, params = use_file_view(args, job, scene, view)
    settings = job.settings
    with Renderer() as renderer, MeshRenderer(renderer, job.bake_size) as meshes, \
            Progress("mesh", settings.spp or 1, quiet=args.quiet) as bar:
        result = meshes.render(scene, job.preset, settings.size, filter=settings.filter,
                               spp=settings.spp, shading=settings.shading,
                               progress=None if args.quiet else bar)
    if out.suffix.lower() == ".exr":
        # Linear values as they are (world normals unencoded) and the coverage as alpha.
        linear = result.image(settings.shade, background=BACKGROUND)
        write_image(out, np.dstack([linear, result.coverage[..., None]]), ["R", "G", "B", "A"],
                    params)
    else:
        write_image(out, shaded_image(result, settings.shade), ["R", "G", "B"], params)
    if not args.quiet:
        mode = f"reference, {settings.spp} spp" if settings.spp else settings.filter
        print(f"wrote {os.fspath(out)} ({settings.size[0]}x{settings.size[1]}, {scene.name}, "
              f"{camera_text}, {mode}, {settings.shade}, {result.seconds:.2f} s)",
              file=sys.stderr)
    return 0


def _given(args: argparse.Namespace, job: MeshJob, key: str) -> bool:
    """Whether the caller chose ``key`` (camera, light, size): a flag, or the preset's
    ``mesh`` section (a preset is a choice too)."""
    return getattr(args, key, None) is not None or key in job.preset.extra.get("mesh", {})


def file_view_job(args: argparse.Namespace, job: MeshJob):
    """(the glTF file's camera and lights, or None for other meshes; the job). Seen through
    the file's perspective camera with an ``aspectRatio``, the default size takes that
    aspect (640 wide)."""
    from ...mesh.geometry import BUILTIN_SHAPES
    from ...mesh.gltf import is_gltf, read_gltf
    from ...mesh.settings import DEFAULT_SIZE

    # A missing or empty file is left to load_scene, which names those cases.
    if (args.mesh in BUILTIN_SHAPES or not is_gltf(args.mesh) or not os.path.isfile(args.mesh)
            or os.path.getsize(args.mesh) == 0):
        return None, job
    view = read_gltf(args.mesh)
    camera = view.camera
    if (camera is not None and camera.aspect_ratio and not _given(args, job, "camera")
            and not _given(args, job, "size")):
        width = DEFAULT_SIZE[0]
        size = (width, max(1, round(width / camera.aspect_ratio)))
        job = cli_mesh_job(args, {"size": size})
    return view, job


def use_file_view(args: argparse.Namespace, job: MeshJob, scene, view):
    """Switch ``scene`` to the file's camera and lights unless the caller chose their own;
    say so on stderr. Returns (how the output line names the camera, the output's params:
    without the mesh.camera or mesh.light the file's replaced, so a repeat uses them too)."""
    from ...mesh.file_view import FileView

    own_camera, own_light = _given(args, job, "camera"), _given(args, job, "light")
    camera, lights = FileView(scene, view).use(not own_camera, not own_light)
    params = job.params()
    if camera:
        del params["mesh"]["camera"]
    if lights:
        del params["mesh"]["light"]
    if not args.quiet:
        kinds = [light.kind for light in view.lights]
        said = []
        if camera:
            said.append(f"its {view.camera.kind} camera")
        if lights:
            said.append(f"its {len(kinds)} light{'s' * (len(kinds) != 1)} "
                        f"({', '.join(kinds)})")
        unused = []
        if view.camera is None:
            unused.append("it has no camera: framed as --camera says")
        elif not camera:
            unused.append("its camera replaced by --camera")
        if not view.lights:
            unused.append("it has no lights: the --light directional light")
        elif not lights:
            unused.append("its lights replaced by --light")
        text = "; ".join(part for part in (
            f"using {' and '.join(said)}" if said else "", *unused) if part)
        print(f"stylize: {Path(args.mesh).name}: {text}", file=sys.stderr)
    return ("file camera" if camera else str(job.settings.camera)), params
