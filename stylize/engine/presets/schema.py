"""The JSON Schema of a preset file, written from the preset model's one declaration of the
format (:data:`stylize.engine.model.PRESET_FIELDS`, :data:`~stylize.engine.model.GAUSSIAN_FIELDS`),
and shipped beside the bundled presets as :data:`SCHEMA_FILE`, which each of them names in its
``"$schema"`` key, so that an editor checks a preset as it is written.

The schema says what a JSON validator can: keys, types, ranges, lengths and choices. The
model checks a little more (``weights`` in order, a non-empty uv window, the size's pixel
count, the ``photo``, ``mesh`` and ``composite`` sections, which their own modules validate).
Regenerate the shipped file after changing the declaration::

    python -m stylize.engine.presets.schema
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from ...base.limits import MAX_SIDE
from ..model import GAUSSIAN_FIELDS, PRESET_FIELDS, PresetField
from .bundled import PACKAGE

SCHEMA_FILE = "preset.schema.json"
"""The shipped schema, in the bundled presets' folder (their ``"$schema"`` is this name)."""
DIALECT = "https://json-schema.org/draft/2020-12/schema"
SIZE_PATTERN = r"^\s*\d+\s*([xX]\s*\d+\s*)?$"
"""``N`` or ``WxH`` as text (the model's :func:`~stylize.engine.model.parse_size`)."""


def _property(spec: PresetField, gaussian: dict) -> dict:
    if spec.kind in ("number", "integer"):
        out = {"type": spec.kind, "minimum": spec.low, "maximum": spec.high}
    elif spec.kind == "numbers":
        out = {"type": "array", "items": {"type": "number", "minimum": spec.low,
                                          "maximum": spec.high},
               "minItems": spec.length, "maxItems": spec.length}
    elif spec.kind == "choice":
        out = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "text":
        out = {"type": "string"}
    elif spec.kind == "object":
        out = {"type": "object"}
    elif spec.kind == "kernel":
        out = {"type": "array", "items": gaussian, "minItems": 1, "maxItems": spec.length}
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


def _object(fields: dict[str, PresetField], gaussian: dict) -> dict:
    return {
        "type": "object",
        "properties": {key: _property(spec, gaussian) for key, spec in fields.items()},
        "required": [key for key, spec in fields.items() if spec.required],
        "additionalProperties": False,
    }


def preset_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a preset, from the model's declaration."""
    gaussian = _object(GAUSSIAN_FIELDS, {})
    return {"$schema": DIALECT, "title": "stylize preset",
            **_object(PRESET_FIELDS, gaussian)}


def schema_text() -> str:
    """:func:`preset_schema` as the shipped file holds it."""
    return json.dumps(preset_schema(), indent=2, ensure_ascii=False) + "\n"


def shipped_schema_text() -> str:
    """The schema file shipped with the package."""
    return resources.files(PACKAGE).joinpath(SCHEMA_FILE).read_text("utf-8")


if __name__ == "__main__":
    target = Path(str(resources.files(PACKAGE).joinpath(SCHEMA_FILE)))
    target.write_text(schema_text(), "utf-8")
    print(f"wrote {target}")
