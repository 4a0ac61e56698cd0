"""Control maps for one photograph: what each layer's noise reads at its impulse positions.

The photo is reduced once to a *working image* (longer side at most ``WORKING_SIDE``, area
averaged) and every map is made at that size: the analysis of :mod:`.analysis` runs there
(its spatial parameters are working pixels), and the maps cover the output's uv window like
any :class:`~stylize.engine.control_maps.ControlMaps`, so the output may be larger than the
maps. A map only has to resolve the spots (a few working pixels per grid cell), not the
output pixels.

A user's own control image (paper Fig. 7) overrides any map through a *mapping*
``{"rotation": "B", "density": "G", "randomness": "A"}``: the channel's value v in [0, 1]
(as stored in the file: sRGB-encoded integer files are not decoded) becomes

* ``rotation``: v π radians (replaces the photo's structure; added to the preset's rotation),
* ``scale``: ``scale_range[0] (scale_range[1] / scale_range[0])^v``,
* ``density``: ``density_range[0] + (density_range[1] - density_range[0]) v``,
* ``randomness`` and ``jitter``: v.

A channel is one of R, G, B, A or L (Rec. 709 luminance of RGB), optionally written ``1-G``
for the inverted value.
"""

from __future__ import annotations

import math
from functools import cached_property

import cv2
import numpy as np

from ..base.errors import FieldError, StylizeError
from ..engine.control_maps import ControlMaps
from ..engine.model import Preset
from ..io.images import srgb_decode
from . import analysis, cues, tone
from .lines import LineSettings, line_coverage
from .style import LayerStyle, PhotoStyle
from .tone import ToneCurve

WORKING_SIDE = 1024
"""Longer side of the working image, pixels: the analysis scales (``structure_sigma`` etc.)
are in these pixels, and four or more of them per grid cell resolve every spot."""

MAP_PARAMETERS = ("rotation", "scale", "density", "randomness", "jitter")
CHANNELS = ("R", "G", "B", "A", "L")


def working_size(width: int, height: int, side: int = WORKING_SIDE) -> tuple[int, int]:
    """(W, H) of the working image: the photo's, or scaled down to ``side`` pixels long."""
    if max(width, height) <= side:
        return width, height
    factor = side / max(width, height)
    return max(1, round(width * factor)), max(1, round(height * factor))


def parse_mapping(text: str, where: str = "mapping") -> dict[str, str]:
    """``"rotation=B,density=1-G"`` -> ``{"rotation": "B", "density": "1-G"}``, validated."""
    mapping: dict[str, str] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        name, sep, channel = item.partition("=")
        if not sep:
            raise FieldError(where, f"{item!r}: expected PARAM=CHANNEL, e.g. density=G")
        mapping[name.strip()] = channel.strip().upper()
    if not mapping:
        raise FieldError(where, "expected PARAM=CHANNEL pairs, e.g. rotation=B,density=G")
    check_mapping(mapping, where)
    return mapping


def check_mapping(mapping: dict[str, str], where: str = "mapping") -> None:
    for name, channel in mapping.items():
        if name not in MAP_PARAMETERS:
            raise FieldError(where, f"{name!r} is not a parameter a control image can drive "
                                    f"(use {', '.join(MAP_PARAMETERS)})")
        base = channel[2:] if channel.startswith("1-") else channel
        if base not in CHANNELS:
            raise FieldError(where, f"{name}={channel}: the channel must be one of "
                                    f"{', '.join(CHANNELS)} (or 1-G for the inverted value)")


def control_channel(control: np.ndarray, channel: str, where: str = "control image") -> np.ndarray:
    """One channel of an (H, W, C) control image as an (H, W) float32 map, clipped to [0, 1]."""
    invert = channel.startswith("1-")
    name = channel[2:] if invert else channel
    image = np.asarray(control, dtype=np.float32)
    if image.ndim == 2:
        image = image[..., None]
    count = image.shape[2]
    if name == "L":
        rgb = image[..., :3] if count >= 3 else np.repeat(image[..., :1], 3, axis=2)
        values = analysis.luminance(rgb)
    elif name == "A":
        if count not in (2, 4):
            raise StylizeError(f"{where}: has no alpha channel (it has {count} channels)")
        values = image[..., count - 1]
    else:
        index = "RGB".index(name)
        if count < 3 and index > 0:
            raise StylizeError(f"{where}: has no {name} channel (it has {count} channels)")
        values = image[..., index if count >= 3 else 0]
    values = np.clip(values, 0.0, 1.0)
    return np.ascontiguousarray(1.0 - values if invert else values, dtype=np.float32)


def blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of ``sigma`` pixels; below a third of a pixel it changes nothing visible
    and the image is returned as it is."""
    return cv2.GaussianBlur(image, (0, 0), sigma) if sigma > 0.3 else image


def saturate(rgb: np.ndarray, amount: float) -> np.ndarray:
    """Scale chroma about the Rec. 709 luminance: Y + amount (c - Y), kept non-negative."""
    if amount == 1.0:
        return rgb
    lum = analysis.luminance(rgb)[..., None]
    return np.maximum(lum + amount * (rgb - lum), 0.0).astype(np.float32)


def checked_photo(rgb) -> np.ndarray:
    """``rgb`` as (H, W, 3) float32, or a StylizeError saying what it is instead."""
    rgb = np.asarray(rgb, dtype=np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise StylizeError(f"photo: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    return rgb


class PhotoAnalysis:
    """The working image of one photo and its analysis, each computed once when first asked
    for and shared by every layer.

    Structure (orientation, detail, saliency) is read from the photo as it is; tone and
    colour from the photo with its tone replaced by the *drive* tone, ``curve.drive`` of the
    target tone (:mod:`.tone`), so that the layers reproduce the photo's tone. Without a
    curve the drive is the target tone itself.
    """

    def __init__(self, rgb: np.ndarray, style: PhotoStyle, side: int = WORKING_SIDE,
                 curve: ToneCurve | None = None):
        rgb = checked_photo(rgb)
        self.style = style
        self.curve = curve
        self.size = working_size(rgb.shape[1], rgb.shape[0], side)
        self.rgb = np.maximum(analysis.resize_map(rgb, self.size), 0.0)

    @cached_property
    def luminance(self) -> np.ndarray:
        return analysis.luminance(self.rgb)

    @cached_property
    def orientation(self) -> tuple[np.ndarray, np.ndarray]:
        """(edge-tangent angle, coherence) at working resolution."""
        return analysis.orientation_field(
            self.luminance, sigma=self.style.structure_sigma,
            smoothing=self.style.structure_smoothing, flow=self.style.structure_flow,
            flat_level=self.style.structure_flat, flat_angle=self.style.flat_angle,
            max_side=None,
        )

    @cached_property
    def light(self) -> np.ndarray:
        """CIE lightness L*/100 of the photo as it is (what the line drawing reads)."""
        return analysis.lightness(self.luminance)

    @cached_property
    def detail(self) -> np.ndarray:
        """Normalised local detail in [0, 1] (1 = the photo's most detailed areas).

        ``detail_scale`` maps detail d to large (small/large)^d; with small = 1/2 and
        large = 1 that is 2^-d, so d = -log2(scale) exactly.
        """
        scale = cues.detail_scale(self.luminance, small=0.5, large=1.0, max_side=None)
        return np.clip(-np.log2(scale), 0.0, 1.0).astype(np.float32)

    @cached_property
    def saliency(self) -> np.ndarray:
        return cues.saliency_density(self.rgb, max_side=None)

    @cached_property
    def target(self) -> np.ndarray:
        """The tone the picture should have (:func:`target_tone`), in [0, 1]."""
        return target_tone(self.rgb, self.style)

    @cached_property
    def drive(self) -> np.ndarray:
        """The tone the layers are driven with to reproduce :attr:`target`."""
        return self.curve.drive(self.target) if self.curve is not None else self.target

    @cached_property
    def color_rgb(self) -> np.ndarray:
        """The working image with the drive tone: the colours spots and canvas take."""
        return tone.with_tone(self.rgb, self.drive)

    @cached_property
    def tone(self) -> np.ndarray:
        """CIE lightness L*/100 of the drive tone, in [0, 1]: what ``darkness`` and
        ``lightness`` read."""
        return analysis.lightness(srgb_decode(self.drive))

    @cached_property
    def contours(self) -> np.ndarray:
        """Ink coverage of the photo's line drawing (:func:`.lines.line_coverage`) with the
        style's ``lines`` settings, or the defaults."""
        settings = self.style.lines.settings if self.style.lines is not None else LineSettings()
        tangent, coherence = self.orientation
        return line_coverage(self.light, tangent, coherence, settings)

    def density_source(self, name: str, pixels_per_cell: float = 1.0) -> np.ndarray:
        if name == "contours":
            # Lines are a pixel or two wide; spread over half a cell, every impulse whose
            # stroke would touch one sees it. Coverage 1/4 after the spread counts as full.
            near = blur(self.contours, 0.5 * pixels_per_cell)
            return np.clip(4.0 * near, 0.0, 1.0).astype(np.float32)
        if name == "darkness":
            return 1.0 - self.tone
        if name == "lightness":
            return self.tone
        if name == "saliency":
            return self.saliency
        return self.detail


def target_tone(rgb: np.ndarray, style: PhotoStyle, pixel_scale: float = 1.0) -> np.ndarray:
    """The photo's tone (:func:`.tone.tone_of`) with the style's ``levels`` (contrast about
    the mean, :func:`.tone.contrast`) and ``sharpen`` (unsharp masking of ``sharpen_radius``
    working pixels, times ``pixel_scale`` output pixels per working pixel), in [0, 1]."""
    target = tone.contrast(tone.tone_of(rgb), style.levels)
    if style.sharpen > 0:
        target = target + style.sharpen * (
            target - blur(target, style.sharpen_radius * pixel_scale))
    return np.clip(target, 0.0, 1.0).astype(np.float32)


def layer_controls(
    photo: PhotoAnalysis,
    layer: LayerStyle,
    noise: Preset,
    index: int = 0,
    control: np.ndarray | None = None,
    mapping: dict[str, str] | None = None,
    residual: np.ndarray | None = None,
) -> ControlMaps:
    """The control maps of one layer at working resolution (see the module docstring);
    ``residual`` is the ``"residual"`` density source, in [0, 1], at any size."""
    maps = ControlMaps()
    if layer.rotation == "structure":
        maps.rotation = photo.orientation[0]
    if layer.scale == "detail":
        small, large = layer.scale_range
        maps.scale = large * (small / large) ** photo.detail
    if layer.density != "none":
        low, high = layer.density_range
        if layer.density == "residual":
            if residual is None:
                raise StylizeError("photo: the residual density source needs the canvas")
            source = analysis.resize_map(residual, photo.size)
        else:
            source = photo.density_source(layer.density, photo.size[1] / noise.frequency)
        source = source ** np.float32(layer.density_gamma)
        maps.density = low + (high - low) * source
        if maps.scale is not None:
            # Strokes shrunk by s cover s² of the area: as many more of them keep the
            # coverage, and so the tone, of the flat areas the tone curve was measured on.
            maps.density = np.minimum(maps.density * (layer.scale_range[1] / maps.scale) ** 2,
                                      1.0)
    if layer.randomness == "coherence":
        clean, isotropic = layer.randomness_range
        maps.randomness = clean + (isotropic - clean) * (1.0 - photo.orientation[1])
    if layer.color == "photo":
        maps.color = _spot_colors(photo, layer, noise.seed + index,
                                  photo.size[1] / noise.frequency)
    if control is not None and mapping:
        _apply_mapping(maps, layer, photo.size, control, mapping)
    for name in maps.present():
        setattr(maps, name, np.ascontiguousarray(getattr(maps, name), dtype=np.float32))
    return maps


def _spot_colors(photo: PhotoAnalysis, layer: LayerStyle, seed: int,
                 pixels_per_cell: float) -> np.ndarray:
    """The photo's colour per texel, blurred, saturated, times a random factor per texel.

    Each impulse reads one texel, so an independent factor per texel is a random colour per
    spot: exp(b N + t N_c), b shared by the channels (brightness), t per channel (tint).
    """
    colors = saturate(blur(photo.color_rgb, layer.color_blur * pixels_per_cell), layer.saturation)
    if layer.color_variation > 0 or layer.tint_variation > 0:
        rng = np.random.default_rng(seed)
        height, width = colors.shape[:2]
        shared = rng.standard_normal((height, width, 1)) * layer.color_variation
        tint = rng.standard_normal((height, width, 3)) * layer.tint_variation
        colors = colors * np.exp(shared + tint).astype(np.float32)
    return colors


def _apply_mapping(maps: ControlMaps, layer: LayerStyle, size: tuple[int, int],
                   control: np.ndarray, mapping: dict[str, str]) -> None:
    check_mapping(mapping)
    for name, channel in mapping.items():
        values = control_channel(control, channel)
        if name == "rotation":
            # Angles resize as doubled-angle vectors (no wrap-around at 0 / π).
            maps.rotation = analysis.resize_angle(values * math.pi, size)
            continue
        values = analysis.resize_map(values, size)
        if name == "scale":
            small, large = layer.scale_range
            maps.scale = small * (large / small) ** values
        elif name == "density":
            low, high = layer.density_range
            maps.density = low + (high - low) * values
        elif name == "randomness":
            maps.randomness = values
        else:
            maps.jitter = values
