"""Image files through OpenImageIO: linear float32 in, linear float32 out.

Integer formats (PNG, JPEG, TIFF, WebP) store sRGB-encoded values; float formats (EXR, HDR,
float TIFF) store linear values. Every write goes to a temporary file beside the target and is
renamed into place, so a failed write never leaves a partial output behind. Parameters travel
in ``ImageDescription`` (kept by every format here) and ``stylize:params`` (PNG and EXR).

Example:

>>> import numpy as np
>>> from stylize.io.images import read_image, read_params, write_image
>>> write_image("grey.png", np.full((2, 3, 3), 0.5), params={"preset": "hive"})
PosixPath('grey.png')
>>> image = read_image("grey.png")  # 188 of 255 in the file (sRGB), linear again here
>>> image.size, round(float(image.pixels[0, 0, 0]), 3), read_params("grey.png")
((3, 2), 0.503, {'preset': 'hive'})
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .. import __version__
from ..base.errors import ImageError, StylizeError
from ..base.limits import MAX_PIXELS
from .files import reserve_temporary
from .jsontext import JSONTextError, MalformedJSON, parse_json

PARAMS_ATTRIBUTE = "stylize:params"
WRITE_FORMATS = {
    ".exr": "float", ".png": "int", ".tif": "int", ".tiff": "int",
    ".jpg": "int8", ".jpeg": "int8", ".webp": "int8",
}
WRITE_BAND_PIXELS = 1024 * 1024
"""Most pixels :func:`write_image` converts at once, so the sRGB encoding's and quantising's
temporaries (about 63 bytes a pixel) are a band's, not the image's; an image of at most this
many pixels is written in one call."""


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


def _open(path: str, max_pixels: int):
    """An open ImageInput on ``path`` and its spec, the pixel limit checked from the header
    before anything is decoded; the caller closes it."""
    if not os.path.isfile(path):
        raise ImageError(f"{path}: no such file")
    if os.path.getsize(path) == 0:
        raise ImageError(f"{path}: the file is empty")
    handle = oiio.ImageInput.open(path)
    if handle is None:
        reason = _first_line(oiio.geterror())
        raise ImageError(f"{path}: not a readable image ({reason or 'unknown'})")
    spec = handle.spec()
    if spec.width <= 0 or spec.height <= 0 or spec.width * spec.height > max_pixels:
        handle.close()
        if spec.width <= 0 or spec.height <= 0:
            raise ImageError(f"{path}: the image has no pixels")
        raise ImageError(f"{path}: {spec.width}x{spec.height} is over the limit of "
                         f"{max_pixels} pixels")
    return handle, spec


def read_header(path: str | os.PathLike, max_pixels: int = MAX_PIXELS) -> oiio.ImageSpec:
    """The image's spec, read from its header only; checks the pixel limit before decoding."""
    handle, spec = _open(str(path), max_pixels)
    handle.close()
    return spec


READ_BAND_ROWS = 64
"""Rows :func:`_decode` asks the reader for at a time: where a truncated file's data stops is
then known to within this many rows."""


def _colour_channels(channels: int) -> int:
    """How many leading channels hold colour (sRGB-encoded in integer files): RGB of RGB(A),
    the grey of grey(+alpha)."""
    return min(channels, 3) if channels != 2 else 1


def _read_rows(path: str, handle, spec: oiio.ImageSpec, decode: bool) -> np.ndarray:
    """The first subimage as (H, W, C) float32, read :data:`READ_BAND_ROWS` scanlines at a
    time and sRGB-decoded band by band where ``decode`` (so that the decoding's temporaries
    are a band's); a band the decoder cannot give is an :class:`ImageError` naming the rows
    where the file's data stops."""
    height, channels = spec.height, spec.nchannels
    pixels = np.empty((height, spec.width, channels), dtype=np.float32)
    for y in range(0, height, READ_BAND_ROWS):
        end = min(height, y + READ_BAND_ROWS)
        band = handle.read_scanlines(spec.y + y, spec.y + end, spec.z, 0, channels, oiio.FLOAT)
        error = _first_line(handle.geterror())  # retrieved always: OIIO warns of unread ones
        if band is None or error:
            raise ImageError(f"{path}: cannot decode, the file is truncated or damaged: its "
                             f"data ends or breaks in rows {y}-{end - 1} of {height} "
                             f"({error or 'no pixels'})")
        band = np.asarray(band, dtype=np.float32).reshape(end - y, spec.width, channels)
        if decode:
            colour = _colour_channels(channels)
            band[..., :colour] = srgb_decode(band[..., :colour])
        pixels[y:end] = band
    return pixels


