"""A line (contour) layer: the ink coverage of a pen drawing of a photograph's lines and edges.

The input is CIE lightness L*/100 at the working resolution (``maps.WORKING_SIDE``, longer
side at most 1024 pixels) with the edge tangent flow of ``analysis.orientation_field`` at
the same size. Every length here (``width``, ``length``, ``texture_radius``) is in working
pixels, so a drawing looks the same whatever the photo's size; the coverage map is smooth
and can be resized bilinearly to the output.

Method:

1. Difference of Gaussians ACROSS the flow (Kang, Lee & Chui, "Coherent Line Drawing",
   NPAR 2007, Eq. 6-7): at every pixel the lightness is sampled along the normal of the
   edge tangent and filtered with f(t) = G_sc(t) - G_ss(t), sc = ``width`` and ss = 1.6 sc
   (the ratio at which a DoG approximates the Laplacian of Gaussian, Marr & Hildreth 1980).
   Each Gaussian's samples are normalised to sum 1, so flat and linearly shaded areas give
   exactly 0 (Kang's rho = 1).
2. Gaussian smoothing ALONG the flow (Kang et al. Eq. 9) with sigma_m = ``length``. Kang
   traces each streamline step by step through the tangent field; here the streamline
   through a pixel is its second-order Taylor expansion c(s) = x + s t + (s^2 / 2) k n, with
   the flow's curvature k = d theta / ds measured once from the tangent field. That is
   exact on straight flow and off a circle by O(s^3) (within 0.05 pixel of a radius-10
   circle up to s = 1.5 sigma_m = 4.5), costs one remap per sample instead of two plus the
   bookkeeping of the direction's sign, and is smooth where the field has small kinks.
   Along-flow smoothing joins broken lines and averages away noise and texture that does
   not follow the flow. The cost grows with ``length``: about 2 length / 1.5 samples.
3. A soft threshold (Winnemoeller, Kyprianidis & Olsen, "XDoG: an eXtended
   difference-of-Gaussians compendium including advanced image stylization", Computers &
   Graphics 36(6), 2012, Eq. 7-8): with the darkness response r = -DoG (positive on a dark
   line and on the dark side of an edge), coverage = tanh(max(r - eps, 0) / softness),
   XDoG's 1 - T(u) with phi = 1 / softness. Only the DoG is thresholded (XDoG's p -> infinity
   limit with eps and phi rescaled by p), not XDoG's sharpened image: dark but flat regions
   stay paper, as in a contour drawing, instead of filling with tone. The ramp is
   averaged over each pixel's footprint (``_antialiased_ramp``), so even high-contrast
   lines, whose response crosses the whole ramp within a pixel, come out anti-aliased and
   resample bilinearly without jaggies.
4. The threshold eps is never below the noise: ``noise`` times the deviation that white
   noise of the photo's own level gives r (the level estimated with Immerkaer's Laplacian
   difference mask, "Fast noise variance estimation", CVIU 64(2), 1996, with the median
   of |response| instead of the mean so that edges and texture don't count as noise).
   And it is raised in texture such as fur, grass or gravel to ``texture`` times the local
   mean of |DoG| (taken before the along-flow smoothing, so that texture which does not
   follow the flow counts in full) times (1 - the local mean coherence): a lone line stands
   well above the mean activity around it, and coherent line patterns (spokes, a lattice)
   keep their lines, while one blade of grass among many randomly oriented ones does not.
   Ink is about 2 % of the grass and 5 % of the gravel texture of scikit-image's samples
   with the defaults, against 3-8 % of a portrait or a street scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["RANGES", "LineSettings", "line_coverage"]

# Surround to centre scale of the DoG (Kang et al. 2007 and Winnemoeller et al. 2012 use
# 1.6, Marr & Hildreth's approximation of the Laplacian of Gaussian).
_SURROUND = 1.6

# The DoG kernel and the along-flow Gaussian are cut at this many sigmas; the cut mass of
# the wider Gaussian (about 1.2 %) is put back by normalising the samples.
_EXTENT = 2.5

# Largest curvature (1 / working pixels) the streamline expansion follows: a radius of 4
# pixels. Kinks of the tangent field (where two regions' flows meet) measure larger values,
# which would bend the sampling path off the line.
_MAX_CURVATURE = 0.25

# Median of |N(0, 1)|: turns a median absolute deviation into a standard deviation.
_MAD_TO_SIGMA = 0.6745


@dataclass(frozen=True)
class LineSettings:
    """The keys of a preset's ``"photo.lines"`` object. Lengths are working pixels (the
    working image's longer side is at most 1024); contrasts are in lightness L*/100 units."""

    width: float = 1.0
    """Line width scale, the DoG's centre sigma sc (0.5..4); ink lines are 2-3 sc wide."""
    length: float = 3.0
    """Smoothing along the flow, Kang's sigma_m (0..16); longer joins and cleans lines."""
    threshold: float = 0.008
    """Darkness response where ink starts, XDoG's eps (0..0.5): a dark one-pixel line of
    depth d gives r = 0.15 d / width (width >= 1), the dark side of a step edge of height h
    r = 0.11 h."""
    softness: float = 0.008
    """Width of the soft ramp above the threshold, XDoG's 1 / phi (0.001..0.5): coverage is
    tanh((r - eps) / softness), 0.5 at eps + 0.55 softness."""
    noise: float = 5.0
    """Threshold floor in standard deviations of the response to the photo's noise (0..20)."""
    texture: float = 2.5
    """Threshold floor in local mean |DoG| times (1 - local coherence) (0..8); 0 disables the
    texture suppression."""
    texture_radius: float = 8.0
    """Sigma of the neighbourhood of the texture measure, working pixels (2..64)."""


