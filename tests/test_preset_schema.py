"""The preset format is declared once (``PRESET_FIELDS`` and ``GAUSSIAN_FIELDS`` in
stylize/engine/model.py, each section beside the code that owns it): the parsers validate by
it, and the JSON Schema shipped beside the bundled presets is written from all of it
(stylize/cli/preset_schema.py). Every bundled preset names that schema and passes it.

The schema is checked with a small validator of the subset it uses (below), so that the
tests need no JSON Schema package; where ``jsonschema`` is installed it checks too.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from stylize.base.errors import FieldError
from stylize.cli.preset_schema import SECTIONS, complete_schema, complete_schema_text
from stylize.engine.model import PRESET_FIELDS, preset_from_dict
from stylize.engine.presets import bundled_preset_data, bundled_preset_names
from stylize.engine.presets.schema import SCHEMA_FILE, preset_schema, shipped_schema_text

PRESETS = Path(__file__).resolve().parent.parent / "stylize" / "engine" / "presets"
KEYWORDS = {"$schema", "title", "description", "default", "type", "minimum", "maximum",
            "enum", "items", "minItems", "maxItems", "properties", "required",
            "additionalProperties", "anyOf", "pattern"}


def _type_holds(kind: str, value) -> bool:
    if kind == "integer":
        return (isinstance(value, int) and not isinstance(value, bool)) or (
            isinstance(value, float) and value.is_integer())
    if kind == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, {"string": str, "array": list, "object": dict,
                              "boolean": bool}[kind])


def violations(schema: dict, value, where: str = "") -> list[str]:
    """What ``value`` breaks of ``schema`` (the keywords of :data:`KEYWORDS`), by path."""
    unknown = set(schema) - KEYWORDS
    assert not unknown, f"the validator does not know {sorted(unknown)}"
    found = []
    if "anyOf" in schema:
        if all(violations(option, value, where) for option in schema["anyOf"]):
            found.append(f"{where}: matches none of anyOf")
    if "type" in schema and not _type_holds(schema["type"], value):
        return [*found, f"{where}: not of type {schema['type']}"]
    if "enum" in schema and value not in schema["enum"]:
        found.append(f"{where}: not one of {schema['enum']}")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if "minimum" in schema and not value >= schema["minimum"]:
            found.append(f"{where}: below {schema['minimum']}")
        if "maximum" in schema and not value <= schema["maximum"]:
            found.append(f"{where}: above {schema['maximum']}")
    if isinstance(value, str) and "pattern" in schema and not re.search(schema["pattern"], value):
        found.append(f"{where}: does not match {schema['pattern']}")
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0):
            found.append(f"{where}: fewer than {schema['minItems']} items")
        if len(value) > schema.get("maxItems", math.inf):
            found.append(f"{where}: more than {schema['maxItems']} items")
        if "items" in schema:
            for i, item in enumerate(value):
                found += violations(schema["items"], item, f"{where}.{i}")
    if isinstance(value, dict):
        properties = schema.get("properties", {})
        found += [f"{where}.{key}: missing" for key in schema.get("required", [])
                  if key not in value]
        for key, item in value.items():
            if key in properties:
                found += violations(properties[key], item, f"{where}.{key}")
            elif schema.get("additionalProperties", True) is False:
                found.append(f"{where}.{key}: not allowed")
    return found


def _file(name: str) -> dict:
    return json.loads((PRESETS / f"{name}.json").read_text("utf-8"))


def test_the_shipped_schema_is_the_one_the_declaration_gives():
    assert shipped_schema_text() == complete_schema_text()
    assert json.loads(shipped_schema_text()) == complete_schema()


def test_every_section_is_declared_in_full():
    properties = complete_schema()["properties"]
    sections = [key for key, spec in PRESET_FIELDS.items() if spec.kind == "object"]
    assert sorted(sections) == ["composite", "mesh", "photo"]
    for key in sections:
        assert properties[key]["additionalProperties"] is False, key
        assert properties[key]["properties"], key
    assert preset_schema()["properties"]["photo"] == {
        "description": PRESET_FIELDS["photo"].description, "type": "object"}
    with pytest.raises(ValueError, match="not a section"):
        preset_schema({"frequency": SECTIONS["photo"]})


def test_the_schema_is_no_bundled_preset():
    assert "preset.schema" not in bundled_preset_names()
    assert len(bundled_preset_names()) == len(list(PRESETS.glob("*.json"))) - 1


@pytest.mark.parametrize("name", bundled_preset_names())
def test_every_bundled_preset_names_the_schema(name):
    data = _file(name)
    assert data["$schema"] == SCHEMA_FILE
    assert (PRESETS / data["$schema"]).is_file()


@pytest.mark.parametrize("name", bundled_preset_names())
def test_every_bundled_preset_passes_the_schema(name):
    assert violations(complete_schema(), _file(name)) == []


def test_the_bundled_presets_hold_the_photo_and_composite_sections():
    sections = {key for name in bundled_preset_names() for key in _file(name)}
    assert {"photo", "composite"} <= sections


@pytest.mark.parametrize("request_", [{}, {"camera": "grazing", "spp": 4, "shade": "albedo"},
                                      {"camera": "30,-20,3.5", "light": "10,60"}])
def test_the_mesh_section_an_output_stores_passes_the_schema(request_):
    from stylize.mesh.settings import resolve

    data = _file("hive")
    data["mesh"] = resolve(preset_from_dict(bundled_preset_data("hive")), request_).to_dict()
    assert violations(complete_schema(), data) == []


def test_the_parser_ignores_the_schema_key():
    data = bundled_preset_data("hive")
    assert "$schema" not in data
    assert preset_from_dict({**data, "$schema": "elsewhere.json"}) == preset_from_dict(data)


@pytest.mark.parametrize("change", [
    {"density": 1.5}, {"impulses_per_cell": 0}, {"weights": [1.0]}, {"rotation_mode": "spin"},
    {"kernel": []}, {"size": "12 by 3"}, {"uv": [0, 0, 1]}, {"unknown": 1},
    {"kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [5.0, 0.1], "angle": 0}]},
    {"composite": {"layers": [{"color": [0, 0, 0]}]}},
    {"composite": {"layers": [{"color": [0, 0, 0]}, {"color": [1, 1, 1], "mask": {}}]}},
    {"composite": {"layers": [{"color": [0, 0, 0]}, {"color": [1, 1, 1],
                                                      "mask": {"transfer": "step"}}]}},
    {"composite": {"layers": [{"exemplar": "nowhere"}, {"color": [1, 1, 1]}]}},
])
def test_what_the_schema_refuses_the_parser_refuses(change):
    data = {**bundled_preset_data("hive"), **change}
    assert violations(complete_schema(), data) != []
    with pytest.raises(FieldError):
        preset_from_dict(data)


@pytest.mark.parametrize("section", [
    {"photo": {"density": "brightness"}}, {"photo": {"paper": [1, 1]}},
    {"photo": {"lines": {"width": 9}}}, {"photo": {"lines": 1}},
    {"photo": {"layers": [{}, {}, {}, {}]}}, {"photo": {"layers": [{"unknown": 1}]}},
    {"mesh": {"roughness": 3}}, {"mesh": {"spp": 0}}, {"mesh": {"shade": "flat"}},
    {"mesh": {"camera": "above"}}, {"mesh": {"light": "1"}}, {"mesh": {"slope_pairs": 1}},
    {"mesh": {"unknown": 1}},
])
def test_what_the_schema_refuses_in_a_section_its_module_refuses(section):
    from stylize.base.errors import PresetError
    from stylize.mesh.settings import resolve
    from stylize.photo import photo_style

    data = {**bundled_preset_data("hive"), **section}
    assert violations(complete_schema(), data) != []
    with pytest.raises(PresetError):
        preset = preset_from_dict(data)
        photo_style(preset) if "photo" in section else resolve(preset, {})


def test_a_missing_key_is_refused_by_both():
    data = bundled_preset_data("hive")
    del data["frequency"]
    assert violations(complete_schema(), data) == [".frequency: missing"]
    with pytest.raises(FieldError, match="frequency: missing"):
        preset_from_dict(data)


def test_a_validator_of_the_standard_agrees():
    jsonschema = pytest.importorskip("jsonschema")
    schema = complete_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for name in bundled_preset_names():
        assert list(validator.iter_errors(_file(name))) == []


def test_stylize_presets_schema_prints_the_shipped_schema(capsys):
    from stylize.cli.command_line import main

    assert main(["presets", "--schema"]) == 0
    assert capsys.readouterr().out == shipped_schema_text()
