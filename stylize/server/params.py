"""Request parameters -> validated :mod:`stylize.model` values.

A preset in a request is a bundled *name* (looked up in the bundled list only: a name is never
turned into a path, so no request can make the server read a file) or a whole preset *object*
(what the page's editor holds). Overrides are preset keys, dotted as for ``--set``
(``{"density": 0.5, "kernel.0.angle": 1.2}``), applied with :func:`stylize.model.apply_overrides`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from ..errors import PresetError, StylizeError
from ..model import (
    FILTERS,
    Preset,
    apply_overrides,
    bundled_preset_names,
    load_preset_data,
    parse_filter,
    parse_size,
    parse_uv,
    preset_from_dict,
)

DEFAULT_TEXTURE_PRESET = "hive"
VIEWS = ("albedo", "lit", "normals")
"""What a texture render shows: the albedo, the albedo lit through the bump normals (paper
Eq. 9) by a light from the upper left, or the tangent-space normals as colour."""


class NotFound(StylizeError):
    """A named thing (preset, sample) is not among the bundled ones (HTTP 404)."""


def bundled_data(name: str) -> dict:
    """The JSON of the bundled preset ``name``; anything else is :class:`NotFound`."""
    if not isinstance(name, str) or name not in bundled_preset_names():
        shown = name if isinstance(name, str) else json.dumps(name)
        raise NotFound(f"unknown preset {shown[:80]!r} (bundled: "
                       f"{', '.join(bundled_preset_names())})")
    return load_preset_data(name)


def preset_request_data(spec, overrides: dict | None = None,
                        default: str = DEFAULT_TEXTURE_PRESET) -> tuple[dict, str]:
    """(preset JSON with ``overrides`` applied, its name) from a bundled name or an object;
    not yet validated."""
    if spec is None:
        spec = default
    if isinstance(spec, str):
        data, name = bundled_data(spec), spec
    elif isinstance(spec, dict):
        data, name = spec, str(spec.get("name", "custom"))
    else:
        raise PresetError("preset: expected a bundled preset name or a preset object")
    if overrides is not None and not isinstance(overrides, dict):
        raise StylizeError("overrides: expected an object of preset keys")
    if overrides:
        assignments = [f"{key}={json.dumps(value)}" for key, value in overrides.items()]
        try:
            data = apply_overrides(data, assignments)
        except PresetError as exc:
            # apply_overrides words its messages for the CLI's --set.
            raise PresetError(str(exc).replace("--set ", "params: ", 1)) from None
    return data, name


def resolve_preset(spec, overrides: dict | None = None, default: str = DEFAULT_TEXTURE_PRESET
                   ) -> Preset:
    """A validated preset from a bundled name or a preset object, with ``overrides``."""
    data, name = preset_request_data(spec, overrides, default)
    return preset_from_dict(data, name=name)


def parse_params_text(text: str | None) -> dict:
    """The ``params`` form field: JSON object text (empty or absent means ``{}``)."""
    if text is None or not text.strip():
        return {}
    try:
        params = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StylizeError(f"params: malformed JSON at column {exc.colno}: {exc.msg}") from None
    if not isinstance(params, dict):
        raise StylizeError("params: expected a JSON object such as {\"preset\": \"hive\"}")
    return params


@dataclass(frozen=True)
class TextureRequest:
    """One texture render: what the texture tab's preview and its downloads ask for."""

    preset: Preset
    size: tuple[int, int]
    uv: tuple[float, float, float, float]
    filter: str
    view: str = "albedo"

    def params(self) -> dict:
        """The preset JSON plus the render settings, for the file's metadata."""
        data = self.preset.to_dict()
        data.update(size=list(self.size), uv=list(self.uv), filter=self.filter)
        return data


def texture_request(body: dict, max_pixels: int, default_size: tuple[int, int]
                    ) -> TextureRequest:
    """Validate ``{"preset": NAME|OBJECT, "overrides": {...}, "size": .., "uv": ..,
    "filter": .., "view": ..}``; size, uv and filter default to the preset's own."""
    if not isinstance(body, dict):
        raise StylizeError("expected a JSON object")
    preset = resolve_preset(body.get("preset"), body.get("overrides"))
    size = parse_size(body["size"]) if "size" in body else (preset.size or default_size)
    if size[0] * size[1] > max_pixels:
        raise StylizeError(f"size: {size[0]}x{size[1]} is over this server's limit of "
                           f"{max_pixels} pixels")
    uv = parse_uv(body["uv"]) if "uv" in body else (preset.uv or (0.0, 0.0, 1.0, 1.0))
    filter_ = parse_filter(body["filter"]) if "filter" in body else (preset.filter or FILTERS[0])
    view = body.get("view", "albedo")
    if view not in VIEWS:
        raise StylizeError(f"view: {json.dumps(view)} is not one of {', '.join(VIEWS)}")
    return TextureRequest(preset, size, uv, filter_, view)
