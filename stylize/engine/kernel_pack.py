"""A preset as the shaders read it: the float32 arrays and scalars of ``lcsn.glsl``'s
uniforms, derived once per preset on the CPU (no GPU here: :meth:`Renderer.bind_noise
<stylize.engine.renderer.Renderer.bind_noise>` uploads them).

Every per-Gaussian row is precomputed so the shader does no inversion per impulse: Σ and Σ⁻¹
(paper Eq. 3, in the covariance form of ``docs/MATH.md``), the reach |μ| + 4.5 σmax used to
cull impulses, and the masses behind the far field's analytic mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import gaussmath
from .model import REACH_SIGMAS, Gaussian, Preset


@dataclass(frozen=True)
class KernelPack:
    """The float32 arrays and scalars ``lcsn.glsl`` reads for one preset (see its uniforms)."""

    mean_amp: np.ndarray  # (N, 4): μ.xy, λ, |μ| + 4.5 σmax
    cov: np.ndarray  # (N, 4): Σ xx, xy, yy, σmax²
    inv: np.ndarray  # (N, 4): Σ⁻¹ a, b, c, √|Σ|
    color: np.ndarray  # (N, 4): rgb, 0
    pavie_inverse: np.ndarray  # (N, 3, 3): (M R S)^-T diag(1,1,0) (M R S)^-1
    kernel_reach: float
    kernel_variance: float
    mean_height_unit: float
    mean_albedo_unit: np.ndarray  # (3,)
    mean_weight: float
    scale_square_factor: float
    footprint_limit: float
    seed_base: int

    @property
    def count(self) -> int:
        return self.mean_amp.shape[0]


def seed_base(seed: int) -> int:
    """Spread consecutive seeds over 32 bits (Knuth's multiplicative hash; odd, so bijective)."""
    return (seed * 0x9E3779B1) & 0xFFFFFFFF


def pavie_inverse(g: Gaussian) -> np.ndarray:
    """Pavie et al.'s homogeneous V⁻¹ for one Gaussian (paper Eq. 2).

    With p = (q, 1), pᵀ V⁻¹ p = (q-μ)ᵀ Σ⁻¹ (q-μ) + 1 for V⁻¹ = (MRS)^-T (MRS)^-1: the
    homogeneous row adds a constant e^-½ to every Gaussian. Dropping it (diag(1, 1, 0) in the
    middle) makes both parameterizations the same function, so benchmarks compare like with like.
    """
    c, s = math.cos(g.angle), math.sin(g.angle)
    translate = np.array([[1.0, 0.0, g.offset[0]], [0.0, 1.0, g.offset[1]], [0.0, 0.0, 1.0]])
    rotate = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    scale = np.diag([g.scale[0], g.scale[1], 1.0])
    inverse = np.linalg.inv(translate @ rotate @ scale)
    return inverse.T @ np.diag([1.0, 1.0, 0.0]) @ inverse


def pack_kernel(preset: Preset, dtype=np.float32) -> KernelPack:
    """Derive every per-preset constant the shader needs, in float64, stored as ``dtype``
    (float32 for the GPU, float64 for :mod:`stylize.engine.reference`)."""
    n = len(preset.kernel)
    mean_amp = np.zeros((n, 4))
    cov = np.zeros((n, 4))
    inv = np.zeros((n, 4))
    color = np.zeros((n, 4))
    colors = preset.gaussian_colors()
    pavie = np.zeros((n, 3, 3))
    masses = np.zeros(n)
    variances = np.zeros(n)
    for j, g in enumerate(preset.kernel):
        sigma_max = max(g.scale)
        mean_amp[j] = (*g.offset, g.amplitude, math.hypot(*g.offset) + REACH_SIGMAS * sigma_max)
        sigma = g.covariance()
        cov[j] = (sigma[0, 0], sigma[0, 1], sigma[1, 1], sigma_max**2)
        a, b, c = gaussmath.inverse_coefficients(g.angle, *g.scale)
        inv[j] = (a, b, c, g.scale[0] * g.scale[1])
        color[j, :3] = colors[j]
        pavie[j] = pavie_inverse(g)
        masses[j] = gaussmath.gaussian_integral(g.amplitude, sigma)
        variances[j] = 0.5 * (g.scale[0] ** 2 + g.scale[1] ** 2)
    weights = np.abs(masses)
    kernel_variance = float(np.sum(weights * variances) / max(np.sum(weights), 1e-30))
    reach = float(mean_amp[:, 3].max())
    low, high = preset.weights
    return KernelPack(
        mean_amp=mean_amp.astype(dtype),
        cov=cov.astype(dtype),
        inv=inv.astype(dtype),
        color=color.astype(dtype),
        pavie_inverse=pavie.astype(dtype),
        kernel_reach=reach,
        kernel_variance=kernel_variance,
        mean_height_unit=float(masses.sum()),
        mean_albedo_unit=(masses[:, None] * colors).sum(axis=0),
        mean_weight=0.5 * (low + high),
        scale_square_factor=gaussmath.mean_square_scale(1.0, preset.scale_randomness),
        footprint_limit=(preset.filter_reach / REACH_SIGMAS) ** 2,
        seed_base=seed_base(preset.seed),
    )


def analytic_mean(preset: Preset) -> tuple[float, np.ndarray]:
    """(height, albedo) expectation of the noise with no control maps (docs/MATH.md,
    "Far field")."""
    pack = pack_kernel(preset)
    amount = (preset.impulses_per_cell * preset.density * pack.mean_weight
              * pack.scale_square_factor * preset.scale**2)
    height = amount * pack.mean_height_unit
    albedo = np.asarray(preset.background) + amount * pack.mean_albedo_unit
    return height, albedo
