"""Regenerate samples/textures/before_after.png (run from the repo root):

    .venv/bin/python scripts/make_texture_before_after.py

The four textures remade as composites (bubbles, leopard, terrazzo, weave), before and after,
at the gallery's size (384², uv 0..1): the left column is samples/textures/before/NAME.png, the
old spot-noise presets' renders kept as committed images (those presets are gone); the right
column renders the bundled preset now. Below each pair, a 96² crop of both at 4x.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stylize import Renderer, load_preset
from stylize.cli.commands.gallery import labelled
from stylize.engine.composite_render import render_composite
from stylize.io.images import read_image, write_image

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "samples" / "textures"
NAMES = ("bubbles", "leopard", "terrazzo", "weave")
SIZE = 384
CROP = (100, 196)  # rows and columns of the zoomed 96² crop


def zoomed(image: np.ndarray) -> np.ndarray:
    crop = image[CROP[0]:CROP[1], CROP[0]:CROP[1]]
    return np.repeat(np.repeat(crop, 4, axis=0), 4, axis=1)


def main() -> None:
    rows = []
    with Renderer() as renderer:
        for name in NAMES:
            before = read_image(OUT / "before" / f"{name}.png").pixels[..., :3]
            after = render_composite(renderer, load_preset(name), (SIZE, SIZE)).albedo
            rows.append(np.hstack([labelled(before, f"{name}: before"),
                                   labelled(after, f"{name}: after"),
                                   labelled(zoomed(before), "before, 4x"),
                                   labelled(zoomed(after), "after, 4x")]))
    write_image(OUT / "before_after.png", np.vstack(rows))


if __name__ == "__main__":
    main()
