"""Closed forms for the anisotropic 2-D Gaussians of local spot noise, in float64 numpy.

These are the CPU reference formulas behind the shaders: evaluation, slopes, analytic
filtering by a Gaussian pixel footprint, and the far-field mean and variance of the noise.
Every one is checked against brute force (quadrature, finite differences, simulation) in
``tests/test_gaussmath.py``; the derivations are in ``docs/MATH.md``.

Conventions, shared by all functions:

* A Gaussian is ``g(x; λ, μ, Σ) = λ exp(-½ (x-μ)ᵀ Σ⁻¹ (x-μ))`` (Cavalier et al. 2019,
  Eq. 3): ``amplitude`` λ is a scalar, ``mean`` μ has shape ``(2,)`` and ``cov`` Σ is a
  symmetric positive definite ``(2, 2)`` array. The amplitude is the peak value, not a
  normalisation: ``g`` integrates to ``λ 2π √|Σ|``.
* Points ``x`` have shape ``(..., 2)``; results keep the leading shape ``(...)`` (scalars)
  or ``(..., 2)`` (gradients), so a whole image of points is evaluated in one call.
* A pixel footprint is the *normalised* zero-mean Gaussian ``k_P = N(0, Σ_P)`` (unit
  integral, Cavalier et al. 2019 Eq. 5 with Σ_P = σ² J Jᵀ), so filtering a constant leaves
  it unchanged.

All inputs are converted to float64: the tests compare against brute force at 1e-10 and
the shaders' float32 results are compared against these.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "covariance",
    "inverse_coefficients",
    "gaussian",
    "gaussian_gradient",
    "filtered_gaussian",
    "filtered_gaussian_gradient",
    "paper_filtered_gradient_printed",
    "gaussian_integral",
    "pair_integral",
    "noise_mean",
    "noise_variance",
    "mean_square_scale",
    "as_cov",
    "det_2x2",
    "inv_2x2",
    "point_offset",
]

_TWO_PI = 2.0 * math.pi
_LN4 = math.log(4.0)


def as_cov(cov: ArrayLike, name: str = "cov", allow_zero: bool = False) -> NDArray[np.float64]:
    """Return ``cov`` as a float64 (2, 2) array after checking it is a valid covariance.

    Symmetry and positive definiteness are checked on the 2x2 entries directly (trace and
    determinant), because a non-PD matrix would silently give a growing "Gaussian" or a NaN
    square root far from where the bad value was made. ``allow_zero`` admits the zero matrix
    (a point footprint), which is positive semi-definite.
    """
    m = np.asarray(cov, dtype=np.float64)
    if m.shape != (2, 2):
        raise ValueError(f"{name} must have shape (2, 2), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be finite")
    scale = max(abs(m[0, 0]), abs(m[1, 1]), abs(m[0, 1]), abs(m[1, 0]), np.finfo(float).tiny)
    if abs(m[0, 1] - m[1, 0]) > 1e-12 * scale:
        raise ValueError(f"{name} must be symmetric")
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    if allow_zero and not np.any(m):
        return m
    if allow_zero:
        if m[0, 0] < 0 or m[1, 1] < 0 or det < -1e-12 * scale * scale:
            raise ValueError(f"{name} must be positive semi-definite")
    elif m[0, 0] <= 0 or m[1, 1] <= 0 or det <= 0:
        raise ValueError(f"{name} must be positive definite")
    return m


def det_2x2(m: NDArray[np.float64]) -> float:
    """Determinant of a 2x2 matrix, written out (exact formula, no LU pivoting)."""
    return float(m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0])


def inv_2x2(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of a symmetric positive definite 2x2 matrix by the adjugate formula."""
    det = det_2x2(m)
    return np.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det


