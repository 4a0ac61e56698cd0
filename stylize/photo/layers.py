"""The layer stack of a photo preset on the GPU: control maps from the photo, one filtered
noise render per layer, composited on a canvas (paper Fig. 9). No tone calibration, no fill
and no lines: :func:`stylize.photo.pipeline.stylize_photo` adds those around it, and
:mod:`.calibration` measures this stack's tone response.

Noise space: the output (W, H) covers uv = (0, 0, W/H, 1), so grid cells are square and a
preset's ``frequency`` is grid cells per image *height*; strokes keep their size relative to
the picture whatever its resolution. Every layer is rendered at the output resolution with
the analytic filter, so strokes that come out smaller than a pixel (a high frequency on a
small output) turn into their mean colour instead of aliasing.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..engine.renderer import TILE, Renderer
from . import analysis, tone
from .compose import base_canvas, composite_layer, residual
from .maps import PhotoAnalysis, layer_controls, target_tone
from .style import photo_uv


def output_photo(rgb: np.ndarray, work: PhotoAnalysis,
                 size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(photo, target): the photo at the output size with the drive tone of ``work`` (what
    the canvas and the residual compare against) and its target tone. Both are made at the
    output's resolution, so that an output larger than the working image keeps the photo's
    fine tone."""
    width, height = size
    same = (width, height) == (rgb.shape[1], rgb.shape[0])
    photo = rgb if same else analysis.resize_map(rgb, (width, height))
    target = target_tone(photo, work.style, pixel_scale=height / work.size[1])
    # The drive tone and the toning are per pixel: a band at a time, their temporaries are a
    # band's (about 40 bytes a pixel for the whole image at once).
    toned = np.empty(photo.shape, dtype=np.float32)
    rows = band_rows(width)
    for y in range(0, height, rows):
        band = target[y:y + rows]
        drive = work.curve.drive(band) if work.curve is not None else band
        toned[y:y + rows] = tone.with_tone(photo[y:y + rows], drive)
    return toned, target


def band_rows(width: int) -> int:
    """Rows of one band of a layer's render: about a tile's pixels (1024² / width, at most a
    tile's height), so that a layer's render costs a band's memory, not the image's."""
    return max(1, min(TILE, TILE * TILE // max(1, width)))


def progress_steps(size: tuple[int, int], layers: int) -> int:
    """Steps the progress of a photo counts: one per tile of every layer (as
    ``Renderer.render_texture_bands`` reports its tiles, bands of :func:`band_rows`)."""
    width, height = size
    return layers * math.ceil(width / TILE) * math.ceil(height / band_rows(width))


def render_layers(
    renderer: Renderer,
    work: PhotoAnalysis,
    photo: np.ndarray,
    control: np.ndarray | None = None,
    mapping: dict[str, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """The canvas with every layer of ``work.style`` laid on it, (H, W, 3) float32 linear RGB
    of ``photo``'s size (the output photo, :func:`output_photo`). Each layer is rendered
    and laid a band of :func:`band_rows` rows at a time."""
    style = work.style
    height, width = photo.shape[:2]
    uv = photo_uv(width, height)
    canvas = base_canvas(photo, style, height / style.noise[0].frequency)
    layers = len(style.layers)
    steps = progress_steps((width, height), 1)
    for index, (layer, noise) in enumerate(zip(style.layers, style.noise, strict=True)):
        if progress is not None:
            # Also a point where a caller may stop the job (the server's cancellation): the
            # analysis below (structure, lines) runs long on a large photo before any tile.
            progress(index * steps, layers * steps)
        missed = (residual(photo, canvas, height / noise.frequency)
                  if layer.density == "residual" else None)
        maps = layer_controls(work, layer, noise, index, control, mapping, missed)
        if progress is not None:
            progress(index * steps, layers * steps)

        def report(done: int, total: int, index: int = index) -> None:
            if progress is not None:
                progress(index * total + done, layers * total)

        # Compositing is per pixel, so each band of the render is laid on its rows of the
        # canvas as it comes: the same pixels as the whole render's, a band's memory.
        rows = band_rows(width)
        for y, band in renderer.render_texture_bands(
                noise, size=(width, height), uv=uv, band_rows=rows,
                filter=noise.filter or "analytic", controls=maps, progress=report):
            canvas[y:y + rows] = composite_layer(canvas[y:y + rows], band, noise.background,
                                                 layer, noise.frequency)
    return canvas
