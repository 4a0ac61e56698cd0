"""Composite textures (paper Fig. 10 a, c, d): a preset's spot noise as the mask that partitions
texture space between layers (by-example noises, plain colours, other spot-noise presets), and
the filtering of that hierarchy as a whole.

This module is plain Python: the ``composite`` section of a preset and its validation (in
:mod:`.composite_spec`, below the preset model, and re-exported here), and the float64 maths
of the joint filter (docs/MATH.md, "Composite textures"):

- the mask's filtered first and second moments under a Gaussian pixel footprint, from the
  products of the kernel's Gaussians (:func:`mask_moments`);
- the expectation of a transfer function (threshold, smoothstep) of a Gaussian mask of that
  mean and variance (:func:`expected_transfer`), after Heitz et al. 2013, "Filtering Color
  Mapped Textures and Surfaces".

The GPU side is :mod:`stylize.engine.composite_render` with ``shaders/composite.frag``.

A ``composite`` section::

    "composite": {
      "layers": [
        {"exemplar": "moss", "tiles": 3},
        {"exemplar": "gravel", "tiles": 2, "tint": [1.0, 0.9, 0.8], "seed": 4,
         "mask": {"transfer": "smoothstep", "edges": [0.25, 0.4]}},
        {"color": [0.1, 0.1, 0.1], "mask": {"transfer": "threshold", "at": 0.9}},
        {"preset": "fiber", "relief": 1.0, "mask": {"transfer": "threshold", "at": 0.5}}
      ]
    }

Layer 0 is the base; each later layer is laid over the ones before where its ``mask`` (the
preset's spot-noise height through the transfer function) says: result = mix(result, layer,
T(h)). Descending smoothstep edges invert the ramp; ``"below": true`` inverts a threshold.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from ..base.errors import StylizeError
from .composite_spec import (
    LAYER_KINDS,
    MAX_LAYERS,
    TRANSFERS,
    Composite,
    Layer,
    Transfer,
    validate_composite,
)
from .model import REACH_SIGMAS, preset_from_dict


def normal_cdf(z: np.ndarray) -> np.ndarray:
    from math import erf

    return 0.5 * (1.0 + np.vectorize(erf, otypes=[float])(np.asarray(z, np.float64)
                                                          / math.sqrt(2.0)))


def normal_pdf(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, np.float64)
    return np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


SMOOTHSTEP_QUADRATURE_TAU = 0.5
"""Above this σ/(e1 - e0) the smoothstep expectation is a quadrature, not the closed form: the
closed form's terms grow as m³ for |m| up to 1 + 6τ and cancel, and above it the integrand is
smooth enough for 8 Gauss-Legendre nodes (docs/MATH.md)."""
_LEGENDRE = np.polynomial.legendre.leggauss(8)


def expected_transfer(transfer: Transfer, mean, variance) -> np.ndarray:
    """E[T(X)] for X ~ N(mean, variance), elementwise; variance 0 gives T(mean).

    Threshold: Φ((μ - t)/σ). Smoothstep s(y) = 3y² - 2y³ of y = clamp((x - e0)/(e1 - e0)):
    with m = (μ - e0)/d, τ = σ/d, z0 = -m/τ, z1 = (1 - m)/τ, E = 1 - Φ(z1) + Σ_k c_k M_k
    where M_k = ∫_{z0}^{z1} z^k φ are truncated normal moments and c_k the coefficients of
    s(m + τz) (docs/MATH.md, "Composite textures").
    """
    mean = np.asarray(mean, np.float64)
    sigma = np.sqrt(np.maximum(np.asarray(variance, np.float64), 0.0))
    mean, sigma = np.broadcast_arrays(mean, sigma)
    point = transfer(mean)
    if transfer.kind == "threshold":
        safe = np.where(sigma > 0, sigma, 1.0)
        above = normal_cdf((mean - transfer.edges[0]) / safe)
        value = 1.0 - above if transfer.below else above
        return np.where(sigma > 0, value, point)
    e0, e1 = transfer.edges
    flip = e1 < e0
    low, width = (e1, e0 - e1) if flip else (e0, e1 - e0)
    m = (mean - low) / width
    tau = sigma / width
    safe = np.where(tau > 0, tau, 1.0)
    z0, z1 = -m / safe, (1.0 - m) / safe
    p0, p1 = normal_pdf(z0), normal_pdf(z1)
    m0 = normal_cdf(z1) - normal_cdf(z0)
    m1 = p0 - p1
    m2 = m0 + z0 * p0 - z1 * p1
    m3 = 2.0 * m1 + z0 * z0 * p0 - z1 * z1 * p1
    c0 = 3 * m * m - 2 * m**3
    c1 = 6 * m * safe * (1 - m)
    c2 = 3 * safe * safe * (1 - 2 * m)
    c3 = -2 * safe**3
    closed = 1.0 - normal_cdf(z1) + c0 * m0 + c1 * m1 + c2 * m2 + c3 * m3
    # By parts, E = ∫_0^1 s'(y) P(Y > y) dy with s' = 6y(1 - y): smooth for large τ.
    nodes, weights = _LEGENDRE
    y = 0.5 * (nodes + 1.0)
    tail = 1.0 - normal_cdf((y[None, :] - m.reshape(-1, 1)) / safe.reshape(-1, 1))
    quadrature = (0.5 * (weights * 6 * y * (1 - y))[None, :] * tail).sum(axis=1).reshape(m.shape)
    value = np.where(tau > SMOOTHSTEP_QUADRATURE_TAU, quadrature, closed)
    value = 1.0 - value if flip else value
    return np.where(tau > 0, value, point)


def noise_space_gaussians(preset, first, last) -> dict[str, np.ndarray]:
    """Every Gaussian of every kept spot of the cells ``first`` … ``last`` in noise space:
    ``amplitude`` w λ_j (G,), ``mean`` x + s R μ_j (G, 2), ``cov`` s² R Σ_j Rᵀ (G, 2, 2)."""
    from .reference import spots

    found = spots(preset, first, last)
    amplitudes, means, covs = [], [], []
    for g in preset.kernel:
        sigma = g.covariance()
        c, s = np.cos(found["angle"]), np.sin(found["angle"])
        rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (M, 2, 2)
        scale = found["scale"][:, None, None]
        amplitudes.append(found["weight"] * g.amplitude)
        means.append(found["position"] + found["scale"][:, None]
                     * np.einsum("mij,j->mi", rot, np.asarray(g.offset)))
        covs.append(scale**2 * rot @ sigma @ np.transpose(rot, (0, 2, 1)))
    return {"amplitude": np.concatenate(amplitudes), "mean": np.concatenate(means),
            "cov": np.concatenate(covs)}


def _filtered(amplitude, mean, cov, points, footprint) -> np.ndarray:
    """E_P[g] (M, G) of Gaussians (G) at points (M, 2) under footprint (2, 2): Eq. 6,
    λ √(|Σ|/|Σ + Σ_P|) exp(-½ eᵀ(Σ + Σ_P)⁻¹e)."""
    widened = cov + footprint
    inverse = np.linalg.inv(widened)
    e = points[:, None, :] - mean[None, :, :]
    quad = np.einsum("mgi,gij,mgj->mg", e, inverse, e)
    norm = amplitude * np.sqrt(np.linalg.det(cov) / np.linalg.det(widened))
    return norm[None, :] * np.exp(-0.5 * quad)


def mask_moments(preset, points: np.ndarray, footprint: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(E_P[h], E_P[h²]) of the preset's spot-noise height at noise points (M, 2) under one
    Gaussian footprint (2, 2) (noise units², no far field, no control maps), exact in
    float64: h = Σ_a g_a over every Gaussian of every spot, h² = Σ_a Σ_b g_a g_b, and each
    product g_a g_b is the Gaussian λ_a λ_b c exp(-½(x - μ_ab)ᵀS⁻¹(x - μ_ab)) with
    S = (Σ_a⁻¹ + Σ_b⁻¹)⁻¹, μ_ab = S(Σ_a⁻¹μ_a + Σ_b⁻¹μ_b), c = exp(-½δᵀ(Σ_a + Σ_b)⁻¹δ),
    δ = μ_a - μ_b, filtered by Eq. 6 as any Gaussian (docs/MATH.md)."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    footprint = np.asarray(footprint, np.float64)
    # Spots beyond 8σ of every Gaussian and of the footprint add under e^-32 of their peak.
    kernel_reach = max(math.hypot(*g.offset) + 8.0 * max(g.scale) for g in preset.kernel)
    reach = kernel_reach * preset.scale * 2.0**preset.scale_randomness + 8.0 * math.sqrt(
        float(np.max(np.linalg.eigvalsh(footprint))))
    first = tuple(int(v) for v in np.floor(points.min(axis=0) - reach))
    last = tuple(int(v) for v in np.floor(points.max(axis=0) + reach))
    g = noise_space_gaussians(preset, first, last)
    mean = _filtered(g["amplitude"], g["mean"], g["cov"], points, footprint).sum(axis=1)
    inverse = np.linalg.inv(g["cov"])
    second = np.zeros(points.shape[0])
    for a in range(len(g["amplitude"])):
        s_inv = inverse[a][None] + inverse
        s = np.linalg.inv(s_inv)
        mu = np.einsum("gij,gj->gi", s, inverse[a] @ g["mean"][a] + np.einsum(
            "gij,gj->gi", inverse, g["mean"]))
        delta = g["mean"][a][None] - g["mean"]
        c = np.exp(-0.5 * np.einsum("gi,gij,gj->g", delta, np.linalg.inv(g["cov"][a][None]
                                                                         + g["cov"]), delta))
        second += _filtered(g["amplitude"][a] * g["amplitude"] * c, mu, s, points,
                            footprint).sum(axis=1)
    return mean, second


STATIONARY_SAMPLES = 16384
"""Points at which the mask's distribution over the plane is measured."""


