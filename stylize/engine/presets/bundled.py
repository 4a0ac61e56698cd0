"""The presets that ship with stylize (this package's JSON files), read as data.

Apart from the package's ``__init__`` because the preset model reads them too: a composite's
preset layer may name a bundled preset, and validating it must not import the resolution
that imports the model.
"""

from __future__ import annotations

import json
from importlib import resources

from ...base.errors import NotFound, PresetError
from ...io.jsontext import JSONTextError, parse_json

PACKAGE = "stylize.engine.presets"
"""Where the bundled JSON files are (this module's package)."""
SCHEMA_SUFFIX = ".schema.json"
"""The JSON Schema beside the presets (:mod:`.schema`), which is no preset."""


def bundled_preset_names() -> list[str]:
    """Names of the presets that ship with stylize, sorted.

    Example:

    >>> from stylize.engine.presets import bundled_preset_names
    >>> names = bundled_preset_names()
    >>> names[:3], "hive" in names
    (['brushed', 'bubbles', 'cobblestones'], True)
    """
    folder = resources.files(PACKAGE)
    return sorted(p.name[:-5] for p in folder.iterdir()
                  if p.name.endswith(".json") and not p.name.endswith(SCHEMA_SUFFIX))


def parse_preset_json(text: str, where: str) -> dict:
    """A preset's JSON text as data; a malformed text is a :class:`PresetError` naming
    ``where``."""
    try:
        return parse_json(text)
    except JSONTextError as exc:
        raise PresetError(f"{where}: {exc}") from None


def bundled_preset_data(name: str) -> dict:
    """The JSON data of the bundled preset ``name``; anything else is :class:`NotFound`.

    Example:

    >>> from stylize.engine.presets import bundled_preset_data
    >>> bundled_preset_data("hive")["kernel"]
    [{'amplitude': 1.0, 'offset': [0.0, 0.0], 'scale': [0.16, 0.05], 'angle': 0.0}]
    >>> bundled_preset_data("hives")
    Traceback (most recent call last):
    ...
    stylize.base.errors.NotFound: unknown preset 'hives' (bundled: brushed, bubbles, ...)
    """
    if not isinstance(name, str) or name not in bundled_preset_names():
        shown = name if isinstance(name, str) else json.dumps(name)
        raise NotFound(f"unknown preset {shown[:80]!r} (bundled: "
                       f"{', '.join(bundled_preset_names())})")
    text = resources.files(PACKAGE).joinpath(f"{name}.json").read_text("utf-8")
    data = parse_preset_json(text, f"bundled preset {name!r}")
    # The file names its schema for editors; the data every entry point serves is the preset.
    data.pop("$schema", None)
    return data
