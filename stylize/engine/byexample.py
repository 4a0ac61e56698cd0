"""High-performance by-example noise (Heitz and Neyret 2018, "High-Performance By-Example Noise
using a Histogram-Preserving Blending Operator"): the tables computed once per exemplar, in
float64, and a float64 reference of what ``shaders/lib/byexample.glsl`` does with them.

From an exemplar image (linear RGB):

1. **Decorrelated colour space** (their §4.2): the principal axes of the exemplar's RGB
   values, so that each channel can be Gaussianized on its own and the three stay close to
   independent. ``y = Bᵀ(rgb - m)``, ``rgb = m + B y`` with B orthonormal.
2. **Gaussianization** (their §3): each decorrelated channel's value of rank r among n
   becomes ``T(v) = ½ + ⅙ Φ⁻¹((r + ½)/n)``, so the Gaussianized exemplar G has the
   histogram N(½, 1/36) whatever the exemplar's.
3. **Inverse table** T⁻¹ at L = :data:`LUT_SIZE` points x_i = (i + ½)/L (texture coordinates
   of a linearly filtered 1-D texture): the channel's quantile at Φ(6 (x_i - ½)).
4. **Prefiltered inverse tables** (their §5): mip level l of G (2x2 box averages, as the
   shader samples them) keeps variance σ_l² of the σ_0² at level 0. The texels a level-l
   value x averages are x plus a residual independent of it, of variance v_l = σ_0² - σ_l²
   (the mip value is their mean), so the colour that value stands for is
   ``T⁻¹_l(x) = E[T⁻¹(x + √v_l Z)]``, Z ~ N(0, 1) (32-point Gauss-Hermite quadrature). Row l
   of the table is level l; the shader interpolates rows at fractional levels.

At run time (:func:`evaluate`) the plane is tiled by a triangle grid; each vertex draws a random
offset into the exemplar, the three samples of a point's triangle are blended with weights
w_i by the variance-preserving ``½ + Σ w_i (G_i - ½)/√(Σ w_i²)`` (their Eq. 16), which keeps
the N(½, 1/36) histogram, and the inverse table turns the result back into the exemplar's
histogram, channel by channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from statistics import NormalDist

import numpy as np

from ..base.errors import FieldError
from .exemplars import exemplar_names

LUT_SIZE = 256
"""Entries of the inverse table per channel (x_i = (i + ½)/L)."""
GAUSSIAN_MEAN = 0.5
GAUSSIAN_STD = 1.0 / 6.0
"""The Gaussianized histogram N(½, (1/6)²): [0, 1] holds ±3σ, as in Heitz and Neyret 2018."""
GRID_SCALE = 2.0 * math.sqrt(3.0)
"""Triangle-grid vertices per exemplar width before the skew (Heitz and Neyret's choice):
patches about a third of the exemplar wide, large enough to keep its structures."""
_SKEW = np.array([[1.0, 0.0], [-1.0 / math.sqrt(3.0), 2.0 / math.sqrt(3.0)]])
"""Maps the plane onto the lattice whose unit cells are pairs of equilateral triangles."""
_HERMITE = np.polynomial.hermite_e.hermegauss(32)
"""Nodes and weights of ∫ f(z) e^{-z²/2} dz (probabilists' Hermite), for E[f(Z)]."""


def load_exemplar(name: str, where: str = "exemplar") -> np.ndarray:
    """(H, W, 3) float64 linear RGB of the bundled exemplar ``name`` (grey ones repeated on
    three channels); an unknown name is a :class:`FieldError` naming ``where``."""
    import cv2

    from ..io.images import srgb_decode
    from .checks import shown

    names = exemplar_names()
    if name not in names:
        raise FieldError(where, f"{shown(name)} is not a bundled exemplar "
                                f"(bundled: {', '.join(names)})")
    data = resources.files("stylize.engine.exemplars").joinpath(f"{name}.png").read_bytes()
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    return srgb_decode(image.astype(np.float64) / 255.0).astype(np.float64)


@dataclass(frozen=True)
class ExemplarTables:
    """What the shader needs of one exemplar, float64 (uploaded as float32)."""

    mean: np.ndarray  # (3,) mean linear RGB m
    basis: np.ndarray  # (3, 3) orthonormal principal axes B (columns), rgb = m + B y
    mips: tuple[np.ndarray, ...]  # level l: (H >> l, W >> l, 3) Gaussianized channels
    lut: np.ndarray  # (levels, LUT_SIZE, 3): row l is T⁻¹_l, the level-l prefiltered table
    sorted_values: np.ndarray  # (n, 3) each decorrelated channel's values, ascending

    @property
    def levels(self) -> int:
        return len(self.mips)

    @property
    def size(self) -> int:
        return self.mips[0].shape[1]

    def rgb(self, decorrelated: np.ndarray) -> np.ndarray:
        """Linear RGB of decorrelated values (..., 3)."""
        return self.mean + decorrelated @ self.basis.T

    def decorrelated(self, rgb: np.ndarray) -> np.ndarray:
        return (rgb - self.mean) @ self.basis

    def decorrelated_at(self, uv: np.ndarray, seed: int, lod: np.ndarray) -> np.ndarray:
        """The noise's decorrelated values at exemplar coordinates uv and levels lod."""
        return _decorrelated_at(self, uv, seed, lod)

    def inverse(self, x: np.ndarray) -> np.ndarray:
        """T⁻¹ at Gaussianized values x (..., 3), exact (no table): the quantile at
        Φ(6(x - ½)), clamped to the extreme values beyond the ranks' range."""
        n = self.sorted_values.shape[0]
        u = _phi((np.asarray(x, np.float64) - GAUSSIAN_MEAN) / GAUSSIAN_STD)
        position = u * n - 0.5
        ranks = np.arange(n)
        return np.stack([np.interp(position[..., c], ranks, self.sorted_values[:, c])
                         for c in range(3)], -1)


def _phi(z: np.ndarray) -> np.ndarray:
    """Standard normal CDF, float64."""
    from math import erf

    return 0.5 * (1.0 + np.vectorize(erf)(np.asarray(z) / math.sqrt(2.0)))


@cache
def _normal_quantiles(n: int) -> np.ndarray:
    """Φ⁻¹((r + ½)/n) for r = 0 … n-1."""
    dist = NormalDist()
    return np.array([dist.inv_cdf((r + 0.5) / n) for r in range(n)])


def gaussianize(values: np.ndarray) -> np.ndarray:
    """(n,) values -> their Gaussianized values ½ + ⅙ Φ⁻¹((rank + ½)/n); ties are ranked in
    order of appearance, so the histogram is exactly the sampled Gaussian."""
    order = np.argsort(values, kind="stable")
    out = np.empty(values.shape[0])
    out[order] = GAUSSIAN_MEAN + GAUSSIAN_STD * _normal_quantiles(values.shape[0])
    return out


def mip_chain(image: np.ndarray) -> tuple[np.ndarray, ...]:
    """Level 0 and every 2x2-box level down to 1x1 (a power-of-two square image), as
    glGenerateMipmap builds them and as the shader samples them."""
    side = image.shape[0]
    if image.shape[1] != side or side & (side - 1):
        raise ValueError(f"exemplars must be power-of-two squares, not {image.shape[:2]}")
    levels = [image]
    while levels[-1].shape[0] > 1:
        a = levels[-1]
        levels.append(0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2]))
    return tuple(levels)


