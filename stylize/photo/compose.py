"""Laying a layer's filtered noise on the canvas (numpy; ``shaders/lib/photo.glsl`` is the same
arithmetic for live frames, and a test holds the two together).

The GPU filters only linear quantities: the albedo ``A = background + Σ w c g`` and the
height ``h = Σ w g`` (paper Eq. 4 with the footprint filter of Eq. 6). Everything nonlinear
happens after filtering, per pixel, on those filtered values:

* the stroke colour is the coverage-weighted mean colour of the spots, ``(A - background) / h``;
  where a footprint covers many spots it is their mean colour, so minified strokes keep their
  tone instead of aliasing;
* the coverage is ``α = 1 - exp(-opacity · h)`` (overlapping translucent strokes, Beer-Lambert);
  of a footprint that covers many spots it gives ``1 - exp(-opacity · mean h)``, a little more
  than the mean of α (Jensen), so very small strokes read slightly darker than large ones;
* impasto: the height's analytic slope (paper Eqs. 7-9) lights the stroke from the upper left.
"""

from __future__ import annotations

import numpy as np

from ..engine.texture_result import TextureResult
from ..io.images import srgb_encode
from .analysis import resize_map
from .maps import blur
from .style import LayerStyle, LineStyle, PhotoStyle
from .tone import fill_weight, tone_of

LIGHT = np.array([-1.0, -1.0, 2.0]) / np.sqrt(6.0)
"""Unit light direction for impasto, image axes (x right, y down, z toward the viewer): from
the upper left, 35 degrees above the canvas. Shading is n·L / L_z, 1 on flat paint."""

RESIDUAL_REFERENCE = 0.15
"""Colour distance (sRGB-encoded units, RMS over the channels) that counts as residual 1:
about a sixth of the range, a difference anyone sees."""

HEIGHT_EPSILON = 1e-6
"""Height under which the stroke colour is not divided out: α < opacity × 1e-6 there."""


def base_canvas(rgb: np.ndarray, style: PhotoStyle, pixels_per_cell: float) -> np.ndarray:
    """The canvas under the first layer: ``paper`` mixed with the photo, blurred by
    ``base_blur`` grid cells, in proportion ``base_photo``. ``rgb`` has the output's size."""
    height, width = rgb.shape[:2]
    paper = np.broadcast_to(np.asarray(style.paper, dtype=np.float32), (height, width, 3))
    if style.base_photo <= 0:
        return np.array(paper)
    photo = blur(rgb, style.base_blur * pixels_per_cell)
    return ((1.0 - style.base_photo) * paper + style.base_photo * photo).astype(np.float32)


def stroke_shading(dhdp_x: np.ndarray, dhdp_y: np.ndarray, strength: float) -> np.ndarray:
    """n·L / L_z with n = normalize(-α ∂h/∂x, -α ∂h/∂y, 1) (paper Eq. 9), slopes per cell."""
    nx, ny = -strength * dhdp_x, -strength * dhdp_y
    dot = (nx * LIGHT[0] + ny * LIGHT[1] + LIGHT[2]) / np.sqrt(nx * nx + ny * ny + 1.0)
    return np.maximum(dot / LIGHT[2], 0.0).astype(np.float32)


def composite_layer(
    canvas: np.ndarray,
    noise: TextureResult,
    background: tuple[float, float, float],
    layer: LayerStyle,
    frequency: float,
) -> np.ndarray:
    """The canvas with one layer laid on it; ``noise`` was rendered over uv = (0, 0, W/H, 1),
    so ∂h/∂p = (∂h/∂u) / frequency with p in grid cells."""
    height = np.maximum(noise.height, 0.0)[..., None]
    color = (noise.albedo - np.asarray(background, dtype=np.float32)) / np.maximum(
        height, HEIGHT_EPSILON)
    if layer.impasto > 0:
        shade = stroke_shading(noise.dhdu / frequency, noise.dhdv / frequency, layer.impasto)
        color = color * shade[..., None]
    alpha = 1.0 - np.exp(-layer.opacity * height)
    if layer.composite == "multiply":
        out = canvas * (1.0 - alpha + color * alpha)
    else:
        out = canvas * (1.0 - alpha) + color * alpha
    return out.astype(np.float32)


