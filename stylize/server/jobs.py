"""The work the render thread does for requests: functions of a :class:`Renderer`.

Each ``*_job`` returns a closure for :meth:`RenderWorker.run`; everything GL happens inside
it, on the render thread. Encoding (PNG, JPEG) happens afterwards, off that thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import StylizeError
from ..images import srgb_decode
from .params import TextureRequest

# Light for the "lit" view, in tangent space (x = +u, y = +v = down the image, z = out of the
# surface): from the upper left and 45 degrees up, the usual convention for reading relief.
_LIGHT = np.array([-0.5, -0.5, 0.70710678], dtype=np.float32)
_AMBIENT = 0.3


class PhotoUnavailable(StylizeError):
    """The photo feature (``stylize.photo.stylize_photo``) is not installed (HTTP 503)."""


@dataclass
class Rendered:
    pixels: np.ndarray  # (H, W, 3) float32, linear RGB (or normals stored as data, see view)
    render_ms: float
    channels: tuple[np.ndarray, list[str]] | None = None  # every texture channel, for EXR


def texture_view(result, request: TextureRequest) -> np.ndarray:
    """(H, W, 3) linear RGB that shows ``request.view`` of a :class:`TextureResult`."""
    if request.view == "albedo":
        return result.albedo
    normals = result.normals(request.preset.bump)
    if request.view == "normals":
        # 0.5 + 0.5 n as the stored bytes: decoded here so the writer's sRGB curve undoes it.
        return srgb_decode(0.5 + 0.5 * normals)
    # Lambert with ambient, scaled so a flat surface (n = z) shows the albedo unchanged.
    shade = _AMBIENT + (1.0 - _AMBIENT) * np.clip(normals @ _LIGHT, 0.0, None)
    flat = _AMBIENT + (1.0 - _AMBIENT) * _LIGHT[2]
    return (result.albedo * (shade / flat)[..., None]).astype(np.float32)


def texture_job(request: TextureRequest, channels: bool = False) -> Callable:
    """Render ``request``; with ``channels``, also keep the EXR channels of ``stylize
    texture`` (R, G, B, height, dhdu, dhdv)."""
    def run(renderer) -> Rendered:
        started = time.perf_counter()
        result = renderer.render_texture(request.preset, size=request.size, uv=request.uv,
                                         filter=request.filter)
        pixels = texture_view(result, request)
        return Rendered(pixels, (time.perf_counter() - started) * 1000.0,
                        result.channels() if channels else None)

    return run


def photo_stylizer() -> Callable:
    """``stylize.photo.stylize_photo``, or :class:`PhotoUnavailable` saying what is missing."""
    try:
        from ..photo import stylize_photo
    except ImportError as exc:
        raise PhotoUnavailable(f"photo stylization is not available in this installation "
                               f"({exc})") from None
    return stylize_photo


def photo_mapping(value) -> dict[str, str] | None:
    """The ``mapping`` of a photo request: ``"rotation=B,density=G"`` text (as ``--map``) or
    an object ``{"rotation": "B"}``; checked by the photo feature's own parser."""
    if value is None or value == "" or value == {}:
        return None
    try:
        from ..photo.maps import check_mapping, parse_mapping
    except ImportError as exc:
        raise PhotoUnavailable(f"control images need the photo feature ({exc})") from None

    if isinstance(value, str):
        return parse_mapping(value, "mapping")
    if isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
        mapping = {str(k): v.strip().upper() for k, v in value.items()}
        check_mapping(mapping)
        return mapping
    raise StylizeError('mapping: expected "PARAM=CHANNEL,..." text or an object of channels')


def photo_job(stylize: Callable, rgb: np.ndarray, preset, control=None, mapping=None
              ) -> Callable:
    def run(renderer) -> Rendered:
        started = time.perf_counter()
        out = stylize(renderer, rgb, preset, control=control, mapping=mapping)
        out = np.asarray(out, dtype=np.float32)
        if out.shape != rgb.shape:
            raise RuntimeError(f"the photo stylizer returned shape {out.shape} for an input "
                               f"of shape {rgb.shape}")
        return Rendered(out, (time.perf_counter() - started) * 1000.0)

    return run
