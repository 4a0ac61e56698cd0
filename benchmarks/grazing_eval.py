"""Filtered normals at grazing angles: every bundled preset through ``stylize compare``'s
modes on the grazing plane, at two bumps.

    .venv/bin/python benchmarks/grazing_eval.py [-o build/grazing] [--preset A,B]
                                                [--bump 0.004,0.01] [--size 320x200] [--spp 128]

Per preset and bump: the lit RMSE (linear RGB, pixels fully covered in the reference) of one
point sample (``none``), the mipmapped bake, mean slopes (the paper's shading), the hidden
variance in one Gaussian lobe, the default two-part lobe and the same with the cross terms
between spots (``--slope-pairs``), beside the reference's own noise, and the seconds the default
and the pairs took. Composites are measured on their mask (the preset without its ``composite``
section): the mask's relief is what the filtered normals shade, and
``benchmarks/composite_mesh_eval.py`` measures the composites' layers. ``-o`` gets
``results.json`` and ``results.md`` (the table, goals marked: the default at most half the
mipmapped bake's and never above mean slopes'). The camera, light and uv scale are ``stylize
compare``'s defaults with ``--uv-scale 4``, as the README's figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

COLUMNS = ("none", "mipmap", "analytic_mean_slopes", "analytic_gaussian_lobe", "analytic",
           "analytic_spot_pairs")
HEADERS = ("none", "mipmap", "mean slopes", "one lobe", "two-part", "with pairs", "ref. noise",
           "two-part / mipmap", "seconds", "with pairs, seconds")


def measure(meshes, preset_name: str, bump: float, size, spp: int) -> dict:
    from dataclasses import replace

    from stylize.cli.command_line import build_parser
    from stylize.cli.commands.mesh import cli_mesh_job, load_scene_for
    from stylize.engine.model import preset_from_dict
    from stylize.mesh.comparison import compare
    from stylize.mesh.jobs import COMPARE_DEFAULTS

    args = build_parser().parse_args(
        ["compare", "plane", "-o", "unused.png", "--preset", preset_name, "--bump", str(bump),
         "--size", f"{size[0]}x{size[1]}", "--uv-scale", "4", "--quiet"])
    args.spp = None
    job = cli_mesh_job(args, COMPARE_DEFAULTS)
    if "composite" in job.preset.extra:
        mask = {key: value for key, value in job.preset.to_dict().items() if key != "composite"}
        job = replace(job, preset=preset_from_dict(mask))
    scene = load_scene_for(job, True)
    metrics = compare(meshes, scene, job.preset, job.settings.size, spp,
                      job.settings.shading).metrics
    row = {mode: metrics["modes"][mode]["lit_rmse"] for mode in COLUMNS}
    row.update(preset=preset_name, bump=bump, noise=metrics["reference_noise"]["lit"],
               seconds=metrics["modes"]["analytic"]["seconds"],
               pairs_seconds=metrics["modes"]["analytic_spot_pairs"]["seconds"])
    return row


def markdown(rows: list[dict]) -> str:
    lines = ["| preset | bump | " + " | ".join(HEADERS) + " |",
             "| --- | --- | " + " | ".join("---" for _ in HEADERS) + " |"]
    for row in rows:
        ratio = row["analytic"] / row["mipmap"]
        met = ratio <= 0.5 and row["analytic"] <= row["analytic_mean_slopes"]
        cells = [f"{row[mode]:.3f}" for mode in COLUMNS]
        cells[-2] = f"**{cells[-2]}**"
        cells += [f"{row['noise']:.3f}", f"{ratio:.2f}" + ("" if met else " (missed)"),
                  f"{row['seconds']:.2f}", f"{row['pairs_seconds']:.2f}"]
        lines.append(f"| {row['preset']} | {row['bump']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    from stylize.benchmark.report import write_results
    from stylize.engine.model import parse_size
    from stylize.engine.presets import bundled_preset_names
    from stylize.engine.renderer import Renderer
    from stylize.mesh.shading import MeshRenderer

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default=str(ROOT / "build" / "grazing"))
    parser.add_argument("--preset", help="comma-separated names (default: every bundled one)")
    parser.add_argument("--bump", default="0.004,0.01")
    parser.add_argument("--size", default="320x200")
    parser.add_argument("--spp", type=int, default=128)
    args = parser.parse_args()
    names = args.preset.split(",") if args.preset else bundled_preset_names()
    bumps = [float(b) for b in args.bump.split(",")]
    size = parse_size(args.size, "--size")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    start = time.perf_counter()
    with Renderer() as renderer, MeshRenderer(renderer) as meshes:
        for name in names:
            for bump in bumps:
                row = measure(meshes, name, bump, size, args.spp)
                rows.append(row)
                print(f"{name:<14} bump {bump:<6g} mipmap {row['mipmap']:.3f}  mean slopes "
                      f"{row['analytic_mean_slopes']:.3f}  one lobe "
                      f"{row['analytic_gaussian_lobe']:.3f}  two-part {row['analytic']:.3f}  "
                      f"with pairs {row['analytic_spot_pairs']:.3f}",
                      flush=True)
    write_results(out, rows, markdown(rows), start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