def stationary_heights(preset) -> np.ndarray:
    """The preset's spot-noise height (point sampled, float64 reference) at
    :data:`STATIONARY_SAMPLES` uniform points of a 64 x 64-cell square (fixed seed, so a
    preset always gets the same values): a sample of the mask's distribution over the plane,
    which is the far field's limit of its distribution under a footprint."""
    import json

    return _stationary_heights(json.dumps(preset.to_dict(), sort_keys=True))


@cache
def _stationary_heights(text: str) -> np.ndarray:
    import json

    from .reference import evaluate

    data = json.loads(text)
    data.pop("composite", None)
    points = np.random.default_rng(0).uniform(0.0, 64.0, (STATIONARY_SAMPLES, 2))
    heights = evaluate(preset_from_dict(data), points)["height"]
    heights.setflags(write=False)
    return heights


def stationary_mask_variance(preset) -> float:
    """Var[h] over the plane, measured (:func:`stationary_heights`; sampling error about
    2 %), not by Campbell's theorem: that assumes a Poisson process, and on a jittered grid
    with one impulse a cell (the cobblestones) it gives 5 times the variance the noise has."""
    return float(np.var(stationary_heights(preset)))


def stationary_weights(preset, composite: Composite) -> list[float]:
    """E[T_k(h)] over the plane for each layer (1 for the base): the weight a footprint
    covering the whole plane gives each layer, measured on :func:`stationary_heights`.
    Far-field pixels tend to it (docs/MATH.md)."""
    heights = stationary_heights(preset)
    return [1.0 if layer.transfer is None else float(np.mean(layer.transfer(heights)))
            for layer in composite.layers]


