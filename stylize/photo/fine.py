"""Thin, faint structure (cracks, hair, twigs, leaf veins, pencil writing): lines a few pixels
wide at a few per cent of contrast, which the layers lose because their density follows a
tone seen at a stroke's scale and their strokes' own texture is far stronger than the lines.
Plain NumPy and OpenCV.

The lines are found by their *thin-structure response*: the white top-hat minus the black
top-hat of the tone (grey opening and closing with an ellipse :data:`SIDE` pixels across at
512 px; Serra 1982, "Image analysis and mathematical morphology"), positive on light lines
narrower than the ellipse, negative on dark ones, zero on smooth ground and on broad shapes.
``stylize evaluate photos`` measures how much of it a result keeps
(:func:`stylize.photo.evaluation.faint_structure`).

:func:`fine_layer` draws it over the canvas: the response less the photo's own grain (a few
robust deviations of it), raised so that a line of :data:`FULL` contrast or more is drawn with
the style's ``fine`` contrast, and made zero-mean (less its blur over :data:`HALO` pixels):
a dark line gets a light rim about as wide as itself, so the tone seen from a little way off,
which the tone calibration holds, does not move.
Strong lines (above :data:`FAINT`) are left to the layers, which draw them already.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..io.images import srgb_decode, srgb_encode
from .tone import tone_of, with_tone

SIGMA = 1.0
"""Pixels at 512 px: the response is taken on the tone smoothed by this much, so that the
single-pixel grain of a photo (and of JPEG) is not taken for lines."""
SIDE = 9
"""Pixels across the top-hats' ellipse at 512 px: lines up to about 8 px wide count as thin,
broad shapes and tone areas do not."""
FULL = 0.02
"""Contrast of the response (tone units, 0..1) at and above which a line is drawn at the
style's full ``fine`` contrast: faint lines of 2-12 % all read alike (3 % was tried: hair
under ``sketch`` scored 0.41 on the evaluation's faint measure instead of 0.45)."""
FAINT, STRONG = 0.12, 0.25
"""Response (tone units) up to which a line counts as faint, and at which the layer has faded
out: the faint lines a stroke texture hides are those of 3-12 % contrast."""
GRAIN = 2.0
"""Robust deviations (1.4826 x the median absolute deviation) of the response taken as the
photo's grain and left out: thin lines are sparse, so the median deviation is the ground's."""
HALO = 2.5
"""Pixels at 512 px: the blur the layer's mean is taken over, a rim about as wide as the line
beside it. Narrower than the scale tone is seen at (the evaluation's blur of 4 px), so seen
from a little way off the rim and its line cancel; wider rims (4 px was tried) turn a
textured photo's blurred structure into a band-pass copy of itself (hatching on the
astronaut: SSIM 0.79 instead of 0.82)."""
DARK = 0.04
"""Photo tone below which the surround is black: the layer never lightens it (a vignette's or
a field of view's black stays black, with no rim of the halo)."""


def scale_of(size: tuple[int, int]) -> float:
    """The layer's spatial parameters are set at 512 px and scale with the picture's longer
    side, so a line is found at any output size."""
    return max(size) / 512.0


