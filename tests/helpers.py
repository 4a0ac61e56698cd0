"""Small helpers shared by the tests: numbers, and GLB files taken apart (they are put
together with the package's own ``stylize.mesh.gltf.pack_glb``)."""

from __future__ import annotations

import json
import struct

import numpy as np


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def unpack_glb(data: bytes) -> tuple[dict, bytes]:
    (length,) = struct.unpack_from("<I", data, 12)
    document = json.loads(data[20 : 20 + length])
    (bin_length,) = struct.unpack_from("<I", data, 20 + length)
    return document, data[28 + length : 28 + length + bin_length]