MAX_MASK_TERMS = 128
"""Gaussians one pixel's mask moments gather at most (``COMPOSITE_MAX_TERMS`` of
``composite_mask.glsl``); the rest are dropped, which biases the moments."""


MIN_MASK_REACH = 0.25
"""The narrowest footprint reach of the mask's moments (the model's smallest ``filter_reach``):
a mask so dense that even it overflows the cap drops Gaussians rather than evaluate nothing."""


def mask_footprint_limit(preset) -> float:
    """σ_c² (noise units²) up to which the mask's moments are evaluated exactly
    (``composite_mask.glsl``; beyond it the weight is blended to the plane's as the far field
    blends the height): the preset's own far-field limit (``filter_reach`` / 4.5)², narrowed
    where its window would gather more than :data:`MAX_MASK_TERMS` Gaussians.

    A spot's Gaussian j, of largest standard deviation σ_j s (s the impulse's scale), is
    gathered within √((4.5 σ_j s)² + R²) of the point, R = 4.5 σ_c the footprint's reach, so by
    stationarity a point gathers on average E(R) = ρ Σ_j π ((4.5 σ_j s)² + R²) of them, ρ the
    impulses per unit cell (``impulses_per_cell`` × ``density``; s the largest scale, an upper
    bound). R is the largest at which E + 4 √E (four standard
    deviations of a Poisson count, more than a jittered grid's) stays within the cap. For the
    bundled composites that is 2.56 (cobblestones), 1.54 (leopard fur) and 1.97 (rust on metal)
    cells: their flat textures (``filter_reach`` 1.5) keep their own limit; on meshes
    (``filter_reach`` 4) leopard fur would gather about 540 at 4."""
    intensity = preset.impulses_per_cell * preset.density
    scale = preset.scale * 2.0**preset.scale_randomness
    spots = sum((REACH_SIGMAS * scale) ** 2 * float(np.linalg.eigvalsh(g.covariance()).max())
                for g in preset.kernel)
    most = (math.sqrt(MAX_MASK_TERMS + 4.0) - 2.0) ** 2  # E + 4 √E = MAX_MASK_TERMS
    reach_squared = (most / (math.pi * max(intensity, 1e-12)) - spots) / len(preset.kernel)
    reach = min(preset.filter_reach, math.sqrt(max(reach_squared, 0.0)))
    return (max(reach, MIN_MASK_REACH) / REACH_SIGMAS) ** 2


