"""Regenerate the engine's sample pictures in samples/ (run from the repo root):

    .venv/bin/python scripts/make_texture_samples.py

- samples/textures/NAME.png: every bundled texture preset (`stylize gallery`);
- samples/filtering.png: one zoomed-out view three ways, as in the paper's Fig. 2: point
  sampled (Pavie et al.), analytic filter (this engine), and the brute-force reference (8x8
  supersampled, Gaussian pixel filter σ = 0.5 pixel).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from stylize import Renderer, load_preset
from stylize.cli.commands.gallery import labelled
from stylize.io.images import write_image

ROOT = Path(__file__).resolve().parent.parent


def filtering_figure(renderer: Renderer, name: str, size: int, span: float) -> np.ndarray:
    preset = load_preset(name)
    uv = (0.0, 0.0, span, span)
    point = renderer.render_texture(preset, size=(size, size), uv=uv, filter="none").albedo
    analytic = renderer.render_texture(preset, size=(size, size), uv=uv).albedo
    reference = renderer.render_texture_reference(preset, size=(size, size), uv=uv).albedo
    return np.hstack([labelled(point, f"{name}: point sampled"),
                      labelled(analytic, "analytic filter"),
                      labelled(reference, "reference 64 spp")])


def main() -> None:
    subprocess.run([sys.executable, "-m", "stylize", "gallery", str(ROOT / "samples/textures"),
                    "--size", "384", "--no-photos"], check=True)
    with Renderer() as renderer:
        rows = [filtering_figure(renderer, "fiber", 256, 6.0),
                filtering_figure(renderer, "hive", 256, 14.0)]
    write_image(ROOT / "samples/filtering.png", np.vstack(rows))


if __name__ == "__main__":
    main()
