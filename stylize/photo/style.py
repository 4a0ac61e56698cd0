"""The ``"photo"`` section of a preset: how a photograph drives the noise and how the layers
are laid down. Plain Python, no GPU; :func:`photo_style` validates, errors name the field.

A photo preset is a stack of *layers* drawn in order on a canvas. The canvas starts as
``paper`` mixed with the (blurred) photo by ``base_photo``. Layer 0 is the preset's own noise
with the section's layer keys; every entry of ``layers`` is drawn on top of it and inherits
both, then overrides what it names (``"noise"`` overrides preset keys such as ``rotation``
or ``kernel``, the other keys override layer keys)::

    "photo": {
      "paper": [0.86, 0.84, 0.78], "base_photo": 0.0,
      "rotation": "structure", "density": "darkness", "density_gamma": 1.5,
      "layers": [{"noise": {"rotation": 1.5708}, "density_gamma": 3.0}]
    }

Tone keys (:mod:`stylize.photo.tone`): ``tone`` is ``"calibrated"`` (default: the layers are
driven through the preset's measured tone response, so the picture keeps the photo's tone)
or ``"none"`` (the photo's tone drives the layers as it is). ``levels`` (0..1) raises the
contrast about the mean tone, by that fraction of the stretch that takes the 1st or 99th
percentile to black or white (the mean tone stays), ``sharpen`` adds that many times the
local contrast ``t - blur(t)`` (unsharp masking, the usual preparation for halftoning) with
a blur of ``sharpen_radius`` working pixels. ``fill`` (0..1, default 1) is how much ink
fills the gaps between strokes where the photo is darker than the densest strokes reach
(solid blacks); the ink is the first layer's colour, or the photo's where it takes the
photo's.

``structure_sigma`` and ``structure_smoothing`` are the analysis scales of
:func:`stylize.photo.analysis.orientation_field`, and ``structure_flow`` its ``flow``: the
fraction of the photo's strongest structure (its 99th percentile of coherent gradient
energy) below which an area counts as flat and takes the direction of the structure around
it, smoothly filled in, instead of its own noise. ``structure_flat`` (0..1, default 0) goes
further: where the coherent energy is below that fraction of the 99th percentile, strokes
turn toward ``flat_angle`` (radians from the x axis toward the bottom, default π/4, plus
each layer's own rotation; all of the way where there is no structure at all), as an
engraver lays even parallel lines over a sky.

``lines``: a flow-guided contour drawing inked over the layers (:mod:`stylize.photo.lines`:
a difference of Gaussians across the edge tangent flow, smoothed along it, soft-thresholded),
so that thin, important structures (spectacles, spokes, vessels) survive whatever the strokes
do; ``true`` for the defaults or an object of ``width``, ``length``, ``threshold``,
``softness``, ``noise``, ``texture``, ``texture_radius`` (working pixels and lightness units,
see :class:`stylize.photo.lines.LineSettings`), ``color`` (linear RGB) and ``strength``
(0..1).

Layer keys (all optional):

* ``rotation``: ``"structure"`` (edge tangents of the photo, added to the preset's rotation)
  or ``"none"``;
* ``scale``: ``"detail"`` (``scale_range[0]`` where the photo has detail, ``scale_range[1]``
  where it is flat) or ``"none"``;
* ``density``: ``"darkness"`` (1 - L*), ``"lightness"`` (L*), ``"saliency"``, ``"detail"``,
  ``"contours"`` (near the lines of the photo's line drawing, the ``lines`` settings or their
  defaults, spread over half a grid cell: a finer layer there lays small strokes or tiles in
  rows along the contours),
  ``"residual"`` (how far the canvas so far is from the photo: later layers paint where the
  earlier ones missed, as Hertzmann's 1998 painterly rendering does) or ``"none"``; the map
  is ``low + (high - low) s^density_gamma`` with ``density_range``;
* ``randomness``: ``"coherence"`` (``randomness_range[0]`` on clean edges up to ``[1]`` where
  the structure is isotropic) or ``"none"`` (the preset's rotation_randomness);
* ``color``: ``"photo"`` (each spot takes the photo's colour at its impulse, times the
  preset's colours, blurred by ``color_blur`` grid cells so that a spot takes the mean colour
  of the area it covers) or ``"preset"``; ``saturation`` scales the photo colour's chroma,
  ``color_variation`` and ``tint_variation`` give each spot a random brightness and hue
  (standard deviations of a natural-log factor, shared by the channels and per channel);
* ``composite``: ``"over"`` (``canvas (1 - α) + colour α``) or ``"multiply"``
  (``canvas (1 - α + colour α)``), with coverage ``α = 1 - exp(-opacity · height)``;
* ``impasto``: bump strength of the strokes' analytic slopes (paper Eq. 9), per grid cell;
  the layer is lit from the upper left; 0 turns it off.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field, replace

from ..base.errors import PresetError
from ..engine.model import Preset, preset_from_dict, ranged_number, ranged_vector
from .lines import RANGES as LINE_RANGES
from .lines import LineSettings

ROTATION_SOURCES = ("structure", "none")
SCALE_SOURCES = ("detail", "none")
DENSITY_SOURCES = ("darkness", "lightness", "saliency", "detail", "contours", "residual",
                   "none")
RANDOMNESS_SOURCES = ("coherence", "none")
COLOR_SOURCES = ("photo", "preset")
COMPOSITES = ("over", "multiply")
TONE_MODES = ("calibrated", "none")
MAX_LAYERS = 4


@dataclass(frozen=True)
class LayerStyle:
    """How one layer's noise is driven by the photo and composited on the canvas."""

    rotation: str = "structure"
    scale: str = "none"
    scale_range: tuple[float, float] = (0.5, 1.5)
    density: str = "none"
    density_gamma: float = 1.0
    density_range: tuple[float, float] = (0.0, 1.0)
    randomness: str = "none"
    randomness_range: tuple[float, float] = (0.0, 0.25)
    color: str = "preset"
    color_blur: float = 0.0
    saturation: float = 1.0
    color_variation: float = 0.0
    tint_variation: float = 0.0
    composite: str = "over"
    opacity: float = 2.0
    impasto: float = 0.0


