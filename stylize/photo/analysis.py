"""Image analysis that turns a photograph into control maps for the spot noise: luminance,
lightness, the structure tensor and the orientation field, and the resampling of maps (the
density and scale cues built on them are :mod:`.cues`).

Conventions shared with the GPU engine:

* Input photographs are float32 arrays of shape (H, W, 3) holding LINEAR RGB in [0, 1]
  (not sRGB); row 0 is the top of the image.
* x is the column index (to the right), y the row index (downward). An angle phi is
  measured from +x toward +y, i.e. ``phi = atan2(dy, dx)`` in row-down coordinates.
* The spot kernel's long axis is its local x axis rotated by phi, so the rotation map
  produced here is the EDGE TANGENT (direction of least change), not the gradient.
  Orientations are pi-periodic and returned in [-pi/2, pi/2).

Every map returned is float32, C-contiguous, free of NaN/Inf and has the H x W of the
input. Large photographs are analysed at a reduced working resolution (``max_side``: the
longer side is scaled down to at most that many pixels with area averaging) and the
result is resized back; spatial parameters (``sigma``, ``smoothing``) are therefore in
pixels of that working image, which keeps the look independent of the photo's size.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = [
    "lightness",
    "luminance",
    "orientation_field",
    "resize_angle",
    "resize_map",
    "structure_tensor",
]

# Rec. ITU-R BT.709 luma coefficients; applied to linear RGB they give relative luminance Y.
_REC709 = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)

# pi/2 rounded to float32 (slightly above pi/2): the orientation range [-pi/2, pi/2) is
# [-_HALF_PI, _HALF_PI) in float32.
_HALF_PI = np.float32(np.pi / 2)

# Structure-tensor trace below which a pixel counts as flat. Units are (lightness per
# working pixel)^2: 1e-10 is a gradient of 1e-5 per pixel (under one 16-bit code value per
# pixel), far above float32 round-off on a near-constant image (~1e-7 per pixel, ~1e-14).
_ENERGY_EPS = 1e-10



def _as_rgb(rgb: np.ndarray) -> np.ndarray:
    """Validate an (H, W, 3) image and return it as finite float32."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) RGB image, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError("image is empty")
    return _finite(arr.astype(np.float32, copy=False), posinf=1.0)


def _finite(arr: np.ndarray, posinf: float = 0.0) -> np.ndarray:
    """``arr`` with NaN -> 0, -inf -> 0 and +inf -> ``posinf``; a no-op (no copy) when the
    array is already finite, which is the common case and ~10x cheaper than nan_to_num."""
    if np.isfinite(arr).all():
        return arr
    return np.nan_to_num(arr, nan=0.0, posinf=posinf, neginf=0.0)


