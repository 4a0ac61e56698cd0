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
    drive = work.curve.drive(target) if work.curve is not None else target
    return tone.with_tone(photo, drive), target


def progress_steps(size: tuple[int, int], layers: int) -> int:
    """Steps the progress of a photo counts: one per tile of every layer (as
    ``Renderer.render_texture`` reports its tiles)."""
    width, height = size
    return layers * math.ceil(width / TILE) * math.ceil(height / TILE)


def render_layers(
    renderer: Renderer,
    work: PhotoAnalysis,
    photo: np.ndarray,
    control: np.ndarray | None = None,
    mapping: dict[str, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """The canvas with every layer of ``work.style`` laid on it, (H, W, 3) float32 linear RGB
    of ``photo``'s size (the output photo, :func:`output_photo`)."""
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

        result = renderer.render_texture(noise, size=(width, height), uv=uv,
                                         filter=noise.filter or "analytic", controls=maps,
                                         progress=report)
        canvas = composite_layer(canvas, result, noise.background, layer, noise.frequency)
    return canvas
