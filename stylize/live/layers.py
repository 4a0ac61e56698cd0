"""The layers a :class:`~stylize.live.postprocess.FramePostProcessor` draws: a preset's photo
style read for live frames (which controls each layer takes, and how ``live_controls.frag``
numbers them), and the calibrated tone table that drives them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import StylizeError
from ..engine.control_maps import (
    FLAG_COLOR,
    FLAG_DENSITY,
    FLAG_RANDOMNESS,
    FLAG_ROTATION,
    FLAG_SCALE,
)
from ..engine.kernel_pack import KernelPack, pack_kernel
from ..engine.model import Preset
from ..engine.renderer import Renderer
from ..photo.calibration import tone_curve
from ..photo.style import LayerStyle, PhotoStyle

DETAIL_REFERENCE = 0.1
"""RMS gradient of L*/100 per control texel that counts as full detail (``detail`` 1). A photo
normalises by its own 95th percentile (:func:`stylize.photo.cues.detail_scale`); a frame
cannot afford that per frame, so this is a typical value: the 95th percentiles of the sample
photographs at half resolution, with the live tensor blur, are 0.08 to 0.15."""

ROTATION_CODES = {"none": 0, "structure": 1}
SCALE_CODES = {"none": 0, "detail": 1}
# "residual" (where the canvas so far misses the photo) would need the canvas read back per
# layer; live frames use "detail" for it, which is where the coarse layers miss most.
DENSITY_CODES = {"none": 0, "darkness": 1, "lightness": 2, "detail": 3, "residual": 3}
RANDOMNESS_CODES = {"none": 0, "coherence": 1}
COLOR_CODES = {"preset": 0, "photo": 1}
SCALE_FROM_DEPTH = 2
DRIVE_STEPS = 16
"""live_controls.frag's LIVE_DRIVE_STEPS: the drive table holds tones k/16, k = 0..16."""
def drive_table(renderer: Renderer, style: PhotoStyle, height: int) -> np.ndarray | None:
    """The calibrated drive tone at display tones k/16 (the photo pipeline's tone curve for
    frames ``height`` pixels tall), or None when the style's tone is not calibrated."""
    if style.tone != "calibrated":
        return None
    curve = tone_curve(renderer, style, height)
    return curve.drive(np.linspace(0.0, 1.0, DRIVE_STEPS + 1)).astype(np.float32)


@dataclass(frozen=True)
class LiveLayer:
    """One layer of the preset's photo style as live frames draw it: its style, its noise and
    that noise's kernel pack, the control flags it sets and its largest impulse scale."""

    style: LayerStyle
    noise: Preset
    pack: KernelPack
    flags: int
    scale_max: float


def live_layer(style: LayerStyle, noise: Preset, where: str) -> LiveLayer:
    """The :class:`LiveLayer` of one photo-style layer; a control live frames cannot compute
    (``residual`` density is read as ``detail``; others are refused) names ``where``."""
    if style.density not in DENSITY_CODES:
        raise StylizeError(f"{where}.density: {style.density!r} is not available for live "
                           f"frames (use {', '.join(DENSITY_CODES)})")
    flags = ((FLAG_ROTATION if style.rotation != "none" else 0)
             | (FLAG_SCALE if style.scale != "none" else 0)
             | (FLAG_DENSITY if style.density != "none" else 0)
             | (FLAG_RANDOMNESS if style.randomness != "none" else 0)
             | (FLAG_COLOR if style.color == "photo" else 0))
    largest = max(style.scale_range) if style.scale != "none" else 1.0
    scale_max = noise.scale * 2.0**noise.scale_randomness * largest
    return LiveLayer(style, noise, pack_kernel(noise), flags, scale_max)
