"""The complete JSON Schema of a preset: the engine's declaration of the format with the
sections declared above the engine (``photo`` by :mod:`stylize.photo.style`, ``mesh`` by
:mod:`stylize.mesh.settings`), which only this top layer sees together. Rewrite the shipped
file (:data:`stylize.engine.presets.schema.SCHEMA_FILE`) after a change to any declaration::

    python -m stylize.cli.preset_schema

``stylize presets --schema`` prints the same schema.
"""

from __future__ import annotations

from ..engine.presets.schema import preset_schema, schema_text, shipped_schema_path
from ..mesh.settings import MESH_SECTION
from ..photo.style import PHOTO_SECTION

SECTIONS = {"photo": PHOTO_SECTION, "mesh": MESH_SECTION}
"""The sections of a preset that are declared above the engine, by key."""


def complete_schema() -> dict:
    """The JSON Schema of a preset with every section's keys, as shipped."""
    return preset_schema(SECTIONS)


def complete_schema_text() -> str:
    """:func:`complete_schema` as the shipped file holds it."""
    return schema_text(complete_schema())


if __name__ == "__main__":
    target = shipped_schema_path()
    target.write_text(complete_schema_text(), "utf-8")
    print(f"wrote {target}")
