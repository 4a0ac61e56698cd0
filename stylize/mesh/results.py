"""What a mesh render returns, and how the passes of one are summed: :class:`MeshResult`,
the sub-pixel offsets of the reference's Gaussian pixel filter, and the float64 accumulator
of the passes' colours, coverage and slope moments. Plain numpy: the GPU side is
:mod:`.shading`.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from ..base.errors import FieldError
from .settings import MAX_SPP, PIXEL_SIGMA


@dataclass
class MeshResult:
    """One render; every array is float32, row 0 at the top of the image.

    Colour arrays are weighted by coverage (zero where no surface is seen), so a pixel half
    covered by the surface holds half its colour: composite with :meth:`image`.
    """

    lit: np.ndarray  # (H, W, 3) linear radiance
    albedo: np.ndarray  # (H, W, 3) linear
    normal: np.ndarray  # (H, W, 3) world-space shading normal (unit where covered)
    coverage: np.ndarray  # (H, W) fraction of the pixel's samples on the surface
    uv: np.ndarray  # (H, W, 2) scaled uv, averaged over covered samples
    slope: np.ndarray  # (H, W, 2) surface slope α ∂h/∂(u, v), mean over the pixel
    slope_covariance: np.ndarray  # (H, W, 3) its covariance within the pixel (uu, uv, vv)
    mode: str
    spp: int
    seconds: float
    depth: np.ndarray | None = None  # (H, W) eye-space distance along the view axis, 0: none
    # (H, W) the share q of the two-part lobe (lib/brdf.glsl): one analytic pass, the
    # shader's; several passes, the samples' own G(C) / E|s - m|⁴ (at most 1), what q matches.
    slope_share: np.ndarray | None = None

    def image(self, shade: str, background=(0.0, 0.0, 0.0)) -> np.ndarray:
        """(H, W, 3) ``lit`` or ``albedo`` over ``background``, or ``normals`` (world xyz)."""
        if shade == "normals":
            return self.normal
        colour = self.lit if shade == "lit" else self.albedo
        rest = (1.0 - self.coverage)[..., None]
        return (colour + rest * np.asarray(background, np.float32)).astype(np.float32)

    def covered(self) -> np.ndarray:
        """Pixels every sample of which hit the surface."""
        return self.coverage >= 1.0 - 1e-6


def pixel_filter_offsets(
    count: int, sigma: float = PIXEL_SIGMA, shift: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """(count, 2) sub-pixel offsets, equally weighted, distributed as N(0, σ² I).

    Stratified: the 2-D Hammersley set ((i + ½)/N, radical inverse of i + ½/N), which puts one
    point in every one of N equal strata along each axis (and in every elementary interval when
    N is a power of two), mapped through the inverse normal CDF. Importance sampling the
    Gaussian this way gives every pass the same weight. ``count = 1`` is the pixel centre.
    ``shift`` rotates the unit square first (Cranley-Patterson), for independent replicates.
    """
    if not 1 <= count <= MAX_SPP:
        raise FieldError("spp", f"{count} is out of range (1 to {MAX_SPP})", "request")
    normal = NormalDist(0.0, sigma)
    offsets = np.empty((count, 2))
    for i in range(count):
        bits, radical, base = i, 0.0, 0.5
        while bits:
            radical += base * (bits & 1)
            bits >>= 1
            base *= 0.5
        unit = np.array([(i + 0.5) / count, radical + 0.5 / count]) + shift
        unit = np.clip(unit % 1.0, 1e-12, 1.0 - 1e-12)
        offsets[i] = (normal.inv_cdf(unit[0]), normal.inv_cdf(unit[1]))
    return offsets


class PassAccumulator:
    """Float64 sums over passes: colours, coverage, and the slope's first and second moments."""

    def __init__(self, width: int, height: int):
        shape = (height, width)
        self.lit = np.zeros((*shape, 3))
        self.albedo = np.zeros((*shape, 3))
        self.normal = np.zeros((*shape, 3))
        self.hits = np.zeros(shape)
        self.uv = np.zeros((*shape, 2))
        self.slope = np.zeros((*shape, 2))
        self.slope_outer = np.zeros((*shape, 3))
        self.hidden = np.zeros((*shape, 3))
        self.share = np.zeros(shape)
        self.slope_fourth = np.zeros(shape)  # Σ |s|⁴
        self.slope_third = np.zeros((*shape, 2))  # Σ |s|² s
        self.depth = np.zeros(shape)
        self.passes = 0

    def add(self, layers: list[np.ndarray]) -> None:
        lit, albedo, normal, surface, hidden = layers
        self.lit += lit[..., :3]
        self.albedo += albedo[..., :3]
        self.depth += albedo[..., 3]  # zero where no surface was drawn
        self.normal += normal[..., :3]
        self.hits += lit[..., 3]
        self.uv += surface[..., :2]
        s = surface[..., 2:].astype(np.float64)
        self.slope += s
        self.slope_outer += np.stack([s[..., 0] ** 2, s[..., 0] * s[..., 1], s[..., 1] ** 2], -1)
        self.hidden += hidden[..., :3]
        self.share += hidden[..., 3]
        square = s[..., 0] ** 2 + s[..., 1] ** 2
        self.slope_fourth += square * square
        self.slope_third += square[..., None] * s
        self.passes += 1

    def result(self, mode: str, spp: int, seconds: float) -> MeshResult:
        n = float(self.passes)
        hits = np.maximum(self.hits, 1.0)[..., None]
        slope = self.slope / hits
        outer = np.stack([slope[..., 0] ** 2, slope[..., 0] * slope[..., 1],
                          slope[..., 1] ** 2], -1)
        # One pass: the shader's hidden covariance; several: the samples' own covariance.
        covariance = self.hidden / hits if self.passes == 1 else self.slope_outer / hits - outer
        if self.passes == 1:
            share = self.share / hits[..., 0]
        else:
            # E|s - m|⁴ = E|s|⁴ - 4 m·E[|s|² s] + 4 mᵀE[s sᵀ]m + 2|m|² E|s|² - 3|m|⁴.
            second = self.slope_outer / hits
            m2 = slope[..., 0] ** 2 + slope[..., 1] ** 2
            fourth = (self.slope_fourth / hits[..., 0]
                      - 4.0 * np.sum(slope * self.slope_third / hits, -1)
                      + 4.0 * (second[..., 0] * slope[..., 0] ** 2
                               + 2.0 * second[..., 1] * slope[..., 0] * slope[..., 1]
                               + second[..., 2] * slope[..., 1] ** 2)
                      + 2.0 * m2 * (second[..., 0] + second[..., 2]) - 3.0 * m2 * m2)
            trace = covariance[..., 0] + covariance[..., 2]
            gaussian = trace * trace + 2.0 * (covariance[..., 0] ** 2
                                              + 2.0 * covariance[..., 1] ** 2
                                              + covariance[..., 2] ** 2)
            share = np.where(fourth > 0, np.minimum(gaussian / np.maximum(fourth, 1e-300), 1.0),
                             1.0)
        length = np.linalg.norm(self.normal, axis=-1, keepdims=True)
        normal = np.where(length > 0, self.normal / np.maximum(length, 1e-30), 0.0)
        return MeshResult(
            lit=(self.lit / n).astype(np.float32),
            albedo=(self.albedo / n).astype(np.float32),
            normal=normal.astype(np.float32),
            coverage=(self.hits / n).astype(np.float32),
            uv=(self.uv / hits).astype(np.float32),
            slope=slope.astype(np.float32),
            slope_covariance=covariance.astype(np.float32),
            slope_share=share.astype(np.float32),
            mode=mode,
            spp=int(n),
            seconds=seconds,
            depth=(self.depth / hits[..., 0]).astype(np.float32),
        )


__all__ = ["MeshResult", "PassAccumulator", "pixel_filter_offsets"]
