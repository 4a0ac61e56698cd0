"""Second moments of spot-noise slopes over a pixel footprint: what filtering the normals loses.

The paper (Section 6) leaves filtered normal shading open: shading with the filtered *mean*
slope drops the slope variance inside the pixel, so distant bumps shade like a mirror. LEAN
mapping (Olano & Baker 2010) and Toksvig (2005) hand that variance to the BRDF as extra
roughness; these closed forms give it for Gaussian kernels, per Gaussian. They are the float64
statements of what ``shaders/lib/lcsn.glsl`` accumulates under ``LCSN_MOMENTS``, and each one
is checked by quadrature in ``tests/test_mesh_moments.py``.

Conventions as in :mod:`stylize.gaussmath`: ``g(x) = λ exp(-½ eᵀ Σ⁻¹ e)``, ``e = x - μ``, and
the footprint ``k_P = N(0, Σ_P)`` is normalised; ``E_P[f](x) = ∫ f(y) k_P(y - x) dy``.

Derivation (checked numerically). ``∇g = -g Σ⁻¹ e`` so ``∇g ∇gᵀ = g² Σ⁻¹ e eᵀ Σ⁻¹``, and
``g² = λ² exp(-½ eᵀ S⁻¹ e)`` with ``S = Σ/2``. The product of that Gaussian with ``k_P(y-x)``
is a Gaussian in ``y`` of covariance ``C = (S⁻¹ + Σ_P⁻¹)⁻¹`` and mean ``m = S W⁻¹ d``, with
``W = S + Σ_P`` and ``d = x - μ``, times ``√(|S|/|W|) exp(-½ dᵀ W⁻¹ d)``. Taking ``E[e eᵀ] =
C + m mᵀ`` and using ``Σ⁻¹ = ½ S⁻¹``, ``S⁻¹ C S⁻¹ = S⁻¹ - W⁻¹`` and ``S⁻¹ m = W⁻¹ d``::

    E_P[∇g ∇gᵀ](x) = ¼ λ² √(|S|/|W|) exp(-½ dᵀ W⁻¹ d) (S⁻¹ - W⁻¹ + W⁻¹ d dᵀ W⁻¹)

With Σ_P = 0 it is ``∇g ∇gᵀ`` again. The covariance lost by filtering is that minus
``∇(g ⊛ k_P) ∇(g ⊛ k_P)ᵀ`` (docs/MATH.md, "Slope moments"). ``S⁻¹ - W⁻¹ = S⁻¹ Σ_P W⁻¹``
is computed in that product form, which does not cancel when Σ_P is small.

For a whole noise the per-impulse covariances add when the spots do not overlap (impulse
weights and positions are fixed inside one pixel); the cross terms between overlapping
Gaussians are dropped: the paper's reason for calling moments unsuited to on-the-fly
evaluation is exactly their number. Far from the camera the stationary value
``ρ E[w²] Σ_j ∫ ∇g_j ∇g_jᵀ`` (Campbell's theorem, same approximation) takes over.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..gaussmath import _as_cov, _det, _inv, _offset, filtered_gaussian_gradient
from ..model import Preset

__all__ = [
    "slope_second_moment",
    "filtered_slope_covariance",
    "slope_energy",
    "stationary_slope_variance_unit",
]


def slope_second_moment(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike, footprint_cov: ArrayLike
) -> NDArray[np.float64]:
    """``E_P[∇g ∇gᵀ](x)``, shape (..., 2, 2), for points ``x`` of shape (..., 2).

    ``footprint_cov`` is symmetric positive semi-definite (zero gives ``∇g ∇gᵀ``).
    """
    sigma = _as_cov(cov)
    footprint = _as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    half = 0.5 * sigma
    widened = half + footprint
    w_inv = _inv(widened)
    d = _offset(x, mean)
    wd = d @ w_inv  # W⁻¹ d (W symmetric)
    quad = np.sum(d * wd, axis=-1)
    scale = 0.25 * float(amplitude) ** 2 * math.sqrt(_det(half) / _det(widened))
    lost = _inv(half) @ footprint @ w_inv  # S⁻¹ - W⁻¹, in the form that does not cancel
    lost = 0.5 * (lost + lost.T)
    outer = wd[..., :, None] * wd[..., None, :]
    return (scale * np.exp(-0.5 * quad))[..., None, None] * (lost + outer)


def filtered_slope_covariance(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike, footprint_cov: ArrayLike
) -> NDArray[np.float64]:
    """``Cov_P[∇g](x) = E_P[∇g ∇gᵀ] - ∇(g ⊛ k_P) ∇(g ⊛ k_P)ᵀ``, shape (..., 2, 2).

    The slope covariance one Gaussian spot hides inside a pixel footprint centred at ``x``:
    zero for a point footprint, and positive semi-definite.
    """
    second = slope_second_moment(x, amplitude, mean, cov, footprint_cov)
    gradient = filtered_gaussian_gradient(x, amplitude, mean, cov, footprint_cov)
    return second - gradient[..., :, None] * gradient[..., None, :]


def slope_energy(amplitude: float, cov: ArrayLike) -> NDArray[np.float64]:
    """``∫ ∇g ∇gᵀ dx = λ² (π/2) √|Σ| Σ⁻¹`` over the plane, (2, 2).

    From ``∫ exp(-eᵀ Σ⁻¹ e) e eᵀ de = 2π √|Σ/2| Σ/2``. Scaling a kernel by s multiplies Σ by
    s², so this is scale-invariant: spots that shrink get steeper by as much as they get
    smaller, and the stationary slope variance depends on the spot count only.
    """
    sigma = _as_cov(cov)
    return float(amplitude) ** 2 * 0.5 * math.pi * math.sqrt(_det(sigma)) * _inv(sigma)


def stationary_slope_variance_unit(preset: Preset) -> float:
    """Per-axis slope variance of the noise per unit impulse intensity, isotropic average.

    ``E[w²] Σ_j ½ tr ∫ ∇g_j ∇g_jᵀ``: times the intensity ρ = K·d it is the variance of each
    noise-space slope component far away (rotations averaged to an isotropic covariance, cross
    terms between Gaussians dropped, as in the shader). ``lcsn.glsl``'s ``u_slope_moment_unit``.
    """
    low, high = preset.weights
    mean_square_weight = (low * low + low * high + high * high) / 3.0
    total = sum(0.5 * float(np.trace(slope_energy(g.amplitude, g.covariance())))
                for g in preset.kernel)
    return mean_square_weight * total