def _decode(path: str, handle, spec: oiio.ImageSpec, decode: bool) -> np.ndarray:
    """The first subimage as float32 through the reader itself, not an ImageBuf: a decoder
    that meets the end of a truncated file says so only as the reader's error (libjpeg's
    "Premature end of JPEG file", with the rest of the picture filled in grey), which an
    ImageBuf drops. Any error refuses the file. Flat images are read in bands of scanlines
    (:func:`_read_rows`), so that the error says where the data stops. Colour channels are
    sRGB-decoded where ``decode``."""
    if spec.depth <= 1:
        pixels = _read_rows(path, handle, spec, decode)
    else:
        pixels = handle.read_image(oiio.FLOAT)
        error = _first_line(handle.geterror())
        if pixels is None or error:
            raise ImageError(f"{path}: cannot decode, the file is truncated or damaged "
                             f"({error or 'no pixels'})")
        if decode:
            pixels = np.asarray(pixels, dtype=np.float32)
            colour = _colour_channels(pixels.shape[-1])
            pixels[..., :colour] = srgb_decode(pixels[..., :colour])
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 4:  # volume images: keep the first slice
        pixels = pixels[0]
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    orientation = int(spec.getattribute("Orientation") or 1)
    if orientation != 1:
        buf = oiio.ImageBuf(np.ascontiguousarray(pixels))
        buf.specmod().attribute("Orientation", orientation)
        pixels = np.asarray(oiio.ImageBufAlgo.reorient(buf).get_pixels(oiio.FLOAT),
                            dtype=np.float32)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
    return pixels


