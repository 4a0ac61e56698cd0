"""Composite textures on a mesh, per pixel: the bundled composites through ``stylize compare``'s
modes on the grazing plane, plus the paper's per-layer filter.

    .venv/bin/python benchmarks/composite_mesh_eval.py [-o build/composite_mesh]
        [--preset cobblestones,leopard_fur,rust_metal] [--bump preset] [--size 320x200]
        [--spp 128] [--no-thresholds]

Per composite and bump (``preset``: the preset's own), and for two threshold masks between
black and white (the cobblestones' at 0.5, leopard fur's at 0.55, as
``scripts/make_composite_samples.py`` measures flat), the albedo and lit RMSE (linear RGB,
pixels fully covered in the reference) against the supersampled reference, which point-samples
the whole composite, of:

- ``none``: one point sample of the whole composite (mask and exemplars);
- ``mipmap``: the composite's 2048² bake (its joint filter at the bake's texel size), hardware
  mipmaps and 16x anisotropy, the way meshes shaded composites before;
- ``layers``: each layer filtered on its own at the pixel's footprint and the transfer function
  applied to the filtered mask (the paper, §8);
- ``joint``: the default, the expectation of each transfer function under the mask's
  distribution over the footprint;

beside the reference's own noise, and the seconds per frame of ``joint``, ``layers`` and
``mipmap`` (the bake made beforehand; best of two after a warm-up; and its first frame, which
makes the bake) and of the mask alone (the preset without its ``composite`` section,
analytic). ``-o`` gets ``results.json`` and ``results.md`` (the tables, the composites' goal
marked on the albedo: joint at most 0.5x the paper's and 0.25x point sampling's; lit shading
takes its normals from the mask's slopes in both filters). Camera, light and uv scale are
``stylize compare``'s defaults with ``--uv-scale 4``, as ``benchmarks/grazing_eval.py`` sets
them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

COMPOSITES = ("cobblestones", "leopard_fur", "rust_metal")
THRESHOLDS = {"cobblestones": 0.5, "leopard_fur": 0.55}
MODES = ("none", "mipmap", "layers", "joint")
SHADES = ("albedo", "lit")


def job_for(preset_name: str, bump: str, size) -> object:
    """The ``stylize compare plane --uv-scale 4`` job of the composite (its own bump unless
    ``bump`` is a number)."""
    from stylize.cli.command_line import build_parser
    from stylize.cli.commands.mesh import cli_mesh_job
    from stylize.mesh.jobs import COMPARE_DEFAULTS

    argv = ["compare", "plane", "-o", "unused.png", "--preset", preset_name,
            "--size", f"{size[0]}x{size[1]}", "--uv-scale", "4", "--quiet"]
    if bump != "preset":
        argv += ["--bump", bump]
    args = build_parser().parse_args(argv)
    args.spp = None
    return cli_mesh_job(args, COMPARE_DEFAULTS)


def threshold_preset(name: str, at: float, folder: Path) -> str:
    """A file with ``name``'s mask over black and white at a threshold (``filter_reach`` left
    to the mesh default, as for a bundled preset); returns its path."""
    from stylize import load_preset

    data = load_preset(name).to_dict()
    data.pop("filter_reach")
    data["name"] = f"{name}_threshold"
    data["composite"] = {"layers": [{"color": [0.0, 0.0, 0.0]}, {
        "color": [1.0, 1.0, 1.0], "mask": {"transfer": "threshold", "at": at}}]}
    path = folder / f"{name}_threshold.json"
    path.write_text(json.dumps(data))
    return str(path)


def best_seconds(render) -> float:
    """Seconds of ``render()`` (a MeshResult's own timing): best of two after a warm-up."""
    render()
    return min(render().seconds for _ in range(2))


def measure(meshes, preset_name: str, bump: str, size, spp: int) -> dict:
    from stylize.cli.commands.mesh import load_scene_for
    from stylize.engine.model import preset_from_dict
    from stylize.mesh.comparison import compare, rmse

    job = job_for(preset_name, bump, size)
    scene = load_scene_for(job, True)
    shading = job.settings.shading
    comparison = compare(meshes, scene, job.preset, job.settings.size, spp, shading)
    metrics = comparison.metrics
    results = {"none": comparison.results["none"], "mipmap": comparison.results["mipmap"],
               "joint": comparison.results["analytic"]}

    def layers():
        return meshes.render(scene, job.preset, job.settings.size, shading=shading,
                             hierarchy="layers")

    results["layers"] = layers()
    row = {"preset": job.preset.name, "bump": shading.bump, "spp": spp, "size": list(size),
           "noise": metrics["reference_noise"]}
    for mode in MODES:
        row[mode] = {shade: rmse(getattr(results[mode], shade),
                                 getattr(comparison.reference, shade), comparison.mask)
                     for shade in SHADES}
    mask = preset_from_dict({key: value for key, value in job.preset.to_dict().items()
                             if key != "composite"})
    row["seconds"] = {
        "joint": best_seconds(lambda: meshes.render(scene, job.preset, job.settings.size,
                                                    shading=shading)),
        "layers": best_seconds(layers),
        "mipmap": best_seconds(lambda: meshes.render(scene, job.preset, job.settings.size,
                                                     filter="mipmap", shading=shading)),
        "mask alone": best_seconds(lambda: meshes.render(scene, mask, job.settings.size,
                                                         shading=shading)),
        "mipmap, first frame": metrics["modes"]["mipmap"]["seconds"],
    }
    return row


def markdown(rows: list[dict]) -> str:
    lines = []
    for shade in SHADES:
        lines += [f"{shade} RMSE:", "",
                  "| preset | bump | none | mipmap | layers (paper) | joint | ref. noise "
                  "| joint / paper | joint / none |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for row in rows:
            values = [row[mode][shade] for mode in MODES]
            paper = row["joint"][shade] / row["layers"][shade]
            point = row["joint"][shade] / row["none"][shade]
            marks = ["", ""]
            if shade == "albedo":
                marks = [" (met)" if paper <= 0.5 else " (missed)",
                         " (met)" if point <= 0.25 else " (missed)"]
            lines.append(f"| {row['preset']} | {row['bump']:g} | "
                         + " | ".join(f"{v:.4f}" for v in values)
                         + f" | {row['noise'][shade]:.4f} | {paper:.2f}{marks[0]} "
                         + f"| {point:.2f}{marks[1]} |")
        lines.append("")
    lines += ["seconds per frame (best of 2 after a warm-up):", "",
              "| preset | joint | layers (paper) | mipmap (bake made) | mipmap, first frame "
              "(with the bake) | mask alone |",
              "| --- | --- | --- | --- | --- | --- |"]
    for row in rows:
        t = row["seconds"]
        lines.append(f"| {row['preset']} | {t['joint']:.3f} | {t['layers']:.3f} "
                     f"| {t['mipmap']:.3f} | {t['mipmap, first frame']:.2f} "
                     f"| {t['mask alone']:.3f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    from stylize.benchmark.report import write_results
    from stylize.engine.model import parse_size
    from stylize.engine.renderer import Renderer
    from stylize.mesh.shading import MeshRenderer

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default=str(ROOT / "build" / "composite_mesh"))
    parser.add_argument("--preset", default=",".join(COMPOSITES))
    parser.add_argument("--bump", default="preset",
                        help="comma-separated bumps, 'preset' for the preset's own")
    parser.add_argument("--size", default="320x200")
    parser.add_argument("--spp", type=int, default=128)
    parser.add_argument("--no-thresholds", dest="thresholds", action="store_false",
                        help="skip the black-and-white threshold masks")
    args = parser.parse_args()
    size = parse_size(args.size, "--size")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    cases = args.preset.split(",")
    if args.thresholds:
        cases += [threshold_preset(name, at, out) for name, at in THRESHOLDS.items()]
    rows = []
    start = time.perf_counter()
    with Renderer() as renderer, MeshRenderer(renderer) as meshes:
        for name in cases:
            for bump in args.bump.split(","):
                row = measure(meshes, name, bump, size, args.spp)
                rows.append(row)
                print(f"{row['preset']:<13} bump {row['bump']:<6g} "
                      + "  ".join(f"{mode} {row[mode]['albedo']:.4f}/{row[mode]['lit']:.4f}"
                                  for mode in MODES)
                      + f"  noise {row['noise']['albedo']:.4f}/{row['noise']['lit']:.4f}  "
                      + "  ".join(f"{k} {v:.2f}s" for k, v in row["seconds"].items()),
                      flush=True)
    write_results(out, rows, markdown(rows), start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