def thin_structure(grey: np.ndarray, sigma: float = SIGMA, side: int = SIDE) -> np.ndarray:
    """The signed thin-structure response of a grey image (float32, in its units): white
    top-hat minus black top-hat of the grey smoothed by ``sigma`` pixels, with an ellipse of
    ``side`` pixels (odd, at least 3). A line of contrast c narrower than the ellipse on a flat
    ground answers about ±c along it and 0 beside it."""
    smooth = np.asarray(grey, dtype=np.float32)
    if sigma > 0:
        smooth = cv2.GaussianBlur(smooth, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    side = max(3, int(side) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (side, side))
    white = cv2.morphologyEx(smooth, cv2.MORPH_TOPHAT, kernel, borderType=cv2.BORDER_REFLECT)
    black = cv2.morphologyEx(smooth, cv2.MORPH_BLACKHAT, kernel, borderType=cv2.BORDER_REFLECT)
    return (white - black).astype(np.float32)


def fine_lines(photo_tone: np.ndarray, contrast: float) -> np.ndarray:
    """The photo's faint thin lines above its grain, signed, at ``contrast`` (0..1 of tone;
    lines below :data:`FULL` fade in proportion, lines above :data:`FAINT` fade out), H x W
    float32."""
    photo_tone = np.asarray(photo_tone, dtype=np.float32)
    scale = scale_of(photo_tone.shape[::-1])
    response = thin_structure(photo_tone, SIGMA * scale, round(SIDE * scale))
    deviation = 1.4826 * float(np.median(np.abs(response - np.median(response))))
    strength = np.abs(response)
    lines = np.sign(response) * np.clip((strength - GRAIN * deviation) / FULL, 0.0, 1.0)
    # Strong lines the layers draw by themselves (the eye and the tone calibration see them):
    # the layer fades out above FAINT, so a photo's contours are not drawn twice.
    lines *= np.clip((STRONG - strength) / (STRONG - FAINT), 0.0, 1.0)
    return (lines * np.float32(contrast)).astype(np.float32)


def fine_detail(photo_tone: np.ndarray, canvas_tone: np.ndarray, contrast: float,
                ceiling: np.ndarray | float = 1.0) -> np.ndarray:
    """The linear luminance to add to a canvas of tone ``canvas_tone`` (H, W float32,
    zero-mean at :data:`HALO`'s scale): :func:`fine_lines` added to the canvas' tone, less
    their blur.

    A dark line's light rim has only the canvas' headroom below white to go into (and a light
    line's dark rim its tone above black); where the lines would need more, to keep the mean
    they are drawn fainter, by the ratio of the room to the need, both seen at the halo's
    scale. Dense faint writing on white paper is drawn lighter rather than turned grey.
    ``ceiling`` is the lightest tone each pixel can take (1, or less for a saturated colour
    whose hue is kept)."""
    lines = fine_lines(photo_tone, contrast)
    halo = HALO * scale_of(lines.shape[::-1])

    def mean(x: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(x, (0, 0), halo, borderType=cv2.BORDER_REFLECT)

    canvas_tone = np.asarray(canvas_tone, dtype=np.float32)
    room = np.maximum(ceiling - canvas_tone, 0.0)
    # A line goes no further than black or white: a clipped line would leave its halo's
    # lightness (or darkness) unbalanced.
    dark = np.minimum(np.maximum(-lines, 0.0), canvas_tone)
    light = np.minimum(np.maximum(lines, 0.0), room)
    # The halo of a dark line lightens about mean(dark) of the ground around it.
    fit_dark = np.minimum(1.0, mean(room) / np.maximum(mean(dark), 1e-6))
    fit_light = np.minimum(1.0, mean(canvas_tone) / np.maximum(mean(light), 1e-6))
    lines = light * fit_light - dark * fit_dark
    # The rim balances the line in linear light, where neighbouring pixels mix as the eye
    # (and a blur of linear RGB) mixes them; balanced in sRGB tone, a line and its rim would
    # come out lighter on average, srgb_decode being convex.
    current = srgb_decode(np.clip(canvas_tone, 0.0, 1.0))
    lines = srgb_decode(np.clip(canvas_tone + lines, 0.0, 1.0)) - current
    detail = lines - mean(lines)
    # A halo must not light a black surround: there the layer may only darken.
    detail = np.where(photo_tone < DARK, np.minimum(detail, 0.0), detail)
    return detail.astype(np.float32)


def fine_layer(canvas: np.ndarray, photo_tone: np.ndarray, contrast: float) -> np.ndarray:
    """The canvas (H, W, 3 linear RGB) with the photo's thin lines (:func:`fine_detail` of
    ``photo_tone``, the photo's tone at the canvas' size) added to its tone, each pixel's
    colour kept."""
    if contrast <= 0:
        return canvas
    tone = tone_of(canvas)
    # with_tone keeps each pixel's chromaticity, so the lightest it can make a colour is the
    # one whose largest channel reaches 1: Y / max(R, G, B). Rims stay below it, or a
    # saturated red's would be clipped darker than meant and leave its line unbalanced.
    brightest = np.max(np.asarray(canvas, dtype=np.float32), axis=2)
    ceiling = srgb_encode(np.clip(srgb_decode(tone) / np.maximum(brightest, 1e-6), 0.0, 1.0))
    detail = fine_detail(photo_tone, tone, contrast, ceiling)
    wanted = np.clip(srgb_decode(tone) + detail, 0.0, 1.0)
    return with_tone(canvas, srgb_encode(wanted))
