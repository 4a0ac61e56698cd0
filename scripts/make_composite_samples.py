"""Regenerate samples/composite/ (run from the repo root):

    .venv/bin/python scripts/make_composite_samples.py [--quick] [--meshes-only]

- NAME.png: each bundled composite preset, its albedo and the albedo lit through its normals;
- filtering.png: a zoomed-out composite four ways: point sampled, each layer filtered on its
  own (the paper), the joint filter, and the 8 x 8 supersampled reference;
- cobblestones_sphere.png: ``stylize mesh sphere --preset cobblestones --size 480x360``, the
  composite evaluated per pixel by the joint filter;
- grazing.png: the cobblestones on ``stylize compare``'s grazing plane (``--uv-scale 4``,
  320x200), albedo above and lit below: the 128-sample reference, one point sample, the
  mipmapped 2048² bake, each layer filtered on its own at the pixel's footprint (the paper),
  and the joint filter (numbers: ``benchmarks/composite_mesh_eval.py``);
- measurements.json: the relative RMSE (RMSE over the reference's RMS) of the three against the
  reference on a zoom-out sweep and on 16:1 anisotropic footprints (a flat stand-in for a
  grazing plane): threshold and smoothstep masks between black and white, the bundled
  composites with their exemplars, and by-example layers alone; and the time per frame of each
  composite at 1024² against its spot noise alone.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from stylize import Renderer, load_preset
from stylize.cli.commands.gallery import labelled
from stylize.engine.composite_render import render_composite, render_composite_reference
from stylize.engine.model import preset_from_dict
from stylize.io.images import write_image
from stylize.texture.jobs import texture_job

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "samples" / "composite"
COMPOSITES = ("cobblestones", "leopard_fur", "rust_metal")
MASKS = {
    "cobblestones": [{"transfer": "threshold", "at": 0.5},
                     {"transfer": "smoothstep", "edges": [0.56, 0.7]}],
    "leopard_fur": [{"transfer": "threshold", "at": 0.55},
                    {"transfer": "smoothstep", "edges": [0.5, 0.62]}],
}


def black_and_white(name: str, mask: dict):
    data = load_preset(name).to_dict()
    data["composite"] = {"layers": [{"color": [0.0, 0.0, 0.0]},
                                    {"color": [1.0, 1.0, 1.0], "mask": mask}]}
    return preset_from_dict(data)


def exemplar_only(name: str, tiles: float):
    """The by-example layer alone: a second layer whose threshold the mask never reaches."""
    data = load_preset("hive").to_dict()
    data["composite"] = {"layers": [
        {"exemplar": name, "tiles": tiles, "seed": 9},
        {"color": [1.0, 0.0, 0.0], "mask": {"transfer": "threshold", "at": 1000.0}}]}
    return preset_from_dict(data)


def relative_rmse(image, reference) -> float:
    return float(np.sqrt(np.mean((image - reference) ** 2) / np.mean(reference**2)))


def errors(renderer, preset, size, uv) -> dict:
    reference = render_composite_reference(renderer, preset, size, uv).albedo
    out = {}
    for label, filter_, hierarchy in (("point", "none", "joint"),
                                      ("layers", "analytic", "layers"),
                                      ("joint", "analytic", "joint")):
        image = render_composite(renderer, preset, size, uv, filter=filter_,
                                 hierarchy=hierarchy).albedo
        out[label] = round(relative_rmse(image, reference), 4)
    out["joint/layers"] = round(out["joint"] / out["layers"], 3)
    out["joint/point"] = round(out["joint"] / out["point"], 3)
    return out


def sweep(renderer, quick: bool) -> dict:
    widths = (0.5, 2.0, 8.0) if quick else (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
    size = (32, 32)
    results = {}
    cases = [(f"{name} {mask['transfer']}", black_and_white(name, mask))
             for name, masks in MASKS.items() for mask in masks]
    cases += [(f"{name} (its exemplars)", load_preset(name)) for name in COMPOSITES]
    cases += [(f"exemplar {name} alone", exemplar_only(name, tiles))
              for name, tiles in (("gravel", 2.0), ("moss", 3.0), ("fur_light", 2.5))]
    for label, preset in cases:
        rows = {}
        for width in widths:
            rows[f"zoom {width:g} uv"] = errors(renderer, preset, size,
                                                (0.1, 0.2, 0.1 + width, 0.2 + width))
        for width in (0.25, 1.0) if quick else (0.25, 0.5, 1.0):
            # 16:1 footprints: 32 pixels across a width, 32 down 16 widths.
            rows[f"anisotropic 16:1, {width:g} uv across"] = errors(
                renderer, preset, size, (0.1, 0.2, 0.1 + width, 0.2 + 16 * width))
        results[label] = rows
        print(label, json.dumps(rows, indent=1), flush=True)
    return results


def timing(renderer, quick: bool) -> dict:
    size = (512, 512) if quick else (1024, 1024)
    out = {"size": list(size), "device": renderer.info.get("renderer", "")}
    for name in COMPOSITES:
        preset = load_preset(name)
        row = {}
        for label, call in (
            ("spot noise alone", lambda p=preset: renderer.render_texture(p, size)),
            ("composite, joint", lambda p=preset: render_composite(renderer, p, size)),
            ("composite, layers", lambda p=preset: render_composite(renderer, p, size,
                                                                    hierarchy="layers")),
        ):
            call()  # compile and upload once
            best = min(_timed(call) for _ in range(2))
            row[label] = round(best, 3)
        out[name] = row
        print(name, row, flush=True)
    return out


def _timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def pictures(renderer) -> None:
    for name in COMPOSITES:
        job = texture_job(load_preset(name), size=512)
        result = job.render(renderer)
        lit = texture_job(load_preset(name), size=512, view="lit").view_pixels(result)
        write_image(OUT / f"{name}.png", np.hstack([labelled(result.albedo, name),
                                                    labelled(lit, "lit")]), params=job.params())
    preset = load_preset("leopard_fur")
    size, uv = (160, 160), (0.0, 0.0, 8.0, 8.0)
    panels = [
        ("point sampled", render_composite(renderer, preset, size, uv, filter="none").albedo),
        ("layers filtered (paper)",
         render_composite(renderer, preset, size, uv, hierarchy="layers").albedo),
        ("joint filter", render_composite(renderer, preset, size, uv).albedo),
        ("reference 8x8", render_composite_reference(renderer, preset, size, uv).albedo),
    ]
    write_image(OUT / "filtering.png", np.hstack([labelled(image, label)
                                                  for label, image in panels]))


def meshes() -> None:
    """The composite on meshes: a sphere by the CLI (its settings in the file's metadata) and
    the grazing plane in every mode."""
    from stylize.mesh.jobs import BACKGROUND, mesh_preset
    from stylize.mesh.scene import load_scene
    from stylize.mesh.settings import Shading
    from stylize.mesh.shading import MeshRenderer

    subprocess.run([sys.executable, "-m", "stylize", "mesh", "sphere", "--preset", "cobblestones",
                    "--size", "480x360", "-o", str(OUT / "cobblestones_sphere.png"), "--quiet"],
                   check=True)
    preset = mesh_preset("cobblestones")
    scene = load_scene("plane", "grazing")
    shading = Shading(bump=preset.bump, uv_scale=4.0)
    size = (320, 200)
    with Renderer() as renderer, MeshRenderer(renderer) as renderers:
        panels = [
            ("reference 128 spp", renderers.render(scene, preset, size, spp=128, shading=shading)),
            ("point sampled", renderers.render(scene, preset, size, filter="none",
                                               shading=shading)),
            ("mipmapped bake", renderers.render(scene, preset, size, filter="mipmap",
                                                shading=shading)),
            ("layers filtered (paper)", renderers.render(scene, preset, size, shading=shading,
                                                         hierarchy="layers")),
            ("joint filter", renderers.render(scene, preset, size, shading=shading)),
        ]
    # Albedo and lit radiance share one exposure: the lit row is clipped where it glints.
    rows = [np.hstack([labelled(np.clip(result.image(shade, BACKGROUND), 0.0, 1.0), label)
                       for label, result in panels]) for shade in ("albedo", "lit")]
    write_image(OUT / "grazing.png", np.vstack(rows))


def main() -> None:
    quick = "--quick" in sys.argv
    OUT.mkdir(parents=True, exist_ok=True)
    meshes()
    if "--meshes-only" in sys.argv:
        return
    with Renderer() as renderer:
        pictures(renderer)
        report = {"relative_rmse": sweep(renderer, quick), "time_s": timing(renderer, quick)}
    (OUT / "measurements.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
