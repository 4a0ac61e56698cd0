"""The far field's limit of the slope moments (:mod:`.moments`): what a footprint that covers
the whole plane sees, measured on the noise's own point-sampled slopes rather than derived,
since overlapping spots and the jittered grid's regularity are out of the closed forms'
reach: the plane's slope variance, the peak of its slope distribution, and the roughness
scale the two-part lobe takes from them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine.model import Preset
from .moments import gaussian_fourth_moment, stationary_slope_excess_unit

STATIONARY_SLOPE_WINDOW = (128, 0.5 * (math.sqrt(5.0) - 1.0))
"""Where the noise's slopes over the plane are sampled: ``side`` x ``side`` point samples
``spacing`` cells apart. An irrational spacing puts the samples at equidistributed places
inside the cells (Weyl): a spacing of half a cell would sample four places of every cell and
miss a jittered grid's own regularity; 79 cells a side hold 6,000 to 75,000 impulses of the
bundled presets."""


def plane_slope_variance_unit(preset: Preset, slopes: ArrayLike) -> float:
    """Per-axis slope variance over the plane (isotropic average) per unit impulse intensity,
    from point-sampled noise-space slopes (..., 2) (:data:`STATIONARY_SLOPE_WINDOW`): what
    :func:`stationary_slope_variance_unit` models with Campbell's theorem, measured. The two
    agree for a Poisson process; on the bundled jittered grids the noise's own is 0.3
    (stipple, even thinning) to 1.4 (hive, weave) times the model, the share of the cross terms
    between spots. Sampling error with 16,384 samples: about 2 %. 0 without impulses (density
    0), as the model's ρ-proportional variance is."""
    intensity = preset.impulses_per_cell * preset.density
    if intensity <= 0.0:
        return 0.0
    s = np.asarray(slopes, np.float64).reshape(-1, 2)
    s = s - s.mean(axis=0)
    return 0.5 * float(np.sum(s * s)) / len(s) / intensity


def _gaussian_ball_probability(variances: NDArray[np.float64], radius2: float) -> float:
    """P(|x|² < radius2) for x ~ N(0, diag(variances)) in 2-D: in polar coordinates the radial
    integral is closed, ∫₀^√t exp(-½r²k) r dr = (1 - e^{-tk/2})/k with k(θ) = cos²θ/a + sin²θ/b,
    and the angular one a 256-point midpoint rule (periodic integrand: exponentially accurate)."""
    a, b = (max(float(v), 1e-300) for v in variances)
    theta = (np.arange(256) + 0.5) * (2.0 * math.pi / 256)
    k = np.cos(theta) ** 2 / a + np.sin(theta) ** 2 / b
    return float(np.mean(-np.expm1(-0.5 * radius2 * k) / k) / math.sqrt(a * b))


PEAK_RESOLUTION = 0.02
"""The least change of the core's mass across shares (q from 0.01 to 1) that
:func:`peak_share` resolves: ten times the sampling error of 65,536 draws (16,384 slopes,
four base facets each). Below it the base roughness is so wide that the slopes' shape does
not show in it, nor much in the shading, and the modelled share is kept."""


def peak_share(slopes: ArrayLike, base_variance: float, core: float = 4.0) -> float | None:
    """The share q of the two-part lobe ``(1 - q) N(0, B) + q N(0, B + C/q)`` (B = base_variance
    per axis, C the slopes' covariance) that gives the plane's slopes their measured mass of
    facets that reflect like the base material: P(|s + n|² < 4B), n ~ N(0, B) the base
    roughness' own facets (4B, twice its mean square, bounds its lobe's core). Where the
    slopes hold no more such mass than one Gaussian of their covariance does, q = 1.

    The per-pixel share comes from fourth moments under an independence assumption
    (:func:`lobe_share`); fourth moments weigh the tail and the peak alike, and a footprint of
    dense, even strokes has as heavy a tail as sparse spots with little flat ground between
    them. The mass near the base is what the two-part lobe exists to hold, so it calibrates
    the share at the far field's limit (:func:`excess_scale`). None where no share changes
    the core's mass by :data:`PEAK_RESOLUTION`."""
    s = np.asarray(slopes, np.float64).reshape(-1, 2)
    s = s - s.mean(axis=0)
    base = float(base_variance)
    radius2 = core * base
    noise = np.random.default_rng(0).normal(0.0, math.sqrt(base), (4, *s.shape))
    measured = float(np.mean(np.sum((s[None] + noise) ** 2, axis=-1) < radius2))
    eigen = np.linalg.eigvalsh(s.T @ s / len(s))
    flat = -math.expm1(-0.5 * core)  # P(|n|² < core B) for n ~ N(0, B I)

    def modelled(q: float) -> float:
        return (1.0 - q) * flat + q * _gaussian_ball_probability(base + eigen / q, radius2)

    if modelled(0.01) - modelled(1.0) < PEAK_RESOLUTION:
        return None
    if measured <= modelled(1.0):
        return 1.0
    # modelled(q) falls from `flat` to its one-Gaussian value as q grows: bisection.
    low, high = 1e-4, 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if modelled(middle) > measured else (low, middle)
    return 0.5 * (low + high)


def excess_scale(preset: Preset, slopes: ArrayLike, base_variance: float,
                 core: float = 4.0) -> float:
    """The factor on the pixels' summed excesses (``u_slope_excess_scale``) that makes the far
    field's limit of :func:`lobe_share`, ``G(C)/(G(C) + excess)`` with the modelled excess
    ρ :func:`stationary_slope_excess_unit` / s², equal :func:`peak_share` of the plane's
    slopes: 1 where the independence assumption holds, below it for dense even strokes
    (hatching 0.05 to 0.1), above it for sparse spots on flat ground (hive about 3), and 1
    where the base roughness hides the slopes' shape (:func:`peak_share` None)."""
    s = np.asarray(slopes, np.float64).reshape(-1, 2)
    s = s - s.mean(axis=0)
    modelled = (stationary_slope_excess_unit(preset) * preset.impulses_per_cell
                * preset.density / preset.scale**2)
    if modelled <= 0.0 or not math.isfinite(base_variance):
        return 1.0
    share = peak_share(s, base_variance, core)
    if share is None:
        return 1.0
    wanted = float(gaussian_fourth_moment(s.T @ s / len(s))) * (1.0 / share - 1.0)
    return wanted / modelled


__all__ = ["PEAK_RESOLUTION", "STATIONARY_SLOPE_WINDOW", "excess_scale", "peak_share",
           "plane_slope_variance_unit"]
