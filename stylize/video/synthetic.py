"""Synthetic clips with known motion, and the warping error of a stylized clip (numpy, OpenCV).

A clip is a photograph seen through a moving camera: frame t shows source point
s = c_I + M_t (x - c_F) + T_t at frame pixel x (c_I, c_F the centres of the source and the
frame), M_t = (k / z^t) R(t θ) for a zoom z and a turn θ per frame, k source pixels per frame
pixel, and T_t = -t d for a pan by d frame pixels per frame (the content moves by +d). Its
exact backward flow follows: b_t(x) = c_F + M_{t-1}⁻¹ (s - c_I - T_{t-1}) - x.

The warping error (Lai et al. 2018, "Learning blind video temporal consistency"):
E = mean over the pixels x visible in frames t and t - 1 of |O_t(x) - O_{t-1}(x + b(x))|,
on sRGB-encoded values in [0, 1], averaged over the channels and the frame pairs.

Example:

>>> from stylize.io.images import read_image
>>> from stylize.video.synthetic import MOTIONS, synthetic_clip, warping_error
>>> photo = read_image("samples/photos/chelsea.png").rgb()
>>> frames, flows, masks = synthetic_clip(photo, (48, 32), 3, MOTIONS["pan"])
>>> len(frames), frames[0].shape, flows[1][16, 24]  # each pixel was 3 left, 1 up before
(3, (32, 48, 3), array([-3., -1.], dtype=float32))
>>> warping_error(frames, flows, masks) < 1e-6  # the clip itself moves exactly so
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..io.images import srgb_encode
from .flow import inside, sample_grid


@dataclass(frozen=True)
class Motion:
    """Camera motion per frame: pan (dx, dy) frame pixels, zoom factor, turn (radians)."""

    pan: tuple[float, float] = (0.0, 0.0)
    zoom: float = 1.0
    turn: float = 0.0


MOTIONS = {
    "still": Motion(),
    "pan": Motion(pan=(3.0, 1.0)),
    "zoom": Motion(zoom=1.01),
    "rotate": Motion(turn=math.radians(0.5)),
}
"""The clips of the benchmark and the tests: a still shot, a pan of (3, 1) pixels a frame, a
zoom in by 1 % a frame and a turn of half a degree a frame. The pan moves by whole pixels so
that its warping error measures the strokes alone: with a fractional pan the bilinear
resampling of the previous frame in E blurs sharp strokes, and that error (2.5/255 for the
photo itself at (2, 0.5) pixels a frame) would swamp the strokes' own. Zooms and turns move by
fractions of a pixel everywhere, so their E holds that resampling floor."""


def _matrix(motion: Motion, t: int, k: float) -> np.ndarray:
    angle = t * motion.turn
    scale = k / motion.zoom**t
    return scale * np.array([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]])


def _source_map(motion: Motion, t: int, k: float, size, source_size):
    width, height = size
    frame_centre = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    source_centre = np.array([(source_size[0] - 1) / 2.0, (source_size[1] - 1) / 2.0])
    m = _matrix(motion, t, k)
    offset = source_centre - m @ frame_centre - t * k * np.asarray(motion.pan)
    return m, offset


def synthetic_clip(source: np.ndarray, size: tuple[int, int], frames: int, motion: Motion,
                   scale: float | None = None) -> tuple[list[np.ndarray], list[np.ndarray],
                                                        list[np.ndarray]]:
    """(frames, backward flows, visible masks) of ``source`` ((H, W, 3) linear RGB) seen
    through the camera of ``motion``; frame 0 has no flow (its entries are zeros and False).
    ``scale``: source pixels per frame pixel (default: the frame's width spans half the
    source's, so the motion never leaves it for a few dozen frames)."""
    width, height = size
    source_size = (source.shape[1], source.shape[0])
    k = scale if scale is not None else 0.5 * source_size[0] / width
    out, flows, masks = [], [], []
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pixels = np.stack([xs, ys], axis=2)
    for t in range(frames):
        m, offset = _source_map(motion, t, k, size, source_size)
        affine = np.hstack([m, offset[:, None]]).astype(np.float64)
        frame = cv2.warpAffine(source, affine, (width, height),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REFLECT)
        out.append(np.ascontiguousarray(frame, dtype=np.float32))
        if t == 0:
            flows.append(np.zeros((height, width, 2), np.float32))
            masks.append(np.zeros((height, width), bool))
            continue
        src = pixels @ m.T + offset
        m0, offset0 = _source_map(motion, t - 1, k, size, source_size)
        before = (src - offset0) @ np.linalg.inv(m0).T
        flow = (before - pixels).astype(np.float32)
        flows.append(flow)
        masks.append(inside(*sample_grid(flow)))
    return out, flows, masks


def warping_error(outputs: list[np.ndarray], flows: list[np.ndarray],
                  masks: list[np.ndarray], interpolation: int = cv2.INTER_LINEAR) -> float:
    """E of the module docstring for linear RGB ``outputs`` and the clip's exact flows; the
    frame before is resampled bilinearly, or with ``interpolation`` (an OpenCV flag:
    ``cv2.INTER_CUBIC`` smears strokes about a pixel wide less)."""
    errors = []
    for t in range(1, len(outputs)):
        now = srgb_encode(outputs[t])
        before = srgb_encode(outputs[t - 1])
        map_x, map_y = sample_grid(flows[t])
        carried = cv2.remap(before, map_x, map_y, interpolation,
                            borderMode=cv2.BORDER_REPLICATE)
        difference = np.abs(now - carried).mean(axis=2)
        errors.append(float(difference[masks[t]].mean()))
    return float(np.mean(errors)) if errors else 0.0
