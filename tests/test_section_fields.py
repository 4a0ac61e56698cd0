"""Each part of a preset is declared once (a dict of ``PresetField`` beside the code that owns
it) and its parser validates by that declaration: here every parser is held to it. Every
declared number is accepted at the ends of its range and refused just past them, every
declared choice and flag is accepted and nothing else is, every key the parser accepts is
declared (any other is refused as unknown), every required key is required, and what the
parser fills in for a key left out is the declared default.
"""

from __future__ import annotations

import copy

import pytest

from stylize.base.errors import PresetError
from stylize.engine import composite_spec as composite
from stylize.engine import model
from stylize.mesh import settings
from stylize.photo import photo_style, style

BASE = {"frequency": 4, "impulses_per_cell": 1, "density": 1, "jitter": 0.5,
        "weights": [1, 1], "seed": 1,
        "kernel": [{"amplitude": 1, "offset": [0, 0], "scale": [0.2, 0.2], "angle": 0}]}
THRESHOLD = {"transfer": "threshold", "at": 0.0}


def _composite(layer: dict) -> dict:
    return {"composite": {"layers": [{"color": [0, 0, 0]}, layer]}}


def _layer(key: str, value) -> dict:
    """A second composite layer holding ``key``, of the kind that allows it."""
    if key in ("exemplar", "tint", "tiles", "seed"):
        layer = {"exemplar": composite.LAYER_FIELDS["exemplar"].choices[0]}
    elif key in ("preset", "relief"):
        layer = {"preset": "hive"}
    else:
        layer = {"color": [1, 1, 1]}
    return _composite({**layer, "mask": THRESHOLD, key: value})


def _mask(key: str, value) -> dict:
    """A mask holding ``key``, of the transfer that uses it."""
    if key == "transfer":
        mask = {"at": 0.0} if value == "threshold" else {"edges": [0.0, 1.0]}
    elif key == "edges":
        mask = {"transfer": "smoothstep"}
    else:
        mask = dict(THRESHOLD)
    return _composite({"color": [1, 1, 1], "mask": {**mask, key: value}})


def _kernel(key: str, value) -> dict:
    return {"kernel": [{**BASE["kernel"][0], key: value}]}


# Where a key of each declaration goes in a preset: {name: (fields, place(key, value))}.
PLACES = {
    "preset": (model.PRESET_FIELDS, lambda key, value: {key: value}),
    "kernel": (model.GAUSSIAN_FIELDS, _kernel),
    "composite": (composite.COMPOSITE_FIELDS,
                  lambda key, value: {"composite": {**_layer("color", [1, 1, 1])["composite"],
                                                    key: value}}),
    "composite.layer": (composite.LAYER_FIELDS, _layer),
    "composite.mask": (composite.MASK_FIELDS, _mask),
    "photo": (style.PHOTO_SECTION.fields, lambda key, value: {"photo": {key: value}}),
    "photo.layers": (style.LAYERS_ITEM_FIELDS,
                     lambda key, value: {"photo": {"layers": [{key: value}]}}),
    "photo.lines": (style.LINE_FIELDS, lambda key, value: {"photo": {"lines": {key: value}}}),
    "mesh": (settings.MESH_FIELDS, lambda key, value: {"mesh": {key: value}}),
}
ALL_KEYS = sorted({key for fields, _ in PLACES.values() for key in fields})


def _parse(data: dict) -> None:
    """Every parser of a preset: the model's (and the composite's), the photo's, the mesh's."""
    preset = model.preset_from_dict(data)
    photo_style(preset)
    settings.resolve(preset, {})


def _error(place, key: str, value) -> str | None:
    """The parsers' error for ``key: value`` put at ``place``, or None if accepted."""
    data = {**copy.deepcopy(BASE), **place(key, value)}
    try:
        _parse(data)
    except PresetError as exc:
        return str(exc)
    return None


def _cases(kinds: tuple[str, ...]):
    return [pytest.param(name, key, id=f"{name}.{key}")
            for name, (fields, _) in PLACES.items()
            for key, spec in fields.items() if spec.kind in kinds]


def _vector(name: str, key: str, spec, value) -> list:
    if (name, key) == ("composite.mask", "edges"):
        return [value, 0.0]  # equal edges are refused for a reason of their own
    return [value] * spec.length