RANGES: dict[str, tuple[float, float]] = {
    "width": (0.5, 4.0),
    "length": (0.0, 16.0),
    "threshold": (0.0, 0.5),
    "softness": (0.001, 0.5),
    "noise": (0.0, 20.0),
    "texture": (0.0, 8.0),
    "texture_radius": (2.0, 64.0),
}
"""Inclusive (low, high) of every LineSettings key."""


def _noise_sigma(light: np.ndarray) -> float:
    """Standard deviation of white noise in ``light``. Immerkaer's mask N responds to
    noise of deviation s with deviation 6 s (the root of the sum of its squared taps) and
    hardly at all to smooth shading; the median of |N * I| is robust to the edges and
    texture that would dominate the mean of the original estimator. Every other pixel in
    each direction is plenty for one number and four times cheaper."""
    if min(light.shape) < 3:
        return 0.0
    mask = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)
    high = cv2.filter2D(light, cv2.CV_32F, mask, borderType=cv2.BORDER_REPLICATE)
    return float(np.median(np.abs(high[1:-1:2, 1:-1:2]))) / (_MAD_TO_SIGMA * 6.0)


def _gaussian(offsets: np.ndarray, sigma: float) -> np.ndarray:
    g = np.exp(-0.5 * (offsets / sigma) ** 2)
    return g / g.sum()


def _sample(image: np.ndarray, map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _dog_across(light, gx, gy, nx, ny, width: float) -> tuple[np.ndarray, float]:
    """Kang's 1D DoG along the flow normal (nx, ny); also returns its kernel's L2 norm, the
    factor by which it scales the deviation of white noise."""
    step = min(1.0, width)  # at least one sample per sc: sc = 0.5 is still resolved
    count = max(1, int(math.ceil(_EXTENT * _SURROUND * width / step)))
    offsets = np.arange(-count, count + 1) * step
    kernel = _gaussian(offsets, width) - _gaussian(offsets, _SURROUND * width)
    dog = light * np.float32(kernel[count])
    for i in range(1, count + 1):
        t = i * step
        plus = _sample(light, cv2.scaleAdd(nx, t, gx), cv2.scaleAdd(ny, t, gy))
        minus = _sample(light, cv2.scaleAdd(nx, -t, gx), cv2.scaleAdd(ny, -t, gy))
        # The kernel is symmetric: both sides share one weight.
        dog = cv2.scaleAdd(cv2.add(plus, minus), float(kernel[count + i]), dog)
    return dog, float(np.sqrt(np.sum(kernel**2)))


def _curvature(tx: np.ndarray, ty: np.ndarray) -> np.ndarray:
    """d theta / ds of the flow along itself, from the doubled-angle vector (c, s) =
    (cos 2 theta, sin 2 theta), which is continuous where theta wraps: its derivative along
    the flow is 2 k (-s, c), so k = (c ds - s dc) / 2. Clipped to +-_MAX_CURVATURE."""
    c = tx * tx - ty * ty
    s = 2.0 * tx * ty

    def along(f: np.ndarray) -> np.ndarray:
        fx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3, scale=0.125,
                       borderType=cv2.BORDER_REPLICATE)
        fy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3, scale=0.125,
                       borderType=cv2.BORDER_REPLICATE)
        return tx * fx + ty * fy

    k = 0.5 * (c * along(s) - s * along(c))
    return np.clip(k, -_MAX_CURVATURE, _MAX_CURVATURE)


