"""A whole clip through one renderer: frames in, stylized frames out, in order.

``flow="none"`` stylizes each frame as a photo (:func:`stylize.photo.stylize_photo`: the
strokes stay where the screen puts them); ``flow="auto"`` keeps the strokes on what moves
(:class:`.coherent.CoherentStylizer`). Either way the GL context, the compiled programs and
the measured tone curve are made once for the clip.

Example:

>>> from stylize import load_preset
>>> from stylize.io.images import read_image
>>> from stylize.video.pipeline import ClipStylizer
>>> from stylize.video.synthetic import MOTIONS, synthetic_clip, warping_error
>>> chelsea = read_image("samples/photos/chelsea.png").rgb()
>>> frames, *motion = synthetic_clip(chelsea, (48, 32), 3, MOTIONS["pan"])  # flows, masks
>>> for flow in ("auto", "none"):  # strokes that follow the pan, or stay on the screen
...     with ClipStylizer(renderer, load_preset("stipple"), (48, 32), flow) as stylizer:
...         print(flow, round(warping_error([stylizer.stylize(f) for f in frames], *motion), 3))
auto 0.004
none 0.026
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..engine.model import Preset
from ..engine.renderer import Renderer
from .coherent import CoherentStylizer


class ClipStylizer:
    """Stylizes the frames of one clip, (W, H) = ``size`` each, in order."""

    def __init__(self, renderer: Renderer, preset: Preset, size: tuple[int, int],
                 flow: str = "auto"):
        self.renderer = renderer
        self.preset = preset
        self.size = size
        self.flow = flow
        self._coherent = CoherentStylizer(renderer, preset, size) if flow == "auto" else None

    def release(self) -> None:
        if self._coherent is not None:
            self._coherent.release()

    def __enter__(self) -> ClipStylizer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def stylize(self, rgb: np.ndarray) -> np.ndarray:
        if self._coherent is not None:
            return self._coherent.stylize(rgb)
        from ..photo import stylize_photo

        return stylize_photo(self.renderer, rgb, self.preset, size=self.size)

    def skip(self, rgb: Callable[[], np.ndarray]) -> None:
        """A frame a resumed run already wrote: the coherent layers still follow it (its
        pixels are decoded only then); screen-fixed frames need nothing."""
        if self._coherent is not None:
            self._coherent.skip(rgb())
