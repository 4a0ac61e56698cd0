"""The ``composite`` section of a preset (see :mod:`.composite` for the format): its layers,
their masks' transfer functions, and their validation. Plain Python, below the preset model:
:func:`stylize.engine.model.preset_from_dict` validates the section with
:func:`validate_composite`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import FieldError
from .checks import choice, integer, ranged_number, ranged_vector, shown
from .exemplars import exemplar_names
from .fields import REQUIRED, PresetField

MAX_LAYERS = 4
"""Layers a composite holds (the shader's COMPOSITE_MAX_LAYERS: two texture units each)."""
TRANSFERS = ("threshold", "smoothstep")
LAYER_KINDS = ("color", "exemplar", "preset")
_HEIGHT = (-1000.0, 1000.0)  # shared: a threshold and a smoothstep cut the same height

MASK_FIELDS: dict[str, PresetField] = {
    "transfer": PresetField("choice", "the transfer function T of the mask's height", REQUIRED,
                            choices=TRANSFERS),
    "at": PresetField("number", "threshold (required for one): T = 1 above it", None,
                      *_HEIGHT),
    "below": PresetField("flag", "threshold: T = 1 below at instead", False),
    "edges": PresetField("numbers", "smoothstep (required for one) from e0 to e1, e0 != e1; "
                         "descending edges invert it", None, *_HEIGHT, 2),
}
"""Every key of a layer's ``mask``."""

LAYER_FIELDS: dict[str, PresetField] = {
    "color": PresetField("numbers", "a plain linear RGB colour (one of color, exemplar, "
                         "preset per layer)", None, -10.0, 10.0, 3),
    "exemplar": PresetField("choice", "a bundled exemplar of by-example noise",
                            choices=tuple(exemplar_names())),
    "preset": PresetField("preset", "another spot-noise preset: a bundled name or a preset "
                          "object, not itself a composite"),
    "tint": PresetField("numbers", "exemplar layers: linear RGB multiplier", (1.0, 1.0, 1.0),
                        0.0, 10.0, 3),
    "tiles": PresetField("number", "exemplar layers: repetitions per unit of u and v", 1.0,
                         1e-3, 4096.0),
    "seed": PresetField("integer", "exemplar layers: the patches' offsets", 0, 0, 2**32 - 1),
    "relief": PresetField("number", "preset layers: the layer's height added to the mask's",
                          0.0, -100.0, 100.0),
    "mask": PresetField("object", "where the layer covers the ones before (every layer but "
                        "the first)", fields=MASK_FIELDS),
}
"""Every key of one of a composite's layers."""

COMPOSITE_FIELDS: dict[str, PresetField] = {
    "layers": PresetField("list", "the layers, base first", REQUIRED, length=MAX_LAYERS,
                          min_length=2, fields=LAYER_FIELDS),
}
"""Every key of a preset's ``composite`` section: :func:`validate_composite` validates by it,
and the preset model declares the section with it."""


@dataclass(frozen=True)
class Transfer:
    """T(h): ``threshold`` (1 where h > at, or below it) or ``smoothstep`` between two edges
    (descending edges: 1 below)."""

    kind: str
    edges: tuple[float, float]  # threshold: (at, at); smoothstep: (e0, e1), e0 != e1
    below: bool = MASK_FIELDS["below"].default

    def __call__(self, h: np.ndarray) -> np.ndarray:
        h = np.asarray(h, np.float64)
        if self.kind == "threshold":
            above = (h > self.edges[0]).astype(np.float64)
            return 1.0 - above if self.below else above
        e0, e1 = self.edges
        y = np.clip((h - e0) / (e1 - e0), 0.0, 1.0)
        return y * y * (3.0 - 2.0 * y)


@dataclass(frozen=True)
class Layer:
    """One layer: ``kind`` is color, exemplar or preset."""

    kind: str
    color: tuple[float, float, float] = LAYER_FIELDS["tint"].default  # or an exemplar's tint
    exemplar: str | None = None
    tiles: float = LAYER_FIELDS["tiles"].default  # exemplar repetitions per unit of u and v
    seed: int = LAYER_FIELDS["seed"].default
    preset: object | None = None  # a Preset, for preset layers
    relief: float = LAYER_FIELDS["relief"].default  # preset layers only
    transfer: Transfer | None = None  # None for layer 0


@dataclass(frozen=True)
class Composite:
    layers: tuple[Layer, ...]

    def exemplars(self) -> list[str]:
        return [layer.exemplar for layer in self.layers if layer.kind == "exemplar"]


def _transfer(data, where: str) -> Transfer:
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with transfer and its edges")
    fields = MASK_FIELDS
    unknown = set(data) - set(fields)
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    if "transfer" not in data:
        raise FieldError(f"{where}.transfer", "missing")
    kind = choice(data["transfer"], f"{where}.transfer", fields["transfer"].choices)
    if kind == "threshold":
        for key in ("edges",):
            if key in data:
                raise FieldError(f"{where}.{key}", "not used by a threshold (give at)")
        if "at" not in data:
            raise FieldError(f"{where}.at", "missing")
        at = ranged_number(data["at"], f"{where}.at", *fields["at"].limits)
        below = data.get("below", fields["below"].default)
        if not isinstance(below, bool):
            raise FieldError(f"{where}.below", "expected true or false")
        return Transfer("threshold", (at, at), below)
    for key in ("at", "below"):
        if key in data:
            raise FieldError(f"{where}.{key}", "not used by a smoothstep (give edges)")
    if "edges" not in data:
        raise FieldError(f"{where}.edges", "missing")
    edges = ranged_vector(data["edges"], f"{where}.edges", fields["edges"].length,
                          *fields["edges"].limits)
    if edges[0] == edges[1]:
        raise FieldError(f"{where}.edges", "the two edges are equal (use a threshold)")
    return Transfer("smoothstep", edges)


def _layer(data, where: str, first: bool, parent: str, parse_preset) -> Layer:
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with color, exemplar or preset")
    fields = LAYER_FIELDS
    unknown = set(data) - set(fields)
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    kinds = [k for k in LAYER_KINDS if k in data]
    if len(kinds) != 1:
        raise FieldError(where, "expected exactly one of color, exemplar or preset"
                         + (f" (got {', '.join(kinds)})" if kinds else ""))
    kind = kinds[0]
    if first and "mask" in data:
        raise FieldError(f"{where}.mask", "the first layer is the base and has no mask")
    if not first and "mask" not in data:
        raise FieldError(f"{where}.mask", "missing (where this layer covers the ones before)")
    for key, allowed in (("tint", "exemplar"), ("tiles", "exemplar"), ("seed", "exemplar"),
                         ("relief", "preset")):
        if key in data and kind != allowed:
            raise FieldError(f"{where}.{key}", f"only for {allowed} layers")
    values: dict = {"kind": kind}
    if kind == "color":
        values["color"] = _vector(data, "color", where)
    elif kind == "exemplar":
        name = data["exemplar"]
        if not isinstance(name, str) or name not in fields["exemplar"].choices:
            raise FieldError(f"{where}.exemplar", f"{shown(name)} is not a bundled exemplar "
                                                  f"(bundled: {', '.join(exemplar_names())})")
        values["exemplar"] = name
        if "tint" in data:
            values["color"] = _vector(data, "tint", where)
        if "tiles" in data:
            values["tiles"] = ranged_number(data["tiles"], f"{where}.tiles",
                                            *fields["tiles"].limits)
        if "seed" in data:
            values["seed"] = integer(data["seed"], f"{where}.seed", *fields["seed"].limits)
    else:
        values["preset"] = _layer_preset(data["preset"], f"{where}.preset", parent,
                                         parse_preset)
        if "relief" in data:
            values["relief"] = ranged_number(data["relief"], f"{where}.relief",
                                             *fields["relief"].limits)
    if not first:
        values["transfer"] = _transfer(data["mask"], f"{where}.mask")
    return Layer(**values)


def _vector(data: dict, key: str, where: str) -> tuple[float, ...]:
    spec = LAYER_FIELDS[key]
    return ranged_vector(data[key], f"{where}.{key}", spec.length, *spec.limits)


def _layer_preset(source, where: str, parent: str, parse_preset):
    """A preset layer's spot noise: a bundled name or an inline preset object, itself no
    composite (and not the preset that holds the section)."""
    # Not at the top: the presets package's __init__ imports the model, which imports this.
    from .presets.bundled import bundled_preset_data, bundled_preset_names

    if isinstance(source, str):
        if source not in bundled_preset_names():
            raise FieldError(where, f"unknown preset {source[:80]!r} (bundled: "
                                    f"{', '.join(bundled_preset_names())})")
        if source == parent:
            raise FieldError(where, "a composite cannot be its own layer")
        data, name = bundled_preset_data(source), source
    elif isinstance(source, dict):
        data, name = source, str(source.get("name", "layer"))
    else:
        raise FieldError(where, "expected a bundled preset name or a preset object")
    if "composite" in data:
        raise FieldError(where, "a layer's preset cannot itself be a composite")
    try:
        return parse_preset(data, name=name)
    except FieldError as exc:
        raise FieldError(f"{where}.{exc.field}", exc.reason) from None


def validate_composite(data, parent: str, parse_preset) -> Composite:
    """Validate a ``composite`` section (:mod:`.composite`'s docstring); errors name the
    field (``composite.layers.1.mask.edges``). ``parent`` is the name of the preset holding
    it; ``parse_preset(data, name=...)`` validates a preset layer's own preset (the model's
    parser, which calls this one: passed in so that neither module imports the other)."""
    where = "composite"
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with layers")
    unknown = set(data) - set(COMPOSITE_FIELDS)
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    layers, spec = data.get("layers"), COMPOSITE_FIELDS["layers"]
    if not isinstance(layers, list) or not spec.min_length <= len(layers) <= spec.length:
        raise FieldError(f"{where}.layers", f"expected a list of {spec.min_length} to "
                                            f"{spec.length} layers")
    return Composite(tuple(_layer(layer, f"{where}.layers.{i}", i == 0, parent, parse_preset)
                           for i, layer in enumerate(layers)))