def _quad_form(d: NDArray[np.float64], inv: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dᵀ A d`` for every row of ``d`` (shape (..., 2)) with symmetric ``A`` = (a b; b c).

    Written with the three coefficients, as the shader does (docs/MATH.md, "The model"), rather
    than an einsum: it is cheaper and makes the symmetric cross term explicit.
    """
    dx = d[..., 0]
    dy = d[..., 1]
    return inv[0, 0] * dx * dx + 2.0 * inv[0, 1] * dx * dy + inv[1, 1] * dy * dy


def point_offset(x: ArrayLike, mean: ArrayLike) -> NDArray[np.float64]:
    """``x - μ`` in float64, checking that points have a trailing axis of length 2."""
    xa = np.asarray(x, dtype=np.float64)
    if xa.ndim == 0 or xa.shape[-1] != 2:
        raise ValueError(f"x must have shape (..., 2), got {xa.shape}")
    mu = np.asarray(mean, dtype=np.float64)
    if mu.shape[-1:] != (2,):
        raise ValueError(f"mean must have shape (2,), got {mu.shape}")
    return xa - mu


def covariance(angle: float, sx: float, sy: float) -> NDArray[np.float64]:
    """Covariance ``Σ = R(θ) diag(sx², sy²) R(θ)ᵀ`` of a rotated anisotropic Gaussian.

    ``angle`` θ is in radians (any real value), counter-clockwise from the x axis to the
    Gaussian's first axis; ``sx`` and ``sy`` (> 0) are the standard deviations along the
    rotated first and second axes (docs/MATH.md, "The model"; Cavalier et al. 2019, Section 4,
    Σ = R S S Rᵀ).
    Returns a symmetric positive definite (2, 2) float64 array with eigenvalues sx², sy².
    """
    if not (sx > 0 and sy > 0):
        raise ValueError(f"standard deviations must be positive, got sx={sx}, sy={sy}")
    c = math.cos(angle)
    s = math.sin(angle)
    vx = sx * sx
    vy = sy * sy
    # The product R diag Rᵀ written out entry by entry, so the result is exactly symmetric
    # (a matrix product rounds the two off-diagonal entries differently).
    off = c * s * (vx - vy)
    return np.array([[c * c * vx + s * s * vy, off], [off, s * s * vx + c * c * vy]])


def inverse_coefficients(angle: float, sx: float, sy: float) -> tuple[float, float, float]:
    """Coefficients ``(a, b, c)`` of ``Σ⁻¹ = (a b; b c)`` for ``covariance(angle, sx, sy)``.

    ``a = cos²θ/sx² + sin²θ/sy²``, ``b = cosθ sinθ (1/sx² - 1/sy²)``,
    ``c = sin²θ/sx² + cos²θ/sy²`` (docs/MATH.md, "The model"; the paper's three-number
    parameterisation that replaces Pavie et al.'s homogeneous coordinates). Inputs as in
    :func:`covariance`. Computing them from θ, sx, sy directly avoids inverting Σ, which
    loses precision when sx/sy is large.
    """
    if not (sx > 0 and sy > 0):
        raise ValueError(f"standard deviations must be positive, got sx={sx}, sy={sy}")
    c = math.cos(angle)
    s = math.sin(angle)
    ix = 1.0 / (sx * sx)
    iy = 1.0 / (sy * sy)
    return (c * c * ix + s * s * iy, c * s * (ix - iy), s * s * ix + c * c * iy)


def gaussian(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike
) -> NDArray[np.float64]:
    """Evaluate ``g(x) = λ exp(-½ (x-μ)ᵀ Σ⁻¹ (x-μ))`` (Cavalier et al. 2019, Eq. 3).

    ``x`` has shape (..., 2); returns float64 values of shape (...), in ``[0, λ]`` for
    λ ≥ 0. ``cov`` must be symmetric positive definite.
    """
    inv = inv_2x2(as_cov(cov))
    d = point_offset(x, mean)
    return float(amplitude) * np.exp(-0.5 * _quad_form(d, inv))


def gaussian_gradient(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike
) -> NDArray[np.float64]:
    """Gradient ``∇g(x) = -g(x) Σ⁻¹ (x-μ)`` of :func:`gaussian` (Cavalier et al. 2019, Eq. 8).

    ``x`` has shape (..., 2); returns shape (..., 2) holding (∂g/∂x, ∂g/∂y). The slope of a
    spot noise is the weighted sum of these over impulses and Gaussians (Eq. 7).
    """
    inv = inv_2x2(as_cov(cov))
    d = point_offset(x, mean)
    g = float(amplitude) * np.exp(-0.5 * _quad_form(d, inv))
    return -g[..., None] * (d @ inv)


def filtered_gaussian(
    x: ArrayLike,
    amplitude: float,
    mean: ArrayLike,
    cov: ArrayLike,
    footprint_cov: ArrayLike,
) -> NDArray[np.float64]:
    """Gaussian convolved with the normalised pixel footprint ``N(0, Σ_P)``.

    Returns ``(g ⊛ k_P)(x) = λ √(|Σ|/|Σ+Σ_P|) exp(-½ (x-μ)ᵀ (Σ+Σ_P)⁻¹ (x-μ))``, shape (...)
    for ``x`` of shape (..., 2) (docs/MATH.md, "Filtering"). This is Cavalier et al. 2019 Eq. 6
    with its λ3 and a unit-integral footprint: |(Σ⁻¹+Σ_P⁻¹)⁻¹| = |Σ||Σ_P|/|Σ+Σ_P|. This
    form is used because it stays defined for a degenerate or zero footprint (Σ_P = 0 gives
    back :func:`gaussian`), where Eq. 6's Σ_P⁻¹ does not exist. ``footprint_cov`` must be
    symmetric positive semi-definite.
    """
    sigma = as_cov(cov)
    total = sigma + as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    amp = float(amplitude) * math.sqrt(det_2x2(sigma) / det_2x2(total))
    d = point_offset(x, mean)
    return amp * np.exp(-0.5 * _quad_form(d, inv_2x2(total)))


def filtered_gaussian_gradient(
    x: ArrayLike,
    amplitude: float,
    mean: ArrayLike,
    cov: ArrayLike,
    footprint_cov: ArrayLike,
) -> NDArray[np.float64]:
    """Gradient of :func:`filtered_gaussian`: ``-(g ⊛ k_P)(x) (Σ+Σ_P)⁻¹ (x-μ)``.

    Differentiation commutes with convolution, so this is also ``(∇g) ⊛ k_P``, the slope
    averaged over the pixel footprint (docs/MATH.md, "Slopes and normals"). It replaces the
    paper's printed Section 6 formula (:func:`paper_filtered_gradient_printed`), which fails
    the brute-force check. ``x`` has shape (..., 2); returns shape (..., 2).
    """
    sigma = as_cov(cov)
    total = sigma + as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    inv = inv_2x2(total)
    amp = float(amplitude) * math.sqrt(det_2x2(sigma) / det_2x2(total))
    d = point_offset(x, mean)
    g = amp * np.exp(-0.5 * _quad_form(d, inv))
    return -g[..., None] * (d @ inv)


def paper_filtered_gradient_printed(
    x: ArrayLike,
    amplitude: float,
    mean: ArrayLike,
    cov: ArrayLike,
    footprint_cov: ArrayLike,
) -> NDArray[np.float64]:
    """The paper's printed filtered-slope formula (Cavalier et al. 2019, Section 6), verbatim.

    **Known wrong; kept only so a test can show it.** Use
    :func:`filtered_gaussian_gradient` instead.

    With ``Σ1⁻¹ = (a b; b c)``, ``Σ3 = (Σ1⁻¹+Σ2⁻¹)⁻¹``, ``μ3 = Σ3(Σ1⁻¹μ1 + Σ2⁻¹μ2)`` and
    ``λ3 = g(μ1; λ1λ2, μ2, Σ1+Σ2)`` (the Gaussian-product constants of Appendix Eq. 12),
    returns shape (..., 2) holding::

        -(a, b)·(x - (μ1+μ3)) λ3 2π |Σ3|^½,   -(b, c)·(x - (μ1+μ3)) λ3 2π |Σ3|^½

    Here g1 = g(·; λ, μ, Σ) is the kernel Gaussian and g2 is the normalised footprint:
    ``λ2 = 1/(2π√|Σ2|)``, ``μ2 = 0``, ``Σ2 = footprint_cov`` (positive definite, since Σ2⁻¹
    appears). This interpretation reproduces docs/MATH.md's worked case, (0.076, -2.157); with
    λ2 = 1 the same case gives (0.0079, -0.2247) instead. What goes wrong: the factor
    ``λ3 2π |Σ3|^½`` equals the filtered Gaussian evaluated at the footprint's centre,
    ``(g1 ⊛ k_P)(0)``, so it does not vary with x, and the linear factor uses Σ1⁻¹ and the
    centre μ1+μ3 where the true derivative has (Σ1+Σ2)⁻¹ and μ1.
    """
    sigma1 = as_cov(cov)
    sigma2 = as_cov(footprint_cov, "footprint_cov")
    mu1 = np.asarray(mean, dtype=np.float64)
    mu2 = np.zeros(2)
    lam2 = 1.0 / (_TWO_PI * math.sqrt(det_2x2(sigma2)))
    inv1 = inv_2x2(sigma1)
    inv2 = inv_2x2(sigma2)
    sigma3 = inv_2x2(inv1 + inv2)
    mu3 = sigma3 @ (inv1 @ mu1 + inv2 @ mu2)
    lam3 = float(gaussian(mu1, float(amplitude) * lam2, mu2, sigma1 + sigma2))
    factor = lam3 * _TWO_PI * math.sqrt(det_2x2(sigma3))
    d = point_offset(x, mu1 + mu3)
    return -factor * (d @ inv1)


def gaussian_integral(amplitude: float, cov: ArrayLike) -> float:
    """Integral over the plane of :func:`gaussian`: ``λ 2π √|Σ|``.

    Cavalier et al. 2019, Appendix Eq. 11 with D = 2. The mean does not matter.
    """
    return float(amplitude) * _TWO_PI * math.sqrt(det_2x2(as_cov(cov)))


def pair_integral(
    amp1: float,
    mean1: ArrayLike,
    cov1: ArrayLike,
    amp2: float,
    mean2: ArrayLike,
    cov2: ArrayLike,
) -> float:
    """Integral over the plane of the product of two Gaussians, ``∫ g1 g2 dx``.

    Returns ``λ1λ2 2π √(|Σ1||Σ2|/|Σ1+Σ2|) exp(-½ Δμᵀ (Σ1+Σ2)⁻¹ Δμ)`` with Δμ = μ1-μ2
    (Cavalier et al. 2019, Appendix Eqs. 11-12: the product is a Gaussian with covariance
    (Σ1⁻¹+Σ2⁻¹)⁻¹, whose determinant is |Σ1||Σ2|/|Σ1+Σ2|). It is the building block of
    the noise variance (:func:`noise_variance`; docs/MATH.md, "Far field").
    """
    s1 = as_cov(cov1, "cov1")
    s2 = as_cov(cov2, "cov2")
    total = s1 + s2
    delta = np.asarray(mean1, dtype=np.float64) - np.asarray(mean2, dtype=np.float64)
    q = float(_quad_form(delta, inv_2x2(total)))
    return (
        float(amp1)
        * float(amp2)
        * _TWO_PI
        * math.sqrt(det_2x2(s1) * det_2x2(s2) / det_2x2(total))
        * math.exp(-0.5 * q)
    )


def _kernel_lists(
    amplitudes: Sequence[float] | ArrayLike, covs: Sequence[ArrayLike] | ArrayLike
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """Amplitudes as a 1-D array and covariances as a checked list, of equal length."""
    amps = np.atleast_1d(np.asarray(amplitudes, dtype=np.float64))
    cov_list = [as_cov(c, f"covs[{i}]") for i, c in enumerate(covs)]
    if amps.ndim != 1 or len(cov_list) != amps.shape[0]:
        raise ValueError(f"need one covariance per amplitude, got {amps.shape} and {len(cov_list)}")
    return amps, cov_list


def noise_mean(
    intensity: float,
    mean_weight: float,
    amplitudes: Sequence[float] | ArrayLike,
    covs: Sequence[ArrayLike] | ArrayLike,
) -> float:
    """Mean of a stationary spot noise, ``E[n] = ρ E[w] Σ_j λ_j 2π √|Σ_j|``.

    ``intensity`` ρ ≥ 0 is the impulse intensity per unit area of noise space (K·d per
    cell); ``mean_weight`` is E[w]; the kernel is the sum of the Gaussians ``amplitudes[j]``,
    ``covs[j]`` (their means do not affect the mean). Campbell's theorem applied to
    Cavalier et al. 2019 Eq. 4, with Appendix Eq. 11 for ∫ k (docs/MATH.md, "Far field"). It is
    the value a filtered noise tends to as the footprint grows.
    """
    amps, cov_list = _kernel_lists(amplitudes, covs)
    total = sum(gaussian_integral(a, c) for a, c in zip(amps, cov_list, strict=True))
    return float(intensity) * float(mean_weight) * total


def noise_variance(
    intensity: float,
    mean_sq_weight: float,
    amplitudes: Sequence[float] | ArrayLike,
    means: Sequence[ArrayLike] | ArrayLike,
    covs: Sequence[ArrayLike] | ArrayLike,
) -> float:
    """Variance of a Poisson spot noise, ``Var[n] = ρ E[w²] Σ_j Σ_k ∫ g_j g_k``.

    Campbell's theorem for a Poisson impulse process of intensity ρ ≥ 0 with independent
    weights of second moment ``mean_sq_weight`` = E[w²] (not the weight variance): the
    variance is ρ E[w²] ∫ k², and ∫ k² expands into the pair integrals of the kernel's
    Gaussians (:func:`pair_integral`; docs/MATH.md, "Far field"). The kernel is
    ``amplitudes[j]``, ``means[j]``, ``covs[j]``. For a jittered-grid process this is the
    Poisson approximation, close when the kernel is small against a cell. Passing filtered
    Gaussians (amplitude λ√(|Σ|/|Σ+Σ_P|), covariance Σ+Σ_P) gives the filtered variance.
    """
    amps, cov_list = _kernel_lists(amplitudes, covs)
    mus = [np.asarray(m, dtype=np.float64) for m in means]
    if len(mus) != amps.shape[0]:
        raise ValueError(f"need one mean per amplitude, got {len(mus)} and {amps.shape[0]}")
    total = 0.0
    for j in range(amps.shape[0]):
        for k in range(amps.shape[0]):
            total += pair_integral(amps[j], mus[j], cov_list[j], amps[k], mus[k], cov_list[k])
    return float(intensity) * float(mean_sq_weight) * total


def mean_square_scale(scale: ArrayLike, randomness: ArrayLike) -> NDArray[np.float64] | float:
    """Second moment E[s²] of the per-impulse scale ``s = scale · 2^(ρ(2r-1))``, r ~ U[0, 1).

    ``randomness`` ρ ≥ 0 spreads the scale over ``[scale/2^ρ, scale·2^ρ]`` log-uniformly
    (the result is even in ρ, so a negative value acts as |ρ|).
    Returns ``scale² (4^ρ - 4^-ρ) / (2ρ ln 4)``, which tends to ``scale²`` as ρ → 0. It is
    written as ``scale² sinh(t)/t`` with ``t = ρ ln 4``, the same value, because the
    difference 4^ρ - 4^-ρ cancels catastrophically for small ρ. Kernel areas scale with
    s², so this enters the far-field mean and variance of a noise with random scales.
    Broadcasts over array inputs; returns a float for scalar inputs.
    """
    s = np.asarray(scale, dtype=np.float64)
    t = np.abs(np.asarray(randomness, dtype=np.float64)) * _LN4
    small = t < 1e-4
    safe_t = np.where(small, 1.0, t)
    # sinh(t)/t = 1 + t²/6 + t⁴/120 + ...; below 1e-4 the t⁴ term is under 1e-18 relative.
    ratio = np.where(small, 1.0 + t * t / 6.0, np.sinh(safe_t) / safe_t)
    out = s * s * ratio
    return float(out) if out.ndim == 0 else out
