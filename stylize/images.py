"""Image files through OpenImageIO: linear float32 in, linear float32 out.

Integer formats (PNG, JPEG, TIFF, WebP) store sRGB-encoded values; float formats (EXR, HDR,
float TIFF) store linear values. Every write goes to a temporary file beside the target and is
renamed into place, so a failed write never leaves a partial output behind. Parameters travel
in ``ImageDescription`` (kept by every format here) and ``stylize:params`` (PNG and EXR).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from . import __version__
from .errors import ImageError, StylizeError
from .files import reserve_temporary
from .limits import MAX_PIXELS

PARAMS_ATTRIBUTE = "stylize:params"
WRITE_FORMATS = {
    ".exr": "float", ".png": "int", ".tif": "int", ".tiff": "int",
    ".jpg": "int8", ".jpeg": "int8", ".webp": "int8",
}


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 transfer function, linear [0, 1] -> encoded [0, 1] (input clipped)."""
    x = np.clip(np.asarray(linear, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(
        np.float32
    )


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """Inverse of :func:`srgb_encode`."""
    x = np.asarray(encoded, dtype=np.float32)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4)).astype(
        np.float32
    )


def normals_as_data(normals: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) values that a writer's sRGB curve turns into 0.5 + 0.5 n (times ``weight``,
    (H, W), where given): a normal map is data, not colour, and must be stored unchanged."""
    stored = 0.5 + 0.5 * np.asarray(normals)
    if weight is not None:
        stored = np.asarray(weight)[..., None] * stored
    return srgb_decode(stored)


@dataclass
class Image:
    pixels: np.ndarray  # (H, W, C) float32, linear
    channel_names: list[str]
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def size(self) -> tuple[int, int]:
        return self.pixels.shape[1], self.pixels.shape[0]

    def rgb(self) -> np.ndarray:
        """(H, W, 3) linear RGB: grey replicated, alpha dropped."""
        px = self.pixels
        if px.shape[2] == 1 or px.shape[2] == 2:
            return np.repeat(px[..., :1], 3, axis=2)
        return np.ascontiguousarray(px[..., :3])


def _is_linear(spec: oiio.ImageSpec) -> bool:
    if spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE):
        return True
    space = str(spec.getattribute("oiio:ColorSpace") or "").lower()
    return "lin" in space and "srgb" not in space


def _first_line(message: str) -> str:
    """A library's (often multi-line, repeated) error as one line for a one-line message."""
    lines = message.strip().splitlines()
    return lines[0] if lines else ""


def read_header(path: str | os.PathLike, max_pixels: int = MAX_PIXELS) -> oiio.ImageSpec:
    """The image's spec, read from its header only; checks the pixel limit before decoding."""
    path = str(path)
    if not os.path.isfile(path):
        raise ImageError(f"{path}: no such file")
    if os.path.getsize(path) == 0:
        raise ImageError(f"{path}: the file is empty")
    handle = oiio.ImageInput.open(path)
    if handle is None:
        reason = oiio.geterror().strip().splitlines()
        raise ImageError(f"{path}: not a readable image ({reason[0] if reason else 'unknown'})")
    spec = handle.spec()
    handle.close()
    if spec.width <= 0 or spec.height <= 0:
        raise ImageError(f"{path}: the image has no pixels")
    if spec.width * spec.height > max_pixels:
        raise ImageError(f"{path}: {spec.width}x{spec.height} is over the limit of "
                         f"{max_pixels} pixels")
    return spec


