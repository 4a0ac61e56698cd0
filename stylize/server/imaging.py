"""Uploaded bytes in, encoded bytes out, through :mod:`stylize.io.images`.

``stylize.io.images`` reads and writes paths, so an upload is written to a private temporary
folder first. Before anything decodes it, the bytes must start like one of the formats below
(so no OpenImageIO plug-in ever interprets a text file or a format that refers to other files),
and the pixel count is checked from the header alone.
"""

from __future__ import annotations

import contextlib
import re
import tempfile
from pathlib import Path

import cv2
import numpy as np

from ..base.errors import ImageError
from ..io.images import read_header, read_image, srgb_encode, write_image

# (magic prefix, offset of the prefix, file suffix) of the formats uploads may use.
_SIGNATURES = (
    (b"\x89PNG\r\n\x1a\n", 0, ".png"),
    (b"\xff\xd8\xff", 0, ".jpg"),
    (b"II*\x00", 0, ".tif"),
    (b"MM\x00*", 0, ".tif"),
    (b"WEBP", 8, ".webp"),
    (b"v/1\x01", 0, ".exr"),
    (b"#?RADIANCE", 0, ".hdr"),
    (b"#?RGBE", 0, ".hdr"),
)
UPLOAD_FORMATS = "PNG, JPEG, TIFF, WebP, EXR or Radiance HDR"


class UploadTooLarge(ImageError):
    """An upload has more bytes or pixels than the server accepts (HTTP 413)."""


def image_suffix(data: bytes) -> str | None:
    """The file suffix of the format ``data`` starts like, or None."""
    for magic, offset, suffix in _SIGNATURES:
        if data[offset : offset + len(magic)] == magic:
            if suffix == ".webp" and data[:4] != b"RIFF":
                continue
            return suffix
    return None


def display_name(filename: str | None) -> str:
    """An upload's file name fit for messages: the last path part, printable, 80 chars."""
    name = re.split(r"[\\/]", filename or "")[-1]
    name = "".join(ch for ch in name if ch.isprintable())[:80]
    return name or "upload"


@contextlib.contextmanager
def _upload_file(data: bytes, filename: str | None):
    """(path, display name) of ``data`` written to a private temporary file, once its first
    bytes say it is one of the formats uploads may use."""
    name = display_name(filename)
    if not data:
        raise ImageError(f"{name}: the file is empty")
    suffix = image_suffix(data)
    if suffix is None:
        raise ImageError(f"{name}: not an image this server reads ({UPLOAD_FORMATS})")
    with tempfile.TemporaryDirectory(prefix="stylize-upload-") as folder:
        path = Path(folder) / f"upload{suffix}"
        path.write_bytes(data)
        try:
            yield path, name
        except UploadTooLarge:
            raise
        except ImageError as exc:  # errors name the upload, not the temporary file
            raise ImageError(str(exc).replace(str(path), name)) from None
        except MemoryError:
            raise
        except Exception as exc:  # a decoder's own error on malformed bytes: the client's
            raise ImageError(f"{name}: not a readable image ({type(exc).__name__})") from None


def _checked_pixels(path: Path, name: str, max_pixels: int) -> int:
    spec = read_header(path, max_pixels=2**62)
    if spec.width * spec.height > max_pixels:
        raise UploadTooLarge(f"{name}: {spec.width}x{spec.height} is over this server's "
                             f"limit of {max_pixels} pixels")
    return spec.width * spec.height


def upload_pixels(data: bytes, filename: str | None, max_pixels: int) -> int:
    """The pixel count of an upload, from its header alone (milliseconds, nothing decoded):
    what its work will cost, for the queue's bound. Errors as :func:`decode_upload`."""
    with _upload_file(data, filename) as (path, name):
        return _checked_pixels(path, name, max_pixels)


def decode_upload(data: bytes, filename: str | None, max_pixels: int, raw: bool = False
                  ) -> np.ndarray:
    """(H, W, 3) linear float32 RGB of an uploaded image, or with ``raw`` every channel as
    stored (control images hold data, not colour); errors name the upload, not the temporary
    file. The pixel limit is checked from the header, before decoding. Any failure to decode
    is an :class:`ImageError` (a 4xx): the bytes are a client's."""
    with _upload_file(data, filename) as (path, name):
        _checked_pixels(path, name, max_pixels)
        image = read_image(path, max_pixels=max_pixels, raw=raw)
        return image.pixels if raw else image.rgb()


def encode_image(pixels: np.ndarray, suffix: str, params: dict | None = None,
                 channel_names: list[str] | None = None) -> bytes:
    """Linear float32 ``pixels`` as the bytes of a ``.png`` (8-bit sRGB) or ``.exr`` (float)
    file, ``params`` in its metadata (``stylize info`` reads them back)."""
    with tempfile.TemporaryDirectory(prefix="stylize-out-") as folder:
        path = write_image(Path(folder) / f"result{suffix}", pixels,
                           channel_names or ["R", "G", "B"], params)
        return path.read_bytes()


def encode_jpeg(linear_rgb: np.ndarray, quality: int = 85) -> bytes:
    """A stream frame: sRGB-encoded 8-bit JPEG of (H, W, 3) linear RGB (OpenCV, ~ms)."""
    encoded = np.round(srgb_encode(linear_rgb) * 255.0).astype(np.uint8)
    ok, buffer = cv2.imencode(".jpg", np.ascontiguousarray(encoded[..., ::-1]),
                              [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ImageError("cannot encode a JPEG frame")
    return buffer.tobytes()
