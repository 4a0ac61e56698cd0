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
photo's. ``fine`` (0..1, default 1) is the tone contrast the photo's thin, faint lines are
drawn with over everything (:mod:`stylize.photo.fine`; 0: not at all).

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
from ..engine.fields import PresetField
from ..engine.model import PRESET_FIELDS, Preset, preset_from_dict, ranged_number, ranged_vector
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


def _choice(description: str, default: str, choices: tuple[str, ...]) -> PresetField:
    return PresetField("choice", description, default, choices=choices)


def _pair(description: str, default: tuple[float, float], low: float,
          high: float) -> PresetField:
    return PresetField("numbers", description, default, low, high, 2)


LAYER_FIELDS: dict[str, PresetField] = {
    "rotation": _choice("structure: the photo's edge tangents, added to the preset's rotation",
                        "structure", ROTATION_SOURCES),
    "scale": _choice("detail: scale_range[0] where the photo has detail, [1] where it is flat",
                     "none", SCALE_SOURCES),
    "scale_range": _pair("the scales of scale detail, first <= second", (0.5, 1.5), 0.05,
                         16.0),
    "density": _choice("what drives the density", "none", DENSITY_SOURCES),
    "density_gamma": PresetField("number", "the density map is low + (high - low) s^gamma",
                                 1.0, 0.05, 20.0),
    "density_range": _pair("low and high of the density map", (0.0, 1.0), 0.0, 1.0),
    "randomness": _choice("coherence: randomness_range[0] on clean edges up to [1] where the "
                          "structure is isotropic", "none", RANDOMNESS_SOURCES),
    "randomness_range": _pair("the rotation randomness of randomness coherence", (0.0, 0.25),
                              0.0, 1.0),
    "color": _choice("photo: each spot takes the photo's colour at its impulse", "preset",
                     COLOR_SOURCES),
    "color_blur": PresetField("number", "blur of the photo's colour, grid cells", 0.0, 0.0,
                              8.0),
    "saturation": PresetField("number", "scales the photo colour's chroma", 1.0, 0.0, 4.0),
    "color_variation": PresetField("number", "random brightness per spot (deviation of a log "
                                   "factor)", 0.0, 0.0, 2.0),
    "tint_variation": PresetField("number", "random hue per spot (per channel)", 0.0, 0.0,
                                  2.0),
    "composite": _choice("how the layer lands on the canvas", "over", COMPOSITES),
    "opacity": PresetField("number", "gain of the coverage 1 - exp(-opacity height)", 2.0,
                           0.0, 100.0),
    "impasto": PresetField("number", "bump strength of the strokes, lit from the upper left; "
                           "0 turns it off", 0.0, 0.0, 10.0),
}
"""Every layer key: allowed in the ``photo`` section itself (layer 0) and in each entry of its
``layers``; :class:`LayerStyle`'s defaults."""

_LINE_HELP = {
    "width": "line width scale, the DoG's centre sigma",
    "length": "smoothing along the flow",
    "threshold": "darkness response where ink starts",
    "softness": "width of the soft ramp above the threshold",
    "noise": "threshold floor, in deviations of the response to the photo's noise",
    "texture": "threshold floor in isotropic texture; 0 turns it off",
    "texture_radius": "the neighbourhood of that texture measure",
}
LINE_FIELDS: dict[str, PresetField] = {
    # The line drawing's own ranges and defaults stay with its algorithm (stylize.photo.lines).
    **{key: PresetField("number", _LINE_HELP[key], getattr(LineSettings, key), *limits)
       for key, limits in LINE_RANGES.items()},
    "color": PresetField("numbers", "the ink, linear RGB", (0.002, 0.002, 0.003), 0.0, 10.0,
                         3),
    "strength": PresetField("number", "the ink's coverage, times the line coverage", 1.0, 0.0,
                            1.0),
}
"""Every key of the ``photo.lines`` object: :class:`~stylize.photo.lines.LineSettings`' keys,
then the ink's."""

