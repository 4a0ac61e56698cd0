"""Regenerate samples/photo/faint.jpg: faint thin structure and a dark surround, as the photo
presets draw them, beside OpenCV's pencil sketch.

    .venv/bin/python scripts/make_faint_photos.py      # the pictures, if missing
    .venv/bin/python samples/photo/make_faint_samples.py

One row per picture (``samples/photos/faint/cracks.jpg``, ``veins.jpg`` and
``samples/photos/surround/circle.jpg``): the picture, ``cv2.pencilSketch`` (as
``stylize evaluate photos`` runs it), ``hatching`` without its fine layer
(``photo.fine=0``, as it was drawn before the layer), then ``hatching``, ``stipple`` and
``sketch``, each labelled with its faint-structure correlation.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from stylize.cli.commands.gallery import labelled
from stylize.engine.presets import load_preset
from stylize.engine.renderer import Renderer
from stylize.io.images import read_image, srgb_decode, write_image
from stylize.photo import evaluation as ev
from stylize.photo import stylize_photo

HERE = Path(__file__).resolve().parent
PHOTOS = HERE.parent / "photos"
PICTURES = ("faint/cracks.jpg", "faint/veins.jpg", "surround/circle.jpg")
LOOKS = (("hatching, fine 0", "hatching", ["photo.fine=0"]), ("hatching", "hatching", []),
         ("stipple", "stipple", []), ("sketch", "sketch", []))


def main() -> int:
    rows = []
    with Renderer() as renderer:
        for name in PICTURES:
            rgb = read_image(PHOTOS / name).rgb()
            photo8 = ev.to_srgb8(rgb)
            sketch8 = ev.OPENCV_FILTERS["cv2.pencilSketch"](photo8)
            tiles = [labelled(rgb, Path(name).stem),
                     labelled(srgb_decode(sketch8.astype(np.float32) / 255.0),
                              f"pencilSketch {ev.photo_metrics(photo8, sketch8).faint:.2f}")]
            for title, preset, overrides in LOOKS:
                out = stylize_photo(renderer, rgb, load_preset(preset, overrides))
                faint = ev.photo_metrics(photo8, ev.to_srgb8(out)).faint
                tiles.append(labelled(out, f"{title} {faint:.2f}"))
            # Half size, area-averaged: the strokes become their tone, the lines stay.
            rows.append(np.hstack([cv2.resize(tile, (tile.shape[1] // 2, tile.shape[0] // 2),
                                              interpolation=cv2.INTER_AREA) for tile in tiles]))
    write_image(HERE / "faint.jpg", np.vstack(rows))
    print(f"wrote {HERE / 'faint.jpg'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