def _as_map(values: np.ndarray) -> np.ndarray:
    """Validate an (H, W) map and return it as finite, C-contiguous float32."""
    arr = np.asarray(values)
    if arr.ndim != 2:
        raise ValueError(f"expected an (H, W) map, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError("map is empty")
    return np.ascontiguousarray(_finite(arr.astype(np.float32, copy=False), posinf=1.0))


def _out(values: np.ndarray) -> np.ndarray:
    """Final form of every returned map: float32, C-contiguous, finite."""
    return _finite(np.ascontiguousarray(values, dtype=np.float32))


def _working_size(h: int, w: int, max_side: int | None) -> tuple[int, int]:
    """(width, height) of the working image: longer side at most ``max_side``."""
    if max_side is not None and max_side < 1:
        raise ValueError("max_side must be positive")
    if max_side is None or max(h, w) <= max_side:
        return w, h
    scale = max_side / max(h, w)
    return max(1, round(w * scale)), max(1, round(h * scale))


def _to_working(img: np.ndarray, max_side: int | None) -> np.ndarray:
    h, w = img.shape[:2]
    size = _working_size(h, w, max_side)
    return img if size == (w, h) else resize_map(img, size)


def _half_angle(c2: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Orientation from a doubled-angle vector (cos 2a, sin 2a) scaled by any weight >= 0.

    A zero vector (no information) gives angle 0, i.e. horizontal strokes, explicitly rather
    than through atan2(+-0, +-0), whose result depends on the signs of the zeros.
    """
    c2 = np.asarray(c2, dtype=np.float32)
    s2 = np.asarray(s2, dtype=np.float32)
    angle = np.arctan2(s2, c2)
    angle *= np.float32(0.5)
    angle[(c2 == 0) & (s2 == 0)] = 0.0
    # 0.5 atan2 lies in [-pi/2, pi/2]; +pi/2 is the same orientation as -pi/2.
    angle[angle >= _HALF_PI] = -_HALF_PI
    return angle


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance Y of a linear-RGB image (Rec. 709 / sRGB primaries).

    Args:
        rgb: (H, W, 3) linear RGB, nominally in [0, 1].

    Returns:
        (H, W) float32 luminance; in [0, 1] when the input is (the weights sum to 1).
    """
    img = _as_rgb(rgb)
    return _out(img @ _REC709)


def lightness(lum: np.ndarray) -> np.ndarray:
    """CIE 1976 lightness L*/100 of relative luminance (white point Y = 1).

    Perceptual lightness is used wherever visible contrast matters: linear luminance
    squeezes all shadow detail into a few hundredths. L* is the cube-root law with the CIE
    linear segment near black (CIE 15:2004).

    Args:
        lum: (H, W) linear luminance; values are clipped to [0, 1].

    Returns:
        (H, W) float32 in [0, 1]; 18 % grey (Y = 0.184) maps to 0.5.
    """
    y = np.clip(_as_map(lum), 0.0, 1.0)
    light = np.cbrt(y)
    dark = y <= (6.0 / 29.0) ** 3
    light[dark] = y[dark] * np.float32(29.0**2 / (3.0 * 6.0**2)) + np.float32(4.0 / 29.0)
    light *= np.float32(1.16)
    light -= np.float32(0.16)
    return _out(np.clip(light, 0.0, 1.0, out=light))


def structure_tensor(
    lum: np.ndarray, sigma: float = 2.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smoothed structure tensor J = G_sigma * (grad I grad I^T) (Bigun & Granlund 1987,
    Knutsson 1989; computed as in OpenCV's anisotropic image segmentation sample).

    Derivatives are 3x3 Sobel filters scaled by 1/8, so they estimate dI/dx and dI/dy in
    intensity units per pixel; x is the column and y the row (downward). The products are
    averaged with a Gaussian of standard deviation ``sigma`` pixels (integration scale),
    which turns the rank-one outer products into a tensor whose eigenvectors give the
    dominant local orientation. No resizing is done here.

    Args:
        lum: (H, W) intensity image (any scale).
        sigma: Gaussian integration scale in pixels; <= 0 disables the smoothing.

    Returns:
        (j11, j22, j12): three (H, W) float32 arrays, <Ix^2>, <Iy^2> and <Ix Iy>;
        j11, j22 >= 0 and j12^2 <= j11 j22 up to round-off.
    """
    img = _as_map(lum)
    ix = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3, scale=1.0 / 8.0)
    iy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3, scale=1.0 / 8.0)
    products = np.dstack([ix * ix, iy * iy, ix * iy])
    if sigma > 0:
        products = cv2.GaussianBlur(products, (0, 0), sigma)
    return _out(products[..., 0]), _out(products[..., 1]), _out(products[..., 2])


def _edge_aware_smooth(
    guide: np.ndarray, field: np.ndarray, sigma_spatial: float, sigma_color: float
) -> np.ndarray:
    """Domain-transform smoothing (Gastal & Oliveira 2011) of ``field`` guided by ``guide``.

    Normalised-convolution mode, i.e. a box-like average over the geodesic neighbourhood,
    with non-negative weights. The domain transform filters rows and columns in turn, which
    is not rotation symmetric: along a curved edge the rows reach into the region on one
    side only and bias the averaged orientation (about 11 deg near a radius-60 disc with
    sigma_spatial = 16). Averaging the row-first and the column-first result (filtering the
    transposed image) cancels most of that bias (about 3 deg in the same case).
    """
    def dt(g: np.ndarray, f: np.ndarray) -> np.ndarray:
        return cv2.ximgproc.dtFilter(
            g, f, sigma_spatial, sigma_color, mode=cv2.ximgproc.DTF_NC, numIters=3
        )

    rows_first = dt(guide, field)
    cols_first = dt(np.ascontiguousarray(guide.T), np.ascontiguousarray(field.transpose(1, 0, 2)))
    return 0.5 * (rows_first + cols_first.transpose(1, 0, 2))


def _pyramid_fill(field: np.ndarray, flow: float, min_coherence: float) -> np.ndarray:
    """Fill structure-less regions with the orientation of the surrounding structure.

    ``field`` holds (c2, s2, trace) = (j22 - j11, -2 j12, j11 + j22) per pixel. A push-pull
    scheme over its area-averaged pyramid, down to a 2 x 2 level: from the coarsest level
    down, each level gets the DIRECTION of the coarser estimate added as a doubled-angle
    vector of length ref + min_coherence x trace, where ref = flow x the 99th percentile of
    |(c2, s2)| on the finest level. So a level keeps its own orientation where its coherent
    energy exceeds both a small absolute level (``flow``) and a fraction of its total energy
    (``min_coherence``); in flat regions and in noise or isotropic texture (energy or
    coherence ~0) the coarser estimate wins, so a wide sky follows the horizon instead of
    its noise. Only the direction is passed down, so the fill does not fade over many
    levels. A constant image has ref = 0 and trace = 0 and is returned unchanged.

    Returns the filled (c2, s2) as an (H, W, 2) array.
    """
    ref = flow * float(np.percentile(np.hypot(field[..., 0], field[..., 1]), 99.0))
    if not ref > 0:
        return np.ascontiguousarray(field[..., :2])
    levels = [field]
    while max(levels[-1].shape[:2]) > 2:
        h, w = levels[-1].shape[:2]
        levels.append(resize_map(levels[-1], (max(1, w // 2), max(1, h // 2))))
    acc = np.ascontiguousarray(levels[-1][..., :2])
    for level in reversed(levels[:-1]):
        h, w = level.shape[:2]
        up = resize_map(acc, (w, h))
        length = np.hypot(up[..., 0], up[..., 1])[..., None]
        strength = ref + min_coherence * np.maximum(level[..., 2:3], 0.0)
        acc = level[..., :2] + strength * up / np.maximum(length, ref * 1e-6)
    return acc


def orientation_field(
    lum: np.ndarray,
    sigma: float = 2.0,
    smoothing: float = 16.0,
    edge_sigma: float = 0.15,
    flow: float = 0.002,
    min_coherence: float = 0.2,
    max_side: int | None = 1024,
    flat_level: float = 0.0,
    flat_angle: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Edge-tangent orientation and coherence for spot rotation.

    Method:

    1. Work on CIE lightness (``lightness(lum)``) at the working resolution, so shadow edges
       count as much as highlight edges.
    2. Structure tensor (``structure_tensor``). Its dominant eigenvector is the gradient,
       at angle theta_g = 0.5 atan2(2 j12, j11 - j22); the tangent is theta_g + pi/2, whose
       doubled-angle vector is (j22 - j11, -2 j12), with length lambda1 - lambda2. Using
       this energy-weighted doubled-angle representation makes averaging meaningful for a
       pi-periodic quantity (opposite gradients reinforce rather than cancel).
    3. Edge-aware smoothing of (j22 - j11, -2 j12, j11 + j22) guided by the lightness with
       the domain transform (Gastal & Oliveira 2011, ``cv2.ximgproc.dtFilter``, see
       ``_edge_aware_smooth``). It averages with non-negative weights that fall off across
       lightness edges but spread freely inside regions, so an edge's tangent flows into the
       flat area beside it without leaking across other edges. The guided filter (He et al.
       2010) was not used: its output, q = a I + b with a local linear model, is not a
       non-negative average, so next to step edges it can flip the sign of the averaged
       doubled-angle vector (a 90 deg error) and make the smoothed tensor's trace negative
       (both seen around a disc with radius 4, whatever eps).
    4. A push-pull pyramid (``_pyramid_fill``, ``flow`` and ``min_coherence``) gives regions
       without structure, wider than the smoothing reach, the orientation of their
       surroundings.
    5. The result is resized back as a vector field (never the angle) and the half angle is
       taken.

    Args:
        lum: (H, W) linear luminance in [0, 1].
        sigma: structure-tensor integration scale, working pixels.
        smoothing: spatial sigma of the edge-aware smoothing, working pixels; 0 disables it.
        edge_sigma: lightness difference (0..1) that the smoothing treats as an edge: a step
            of ``edge_sigma`` adds ``smoothing`` pixels of distance.
        flow: strength of the coarse-scale fill as a fraction of the strong-structure energy
            (99th percentile); regions with less coherent energy than that take their angle
            from the surroundings.
        min_coherence: coherence below which a region's own orientation is outvoted by the
            surroundings' (noise, isotropic texture). ``flow = min_coherence = 0`` disables
            the fill.
        max_side: longer side of the working image; None analyses at full resolution.
        flat_level: where the smoothed coherent energy |(j22 - j11, -2 j12)| is below this
            fraction of its 99th percentile, the angle turns toward ``flat_angle``, fully at
            zero energy and linearly in between (doubled-angle vectors of unit length
            mixed), so that flat areas get even strokes instead of a direction filled in
            from far away; 0 disables it.
        flat_angle: the angle flat areas turn toward, radians.

    Returns:
        (angle, coherence): (H, W) float32 arrays. angle is the edge-tangent direction in
        radians in [-pi/2, pi/2), measured from +x (columns) toward +y (rows, downward); it
        is 0 where there is no structure at all (e.g. a constant image). coherence is
        (lambda1 - lambda2) / (lambda1 + lambda2) of the smoothed tensor, in [0, 1]: ~1 on
        straight edges and stripes, ~0 on isotropic texture and exactly 0 on flat input.
    """
    lum = _as_map(lum)
    h, w = lum.shape
    light = lightness(_to_working(lum, max_side))
    j11, j22, j12 = structure_tensor(light, sigma)
    field = np.dstack([j22 - j11, -2.0 * j12, j11 + j22])
    if smoothing > 0:
        field = _edge_aware_smooth(light, field, float(smoothing), float(edge_sigma))
    # Coherence is measured on the locally smoothed tensor (local evidence only); the
    # angle also uses the coarse fill so that it is meaningful everywhere.
    coherence = np.hypot(field[..., 0], field[..., 1]) / (
        np.maximum(field[..., 2], 0.0) + _ENERGY_EPS
    )
    coherence = resize_map(np.clip(coherence, 0.0, 1.0), (w, h))
    if flow > 0 or min_coherence > 0:
        vec = _pyramid_fill(field, float(flow), float(min_coherence))
    else:
        vec = np.ascontiguousarray(field[..., :2])
    if flat_level > 0:
        energy = np.hypot(field[..., 0], field[..., 1])
        reference = flat_level * float(np.percentile(energy, 99.0))
        if reference > 0:
            weight = np.clip(energy / reference, 0.0, 1.0)[..., None]
            unit = vec / np.maximum(np.hypot(vec[..., 0], vec[..., 1]), 1e-20)[..., None]
            flat = np.array([np.cos(2.0 * flat_angle), np.sin(2.0 * flat_angle)], np.float32)
            vec = weight * unit + (1.0 - weight) * flat
    vec = resize_map(vec, (w, h))
    angle = _half_angle(vec[..., 0], vec[..., 1])
    return _out(angle), _out(np.clip(coherence, 0.0, 1.0))


def resize_map(values: np.ndarray, size_wh: tuple[int, int]) -> np.ndarray:
    """Resize a scalar or multi-channel map to ``size_wh`` = (width, height).

    Uses area averaging (cv2.INTER_AREA) when neither side grows, which is the correct
    low-pass for decimation (no aliasing), and bilinear interpolation (cv2.INTER_LINEAR)
    otherwise, since INTER_AREA is not a smooth interpolator for enlarging. Do not use it
    on angles: use ``resize_angle``.

    Args:
        values: (H, W) or (H, W, C) array.
        size_wh: target (width, height), both >= 1.

    Returns:
        float32, C-contiguous array of shape (height, width) or (height, width, C).
    """
    w, h = (int(size_wh[0]), int(size_wh[1]))
    if w < 1 or h < 1:
        raise ValueError(f"invalid size {size_wh}")
    arr = np.ascontiguousarray(values, dtype=np.float32)
    if arr.ndim not in (2, 3):
        raise ValueError(f"expected an (H, W) or (H, W, C) map, got shape {arr.shape}")
    src_h, src_w = arr.shape[:2]
    if (src_w, src_h) == (w, h):
        return arr.copy()
    interp = cv2.INTER_AREA if (w <= src_w and h <= src_h) else cv2.INTER_LINEAR
    out = cv2.resize(arr, (w, h), interpolation=interp)
    if arr.ndim == 3 and out.ndim == 2:
        out = out[..., None]
    return _out(out)


def resize_angle(
    angle: np.ndarray, size_wh: tuple[int, int], weight: np.ndarray | None = None
) -> np.ndarray:
    """Resize a pi-periodic orientation map without wrap-around artefacts.

    Orientations a and a + pi are the same, and -89 deg is 2 deg away from 89 deg, so
    interpolating the angle itself is wrong (it would average those to 0 deg). Instead the
    doubled-angle vector (cos 2a, sin 2a), optionally times ``weight`` (e.g. coherence), is
    resized with ``resize_map`` and the half angle is taken.

    Args:
        angle: (H, W) orientation in radians (any range).
        size_wh: target (width, height).
        weight: optional (H, W) non-negative confidence per pixel.

    Returns:
        (height, width) float32 angle in [-pi/2, pi/2); 0 where every contribution had zero
        weight.
    """
    a = _as_map(angle).astype(np.float64)
    vec = np.dstack([np.cos(2.0 * a), np.sin(2.0 * a)]).astype(np.float32)
    if weight is not None:
        wgt = _as_map(weight)
        if wgt.shape != a.shape:
            raise ValueError("weight must have the shape of angle")
        vec *= np.maximum(wgt, 0.0)[..., None]
    vec = resize_map(vec, size_wh)
    return _out(_half_angle(vec[..., 0], vec[..., 1]))
