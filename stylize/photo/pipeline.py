"""Stylize a photograph with a photo preset: the preset's layer stack
(:mod:`stylize.photo.layers`) driven through its measured tone response
(:mod:`stylize.photo.calibration`), then ink where the strokes cannot reach the photo's
darkest tones (:func:`stylize.photo.compose.ink_fill`) and the preset's line drawing
(:mod:`stylize.photo.lines`) and the photo's thin, faint lines (:mod:`stylize.photo.fine`)
over everything; the photo's blacks stay its own (:func:`stylize.photo.compose.keep_black`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..engine.renderer import Renderer
from .analysis import resize_map
from .calibration import tone_curve
from .compose import ink_fill, ink_lines, keep_black
from .fine import fine_layer
from .layers import output_photo, progress_steps, render_layers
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
    if style.fill > 0 and curve is not None:
        canvas = ink_fill(canvas, photo, target, style, curve.darkest, height)
    if style.lines is not None and style.lines.strength > 0:
        stage(steps)
        canvas = ink_lines(canvas, work.contours, style.lines)
    # The photo as it is, before levels, sharpening and the drive tone: its lines and its
    # blacks as they are.
    source = rgb if (width, height) == (rgb.shape[1], rgb.shape[0]) else resize_map(
        rgb, (width, height))
    source_tone = tone_of(source)
    if style.fine > 0:
        canvas = fine_layer(canvas, source_tone, style.fine)
    return keep_black(canvas, source, source_tone)