def read_image(path: str | os.PathLike, max_pixels: int = MAX_PIXELS, raw: bool = False) -> Image:
    """Decode an image to linear float32, EXIF orientation applied, sRGB decoded; a truncated
    or damaged file is an :class:`ImageError` naming it.

    ``raw=True`` keeps the values as stored (no sRGB decoding), for images that hold data
    rather than colour, such as control maps.
    """
    path = str(path)
    handle, spec = _open(path, max_pixels)
    try:
        # Only integer files are sRGB-decoded, and they hold no NaN or infinity: decoding
        # before the clean-up below gives what decoding after it would.
        pixels = _decode(path, handle, spec, not raw and not _is_linear(spec))
    finally:
        handle.close()
    if not np.all(np.isfinite(pixels)):
        pixels = np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0)
    names = list(spec.channelnames)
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
                data = parse_json(str(text))
            except MalformedJSON:  # a description some other program wrote
                continue
            except JSONTextError as exc:
                raise ImageError(f"{path}: the parameters stored in {key} cannot be "
                                 f"read ({exc})") from None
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
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    height, width, channels = pixels.shape
    rows = max(1, WRITE_BAND_PIXELS // width)
    with ImageWriter(path, (width, height), channels, channel_names, params, bits) as writer:
        for y in range(0, height, rows):
            writer.write(pixels[y : y + rows])
    return writer.path


def _stored(pixels: np.ndarray, kind: str, bits: int) -> np.ndarray:
    """Linear float32 (H, W, C) as the file stores them. Pixel by pixel, so a band of rows
    converts to exactly the rows the whole image would."""
    if kind == "float":
        return pixels
    channels = pixels.shape[2]
    encoded = pixels.copy()
    colour = min(channels, 3)
    encoded[..., :colour] = srgb_encode(pixels[..., :colour])
    encoded = np.clip(encoded, 0.0, 1.0)
    if kind == "int" and bits == 16:
        return np.round(encoded * 65535).astype(np.uint16)
    return np.round(encoded * 255).astype(np.uint8)


class ImageWriter:
    """One image file written a band of rows at a time, top to bottom, so that only a band
    is ever converted and held, whatever the image's size.

    The file is opened once, as a hidden temporary beside ``path``; :meth:`close`, after
    the last row, renames it into place, and :meth:`abort` (or leaving a ``with`` block by
    an exception) removes it, so a failed or stopped write leaves no partial output. Values,
    encoding and metadata are those of :func:`write_image`, which is this writer given the
    whole image as one band.

    Memory: OIIO's PNG, JPEG, TIFF and EXR writers pass scanlines on to their libraries as
    they come; its WebP writer keeps the whole 8-bit image until the last row (libwebp
    encodes in one call).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        size: tuple[int, int],
        channels: int,
        channel_names: list[str] | None = None,
        params: dict | None = None,
        bits: int = 8,
    ):
        path = Path(path)
        ext = path.suffix.lower()
        if ext not in WRITE_FORMATS:
            raise ImageError(f"{path}: unsupported output format {ext or '(none)'} "
                             f"(use {', '.join(sorted(WRITE_FORMATS))})")
        if bits not in (8, 16):
            raise ImageError(f"{path}: --bits must be 8 or 16")
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise ImageError(f"{path}: the folder {folder} does not exist")
        self.path = path
        self.size = width, height = size
        self.channels = channels
        self._kind = WRITE_FORMATS[ext]
        self._bits = bits
        self._row = 0
        fmt = (oiio.FLOAT if self._kind == "float" else
               oiio.UINT16 if self._kind == "int" and bits == 16 else oiio.UINT8)
        spec = oiio.ImageSpec(width, height, channels, fmt)
        if channel_names:
            spec.channelnames = tuple(channel_names)
        spec.attribute("Software", f"stylize {__version__}")
        if params is not None:
            text = json.dumps(params, sort_keys=True)
            spec.attribute("ImageDescription", text)
            spec.attribute(PARAMS_ATTRIBUTE, text)
        if self._kind != "float":
            spec.attribute("oiio:ColorSpace", "srgb_rec709_scene")
        if ext in (".jpg", ".jpeg", ".webp"):
            spec.attribute("Compression", "jpeg:95" if ext != ".webp" else "webp:95")
        try:
            self._temp = str(reserve_temporary(folder, path.stem, ext))
        except StylizeError as exc:
            raise ImageError(str(exc)) from None
        self._out = None
        try:
            out = oiio.ImageOutput.create(self._temp)
            if out is None or not out.open(self._temp, spec):
                reason = (out.geterror() if out else oiio.geterror()).strip()
                raise ImageError(f"{path}: cannot write ({reason or 'unknown error'})")
            self._out = out
        except BaseException:
            self.abort()
            raise

    def __enter__(self) -> ImageWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write(self, pixels: np.ndarray) -> None:
        """Append (h, W, C) linear float32 rows below those already written."""
        if self._out is None:
            raise ImageError(f"{self.path}: the writer is closed")
        pixels = np.asarray(pixels, dtype=np.float32)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        rows, width, channels = pixels.shape
        if (width, channels) != (self.size[0], self.channels) or (
                self._row + rows > self.size[1]):
            self.abort()
            raise ValueError(f"{self.path}: {rows}x{width}x{channels} rows do not fit at row "
                             f"{self._row} of a {self.size[0]}x{self.size[1]}x"
                             f"{self.channels} image")
        data = np.ascontiguousarray(_stored(pixels, self._kind, self._bits))
        try:
            if self._row == 0 and rows == self.size[1]:
                # OIIO's whole-image call: a one-band file is made exactly as a
                # whole-image write makes it.
                ok = self._out.write_image(data)
            else:
                ok = self._out.write_scanlines(self._row, self._row + rows, 0, data)
            if not ok:
                error = self._out.geterror().strip()
                raise ImageError(f"{self.path}: cannot write ({error or 'unknown error'})")
        except BaseException:
            self.abort()
            raise
        self._row += rows

    def close(self) -> Path:
        """Finish the file and rename it into place; every row must have been written."""
        if self._out is None:
            raise ImageError(f"{self.path}: the writer is closed")
        if self._row != self.size[1]:
            missing = self.size[1] - self._row
            self.abort()
            raise ImageError(f"{self.path}: cannot write ({missing} of {self.size[1]} rows "
                             f"missing)")
        out, self._out = self._out, None
        try:
            ok = out.close()
            error = out.geterror().strip()
            if ok is False:
                raise ImageError(f"{self.path}: cannot write ({error or 'unknown error'})")
            os.replace(self._temp, self.path)
        except OSError as exc:
            raise ImageError(f"{self.path}: cannot write ({exc.strerror or exc})") from None
        finally:
            if os.path.exists(self._temp):
                os.unlink(self._temp)
        return self.path

    def abort(self) -> None:
        """Stop writing and remove the temporary file; the target is left as it was."""
        out, self._out = self._out, None
        try:
            if out is not None:
                out.close()
                out.geterror()  # read, so OIIO does not report it at exit
        finally:
            if os.path.exists(self._temp):
                os.unlink(self._temp)
