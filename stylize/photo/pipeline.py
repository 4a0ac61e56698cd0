"""Stylize a photograph with a photo preset: the preset's layer stack
(:mod:`stylize.photo.layers`) driven through its measured tone response
(:mod:`stylize.photo.calibration`), then ink where the strokes cannot reach the photo's
darkest tones (:func:`stylize.photo.compose.ink_fill`) and the preset's line drawing
(:mod:`stylize.photo.lines`) and the photo's thin, faint lines (:mod:`stylize.photo.fine`)
over everything; the photo's blacks stay its own (:func:`stylize.photo.compose.keep_black`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..engine.renderer import Renderer
from .analysis import resize_map
from .calibration import tone_curve
from .compose import ink_fill, ink_lines, keep_black
from .fine import fine_layer
from .layers import band_rows, output_photo, progress_steps, render_layers
from .maps import PhotoAnalysis, check_mapping, checked_photo
from .style import photo_style
from .tone import tone_of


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

    Example:

    >>> import numpy as np
    >>> from stylize import load_preset
    >>> from stylize.photo import stylize_photo
    >>> photo = np.linspace(0, 1, 16 * 24 * 3, dtype=np.float32).reshape(16, 24, 3)
    >>> out = stylize_photo(renderer, photo, load_preset("stipple"), size=(12, 8))
    >>> out.shape, out.dtype
    ((8, 12, 3), dtype('float32'))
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
    steps = progress_steps((width, height), len(style.layers))

    def stage(done: int) -> None:
        # Progress between stages is also where a caller may stop the job.
        if progress is not None:
            progress(done, steps)

    stage(0)
    curve = tone_curve(renderer, style, height) if style.tone == "calibrated" else None
    stage(0)
    work = PhotoAnalysis(rgb, style, curve=curve)
    photo, target = output_photo(rgb, work, (width, height))
    canvas = render_layers(renderer, work, photo, control, mapping, progress)
    lines = style.lines is not None and style.lines.strength > 0
    if lines:
        stage(steps)
    canvas = finished(canvas, photo, target, work, curve, lines)
    # The photo as it is, before levels, sharpening and the drive tone: its lines and its
    # blacks as they are.
    source = rgb if (width, height) == (rgb.shape[1], rgb.shape[0]) else resize_map(
        rgb, (width, height))
    source_tone = tone_of(source)
    if style.fine > 0:
        canvas = fine_layer(canvas, source_tone, style.fine)
    return keep_black(canvas, source, source_tone)


def finished(canvas: np.ndarray, photo: np.ndarray, target: np.ndarray, work: PhotoAnalysis,
             curve, lines: bool) -> np.ndarray:
    """The canvas with the ink fill and the line drawing laid on it, in place, a band of rows
    at a time, so that their temporaries are a band's.

    The fill judges the canvas' tone blurred over a grid cell (sigma = pixels per cell), so
    each band is computed on a window reaching ``reach`` rows beyond it, past the Gaussian's
    support (OpenCV's float kernel spans 4 sigma each side, plus a row of rounding): its rows
    are then those of the whole image. A band's result is laid only after the next band has
    been computed from the canvas as it was, which needs bands at least ``reach`` tall.
    """
    style = work.style
    height, width = canvas.shape[:2]
    fill = style.fill > 0 and curve is not None
    if not fill and not lines:
        return canvas
    coverage = None
    if lines:
        coverage = work.contours
        if coverage.shape != (height, width):
            coverage = resize_map(coverage, (width, height))
    reach = math.ceil(4.0 * height / style.noise[0].frequency) + 2 if fill else 0
    rows = max(band_rows(width), reach)
    pending = None
    for y in range(0, height, rows):
        low, high = max(0, y - reach), min(height, y + rows + reach)
        part = canvas[low:high]
        if fill:
            part = ink_fill(part, photo[low:high], target[low:high], style, curve.darkest,
                            height)
        part = part[y - low:y - low + rows]
        if lines:
            part = ink_lines(part, coverage[y:y + rows], style.lines)
        if pending is not None:
            canvas[pending[0]:pending[0] + rows] = pending[1]
        pending = (y, part)
    canvas[pending[0]:pending[0] + rows] = pending[1]
    return canvas