LAYERS_ITEM_FIELDS: dict[str, PresetField] = {
    **LAYER_FIELDS,
    "noise": PresetField("object", "preset keys this layer's noise overrides (not photo or "
                         "mesh)"),
}
"""Every key of an entry of ``photo.layers``: the layer keys, and its noise's overrides."""

PHOTO_FIELDS: dict[str, PresetField] = {
    # In the order photo_style checks them (the first wrong key is the one reported).
    "paper": PresetField("numbers", "the canvas colour, linear", (1.0, 1.0, 1.0), 0.0, 10.0,
                         3),
    "tone": _choice("calibrated: the layers are driven through the preset's measured tone "
                    "response", "calibrated", TONE_MODES),
    "base_photo": PresetField("number", "how much of the blurred photo is mixed into the "
                              "canvas", 0.0, 0.0, 1.0),
    "base_blur": PresetField("number", "that blur, grid cells", 0.5, 0.0, 16.0),
    "structure_sigma": PresetField("number", "the structure tensor's gradient scale, working "
                                   "pixels", 2.0, 0.0, 32.0),
    "structure_smoothing": PresetField("number", "the structure tensor's smoothing, working "
                                       "pixels", 16.0, 0.0, 256.0),
    "structure_flow": PresetField("number", "below this fraction of the strongest structure "
                                  "an area takes the direction around it", 0.002, 0.0, 1.0),
    "structure_flat": PresetField("number", "below this fraction strokes turn toward "
                                  "flat_angle", 0.0, 0.0, 1.0),
    "flat_angle": PresetField("number", "that direction, radians from x toward the bottom",
                              0.7854, -3.1416, 3.1416),
    "levels": PresetField("number", "raises contrast about the mean tone", 0.0, 0.0, 1.0),
    "sharpen": PresetField("number", "unsharp mask: adds that many times t - blur(t)", 0.0,
                           0.0, 8.0),
    "sharpen_radius": PresetField("number", "the unsharp mask's blur, working pixels", 4.0,
                                  0.5, 64.0),
    "fill": PresetField("number", "ink filling the gaps where the photo is darker than the "
                        "densest strokes reach", 1.0, 0.0, 1.0),
    "fine": PresetField("number", "tone contrast the photo's thin, faint lines are drawn with "
                        "over the layers (0: none)", 1.0, 0.0, 1.0),
    "lines": PresetField("switch", "a flow-guided contour drawing inked over the layers "
                         "(true: the defaults)", False, fields=LINE_FIELDS),
    "layers": PresetField("list", "the layers over layer 0", (), length=MAX_LAYERS - 1,
                          fields=LAYERS_ITEM_FIELDS),
    # What `stylize photo` records in its outputs' metadata (input, control image, mapping):
    # it describes a render and is ignored when the preset is read back.
    "source": PresetField("object", "what stylize photo made an output from (ignored)"),
}
"""Every key of the ``photo`` section but the layer keys (:data:`LAYER_FIELDS`), which it
holds too, for layer 0; :class:`PhotoStyle`'s defaults."""

PHOTO_SECTION = PresetField("object", PRESET_FIELDS["photo"].description,
                            fields={**PHOTO_FIELDS, **LAYER_FIELDS})
"""The ``photo`` section as one field, for the complete JSON Schema
(:func:`stylize.engine.presets.schema.preset_schema`)."""


def _default(fields: dict[str, PresetField], key: str):
    return fields[key].default


