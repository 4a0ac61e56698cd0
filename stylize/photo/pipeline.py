"""Stylize a photograph with a photo preset (paper Fig. 9): control maps from the photo, one
filtered noise render per layer, composited on a canvas.

Noise space: the output (W, H) covers uv = (0, 0, W/H, 1), so grid cells are square and a
preset's ``frequency`` is grid cells per image *height*; strokes keep their size relative to
the picture whatever its resolution. Every layer is rendered at the output resolution with
the analytic filter, so strokes that come out smaller than a pixel (a high frequency on a
small output) turn into their mean colour instead of aliasing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import StylizeError
from ..model import Preset
from ..renderer import Renderer
from . import analysis
from .compose import base_canvas, composite_layer, residual
from .maps import PhotoAnalysis, check_mapping, checked_photo, layer_controls
from .style import photo_style, photo_uv


def stylize_photo(
    renderer: Renderer,
    rgb: np.ndarray,
    preset: Preset,
    control: np.ndarray | None = None,
    mapping: dict[str, str] | None = None,
    size: tuple[int, int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """The stylized photo as (H, W, 3) float32 linear RGB.

    Args:
        renderer: the GPU owner (its context must be current on this thread).
        rgb: (H, W, 3) linear RGB, row 0 at the top.
        preset: a preset; its ``"photo"`` section (``Preset.extra["photo"]``) says how the
            photo drives the noise (an absent section: the noise's own colours over white,
            with strokes along the photo's structure).
        control: an optional (H', W', C) control image (values as stored, 0..1), stretched
            over the output; ``mapping`` says which channel drives what, e.g.
            ``{"rotation": "B", "density": "G", "randomness": "A"}`` (see
            :mod:`stylize.photo.maps`).
        size: output (W, H); default the photo's size.
        progress: called with (done, total) as tiles of every layer finish.
    """
    style = photo_style(preset)
    rgb = checked_photo(rgb)
    if mapping:
        check_mapping(mapping)
        if control is None:
            raise StylizeError("a mapping needs a control image (--control IMAGE)")
    width, height = (int(v) for v in size) if size else (rgb.shape[1], rgb.shape[0])
    if width < 1 or height < 1:
        raise StylizeError(f"size: {width}x{height} has no pixels")
    same = (width, height) == (rgb.shape[1], rgb.shape[0])
    photo = rgb if same else analysis.resize_map(rgb, (width, height))
    work = PhotoAnalysis(rgb, style)
    uv = photo_uv(width, height)
    canvas = base_canvas(photo, style, height / style.noise[0].frequency)
    layers = len(style.layers)
    for index, (layer, noise) in enumerate(zip(style.layers, style.noise, strict=True)):
        missed = (residual(photo, canvas, height / noise.frequency)
                  if layer.density == "residual" else None)
        maps = layer_controls(work, layer, noise, index, control, mapping, missed)

        def report(done: int, total: int, index: int = index) -> None:
            if progress is not None:
                progress(index * total + done, layers * total)

        result = renderer.render_texture(noise, size=(width, height), uv=uv,
                                         filter=noise.filter or "analytic", controls=maps,
                                         progress=report)
        canvas = composite_layer(canvas, result, noise.background, layer, noise.frequency)
    return canvas