@dataclass(frozen=True)
class LineStyle:
    """The ``lines`` object: a flow-guided contour drawing (:mod:`stylize.photo.lines`) inked
    over the layers in ``color`` with coverage ``strength`` times the line coverage."""

    settings: LineSettings = LineSettings()
    color: tuple[float, float, float] = (0.002, 0.002, 0.003)
    strength: float = 1.0


@dataclass(frozen=True)
class PhotoStyle:
    """A validated ``"photo"`` section; ``layers[i]`` pairs with ``noise[i]``."""

    paper: tuple[float, float, float] = (1.0, 1.0, 1.0)
    base_photo: float = 0.0
    base_blur: float = 0.5
    structure_sigma: float = 2.0
    structure_smoothing: float = 16.0
    structure_flow: float = 0.002
    structure_flat: float = 0.0
    flat_angle: float = 0.7854
    tone: str = "calibrated"
    fill: float = 1.0
    levels: float = 0.0
    sharpen: float = 0.0
    sharpen_radius: float = 4.0
    lines: LineStyle | None = None
    layers: tuple[LayerStyle, ...] = (LayerStyle(),)
    noise: tuple[Preset, ...] = field(default_factory=tuple)


_CHOICES = {
    "rotation": ROTATION_SOURCES, "scale": SCALE_SOURCES, "density": DENSITY_SOURCES,
    "randomness": RANDOMNESS_SOURCES, "color": COLOR_SOURCES, "composite": COMPOSITES,
}
# (low, high) of every number; ranges are [low, high] pairs of numbers in those bounds.
_NUMBERS = {
    "density_gamma": (0.05, 20.0), "color_blur": (0.0, 8.0), "saturation": (0.0, 4.0),
    "color_variation": (0.0, 2.0), "tint_variation": (0.0, 2.0), "opacity": (0.0, 100.0),
    "impasto": (0.0, 10.0),
}
_RANGES = {
    "scale_range": (0.05, 16.0), "density_range": (0.0, 1.0), "randomness_range": (0.0, 1.0),
}
_GLOBAL_NUMBERS = {
    "base_photo": (0.0, 1.0), "base_blur": (0.0, 16.0), "structure_sigma": (0.0, 32.0),
    "structure_smoothing": (0.0, 256.0), "structure_flow": (0.0, 1.0),
    "structure_flat": (0.0, 1.0), "flat_angle": (-3.1416, 3.1416), "levels": (0.0, 1.0),
    "sharpen": (0.0, 8.0),
    "sharpen_radius": (0.5, 64.0), "fill": (0.0, 1.0),
}
_LAYER_KEYS = set(_CHOICES) | set(_NUMBERS) | set(_RANGES)
# "source" is what `stylize photo` records in its outputs' metadata (input, control image,
# mapping); it describes a render and is ignored when the preset is read back.
_GLOBAL_KEYS = set(_GLOBAL_NUMBERS) | {"paper", "layers", "source", "tone", "lines"}