@dataclass(frozen=True)
class LayerStyle:
    """How one layer's noise is driven by the photo and composited on the canvas; the
    defaults are :data:`LAYER_FIELDS`'.

    Example:

    >>> from stylize import load_preset
    >>> from stylize.photo import LayerStyle, photo_style
    >>> LayerStyle().rotation, LayerStyle().density  # strokes along the photo's structure
    ('structure', 'none')
    >>> photo_style(load_preset("hatching")).layers[0].density  # more ink where it is dark
    'darkness'
    """

    rotation: str = _default(LAYER_FIELDS, "rotation")
    scale: str = _default(LAYER_FIELDS, "scale")
    scale_range: tuple[float, float] = _default(LAYER_FIELDS, "scale_range")
    density: str = _default(LAYER_FIELDS, "density")
    density_gamma: float = _default(LAYER_FIELDS, "density_gamma")
    density_range: tuple[float, float] = _default(LAYER_FIELDS, "density_range")
    randomness: str = _default(LAYER_FIELDS, "randomness")
    randomness_range: tuple[float, float] = _default(LAYER_FIELDS, "randomness_range")
    color: str = _default(LAYER_FIELDS, "color")
    color_blur: float = _default(LAYER_FIELDS, "color_blur")
    saturation: float = _default(LAYER_FIELDS, "saturation")
    color_variation: float = _default(LAYER_FIELDS, "color_variation")
    tint_variation: float = _default(LAYER_FIELDS, "tint_variation")
    composite: str = _default(LAYER_FIELDS, "composite")
    opacity: float = _default(LAYER_FIELDS, "opacity")
    impasto: float = _default(LAYER_FIELDS, "impasto")


@dataclass(frozen=True)
class LineStyle:
    """The ``lines`` object: a flow-guided contour drawing (:mod:`stylize.photo.lines`) inked
    over the layers in ``color`` with coverage ``strength`` times the line coverage."""

    settings: LineSettings = LineSettings()
    color: tuple[float, float, float] = _default(LINE_FIELDS, "color")
    strength: float = _default(LINE_FIELDS, "strength")


@dataclass(frozen=True)
class PhotoStyle:
    """A validated ``"photo"`` section; ``layers[i]`` pairs with ``noise[i]``; the defaults
    are :data:`PHOTO_FIELDS`'.

    Example:

    >>> from stylize.photo import LayerStyle, PhotoStyle
    >>> default = PhotoStyle()  # what a preset without a "photo" section gets
    >>> default.paper, default.tone, default.layers == (LayerStyle(),)
    ((1.0, 1.0, 1.0), 'calibrated', True)
    """

    paper: tuple[float, float, float] = _default(PHOTO_FIELDS, "paper")
    base_photo: float = _default(PHOTO_FIELDS, "base_photo")
    base_blur: float = _default(PHOTO_FIELDS, "base_blur")
    structure_sigma: float = _default(PHOTO_FIELDS, "structure_sigma")
    structure_smoothing: float = _default(PHOTO_FIELDS, "structure_smoothing")
    structure_flow: float = _default(PHOTO_FIELDS, "structure_flow")
    structure_flat: float = _default(PHOTO_FIELDS, "structure_flat")
    flat_angle: float = _default(PHOTO_FIELDS, "flat_angle")
    tone: str = _default(PHOTO_FIELDS, "tone")
    fill: float = _default(PHOTO_FIELDS, "fill")
    fine: float = _default(PHOTO_FIELDS, "fine")
    levels: float = _default(PHOTO_FIELDS, "levels")
    sharpen: float = _default(PHOTO_FIELDS, "sharpen")
    sharpen_radius: float = _default(PHOTO_FIELDS, "sharpen_radius")
    lines: LineStyle | None = None  # the section's false
    layers: tuple[LayerStyle, ...] = (LayerStyle(),)
    noise: tuple[Preset, ...] = field(default_factory=tuple)


def _value(spec: PresetField, value, where: str):
    """A number or a list of them, checked against ``spec``'s range."""
    if spec.kind == "numbers":
        return ranged_vector(value, where, spec.length, spec.low, spec.high)
    return ranged_number(value, where, spec.low, spec.high)


