"""``stylize compare``: every filter mode of a mesh render against the supersampled reference."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ...base.errors import StylizeError
from ...base.progress import Progress
from ...io.files import FileUse, write_text_atomic
from ._common import check_output, check_writes
from .mesh import add_mesh_arguments, cli_mesh_job, load_scene_for, mesh_reads


def register(subparsers) -> None:
    subparsers.add_parser(
        "compare", help="compare none, mipmap and analytic filtering with the reference",
        add_arguments=_add_arguments,
    )


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ...mesh.jobs import COMPARE_DEFAULTS, COMPARE_SPP  # numpy: only when it is used

    p.description = ("Render MESH with every filter mode and the supersampled reference; "
                     "write a PNG figure (renders and error heat maps, albedo and lit) and a "
                     "JSON of each mode's RMSE against the reference. Defaults: grazing "
                     f"camera, {COMPARE_DEFAULTS['size'][0]}x{COMPARE_DEFAULTS['size'][1]}, "
                     f"{COMPARE_SPP} samples per pixel.")
    add_mesh_arguments(p)
    p.add_argument("--spp", type=int, default=COMPARE_SPP, metavar="N",
                   help=f"reference samples per pixel (default {COMPARE_SPP})")
    p.add_argument("--json", metavar="FILE",
                   help="where the metrics go (default: OUT with a .json suffix)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ...engine.renderer import Renderer
    from ...io.images import write_image
    from ...mesh.comparison import MODES, compare, figure
    from ...mesh.jobs import BACKGROUND, COMPARE_DEFAULTS
    from ...mesh.shading import MeshRenderer

    out = check_output(args.output)
    if out.suffix.lower() != ".png":
        raise StylizeError(f"{args.output}: the figure is written as .png")
    json_path = Path(args.json) if args.json else out.with_suffix(".json")
    if json_path.suffix.lower() != ".json":
        raise StylizeError(f"{json_path}: the metrics file must end in .json")
    if not (json_path.parent if str(json_path.parent) else Path(".")).is_dir():
        raise StylizeError(f"{json_path}: the folder {json_path.parent} does not exist")
    check_writes(args, mesh_reads(args),
                 [FileUse(out, "-o"), FileUse(json_path, "--json" if args.json else
                                              "the metrics file (OUT's name, .json)")])
    spp = args.spp
    args.spp = None  # the modes are chosen here; the reference takes `spp` below
    job = cli_mesh_job(args, COMPARE_DEFAULTS)
    scene = load_scene_for(job, args.quiet)
    with Renderer() as renderer, MeshRenderer(renderer, job.bake_size) as meshes, \
            Progress("compare", 2 + len(MODES), quiet=args.quiet) as bar:
        comparison = compare(meshes, scene, job.preset, job.settings.size, spp,
                             job.settings.shading, progress=None if args.quiet else bar)
    picture = figure(comparison, background=BACKGROUND)
    metrics = comparison.metrics
    write_image(out, picture, ["R", "G", "B"], {"stylize:compare": metrics["modes"]})
    write_text_atomic(json_path, json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    if not args.quiet:
        for mode, entry in metrics["modes"].items():
            print(f"{mode:<22} albedo RMSE {entry['albedo_rmse']:.5f}  "
                  f"lit RMSE {entry['lit_rmse']:.5f}", file=sys.stderr)
        print(f"wrote {os.fspath(out)} and {os.fspath(json_path)}", file=sys.stderr)
    return 0