def read_image(path: str | os.PathLike, max_pixels: int = MAX_PIXELS, raw: bool = False) -> Image:
    """Decode an image to linear float32, EXIF orientation applied, sRGB decoded.

    ``raw=True`` keeps the values as stored (no sRGB decoding), for images that hold data
    rather than colour, such as control maps.
    """
    spec = read_header(path, max_pixels)
    path = str(path)
    buf = oiio.ImageBuf(path)
    if buf.has_error:
        raise ImageError(f"{path}: cannot decode ({_first_line(buf.geterror())})")
    if int(spec.getattribute("Orientation") or 1) != 1:
        buf = oiio.ImageBufAlgo.reorient(buf)
    pixels = buf.get_pixels(oiio.FLOAT)
    if buf.has_error or pixels is None:
        raise ImageError(f"{path}: cannot decode, the file may be truncated "
                         f"({_first_line(buf.geterror()) or 'no pixels'})")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.ndim == 4:  # volume images: keep the first slice
        pixels = pixels[0]
    if not np.all(np.isfinite(pixels)):
        pixels = np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0)
    names = list(spec.channelnames)
    if not raw and not _is_linear(spec):
        colour = min(pixels.shape[2], 3) if pixels.shape[2] != 2 else 1
        pixels[..., :colour] = srgb_decode(pixels[..., :colour])
    metadata = {}
    for key in ("ImageDescription", "Software", PARAMS_ATTRIBUTE):
        value = spec.getattribute(key)
        if value:
            metadata[key] = str(value)
    return Image(np.ascontiguousarray(pixels), names, metadata)


def read_params(path: str | os.PathLike) -> dict:
    """The parameters stylize stored in an output file."""
    spec = read_header(path)
    for key in (PARAMS_ATTRIBUTE, "ImageDescription"):
        text = spec.getattribute(key)
        if text:
            try:
                data = json.loads(str(text))
            except json.JSONDecodeError:
                continue
            if isinstance(data, dict):
                return data
    raise ImageError(f"{path}: no stylize parameters in the metadata")


def write_image(
    path: str | os.PathLike,
    pixels: np.ndarray,
    channel_names: list[str] | None = None,
    params: dict | None = None,
    bits: int = 8,
) -> Path:
    """Write (H, W, C) linear float32 ``pixels``; integer formats get sRGB colour channels.

    ``bits`` (8 or 16) applies where the format allows (PNG, TIFF); EXR is always float32.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in WRITE_FORMATS:
        raise ImageError(f"{path}: unsupported output format {ext or '(none)'} "
                         f"(use {', '.join(sorted(WRITE_FORMATS))})")
    if bits not in (8, 16):
        raise ImageError(f"{path}: --bits must be 8 or 16")
    kind = WRITE_FORMATS[ext]
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    height, width, channels = pixels.shape
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ImageError(f"{path}: the folder {folder} does not exist")

    if kind == "float":
        data, fmt = pixels, oiio.FLOAT
    else:
        encoded = pixels.copy()
        colour = min(channels, 3)
        encoded[..., :colour] = srgb_encode(pixels[..., :colour])
        encoded = np.clip(encoded, 0.0, 1.0)
        if kind == "int" and bits == 16:
            data, fmt = np.round(encoded * 65535).astype(np.uint16), oiio.UINT16
        else:
            data, fmt = np.round(encoded * 255).astype(np.uint8), oiio.UINT8
    spec = oiio.ImageSpec(width, height, channels, fmt)
    if channel_names:
        spec.channelnames = tuple(channel_names)
    spec.attribute("Software", f"stylize {__version__}")
    if params is not None:
        text = json.dumps(params, sort_keys=True)
        spec.attribute("ImageDescription", text)
        spec.attribute(PARAMS_ATTRIBUTE, text)
    if kind != "float":
        spec.attribute("oiio:ColorSpace", "srgb_rec709_scene")
    if ext in (".jpg", ".jpeg", ".webp"):
        spec.attribute("Compression", "jpeg:95" if ext != ".webp" else "webp:95")

    try:
        temp = str(reserve_temporary(folder, path.stem, ext))
    except StylizeError as exc:
        raise ImageError(str(exc)) from None
    try:
        out = oiio.ImageOutput.create(temp)
        if out is None or not out.open(temp, spec):
            reason = (out.geterror() if out else oiio.geterror()).strip()
            raise ImageError(f"{path}: cannot write ({reason or 'unknown error'})")
        ok = out.write_image(np.ascontiguousarray(data))
        error = out.geterror().strip()
        out.close()
        if not ok:
            raise ImageError(f"{path}: cannot write ({error or 'unknown error'})")
        os.replace(temp, path)
    except OSError as exc:
        raise ImageError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        if os.path.exists(temp):
            os.unlink(temp)
    return path
