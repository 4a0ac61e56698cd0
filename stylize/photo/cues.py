"""Density and scale cues of a photograph, built on :mod:`.analysis` and keeping its
conventions (linear RGB in, float32 maps the input's size out, a reduced working resolution
for large photos): how much detail each place holds, how dark it is, and how salient.
"""

from __future__ import annotations

import cv2
import numpy as np

from .analysis import (
    _as_map,
    _as_rgb,
    _out,
    _to_working,
    lightness,
    resize_map,
    structure_tensor,
)

__all__ = ["detail_scale", "luminance_density", "saliency_density"]

# Gradient level (lightness per working pixel, RMS) that always counts as "some" detail when
# normalising detail_scale: an 8-bit flat area's quantisation noise gives about 0.0025, so a
# photo without any real detail is not stretched until its noise looks like texture.
_DETAIL_FLOOR = 0.01


def detail_scale(
    lum: np.ndarray,
    small: float = 0.5,
    large: float = 2.0,
    sigma: float = 4.0,
    percentile: float = 95.0,
    max_side: int | None = 1024,
) -> np.ndarray:
    """Kernel-scale multiplier: small spots where there is detail, large ones where it is flat.

    Detail is the local RMS gradient magnitude of CIE lightness, sqrt(G_sigma * |grad L|^2)
    (the trace of the structure tensor), so it measures local contrast per pixel
    independently of direction. It is normalised robustly by its ``percentile``-th value over
    the image (not the maximum, so a few extreme pixels don't flatten the map), with a floor
    so a featureless photo is not stretched into "detail". The normalised detail d in [0, 1]
    is smoothed again and mapped geometrically, scale = large * (small / large) ** d, because
    scale acts multiplicatively on spot size (equal steps of d give equal size ratios).

    Args:
        lum: (H, W) linear luminance in [0, 1].
        small: multiplier for the most detailed areas (> 0).
        large: multiplier for flat areas (>= small).
        sigma: smoothing scale of the detail measure, working pixels.
        percentile: detail level (percentile over the image) that maps to ``small``.
        max_side: longer side of the working image; None analyses at full resolution.

    Returns:
        (H, W) float32 in [small, large], smooth.
    """
    if not 0 < small <= large:
        raise ValueError("need 0 < small <= large")
    lum = _as_map(lum)
    h, w = lum.shape
    light = lightness(_to_working(lum, max_side))
    j11, j22, _ = structure_tensor(light, sigma)
    energy = np.sqrt(np.maximum(j11 + j22, 0.0))
    norm = max(float(np.percentile(energy, percentile)), _DETAIL_FLOOR)
    detail = np.clip(energy / norm, 0.0, 1.0)
    if sigma > 0:
        detail = cv2.GaussianBlur(detail, (0, 0), sigma)
    scale = large * (small / large) ** detail
    scale = resize_map(scale.astype(np.float32), (w, h))
    return _out(np.clip(scale, small, large))


def luminance_density(
    lum: np.ndarray, gamma: float = 1.0, invert: bool = True
) -> np.ndarray:
    """Spot density from tone, for stippling and hatching.

    Works on CIE lightness L*/100 (``lightness``) rather than linear luminance, so that
    a mid grey as seen (L* = 50, Y = 0.184) gets density 0.5 instead of 0.82.

    Args:
        lum: (H, W) linear luminance; clipped to [0, 1].
        gamma: exponent applied to the density (> 0); > 1 thins light-mid tones,
            < 1 fills them.
        invert: True (default): dark = dense, density = (1 - L)^gamma, strictly
            decreasing in luminance. False: density = L^gamma.

    Returns:
        (H, W) float32 in [0, 1]. Pointwise, so no working resolution is needed.
    """
    if gamma <= 0:
        raise ValueError("gamma must be positive")
    light = lightness(lum)
    base = 1.0 - light if invert else light
    return _out(np.clip(base, 0.0, 1.0) ** np.float32(gamma))


def _linear_to_srgb8(rgb: np.ndarray) -> np.ndarray:
    """Linear RGB in [0, 1] to 8-bit sRGB-encoded BGR (OpenCV channel order)."""
    c = np.clip(rgb, 0.0, 1.0)
    enc = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.ascontiguousarray((enc[..., ::-1] * 255.0 + 0.5).astype(np.uint8))


def saliency_density(
    rgb: np.ndarray,
    method: str = "fine_grained",
    sigma: float = 4.0,
    max_side: int | None = 512,
) -> np.ndarray:
    """Visual saliency as a density map, via ``cv2.saliency`` static saliency.

    ``fine_grained``: Montabone & Soto 2010 (centre-surround differences on an integral
    image), sharp and object-shaped. ``spectral_residual``: Hou & Zhang 2007 (log-spectrum
    residual), blobby, computed internally at 64 x 64. Both expect display-referred 8-bit
    input, so the linear image is sRGB-encoded first. The map is smoothed with a Gaussian of
    ``sigma`` working pixels (the raw maps are speckled) and stretched from its minimum to
    its 99.5th percentile; a map with (almost) no variation, such as that of a constant
    image, becomes all zeros rather than amplified noise.

    Args:
        rgb: (H, W, 3) linear RGB in [0, 1].
        method: "fine_grained" or "spectral_residual".
        sigma: smoothing in working pixels; 0 disables it.
        max_side: longer side of the working image (saliency is low-frequency, so 512 is
            plenty); None analyses at full resolution.

    Returns:
        (H, W) float32 in [0, 1]; 1 = most salient.
    """
    if method == "fine_grained":
        detector = cv2.saliency.StaticSaliencyFineGrained_create()
    elif method == "spectral_residual":
        detector = cv2.saliency.StaticSaliencySpectralResidual_create()
    else:
        raise ValueError(f"unknown saliency method {method!r}")
    img = _as_rgb(rgb)
    h, w = img.shape[:2]
    work = _to_working(img, max_side)
    ok, sal = detector.computeSaliency(_linear_to_srgb8(work))
    if not ok or sal is None:
        return np.zeros((h, w), dtype=np.float32)
    sal = np.nan_to_num(np.asarray(sal, dtype=np.float32))
    if sigma > 0:
        sal = cv2.GaussianBlur(sal, (0, 0), sigma)
    lo, hi = float(sal.min()), float(np.percentile(sal, 99.5))
    # Both detectors normalise their own output to [0, 1]; a spread under 1 % is noise.
    if hi - lo < 1e-2:
        return np.zeros((h, w), dtype=np.float32)
    sal = np.clip((sal - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)
    return _out(np.clip(resize_map(sal, (w, h)), 0.0, 1.0))