def _smooth_along(values, gx, gy, tx, ty, length: float) -> tuple[np.ndarray, float]:
    """Gaussian of sigma ``length`` along the streamlines, sampled on their second-order
    expansion x +- s t + (s^2 / 2) k n; also returns the weights' L2 norm (the factor by
    which it scales the deviation of independent noise)."""
    if length <= 0:
        return values, 1.0
    # Steps of up to 1.5 pixels: the DoG is smooth across the flow and the Gaussian has
    # at least two samples per sigma, so coarser steps would only sample noise less.
    step = min(1.5, length / 2.0)
    count = int(math.ceil(_EXTENT * length / step))
    weights = np.exp(-0.5 * (np.arange(count + 1) * step / length) ** 2)
    weights /= weights[0] + 2.0 * weights[1:].sum()
    half_k = 0.5 * _curvature(tx, ty)
    bend_x, bend_y = -ty * half_k, tx * half_k  # (k / 2) n with n = (-ty, tx)
    acc = values * np.float32(weights[0])
    for i in range(1, count + 1):
        s = i * step
        base_x = cv2.scaleAdd(bend_x, s * s, gx)
        base_y = cv2.scaleAdd(bend_y, s * s, gy)
        ahead = _sample(values, cv2.scaleAdd(tx, s, base_x), cv2.scaleAdd(ty, s, base_y))
        behind = _sample(values, cv2.scaleAdd(tx, -s, base_x), cv2.scaleAdd(ty, -s, base_y))
        acc = cv2.scaleAdd(cv2.add(ahead, behind), float(weights[i]), acc)
    norm = float(np.sqrt(weights[0] ** 2 + 2.0 * np.sum(weights[1:] ** 2)))
    return acc, norm