def _checked_choice(spec: PresetField, value, where: str) -> str:
    if value not in spec.choices:
        raise PresetError(f"{where}: {json.dumps(value)} is not one of "
                          f"{', '.join(spec.choices)}")
    return value


def _layer(data: dict, where: str, inherited: LayerStyle) -> LayerStyle:
    values = {}
    for key, spec in LAYER_FIELDS.items():
        if key not in data:
            continue
        here = f"{where}.{key}"
        if spec.kind == "choice":
            values[key] = _checked_choice(spec, data[key], here)
        else:
            values[key] = _value(spec, data[key], here)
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
    unknown = set(data) - set(LINE_FIELDS)
    if unknown:
        raise PresetError(f"photo.lines.{sorted(unknown)[0]}: unknown key")
    values = {key: _value(spec, data[key], f"photo.lines.{key}")
              for key, spec in LINE_FIELDS.items() if key in data}
    settings = {key: values.pop(key) for key in LINE_RANGES if key in values}
    return LineStyle(settings=LineSettings(**settings), **values)


def photo_style(preset: Preset) -> PhotoStyle:
    """Validate ``preset.extra["photo"]`` (an empty section when absent) into a PhotoStyle,
    by :data:`PHOTO_FIELDS` and :data:`LAYER_FIELDS`.

    Example:

    >>> from stylize import load_preset
    >>> from stylize.photo import photo_style
    >>> style = photo_style(load_preset("painterly"))
    >>> len(style.layers), [noise.name for noise in style.noise], style.paper
    (2, ['painterly', 'painterly'], (0.8, 0.75, 0.65))
    >>> photo_style(load_preset("painterly", ["photo.tone=sepia"]))
    Traceback (most recent call last):
    ...
    stylize.base.errors.PresetError: photo.tone: "sepia" is not one of calibrated, none
    """
    data = preset.extra.get("photo", {})
    if not isinstance(data, dict):
        raise PresetError("photo: expected an object")
    unknown = set(data) - set(PHOTO_SECTION.fields)
    if unknown:
        raise PresetError(f"photo.{sorted(unknown)[0]}: unknown key")
    values: dict = {}
    for key, spec in PHOTO_FIELDS.items():
        if key not in data:
            continue
        if spec.kind == "choice":
            values[key] = _checked_choice(spec, data[key], f"photo.{key}")
        elif spec.kind in ("number", "numbers"):
            values[key] = _value(spec, data[key], f"photo.{key}")
    values["lines"] = _lines(data.get("lines"))
    first = _layer(data, "photo", LayerStyle())
    layers = [first]
    noise = [preset]
    extra, most = data.get("layers", []), PHOTO_FIELDS["layers"].length
    if not isinstance(extra, list) or len(extra) > most:
        raise PresetError(f"photo.layers: expected a list of at most {most} layers")
    for index, item in enumerate(extra, start=1):
        where = f"photo.layers.{index - 1}"
        if not isinstance(item, dict):
            raise PresetError(f"{where}: expected an object")
        unknown = set(item) - set(LAYERS_ITEM_FIELDS)
        if unknown:
            raise PresetError(f"{where}.{sorted(unknown)[0]}: unknown key")
        layers.append(_layer(item, where, first))
        noise.append(_layer_noise(preset, item.get("noise", {}), f"{where}.noise"))
    return PhotoStyle(layers=tuple(layers), noise=tuple(noise), **values)


def photo_uv(width: int, height: int) -> tuple[float, float, float, float]:
    """The uv window of a (W, H) output: square cells, ``frequency`` cells per image height,
    so strokes keep their size relative to the picture whatever its resolution.

    Example:

    >>> from stylize.photo import photo_uv
    >>> photo_uv(1920, 1080), photo_uv(960, 540)  # the same window at half the resolution
    ((0.0, 0.0, 1.7777777777777777, 1.0), (0.0, 0.0, 1.7777777777777777, 1.0))
    """
    return (0.0, 0.0, width / height, 1.0)
