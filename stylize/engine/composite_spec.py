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

MAX_LAYERS = 4
"""Layers a composite holds (the shader's COMPOSITE_MAX_LAYERS: two texture units each)."""
TRANSFERS = ("threshold", "smoothstep")
LAYER_KINDS = ("color", "exemplar", "preset")
_LAYER_KEYS = {"color", "exemplar", "preset", "tint", "tiles", "seed", "relief", "mask"}
_MASK_KEYS = {"transfer", "at", "below", "edges"}
_TILES_LIMITS = (1e-3, 4096.0)
_HEIGHT_LIMITS = (-1000.0, 1000.0)


@dataclass(frozen=True)
class Transfer:
    """T(h): ``threshold`` (1 where h > at, or below it) or ``smoothstep`` between two edges
    (descending edges: 1 below)."""

    kind: str
    edges: tuple[float, float]  # threshold: (at, at); smoothstep: (e0, e1), e0 != e1
    below: bool = False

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
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # the colour, or an exemplar's tint
    exemplar: str | None = None
    tiles: float = 1.0  # exemplar repetitions per unit of u and v
    seed: int = 0
    preset: object | None = None  # a Preset, for preset layers
    relief: float = 0.0  # the layer's own height added to the mask's, preset layers only
    transfer: Transfer | None = None  # None for layer 0


@dataclass(frozen=True)
class Composite:
    layers: tuple[Layer, ...]

    def exemplars(self) -> list[str]:
        return [layer.exemplar for layer in self.layers if layer.kind == "exemplar"]


def _transfer(data, where: str) -> Transfer:
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with transfer and its edges")
    unknown = set(data) - _MASK_KEYS
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    if "transfer" not in data:
        raise FieldError(f"{where}.transfer", "missing")
    kind = choice(data["transfer"], f"{where}.transfer", TRANSFERS)
    if kind == "threshold":
        for key in ("edges",):
            if key in data:
                raise FieldError(f"{where}.{key}", "not used by a threshold (give at)")
        if "at" not in data:
            raise FieldError(f"{where}.at", "missing")
        at = ranged_number(data["at"], f"{where}.at", *_HEIGHT_LIMITS)
        below = data.get("below", False)
        if not isinstance(below, bool):
            raise FieldError(f"{where}.below", "expected true or false")
        return Transfer("threshold", (at, at), below)
    for key in ("at", "below"):
        if key in data:
            raise FieldError(f"{where}.{key}", "not used by a smoothstep (give edges)")
    if "edges" not in data:
        raise FieldError(f"{where}.edges", "missing")
    edges = ranged_vector(data["edges"], f"{where}.edges", 2, *_HEIGHT_LIMITS)
    if edges[0] == edges[1]:
        raise FieldError(f"{where}.edges", "the two edges are equal (use a threshold)")
    return Transfer("smoothstep", edges)


def _layer(data, where: str, first: bool, parent: str, parse_preset) -> Layer:
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with color, exemplar or preset")
    unknown = set(data) - _LAYER_KEYS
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
        values["color"] = ranged_vector(data["color"], f"{where}.color", 3, -10.0, 10.0)
    elif kind == "exemplar":
        name = data["exemplar"]
        if not isinstance(name, str) or name not in exemplar_names():
            raise FieldError(f"{where}.exemplar", f"{shown(name)} is not a bundled exemplar "
                                                  f"(bundled: {', '.join(exemplar_names())})")
        values["exemplar"] = name
        if "tint" in data:
            values["color"] = ranged_vector(data["tint"], f"{where}.tint", 3, 0.0, 10.0)
        if "tiles" in data:
            values["tiles"] = ranged_number(data["tiles"], f"{where}.tiles", *_TILES_LIMITS)
        if "seed" in data:
            values["seed"] = integer(data["seed"], f"{where}.seed", 0, 2**32 - 1)
    else:
        values["preset"] = _layer_preset(data["preset"], f"{where}.preset", parent,
                                         parse_preset)
        if "relief" in data:
            values["relief"] = ranged_number(data["relief"], f"{where}.relief", -100.0, 100.0)
    if not first:
        values["transfer"] = _transfer(data["mask"], f"{where}.mask")
    return Layer(**values)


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
    unknown = set(data) - {"layers"}
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    layers = data.get("layers")
    if not isinstance(layers, list) or not 2 <= len(layers) <= MAX_LAYERS:
        raise FieldError(f"{where}.layers", f"expected a list of 2 to {MAX_LAYERS} layers")
    return Composite(tuple(_layer(layer, f"{where}.layers.{i}", i == 0, parent, parse_preset)
                           for i, layer in enumerate(layers)))