def residual(photo: np.ndarray, canvas: np.ndarray, pixels_per_cell: float) -> np.ndarray:
    """How far the canvas is from the photo, in [0, 1], averaged over about a grid cell: the
    RMS difference of their sRGB-encoded values (a perceptual scale) / RESIDUAL_REFERENCE."""
    difference = srgb_encode(photo) - srgb_encode(canvas)
    distance = np.sqrt(np.mean(np.square(difference), axis=2)).astype(np.float32)
    distance = blur(distance, pixels_per_cell)
    return np.clip(distance / RESIDUAL_REFERENCE, 0.0, 1.0).astype(np.float32)


def ink_fill(canvas: np.ndarray, photo: np.ndarray, target: np.ndarray, style: PhotoStyle,
             darkest: float, height: int) -> np.ndarray:
    """The canvas with ink laid in the gaps between strokes where the target tone is darker
    than the strokes reach (:func:`stylize.photo.tone.fill_weight`), times ``style.fill``.

    The ink is the first layer's colour, or, where that layer takes the photo's colours, the
    (drive-toned) photo itself at each pixel: not blurred, so that beside a highlight the
    dark gaps do not take its colour (a halo). The canvas' tone is judged over a grid cell,
    the scale at which strokes and gaps merge into a tone."""
    pixels_per_cell = height / style.noise[0].frequency
    if style.layers[0].color == "photo":
        ink = photo
        ink_tone = tone_of(ink)
    else:
        color = np.asarray(style.noise[0].color, dtype=np.float32)
        ink = np.broadcast_to(color, canvas.shape)
        ink_tone = float(tone_of(color.reshape(1, 1, 3))[0, 0])
    canvas_tone = blur(tone_of(canvas), pixels_per_cell)
    weight = style.fill * fill_weight(target, canvas_tone, ink_tone, darkest)
    weight = weight[..., None]
    return (canvas * (1.0 - weight) + ink * weight).astype(np.float32)


def ink_lines(canvas: np.ndarray, coverage: np.ndarray, lines: LineStyle) -> np.ndarray:
    """The canvas with the line drawing inked over it: ``coverage`` (any size, resized
    bilinearly to the canvas, which its anti-aliased edges allow) times ``lines.strength``."""
    height, width = canvas.shape[:2]
    if coverage.shape != (height, width):
        coverage = resize_map(coverage, (width, height))
    alpha = (lines.strength * np.clip(coverage, 0.0, 1.0))[..., None]
    color = np.asarray(lines.color, dtype=np.float32)
    return (canvas * (1.0 - alpha) + color * alpha).astype(np.float32)


BLACK_LOW, BLACK_HIGH = 8 / 255, 16 / 255
"""Photo tones (sRGB-encoded) at and below which the result is the photo itself, and above
which the layers are left alone, with a smooth step between: 8 levels is the black of a JPEG's
border, 16 above any of its ringing."""


def keep_black(canvas: np.ndarray, photo: np.ndarray, photo_tone: np.ndarray) -> np.ndarray:
    """The canvas with the photo's blacks (a border, a vignette's corners, the dark around a
    circular field of view) put back as the photo has them: plain, without the strokes that
    reach over their rim from the picture, nor a halo; ``photo`` (linear RGB) and
    ``photo_tone`` have the canvas' size. Pixel by pixel, so the rim stays as sharp as the
    photo's."""
    step = np.clip((BLACK_HIGH - photo_tone) / (BLACK_HIGH - BLACK_LOW), 0.0, 1.0)
    weight = (step * step * (3.0 - 2.0 * step))[..., None]
    if not np.any(weight):
        return canvas
    return (canvas * (1.0 - weight) + photo * weight).astype(np.float32)
