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


RINGS = {
    "name": "rings",
    "description": "Rings made as a difference of two concentric Gaussians, of random size, "
                   "with a small off-centre highlight: a signed kernel whose Gaussians' slopes "
                   "mostly cancel.",
    "frequency": 6, "impulses_per_cell": 2, "density": 0.6, "jitter": 1.0,
    "weights": [0.6, 1.0], "seed": 13, "scale_randomness": 0.8,
    "background": [0.01, 0.04, 0.09], "color": [0.45, 0.75, 0.95], "bump": 0.01,
    "kernel": [
        {"amplitude": 2.2, "offset": [0.0, 0.0], "scale": [0.14, 0.14], "angle": 0.0},
        {"amplitude": -2.2, "offset": [0.0, 0.0], "scale": [0.1, 0.1], "angle": 0.0},
        {"amplitude": 0.6, "offset": [-0.08, -0.08], "scale": [0.02, 0.02], "angle": 0.0,
         "color": [1.0, 1.0, 1.0]},
    ],
}
"""A plain spot-noise preset of difference-of-Gaussians rings, for the tests of signed
kernels (the bundled ``bubbles`` is a composite with a ring of many Gaussians)."""