@pytest.mark.parametrize(("name", "key"), _cases(("number", "integer", "numbers")))
def test_a_declared_number_is_accepted_at_its_ends_and_refused_past_them(name, key):
    fields, place = PLACES[name]
    spec = fields[key]
    step = 1 if spec.kind == "integer" else max(1e-3 * (spec.high - spec.low), 1e-6)
    for value, accepted in ((spec.low, True), (spec.high, True),
                            (spec.low - step, False), (spec.high + step, False)):
        probe = _vector(name, key, spec, value) if spec.kind == "numbers" else value
        error = _error(place, key, probe)
        assert (error is None) == accepted, f"{name}.{key} = {probe}: {error}"
        if not accepted:
            high = f"{spec.high}" if spec.kind == "integer" else f"{spec.high:g}"
            assert f"{key}" in error and high in error, error  # the field and its range


@pytest.mark.parametrize(("name", "key"), _cases(("choice", "flag")))
def test_a_declared_choice_or_flag_is_accepted_and_nothing_else(name, key):
    fields, place = PLACES[name]
    spec = fields[key]
    allowed = spec.choices if spec.kind == "choice" else (True, False)
    for value in allowed:
        assert _error(place, key, value) is None, f"{name}.{key} = {value!r}"
    refused = ("no-such-choice", 1) if spec.kind == "choice" else (1, "true", None)
    for value in refused:
        if value is None and name == "mesh":
            continue  # the mesh section's None is "not given" (the caller's values too)
        assert _error(place, key, value) is not None, f"{name}.{key} = {value!r}"


@pytest.mark.parametrize("name", list(PLACES))
def test_every_key_the_parser_accepts_is_declared(name):
    fields, place = PLACES[name]
    for key in [*ALL_KEYS, "no_such_key"]:
        if key in fields:
            continue
        error = _error(place, key, 1)
        assert error is not None and f"{key}: unknown key" in error, f"{name}.{key}: {error}"


def test_every_required_key_is_required():
    for name, (fields, _) in PLACES.items():
        for key in (key for key, spec in fields.items() if spec.required):
            data = copy.deepcopy(BASE)
            if name == "preset":
                del data[key]
            elif name == "kernel":
                del data["kernel"][0][key]
            elif name == "composite":
                data["composite"] = {}
            else:
                assert name == "composite.mask", f"{name}.{key}: required, not checked here"
                data.update(_composite({"color": [1, 1, 1], "mask": {"at": 0.0}}))
            # The composite's layers, left out, are refused as any other non-list.
            with pytest.raises(PresetError, match=f"{key}: (missing|expected a list)"):
                _parse(data)


def _same(parsed, declared) -> bool:
    return list(parsed) == list(declared) if isinstance(declared, tuple) else parsed == declared


def test_the_photo_parser_fills_in_the_declared_defaults():
    parsed = photo_style(model.preset_from_dict({**BASE, "photo": {"lines": True}}))
    for key, spec in style.PHOTO_FIELDS.items():
        if spec.kind in ("number", "numbers", "choice"):
            assert _same(getattr(parsed, key), spec.default), key
    for layer in (parsed.layers[0], style.LayerStyle()):
        for key, spec in style.LAYER_FIELDS.items():
            assert _same(getattr(layer, key), spec.default), key
    for key, spec in style.LINE_FIELDS.items():
        owner = parsed.lines if key in ("color", "strength") else parsed.lines.settings
        assert _same(getattr(owner, key), spec.default), key
    assert photo_style(model.preset_from_dict(BASE)).lines is None  # the declared false


def test_the_mesh_parser_fills_in_the_declared_defaults():
    parsed = settings.resolve(model.preset_from_dict(BASE), {}).to_dict()
    for key, spec in settings.MESH_FIELDS.items():
        if spec.default is not None:
            assert _same(parsed[key], spec.default), key
    assert "spp" not in parsed and parsed["light"] == "-35,35,3"


def test_the_composite_parser_fills_in_the_declared_defaults():
    fields = composite.LAYER_FIELDS
    data = {"layers": [{"exemplar": fields["exemplar"].choices[0]},
                       {"preset": "hive", "mask": THRESHOLD}]}
    exemplar, preset = composite.validate_composite(data, "custom", model.preset_from_dict).layers
    assert _same(exemplar.color, fields["tint"].default)
    assert exemplar.tiles == fields["tiles"].default and exemplar.seed == fields["seed"].default
    assert preset.relief == fields["relief"].default
    assert preset.transfer.below is composite.MASK_FIELDS["below"].default
