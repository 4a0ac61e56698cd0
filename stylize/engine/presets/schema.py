"""The JSON Schema of a preset file, written from the format's declarations
(:data:`stylize.engine.model.PRESET_FIELDS`, :data:`~stylize.engine.model.GAUSSIAN_FIELDS`,
the ``composite`` section's :data:`~stylize.engine.composite_spec.COMPOSITE_FIELDS`, and the
declarations of the sections owned above the engine, passed in), and shipped beside the
bundled presets as :data:`SCHEMA_FILE`, which each of them names in its ``"$schema"`` key, so
that an editor checks a preset as it is written.

The engine cannot see the ``photo`` and ``mesh`` sections (they are declared by the layers
that use them), so the complete schema is assembled at the top,
:mod:`stylize.cli.preset_schema`, which also rewrites the shipped file after a change to any
declaration::

    python -m stylize.cli.preset_schema

The schema says what a JSON validator can: keys, types, ranges, lengths and choices. The
parsers check a little more (``weights`` in order, a non-empty uv window, the size's pixel
count, which keys a composite layer or a mask's transfer allows, a camera's and a light's
numbers).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

from ...base.limits import MAX_SIDE
from ..fields import PresetField
from ..model import GAUSSIAN_FIELDS, PRESET_FIELDS
from .bundled import PACKAGE

SCHEMA_FILE = "preset.schema.json"
"""The shipped schema, in the bundled presets' folder (their ``"$schema"`` is this name)."""
DIALECT = "https://json-schema.org/draft/2020-12/schema"
SIZE_PATTERN = r"^\s*\d+\s*([xX]\s*\d+\s*)?$"
"""``N`` or ``WxH`` as text (the model's :func:`~stylize.engine.model.parse_size`)."""


def _property(spec: PresetField) -> dict:
    if spec.kind in ("number", "integer"):
        out = {"type": spec.kind, "minimum": spec.low, "maximum": spec.high}
    elif spec.kind == "numbers":
        out = {"type": "array", "items": {"type": "number", "minimum": spec.low,
                                          "maximum": spec.high},
               "minItems": spec.length, "maxItems": spec.length}
    elif spec.kind == "choice":
        out = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "text":
        out = {"type": "string"} if spec.pattern is None else {"type": "string",
                                                                "pattern": spec.pattern}
    elif spec.kind == "flag":
        out = {"type": "boolean"}
    elif spec.kind == "object":
        out = {"type": "object"} if spec.fields is None else _object(spec.fields)
    elif spec.kind == "list":
        out = {"type": "array", "items": _object(spec.fields), "minItems": spec.min_length,
               "maxItems": spec.length}
    elif spec.kind == "switch":
        out = {"anyOf": [{"type": "boolean"}, _object(spec.fields)]}
    elif spec.kind == "preset":
        # A bundled name (not listed, so that a new preset needs no new schema) or a preset.
        out = {"anyOf": [{"type": "string"}, {"type": "object"}]}
    elif spec.kind == "kernel":
        out = {"type": "array", "items": _object(GAUSSIAN_FIELDS), "minItems": 1,
               "maxItems": spec.length}
    elif spec.kind == "size":
        side = {"type": "integer", "minimum": 1, "maximum": MAX_SIDE}
        out = {"anyOf": [side, {"type": "string", "pattern": SIZE_PATTERN},
                         {"type": "array", "items": side, "minItems": 2, "maxItems": 2}]}
    elif spec.kind == "uv":
        out = {"anyOf": [{"type": "string"},
                         {"type": "array", "items": {"type": "number", "minimum": -1e7,
                                                     "maximum": 1e7},
                          "minItems": 4, "maxItems": 4}]}
    else:
        raise ValueError(f"no schema for a field of kind {spec.kind!r}")
    out = {"description": spec.description, **out}
    if spec.default is not None and not spec.required:
        out["default"] = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return out


def _object(fields: Mapping[str, PresetField]) -> dict:
    return {
        "type": "object",
        "properties": {key: _property(spec) for key, spec in fields.items()},
        "required": [key for key, spec in fields.items() if spec.required],
        "additionalProperties": False,
    }


def preset_schema(sections: Mapping[str, PresetField] | None = None) -> dict:
    """The JSON Schema (draft 2020-12) of a preset, from the model's declaration; each of
    ``sections`` (a key of :data:`~stylize.engine.model.PRESET_FIELDS`, declared by the layer
    that owns it) replaces the model's bare entry for that key."""
    sections = dict(sections or {})
    unknown = {key for key in sections
               if key not in PRESET_FIELDS or PRESET_FIELDS[key].kind != "object"}
    if unknown:
        raise ValueError(f"not a section of a preset: {sorted(unknown)[0]}")
    fields = {key: sections.get(key, spec) for key, spec in PRESET_FIELDS.items()}
    return {"$schema": DIALECT, "title": "stylize preset", **_object(fields)}


def schema_text(schema: dict) -> str:
    """``schema`` as the shipped file holds it."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def shipped_schema_path() -> Path:
    """Where the shipped schema file is, in the bundled presets' folder."""
    return Path(str(resources.files(PACKAGE).joinpath(SCHEMA_FILE)))


def shipped_schema_text() -> str:
    """The schema file shipped with the package."""
    return resources.files(PACKAGE).joinpath(SCHEMA_FILE).read_text("utf-8")