def parse_composite(data, parent: str = "") -> Composite:
    """Validate a ``composite`` section (module docstring); errors name the field
    (``composite.layers.1.mask.edges``). ``parent`` is the name of the preset holding it."""
    return validate_composite(data, parent, preset_from_dict)


def preset_composite(preset) -> Composite | None:
    """The parsed composite section of a validated preset, or None."""
    data = preset.extra.get("composite")
    return None if data is None else parse_composite(data, preset.name)


def has_preset_layer(composite: Composite) -> bool:
    """Whether a layer is another spot-noise preset: the flat pass renders it beforehand at
    the image's pixels; a mesh pass has no per-pixel evaluation of a second noise."""
    return any(layer.kind == "preset" for layer in composite.layers)


def check_composite(preset) -> Composite:
    """The composite of ``preset``, or a :class:`StylizeError` when it has none."""
    composite = preset_composite(preset)
    if composite is None:
        raise StylizeError(f"preset {preset.name!r} has no composite section")
    return composite


# The section's format (composite_spec) is part of this module's interface.
__all__ = [
    "LAYER_KINDS", "MAX_LAYERS", "MAX_MASK_TERMS", "MIN_MASK_REACH",
    "SMOOTHSTEP_QUADRATURE_TAU", "STATIONARY_SAMPLES", "TRANSFERS", "Composite", "Layer",
    "Transfer", "check_composite", "expected_transfer",
    "has_preset_layer", "mask_footprint_limit", "mask_moments", "noise_space_gaussians",
    "normal_cdf", "normal_pdf", "parse_composite", "preset_composite", "stationary_heights",
    "stationary_mask_variance", "stationary_weights",
]
