"""Regenerate the before/after pictures in samples/photo/ from the photos in samples/photos/.

    .venv/bin/python samples/photo/make_photo_samples.py

For every photo preset, ``PRESET.jpg``: each of its two photos at its own size, the photo on
the left and the stylized result on the right. ``overview.jpg``: the astronaut's face
(a 256-pixel crop of the full-size results) in every preset, the photo first.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from stylize.cli.commands.gallery import labelled
from stylize.engine.presets import load_preset
from stylize.engine.renderer import Renderer
from stylize.io.images import read_image, write_image
from stylize.photo import stylize_photo

HERE = Path(__file__).resolve().parent
PHOTOS = HERE.parent / "photos"
PAIRS = {
    "painterly": ("astronaut.png", "coffee.png"),
    "stipple": ("chelsea.png", "astronaut.png"),
    "hatching": ("chelsea.png", "coffee.png"),
    "mosaic": ("rocket.jpg", "coffee.png"),
    "pointillism": ("chelsea.png", "coffee.png"),
    "sketch": ("astronaut.png", "coffee.png"),
}
FACE = (slice(0, 256), slice(96, 352))  # rows, columns of astronaut.png


def sheet(rows: list[np.ndarray]) -> np.ndarray:
    """Rows of different widths, left-aligned on a dark ground."""
    width = max(r.shape[1] for r in rows)
    padded = [np.pad(r, ((0, 8), (0, width - r.shape[1]), (0, 0)), constant_values=0.02)
              for r in rows]
    return np.vstack(padded)


def main() -> int:
    photos = {name: read_image(PHOTOS / name).rgb() for name in
              sorted({n for pair in PAIRS.values() for n in pair})}
    faces: dict[str, np.ndarray] = {}
    with Renderer() as renderer:
        for preset_name, names in PAIRS.items():
            preset = load_preset(preset_name)
            rows = []
            for name in names:
                start = time.perf_counter()
                result = stylize_photo(renderer, photos[name], preset)
                print(f"{preset_name:12s} {name:14s} {time.perf_counter() - start:6.1f} s",
                      file=sys.stderr)
                rows.append(np.hstack([photos[name], result]))
                if name == "astronaut.png":
                    faces[preset_name] = result[FACE]
            write_image(HERE / f"{preset_name}.jpg", sheet(rows))
        for preset_name in PAIRS:
            if preset_name not in faces:
                faces[preset_name] = stylize_photo(renderer, photos["astronaut.png"],
                                                   load_preset(preset_name))[FACE]
    tiles = [labelled(photos["astronaut.png"][FACE], "photo")]
    tiles += [labelled(faces[name], name) for name in PAIRS]
    write_image(HERE / "overview.jpg", np.hstack(tiles))
    print(f"wrote {len(PAIRS)} sheets and overview.jpg to {HERE}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
