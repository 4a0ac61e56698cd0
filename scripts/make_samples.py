"""Regenerate the engine's sample pictures in samples/ (run from the repo root):

    .venv/bin/python scripts/make_samples.py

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
from stylize.commands.gallery import labelled
from stylize.images import write_image

ROOT = Path(__file__).resolve().parent.parent


def downsample_matrix(small: int, factor: int, margin: int) -> np.ndarray:
    centres = (np.arange((small + 2 * margin) * factor) + 0.5) / factor - margin
    w = np.exp(-0.5 * ((centres[None, :] - (np.arange(small)[:, None] + 0.5)) / 0.5) ** 2)
    return w / w.sum(axis=1, keepdims=True)


def filtering_figure(renderer: Renderer, name: str, size: int, span: float) -> np.ndarray:
    preset = load_preset(name)
    factor, margin = 8, 3
    pixel = span / size
    uv = (0.0, 0.0, span, span)
    big = (size + 2 * margin) * factor
    uv_big = (-margin * pixel, -margin * pixel, span + margin * pixel, span + margin * pixel)
    point = renderer.render_texture(preset, size=(size, size), uv=uv, filter="none").albedo
    analytic = renderer.render_texture(preset, size=(size, size), uv=uv).albedo
    large = renderer.render_texture(preset, size=(big, big), uv=uv_big, filter="none").albedo
    w = downsample_matrix(size, factor, margin)
    reference = np.stack([w @ large[..., c] @ w.T for c in range(3)], -1)
    return np.hstack([labelled(point, f"{name}: point sampled"),
                      labelled(analytic, "analytic filter"),
                      labelled(reference, "reference 64 spp")])


def main() -> None:
    subprocess.run([sys.executable, "-m", "stylize", "gallery", str(ROOT / "samples/textures"),
                    "--size", "384", "--no-photos"], check=True)
    with Renderer() as renderer:
        rows = [filtering_figure(renderer, "fiber", 256, 6.0),
                filtering_figure(renderer, "weave", 256, 14.0)]
    write_image(ROOT / "samples/filtering.png", np.vstack(rows))


if __name__ == "__main__":
    main()
