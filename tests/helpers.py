"""Small helpers shared by the tests: numbers, and GLB files taken apart and put together."""

from __future__ import annotations

import json
import struct

import numpy as np


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def pack_glb(document: dict, binary: bytes) -> bytes:
    """A GLB: header, JSON chunk padded with spaces, BIN chunk padded with zeros."""
    text = json.dumps(document).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def unpack_glb(data: bytes) -> tuple[dict, bytes]:
    (length,) = struct.unpack_from("<I", data, 12)
    document = json.loads(data[20 : 20 + length])
    (bin_length,) = struct.unpack_from("<I", data, 20 + length)
    return document, data[28 + length : 28 + length + bin_length]