def build_tables(rgb: np.ndarray) -> ExemplarTables:
    """The decorrelated colour space, Gaussianized exemplar with its mipmaps and the
    prefiltered inverse tables of an (H, W, 3) linear-RGB exemplar (module docstring)."""
    rgb = np.asarray(rgb, np.float64)
    flat = rgb.reshape(-1, 3)
    mean = flat.mean(axis=0)
    covariance = np.cov((flat - mean).T)
    eigenvalues, basis = np.linalg.eigh(covariance)
    basis = basis[:, ::-1]  # the principal axis first
    decorrelated = (flat - mean) @ basis
    gaussian = np.stack([gaussianize(decorrelated[:, c]) for c in range(3)], -1)
    mips = mip_chain(gaussian.reshape(rgb.shape))
    sorted_values = np.sort(decorrelated, axis=0)
    tables = ExemplarTables(mean, basis, mips, np.zeros((0, LUT_SIZE, 3)), sorted_values)
    x = (np.arange(LUT_SIZE) + 0.5) / LUT_SIZE
    variance0 = mips[0].reshape(-1, 3).var(axis=0)
    nodes, weights = _HERMITE
    weights = weights / weights.sum()
    rows = []
    for level in mips:
        lost = np.maximum(variance0 - level.reshape(-1, 3).var(axis=0), 0.0)
        # E[T⁻¹(x + √v Z)] per channel: nodes along a new axis.
        shifted = x[:, None, None] + np.sqrt(lost)[None, None, :] * nodes[None, :, None]
        rows.append(np.einsum("q,xqc->xc", weights, tables.inverse(shifted)))
    return ExemplarTables(mean, basis, mips, np.stack(rows), sorted_values)


