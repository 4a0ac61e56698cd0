"""Request bodies -> the jobs of :mod:`stylize.core`: the HTTP side's parsing only.

A preset in a request is a bundled *name* (looked up in the bundled list only: a name is never
turned into a path, so no request can make the server read a file) or a whole preset *object*
(what the page's editor holds). Overrides are an object of dotted preset keys
(``{"density": 0.5, "kernel.0.angle": 1.2}``). Every default, range and rule is the core's;
errors name the JSON key.
"""

from __future__ import annotations

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..engine.presets import Override
from ..engine.presets import resolve_preset as resolve_source
from ..io.jsontext import JSONTextError, MalformedJSON
from ..io.jsontext import parse_json as parse_json_text
from ..mesh.jobs import LiveViewJob, MeshViewJob, live_view_job, mesh_preset, mesh_view_job
from ..texture.jobs import DEFAULT_TEXTURE_PRESET, TextureJob, texture_job


def request_overrides(value) -> list[Override]:
    """The ``overrides`` object of a request as (key, value) pairs."""
    if value is None:
        return []
    if not isinstance(value, dict):
        raise StylizeError("overrides: expected an object of preset keys")
    return list(value.items())


def resolve_preset(spec, overrides: dict | None = None, default: str = DEFAULT_TEXTURE_PRESET
                   ) -> Preset:
    """A validated preset from a bundled name or a preset object, with ``overrides``."""
    return resolve_source(default if spec is None else spec, request_overrides(overrides),
                          files=False)


def parse_json(text: str | bytes, what: str = "the body") -> object:
    """JSON from a client through :func:`stylize.io.jsontext.parse_json` (the CLI's rules:
    bounded nesting, numbers the interpreter can convert), every failure a one-line
    :class:`StylizeError` naming ``what`` (a 400), never the RecursionError or ValueError
    that 10⁵ brackets or a 5000-digit integer raise in :func:`json.loads`."""
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return parse_json_text(text)
    except UnicodeDecodeError as exc:
        raise StylizeError(f"{what} is not JSON (not UTF-8 text: {exc.reason})") from None
    except MalformedJSON as exc:
        raise StylizeError(f"{what} is not JSON ({exc})") from None
    except JSONTextError as exc:
        raise StylizeError(f"{what}: {exc}") from None


def parse_params_text(text: str | None) -> dict:
    """The ``params`` form field: JSON object text (empty or absent means ``{}``)."""
    if text is None or not text.strip():
        return {}
    params = parse_json(text, "params")
    if not isinstance(params, dict):
        raise StylizeError("params: expected a JSON object such as {\"preset\": \"hive\"}")
    return params


def _body(body) -> dict:
    if not isinstance(body, dict):
        raise StylizeError("expected a JSON object")
    return body


def texture_request(body: dict, max_pixels: int, default_size: tuple[int, int]
                    ) -> TextureJob:
    """``{"preset": NAME|OBJECT, "overrides": {...}, "size": .., "uv": .., "filter": ..,
    "view": ..}`` as a texture job; size, uv and filter default to the preset's own."""
    body = _body(body)
    return texture_job(resolve_preset(body.get("preset"), body.get("overrides")),
                       size=body.get("size"), uv=body.get("uv"), filter=body.get("filter"),
                       view=body.get("view"), default_size=default_size,
                       max_pixels=max_pixels)


def mesh_request(body: dict, max_pixels: int) -> MeshViewJob:
    """The Mesh view's request: ``mesh``, ``preset``, ``overrides``, ``camera``,
    ``filters``, ``shade``, ``uv_scale``, ``mapping``, ``size`` (all optional)."""
    body = _body(body)
    preset = mesh_preset(body.get("preset"), request_overrides(body.get("overrides")),
                         files=False)
    return mesh_view_job(preset, mesh=body.get("mesh"), filters=body.get("filters"),
                         size=body.get("size"), camera=body.get("camera"),
                         shade=body.get("shade"), uv_scale=body.get("uv_scale"),
                         mapping=body.get("mapping"), max_pixels=max_pixels)


def live_request(body: dict, max_pixels: int, default_preset: str) -> LiveViewJob:
    """The Live view's request: ``mesh``, ``preset``, ``overrides``, ``azimuth``, ``size``,
    ``strokes``."""
    body = _body(body)
    preset = resolve_preset(body.get("preset"), body.get("overrides"), default=default_preset)
    return live_view_job(preset, mesh=body.get("mesh"), azimuth=body.get("azimuth"),
                         size=body.get("size"), strokes=body.get("strokes"),
                         max_pixels=max_pixels)
