"""Optical flow between video frames and what moves along it (OpenCV, numpy; no GPU).

Conventions: a flow is (H, W, 2) float32 pixels, (dx, dy) with x to the right and y down. The
*backward* flow b of frame t says where each of its pixels was in frame t - 1: pixel x of
frame t shows what x + b(x) showed. Pixel centres are at integer positions here.

Example:

>>> import numpy as np
>>> from stylize.io.images import read_image
>>> from stylize.video.flow import FlowEstimator, flow_gray
>>> from stylize.video.synthetic import MOTIONS, synthetic_clip
>>> frames, _, _ = synthetic_clip(read_image("samples/photos/chelsea.png").rgb(), (48, 32),
...                               2, MOTIONS["pan"])
>>> backward, valid = FlowEstimator().backward_and_valid(*map(flow_gray, frames))
>>> np.round(np.median(backward[valid], axis=0), 2)  # the pan: 3 right, 1 down a frame
array([-3., -1.], dtype=float32)
"""

from __future__ import annotations

import cv2
import numpy as np

from ..io.images import srgb_encode
from ..photo.analysis import luminance

CONSISTENCY_RELATIVE = 0.01
CONSISTENCY_ABSOLUTE = 0.5
"""Forward-backward check of Sundaram, Brox and Keutzer 2010 ("Dense point trajectories by
GPU-accelerated large displacement optical flow", Eq. 5): a pixel is tracked when
|b + f(x + b)|² < 0.01 (|b|² + |f(x + b)|²) + 0.5 (pixels²)."""


def flow_gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W) uint8 sRGB-encoded luminance of linear RGB: what DIS flow reads (8-bit grey)."""
    return np.round(srgb_encode(luminance(rgb)) * 255.0).astype(np.uint8)


class FlowEstimator:
    """Dense flow with OpenCV's DIS optical flow (Kroeger et al. 2016, "Fast optical flow
    using dense inverse search"), its MEDIUM preset.

    The backward flow, which moves the strokes, is refined down to full resolution (finest
    scale 0 instead of the preset's 1): on the synthetic pans of stylize.video.synthetic its
    error drops from 0.11 to 0.005 pixels for 4x the time (9 ms instead of 2.4 ms at 160x120,
    175 ms instead of 45 ms at 640x360). The forward flow only checks it, to half a pixel,
    and keeps the preset."""

    def __init__(self):
        self._fine = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        self._fine.setFinestScale(0)
        self._check = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)

    def backward_and_valid(self, previous: np.ndarray, current: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
        """(b, valid): the backward flow of ``current`` (grey frames, :func:`flow_gray`) and
        where it passes the forward-backward check (:data:`CONSISTENCY_RELATIVE`); pixels
        whose previous position lies outside the frame are not valid either."""
        backward = self._fine.calc(current, previous, None)
        forward = self._check.calc(previous, current, None)
        return backward, consistent(backward, forward)


def sample_grid(flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(map_x, map_y) float32 for cv2.remap: the positions x + flow(x)."""
    height, width = flow.shape[:2]
    xs = np.arange(width, dtype=np.float32)[None, :]
    ys = np.arange(height, dtype=np.float32)[:, None]
    return xs + flow[..., 0], ys + flow[..., 1]


def inside(map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    """Whether positions lie inside the frame (bilinear support: 0 to size - 1)."""
    height, width = map_x.shape
    return (map_x >= 0) & (map_x <= width - 1) & (map_y >= 0) & (map_y <= height - 1)


def warp(image: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """``image`` (of the previous frame) seen from the current one: image(x + b(x)), bilinear,
    the border replicated."""
    map_x, map_y = sample_grid(flow)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def consistent(backward: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(H, W) bool: the forward-backward check of :data:`CONSISTENCY_RELATIVE`, and x + b(x)
    inside the frame."""
    map_x, map_y = sample_grid(backward)
    ahead = cv2.remap(forward, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    loop = np.sum(np.square(backward + ahead), axis=2)
    size = np.sum(np.square(backward), axis=2) + np.sum(np.square(ahead), axis=2)
    return (loop < CONSISTENCY_RELATIVE * size + CONSISTENCY_ABSOLUTE) & inside(map_x, map_y)


def opened(mask: np.ndarray) -> np.ndarray:
    """``mask`` opened by a 3x3 square: isolated pixels and lines one pixel wide (the flow's
    speckle, not disocclusions) dropped; what is left has, along each axis, a neighbour of
    its own at every pixel, so map differences need not straddle its edge."""
    kernel = np.ones((3, 3), np.uint8)
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, kernel) > 0


def resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A flow at another resolution (W, H): resampled, its vectors scaled with the axes."""
    height, width = flow.shape[:2]
    if (width, height) == tuple(size):
        return flow
    out = cv2.resize(flow, tuple(size), interpolation=cv2.INTER_LINEAR)
    out[..., 0] *= size[0] / width
    out[..., 1] *= size[1] / height
    return out


def resize_mask(mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    if mask.shape[::-1] == tuple(size):
        return mask
    return cv2.resize(mask.astype(np.uint8), tuple(size), interpolation=cv2.INTER_NEAREST) > 0


def advect_coords(coords: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """A coordinate map of the previous frame carried to the current one: X(x + b(x)).

    Bilinear inside the frame. Beyond its border, where the content that comes into view
    was never seen, the map is extended linearly, X(c) + J(c) (s - c) with c the nearest
    point inside and J the map's Jacobian there: exact for affine maps (pans, zooms,
    rotations), so new content continues the pattern instead of smearing the edge."""
    height, width = coords.shape[:2]
    map_x, map_y = sample_grid(flow)
    clamped_x = np.clip(map_x, 0.0, width - 1.0)
    clamped_y = np.clip(map_y, 0.0, height - 1.0)
    # One-sided differences at the border (np.gradient's are second order inside).
    jx = np.gradient(coords, axis=1).astype(np.float32)
    jy = np.gradient(coords, axis=0).astype(np.float32)
    stack = np.ascontiguousarray(np.concatenate([coords, jx, jy], axis=2), dtype=np.float32)
    sampled = np.stack([
        cv2.remap(np.ascontiguousarray(stack[..., i]), clamped_x, clamped_y, cv2.INTER_LINEAR)
        for i in range(6)], axis=2)
    dx = (map_x - clamped_x)[..., None]
    dy = (map_y - clamped_y)[..., None]
    return (sampled[..., 0:2] + sampled[..., 2:4] * dx + sampled[..., 4:6] * dy).astype(
        np.float32)