def _layer(data: dict, where: str, inherited: LayerStyle) -> LayerStyle:
    values = {}
    for key in _LAYER_KEYS & set(data):
        here = f"{where}.{key}"
        value = data[key]
        if key in _CHOICES:
            if value not in _CHOICES[key]:
                raise PresetError(f"{here}: {json.dumps(value)} is not one of "
                                  f"{', '.join(_CHOICES[key])}")
            values[key] = value
        elif key in _NUMBERS:
            values[key] = ranged_number(value, here, *_NUMBERS[key])
        else:
            values[key] = ranged_vector(value, here, 2, *_RANGES[key])
    layer = replace(inherited, **values)
    small, large = layer.scale_range
    if small > large:
        raise PresetError(f"{where}.scale_range: {small:g} is above {large:g} "
                          f"(detailed areas get the first, flat ones the second)")
    return layer


def _layer_noise(preset: Preset, overrides, where: str) -> Preset:
    if not isinstance(overrides, dict):
        raise PresetError(f"{where}: expected an object of preset keys")
    for key in ("photo", "mesh"):
        if key in overrides:
            raise PresetError(f"{where}.{key}: a layer cannot override the {key} section")
    data = preset.to_dict()
    data.pop("photo", None)
    data.update(copy.deepcopy(overrides))
    try:
        return preset_from_dict(data, name=preset.name)
    except PresetError as exc:
        raise PresetError(f"{where}.{exc}") from None


def _lines(data) -> LineStyle | None:
    """``photo.lines``: false or absent for none, true for the defaults, or an object."""
    if data is False or data is None:
        return None
    if data is True:
        return LineStyle()
    if not isinstance(data, dict):
        raise PresetError("photo.lines: expected true, false or an object of line keys")
    unknown = set(data) - set(LINE_RANGES) - {"color", "strength"}
    if unknown:
        raise PresetError(f"photo.lines.{sorted(unknown)[0]}: unknown key")
    settings = {key: ranged_number(data[key], f"photo.lines.{key}", *LINE_RANGES[key])
                for key in LINE_RANGES if key in data}
    values = {}
    if "color" in data:
        values["color"] = ranged_vector(data["color"], "photo.lines.color", 3, 0.0, 10.0)
    if "strength" in data:
        values["strength"] = ranged_number(data["strength"], "photo.lines.strength", 0.0, 1.0)
    return LineStyle(settings=LineSettings(**settings), **values)


def photo_style(preset: Preset) -> PhotoStyle:
    """Validate ``preset.extra["photo"]`` (an empty section when absent) into a PhotoStyle."""
    data = preset.extra.get("photo", {})
    if not isinstance(data, dict):
        raise PresetError("photo: expected an object")
    unknown = set(data) - _LAYER_KEYS - _GLOBAL_KEYS
    if unknown:
        raise PresetError(f"photo.{sorted(unknown)[0]}: unknown key")
    values: dict = {}
    if "paper" in data:
        paper = data["paper"]
        values["paper"] = ranged_vector(paper, "photo.paper", 3, 0.0, 10.0)
    if "tone" in data:
        if data["tone"] not in TONE_MODES:
            raise PresetError(f"photo.tone: {json.dumps(data['tone'])} is not one of "
                              f"{', '.join(TONE_MODES)}")
        values["tone"] = data["tone"]
    for key, limits in _GLOBAL_NUMBERS.items():
        if key in data:
            values[key] = ranged_number(data[key], f"photo.{key}", *limits)
    values["lines"] = _lines(data.get("lines"))
    first = _layer(data, "photo", LayerStyle())
    layers = [first]
    noise = [preset]
    extra = data.get("layers", [])
    if not isinstance(extra, list) or len(extra) > MAX_LAYERS - 1:
        raise PresetError(f"photo.layers: expected a list of at most {MAX_LAYERS - 1} layers")
    for index, item in enumerate(extra, start=1):
        where = f"photo.layers.{index - 1}"
        if not isinstance(item, dict):
            raise PresetError(f"{where}: expected an object")
        unknown = set(item) - _LAYER_KEYS - {"noise"}
        if unknown:
            raise PresetError(f"{where}.{sorted(unknown)[0]}: unknown key")
        layers.append(_layer(item, where, first))
        noise.append(_layer_noise(preset, item.get("noise", {}), f"{where}.noise"))
    return PhotoStyle(layers=tuple(layers), noise=tuple(noise), **values)


def photo_uv(width: int, height: int) -> tuple[float, float, float, float]:
    """The uv window of a (W, H) output: square cells, ``frequency`` cells per image height,
    so strokes keep their size relative to the picture whatever its resolution."""
    return (0.0, 0.0, width / height, 1.0)