def _wide_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur for large sigma: on an area-averaged image reduced by up to sigma / 4
    (so at least 4 small pixels per sigma remain), then resized back bilinearly. Only for
    smooth, low-frequency measures: ~10x cheaper than blurring at full size."""
    h, w = image.shape[:2]
    factor = max(1, min(int(sigma // 4), h, w))
    if factor == 1:
        return cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    small = cv2.resize(image, (max(1, w // factor), max(1, h // factor)),
                       interpolation=cv2.INTER_AREA)
    # The box average already spread the data by (factor^2 - 1) / 12 squared pixels.
    rest = math.sqrt(max(sigma * sigma - (factor * factor - 1) / 12.0, 0.0)) / factor
    small = cv2.GaussianBlur(small, (0, 0), rest, borderType=cv2.BORDER_REPLICATE)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _ramp_integral(r: np.ndarray, eps, softness: float) -> np.ndarray:
    """Antiderivative of the ramp F(r) = tanh(max(r - eps, 0) / softness) that is 0 for
    r <= eps: softness log cosh(x), x = (r - eps) / softness, written as
    x + log1p(exp(-2 x)) - log 2 so that it does not overflow."""
    x = np.maximum(r - eps, 0.0) * np.float32(1.0 / softness)
    return np.float32(softness) * (x + np.log1p(np.exp(-2.0 * x)) - np.float32(math.log(2.0)))


def _antialiased_ramp(r: np.ndarray, eps, softness: float) -> np.ndarray:
    """The XDoG ramp F(r) averaged over each pixel's footprint (analytic prefiltering).

    Sampling F(r) at pixel centres aliases where r changes by more than the ramp's width
    from one pixel to the next (high-contrast lines): their edges would step from 0 to 1
    within a pixel and staircase along slanted lines. Over a pixel r is about linear with
    the gradient g; the box average of r + g . xi over the unit square has the variance
    |g|^2 / 12 of a uniform distribution of half width h = |g| / 2, and the mean of F over
    that uniform is (P(r + h) - P(r - h)) / (2 h) with P the ramp's antiderivative. That is
    a smooth function of position again and tends to F(r) where r is flat.
    """
    gx = cv2.Sobel(r, cv2.CV_32F, 1, 0, ksize=3, scale=0.125, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(r, cv2.CV_32F, 0, 1, ksize=3, scale=0.125, borderType=cv2.BORDER_REPLICATE)
    half = 0.5 * np.sqrt(gx * gx + gy * gy)
    # Below a half width of softness / 1000 the average differs from F(r) by under 3e-4
    # (h / 4 softness at the ramp's foot, less elsewhere), while the float32 difference
    # quotient would lose digits (an error of about ulp(r) / 2 h).
    sharp = half > np.float32(1e-3 * softness)
    safe = np.where(sharp, half, np.float32(1.0))
    averaged = (_ramp_integral(r + safe, eps, softness)
                - _ramp_integral(r - safe, eps, softness)) / (2.0 * safe)
    point = np.tanh(np.maximum(r - eps, 0.0) * np.float32(1.0 / softness))
    return np.where(sharp, averaged, point)


def _finite_map(values, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float32)
    if arr.ndim != 2 or arr.size == 0:
        raise ValueError(f"{name}: expected a non-empty (H, W) map, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: shape {arr.shape} differs from the lightness' {shape}")
    return np.ascontiguousarray(np.nan_to_num(arr, nan=0.0, posinf=0.0, neginf=0.0))


def line_coverage(light: np.ndarray, tangent: np.ndarray, coherence: np.ndarray,
                  settings: LineSettings | None = None) -> np.ndarray:
    """Ink coverage of a pen contour drawing of a photograph (see the module docstring).

    Args:
        light: (H, W) CIE lightness L*/100 at working resolution
            (``analysis.lightness(analysis.luminance(rgb))``); clipped to [0, 1].
        tangent: (H, W) edge-tangent angle in radians (any range, pi-periodic), from +x
            (columns) toward +y (rows, downward): ``analysis.orientation_field``'s angle.
        coherence: (H, W) coherence of that field, in [0, 1] (clipped); the texture
            measure reads it.
        settings: see LineSettings; its defaults when None.

    Returns:
        (H, W) float32 in [0, 1], C-contiguous and finite: 1 = full ink, 0 = white paper.
    """
    s = settings or LineSettings()
    light = np.clip(_finite_map(light, "light"), 0.0, 1.0)
    theta = _finite_map(tangent, "tangent", light.shape)
    coherence = np.clip(_finite_map(coherence, "coherence", light.shape), 0.0, 1.0)
    h, w = light.shape
    gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
    tx, ty = np.cos(theta), np.sin(theta)
    dog, dog_norm = _dog_across(light, gx, gy, -ty, tx, s.width)
    smooth, along_norm = _smooth_along(dog, gx, gy, tx, ty, s.length)
    eps = np.float32(max(s.threshold, s.noise * _noise_sigma(light) * dog_norm * along_norm))
    if s.texture > 0:
        local = _wide_blur(np.dstack([np.abs(dog), coherence]), s.texture_radius)
        eps = np.maximum(eps, np.float32(s.texture) * local[..., 0] * (1.0 - local[..., 1]))
    coverage = _antialiased_ramp(-smooth, eps, s.softness)
    return np.ascontiguousarray(np.clip(coverage, 0.0, 1.0), dtype=np.float32)
