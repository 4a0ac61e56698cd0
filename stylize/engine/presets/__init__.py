"""The bundled presets (this package's JSON files) and the one way any entry point turns a
preset *source* into a validated :class:`~stylize.engine.model.Preset`.

A source is a bundled name, a path to a JSON file (only where the caller allows files: the
server never turns a name into a path), or the preset data itself (a dict, as the app's
editor holds it). :func:`resolve_preset` then applies overrides, dotted preset keys with
values (``("kernel.0.angle", 0.5)``), and validates. Each adapter parses its own syntax into
those pairs: ``--set KEY=JSON`` on the command line, an ``overrides`` object over HTTP.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from pathlib import Path

from ...base.errors import OverrideError, PresetError
from ...io.jsontext import JSONTextError, MalformedJSON, parse_json
from ..model import Preset, preset_from_dict
from .bundled import bundled_preset_data, bundled_preset_names, parse_preset_json

Override = tuple[str, object]
"""A dotted preset key and the value to put there.

Example:

>>> from stylize.engine.presets import Override, resolve_preset
>>> turn: Override = ("kernel.0.angle", 0.5)
>>> resolve_preset("hive", [turn]).kernel[0].angle
0.5
"""


def load_preset_data(spec: str) -> dict:
    """JSON data for a bundled preset name or a path to a JSON file."""
    if spec in bundled_preset_names():
        return bundled_preset_data(spec)
    path = Path(spec)
    if not path.suffix and not path.exists():
        names = ", ".join(bundled_preset_names())
        raise PresetError(f"unknown preset {spec!r} (bundled: {names}; or a .json path)")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PresetError(f"cannot read preset {spec!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise PresetError(f"preset file {spec!r}: not UTF-8 text (byte "
                          f"0x{exc.object[exc.start]:02x} at offset {exc.start}); save it as "
                          f"UTF-8") from None
    return parse_preset_json(text, f"preset file {spec!r}")


def apply_overrides(data: dict, overrides: Iterable[Override]) -> dict:
    """A copy of ``data`` with each (dotted key, value) applied.

    ``("kernel.0.angle", 0.5)`` sets the first Gaussian's angle; ``("weights", [0.5, 1])`` a
    list. A key that does not exist yet may be added at the last level only, so typos in the
    middle of a path are reported (:class:`OverrideError`) rather than silently creating
    objects. Values are validated later, with the whole preset.
    """
    result = copy.deepcopy(data)
    for key, value in overrides:
        if not isinstance(key, str) or not key:
            raise OverrideError(str(key), "expected a dotted preset key")
        parts = key.split(".")
        node = result
        for depth, part in enumerate(parts[:-1]):
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise OverrideError(key, f"{where} is not an index of the list")
                node = node[int(part)]
            elif isinstance(node, dict):
                if part not in node:
                    raise OverrideError(key, f"{where} does not exist")
                node = node[part]
            else:
                raise OverrideError(key, f"{where} is not an object or list")
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise OverrideError(key, f"{last} is not an index of the list")
            node[int(last)] = copy.deepcopy(value)
        elif isinstance(node, dict):
            node[last] = copy.deepcopy(value)
        else:
            raise OverrideError(key, f"cannot set inside a {type(node).__name__}")
    return result


def preset_source_data(source, *, files: bool = True) -> tuple[dict, str]:
    """(JSON data, default name) of a preset source: a bundled name, a JSON file path (when
    ``files``), or the data itself (a dict)."""
    if isinstance(source, dict):
        return copy.deepcopy(source), str(source.get("name", "custom"))
    if isinstance(source, str):
        if not files:
            return bundled_preset_data(source), source
        name = source if source in bundled_preset_names() else Path(source).stem
        return load_preset_data(source), name
    raise PresetError("preset: expected a bundled preset name or a preset object")


def resolve_preset_data(
    source,
    overrides: Sequence[Override] = (),
    *,
    seed: int | None = None,
    files: bool = True,
    sections: Sequence[str] = (),
    defaults: dict | None = None,
) -> tuple[dict, str]:
    """(preset data, name) before validation: the source, its empty ``sections`` added (so
    an override such as ``mesh.camera`` works on any preset), the ``overrides``, ``seed``,
    then ``defaults`` for keys still absent.

    Example:

    >>> from stylize.engine.presets import resolve_preset_data
    >>> data, name = resolve_preset_data("hive", [("mesh.camera", "grazing")],
    ...                                  sections=["mesh"], seed=7)
    >>> name, data["mesh"], data["seed"]
    ('hive', {'camera': 'grazing'}, 7)
    """
    data, name = preset_source_data(source, files=files)
    for section in sections:
        data.setdefault(section, {})
    data = apply_overrides(data, overrides)
    if seed is not None:
        data["seed"] = seed
    for key, value in (defaults or {}).items():
        data.setdefault(key, value)
    return data, name


def resolve_preset(source, overrides: Sequence[Override] = (), **options) -> Preset:
    """A validated preset from ``source`` with ``overrides``; ``options`` as
    :func:`resolve_preset_data` (``seed``, ``files``, ``sections``, ``defaults``).

    Example:

    >>> from stylize.engine.presets import resolve_preset
    >>> resolve_preset("hive", [("density", 0.5)]).density
    0.5
    >>> resolve_preset("/etc/passwd", files=False)  # a server's request names no file
    Traceback (most recent call last):
    ...
    stylize.base.errors.NotFound: unknown preset '/etc/passwd' (bundled: brushed, ...)
    """
    data, name = resolve_preset_data(source, overrides, **options)
    return preset_from_dict(data, name=name)


def parse_assignment(text: str) -> Override:
    """``"KEY=VALUE"`` -> (KEY, VALUE parsed as JSON, or the text itself when it is not
    JSON): ``kernel.0.angle=0.5``, ``weights=[0.5,1]``, ``photo.density=darkness``.

    Example:

    >>> from stylize.engine.presets import parse_assignment
    >>> parse_assignment("weights=[0.5,1]"), parse_assignment("photo.density=darkness")
    (('weights', [0.5, 1]), ('photo.density', 'darkness'))
    """
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise OverrideError(text[:80], "expected KEY=VALUE")
    try:
        return key, parse_json(value)
    except MalformedJSON:
        return key, value
    except JSONTextError as exc:
        raise OverrideError(key, str(exc)) from None


def load_preset(spec: str, overrides: Sequence[Override | str] = ()) -> Preset:
    """A bundled or file preset, validated, with overrides given as pairs or as
    ``"KEY=VALUE"`` text: ``load_preset("hive", ["density=0.5"])``.

    Example:

    >>> from stylize import load_preset
    >>> preset = load_preset("hive", ["density=0.5", ("kernel.0.angle", 0.2)])
    >>> preset.name, preset.frequency, preset.density, preset.kernel[0].angle
    ('hive', 12.0, 0.5, 0.2)
    """
    pairs = [parse_assignment(o) if isinstance(o, str) else o for o in overrides]
    return resolve_preset(spec, pairs)


def photo_preset_names() -> list[str]:
    """Bundled presets made for photographs (their JSON has a ``"photo"`` section), sorted.

    Example:

    >>> from stylize.photo import photo_preset_names
    >>> photo_preset_names()[:2], "hive" in photo_preset_names()  # hive has no photo section
    (['hatching', 'mosaic'], False)
    """
    return [name for name in bundled_preset_names() if "photo" in bundled_preset_data(name)]


__all__ = [
    "Override", "bundled_preset_data", "bundled_preset_names", "load_preset",
    "parse_assignment", "photo_preset_names", "resolve_preset", "resolve_preset_data",
]