@cache
def bundled_tables(name: str) -> ExemplarTables:
    """:func:`build_tables` of a bundled exemplar, computed once per process."""
    return build_tables(load_exemplar(name))


# -- the float64 reference of shaders/lib/byexample.glsl ---------------------------------------
def triangle_grid(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(weights (M, 3), vertices (M, 3, 2) int) of the triangle holding each point uv (M, 2)
    (exemplar units): the plane scaled by :data:`GRID_SCALE` and skewed onto a lattice of
    rhombi, each cut into two triangles; the weights are barycentric, 1 at their vertex."""
    skewed = (np.asarray(uv, np.float64) * GRID_SCALE) @ _SKEW.T
    base = np.floor(skewed)
    f = skewed - base
    base = base.astype(np.int64)
    lower = f[:, 0] + f[:, 1] < 1.0
    w = np.where(lower[:, None],
                 np.stack([1.0 - f[:, 0] - f[:, 1], f[:, 0], f[:, 1]], -1),
                 np.stack([f[:, 0] + f[:, 1] - 1.0, 1.0 - f[:, 1], 1.0 - f[:, 0]], -1))
    # Lower triangle: vertices base, base + (1, 0), base + (0, 1); upper: base + (1, 1) first.
    v0 = base + np.where(lower[:, None], 0, 1)
    v1 = base + np.array([1, 0])
    v2 = base + np.array([0, 1])
    return w, np.stack([v0, v1, v2], 1)


def vertex_offsets(vertices: np.ndarray, seed: int, size: int) -> np.ndarray:
    """(…, 2) random offsets in [0, 1)² of grid vertices (…, 2): pcg3d of (x, y, seed), the
    top 24 bits of two lanes, bit-identical to the shader, rounded down to whole texels of a
    ``size``-texel exemplar, so that a sample on a texel centre stays on one and reads the
    exemplar's own value (bilinear reads between texels narrow its histogram)."""
    from .reference import hash_unit, pcg3d

    bits = np.asarray(vertices, np.int64) & 0xFFFFFFFF
    x = bits[..., 0].astype(np.uint32)
    y = bits[..., 1].astype(np.uint32)
    z = np.full(x.shape, seed & 0xFFFFFFFF, dtype=np.uint32)
    h = pcg3d(x, y, z)
    return np.floor(np.stack([hash_unit(h[0]), hash_unit(h[1])], -1) * size) / size


def _bilinear(level: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """GL_LINEAR sampling with GL_REPEAT of a (h, w, C) level at texture coordinates (M, 2)."""
    h, w = level.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xs, ys = (x0 % w, (x0 + 1) % w), (y0 % h, (y0 + 1) % h)
    return ((1 - fy) * ((1 - fx) * level[ys[0], xs[0]] + fx * level[ys[0], xs[1]])
            + fy * ((1 - fx) * level[ys[1], xs[0]] + fx * level[ys[1], xs[1]]))


def sample_levels(tables: ExemplarTables, uv: np.ndarray, lod: np.ndarray) -> np.ndarray:
    """GL_LINEAR_MIPMAP_LINEAR sampling of the Gaussianized exemplar at explicit levels."""
    lod = np.clip(lod, 0.0, tables.levels - 1)
    low = np.floor(lod).astype(np.int64)
    out = np.zeros((uv.shape[0], 3))
    for level in np.unique(low):
        at = low == level
        f = (lod[at] - level)[:, None]
        a = _bilinear(tables.mips[level], uv[at])
        b = _bilinear(tables.mips[min(level + 1, tables.levels - 1)], uv[at]) if np.any(
            f > 0) else a
        out[at] = (1 - f) * a + f * b
    return out


def lut_lookup(tables: ExemplarTables, x: np.ndarray, lod: np.ndarray) -> np.ndarray:
    """The prefiltered inverse tables as a linearly filtered, edge-clamped (L, levels)
    texture read at (x, (lod + ½)/levels): T⁻¹ interpolated in x and between levels."""
    lut = tables.lut
    position = np.clip(x * LUT_SIZE - 0.5, 0.0, LUT_SIZE - 1)
    i0 = np.minimum(np.floor(position).astype(np.int64), LUT_SIZE - 2)
    f = position - i0
    row = np.clip(lod, 0.0, tables.levels - 1)
    r0 = np.minimum(np.floor(row).astype(np.int64), max(tables.levels - 2, 0))
    fr = (row - r0)[:, None]
    r1 = np.minimum(r0 + 1, tables.levels - 1)
    out = np.empty_like(x)
    for c in range(3):
        a = (1 - f[:, c]) * lut[r0, i0[:, c], c] + f[:, c] * lut[r0, i0[:, c] + 1, c]
        b = (1 - f[:, c]) * lut[r1, i0[:, c], c] + f[:, c] * lut[r1, i0[:, c] + 1, c]
        out[:, c] = (1 - fr[:, 0]) * a + fr[:, 0] * b
    return out


def level_of_detail(texels_per_pixel: np.ndarray | float) -> np.ndarray:
    """The mip level whose blur matches the σ = ½ pixel Gaussian pixel filter: level l's
    texels are 2x2 boxes l times over (variance (4^l - 1)/12 texel²) read bilinearly (a tent
    of 4^l/6), against a point-sampled level 0 read bilinearly (1/6) under the pixel filter
    ((ρ/2)² for ρ texels a pixel); equal when 4^l = 1 + ρ², l = ½ log₂(1 + ρ²)."""
    rho = np.asarray(texels_per_pixel, np.float64)
    return 0.5 * np.log2(1.0 + rho * rho)


def evaluate(tables: ExemplarTables, uv: np.ndarray, seed: int,
             lod: np.ndarray | None = None) -> np.ndarray:
    """Linear RGB (M, 3) of the by-example noise at exemplar coordinates uv (M, 2): level 0
    (point sampling) or the levels ``lod`` (M,), with the matching prefiltered tables."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    lod = np.zeros(uv.shape[0]) if lod is None else np.asarray(lod, np.float64)
    return tables.rgb(tables.decorrelated_at(uv, seed, lod))


def _decorrelated_at(tables: ExemplarTables, uv: np.ndarray, seed: int, lod: np.ndarray
                     ) -> np.ndarray:
    """Decorrelated values (M, 3) of the noise at uv (M, 2), levels ``lod`` (M,): the
    shader's ``byexample_decorrelated``."""
    w, vertices = triangle_grid(uv)
    offsets = vertex_offsets(vertices, seed, tables.size)
    blended = np.zeros((uv.shape[0], 3))
    for i in range(3):
        blended += w[:, i : i + 1] * (sample_levels(tables, uv + offsets[:, i], lod)
                                      - GAUSSIAN_MEAN)
    blended = GAUSSIAN_MEAN + blended / np.sqrt(np.sum(w * w, axis=1, keepdims=True))
    return lut_lookup(tables, blended, lod)


MAX_SAMPLES = 8
"""Most evaluations along the major axis of an anisotropic footprint (BYEXAMPLE_MAX_SAMPLES)."""


def footprint_samples(texels_u: float, texels_v: float, size: int
                      ) -> tuple[float, np.ndarray]:
    """(level, offsets (n, 2) in exemplar units) of ``byexample_filtered`` for a footprint of
    ``texels_u`` x ``texels_v`` level-0 texels a pixel: the level matches the minor axis, and
    n = ⌈major / max(minor, 1)⌉ ≤ :data:`MAX_SAMPLES` evaluations s apart along the major one
    add the variance it lacks, (major² - minor²)/4 = s²(n² - 1)/12 texel²."""
    major, minor = max(texels_u, texels_v), min(texels_u, texels_v)
    level = float(level_of_detail(minor))
    n = int(min(max(math.ceil(major / max(minor, 1.0)), 1), MAX_SAMPLES))
    if n == 1:
        return level, np.zeros((1, 2))
    spacing = math.sqrt(3.0 * (major * major - minor * minor) / (n * n - 1)) / size
    positions = (np.arange(n) - 0.5 * (n - 1)) * spacing
    axis = 0 if texels_u >= texels_v else 1
    offsets = np.zeros((n, 2))
    offsets[:, axis] = positions
    return level, offsets


def evaluate_filtered(tables: ExemplarTables, uv: np.ndarray, seed: int, texels_u: float,
                      texels_v: float) -> np.ndarray:
    """Linear RGB (M, 3) of the noise filtered over an axis-aligned footprint of
    ``texels_u`` x ``texels_v`` texels a pixel (the shader's ``byexample_filtered``)."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    level, offsets = footprint_samples(texels_u, texels_v, tables.size)
    lod = np.full(uv.shape[0], level)
    total = np.zeros((uv.shape[0], 3))
    for offset in offsets:
        total += tables.decorrelated_at(uv + offset, seed, lod)
    return tables.rgb(total / len(offsets))
