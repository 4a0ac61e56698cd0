"""Second moments of spot-noise slopes over a pixel footprint: what filtering the normals loses.

The paper (Section 6) leaves filtered normal shading open: shading with the filtered *mean*
slope drops the slope variance inside the pixel, so distant bumps shade like a mirror. LEAN
mapping (Olano & Baker 2010) and Toksvig (2005) hand that variance to the BRDF as extra
roughness; these closed forms give it for Gaussian kernels, per Gaussian. They are the float64
statements of what ``shaders/lib/lcsn.glsl`` accumulates under ``LCSN_MOMENTS``, and each one
is checked by quadrature in ``tests/test_mesh_moments.py``.

Conventions as in :mod:`stylize.engine.gaussmath`: ``g(x) = λ exp(-½ eᵀ Σ⁻¹ e)``, ``e = x - μ``, and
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

A spot's slope is the sum over its kernel's Gaussians, so its covariance needs the cross
terms ``E_P[∇g_a ∇g_bᵀ]`` of every pair (:func:`slope_cross_moment`): for a signed kernel
(Bubbles' ring, a difference of Gaussians) they cancel most of the per-Gaussian terms. For a
whole noise the per-spot covariances add when the spots do not overlap (impulse weights and
positions are fixed inside one pixel); the cross terms between overlapping *spots* are
dropped: the paper's reason for calling moments unsuited to on-the-fly evaluation is exactly
their number. Far from the camera the stationary value ``ρ E[w²] ∫ ∇k ∇kᵀ`` (Campbell's
theorem, same approximation; :func:`kernel_slope_energy`) takes over.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine.gaussmath import as_cov, det_2x2, filtered_gaussian_gradient, inv_2x2, point_offset
from ..engine.model import Preset

__all__ = [
    "slope_second_moment",
    "slope_cross_moment",
    "filtered_slope_covariance",
    "kernel_slope_covariance",
    "slope_energy",
    "slope_cross_energy",
    "kernel_slope_energy",
    "stationary_slope_variance_unit",
    "slope_fourth_moment",
    "quartic_slope_energy",
    "spot_slope_excess",
    "lobe_share",
    "stationary_slope_excess_unit",
    "gaussian_fourth_moment",
]


def slope_second_moment(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike, footprint_cov: ArrayLike
) -> NDArray[np.float64]:
    """``E_P[∇g ∇gᵀ](x)``, shape (..., 2, 2), for points ``x`` of shape (..., 2).

    ``footprint_cov`` is symmetric positive semi-definite (zero gives ``∇g ∇gᵀ``).
    """
    sigma = as_cov(cov)
    footprint = as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    half = 0.5 * sigma
    widened = half + footprint
    w_inv = inv_2x2(widened)
    d = point_offset(x, mean)
    wd = d @ w_inv  # W⁻¹ d (W symmetric)
    quad = np.sum(d * wd, axis=-1)
    scale = 0.25 * float(amplitude) ** 2 * math.sqrt(det_2x2(half) / det_2x2(widened))
    lost = inv_2x2(half) @ footprint @ w_inv  # S⁻¹ - W⁻¹, in the form that does not cancel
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
    sigma = as_cov(cov)
    return float(amplitude) ** 2 * 0.5 * math.pi * math.sqrt(det_2x2(sigma)) * inv_2x2(sigma)


def stationary_slope_variance_unit(preset: Preset) -> float:
    """Per-axis slope variance of the noise per unit impulse intensity, isotropic average.

    ``E[w²] ½ tr ∫ ∇k ∇kᵀ`` with ``k = Σ_j g_j`` the whole kernel: times the intensity
    ρ = K·d it is the variance of each noise-space slope component far away (rotations averaged
    to an isotropic covariance, cross terms between *spots* dropped, as in the shader).
    ``lcsn.glsl``'s ``u_slope_moment_unit``. The cross terms between one kernel's Gaussians
    are kept (:func:`kernel_slope_energy`): a difference of Gaussians has a tenth of the slope
    energy its two Gaussians have apart.
    """
    low, high = preset.weights
    mean_square_weight = (low * low + low * high + high * high) / 3.0
    return mean_square_weight * 0.5 * float(np.trace(kernel_slope_energy(preset.kernel)))


def _quadratic_form_second_moment(a, mean, cov):
    """``E[(eᵀ A e)²]`` for ``e ~ N(mean, cov)`` (shape (..., 2) means): the square of
    ``E[Q] = tr(A C) + mᵀ A m`` plus ``Var Q = 2 tr(A C A C) + 4 mᵀ A C A m`` (Gaussian
    quadratic forms, e.g. Mathai and Provost 1992, Ch. 3)."""
    ac = a @ cov
    am = mean @ a  # A m (A symmetric)
    expected = np.trace(ac) + np.sum(mean * am, axis=-1)
    variance = 2.0 * np.trace(ac @ ac) + 4.0 * np.sum(am * (am @ cov), axis=-1)
    return expected * expected + variance


def slope_fourth_moment(
    x: ArrayLike, amplitude: float, mean: ArrayLike, cov: ArrayLike, footprint_cov: ArrayLike
) -> NDArray[np.float64]:
    """``E_P[|∇g|⁴](x)``, shape (...), for points ``x`` of shape (..., 2).

    ``|∇g|⁴ = g⁴ (eᵀ Σ⁻² e)²`` and ``g⁴ = λ⁴ exp(-½ eᵀ S⁻¹ e)`` with ``S = Σ/4``: as for the
    second moment, the product with the footprint is ``√(|S|/|W|) exp(-½ dᵀ W⁻¹ d)`` times a
    Gaussian in ``e`` of covariance ``C = S W⁻¹ Σ_P`` and mean ``m = S W⁻¹ d`` (``W = S + Σ_P``,
    ``d = x - μ``), under which the quartic is :func:`_quadratic_form_second_moment`.
    """
    sigma = as_cov(cov)
    footprint = as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    quarter = 0.25 * sigma
    widened = quarter + footprint
    w_inv = inv_2x2(widened)
    d = point_offset(x, mean)
    quad = np.sum(d * (d @ w_inv), axis=-1)
    gain = quarter @ w_inv
    posterior = gain @ footprint
    posterior = 0.5 * (posterior + posterior.T)
    inverse = inv_2x2(sigma)
    quartic = _quadratic_form_second_moment(inverse @ inverse, d @ gain.T, posterior)
    scale = float(amplitude) ** 4 * math.sqrt(det_2x2(quarter) / det_2x2(widened))
    return scale * np.exp(-0.5 * quad) * quartic


def quartic_slope_energy(amplitude: float, cov: ArrayLike) -> float:
    """``∫ |∇g|⁴ dx = λ⁴ (π/2) √|Σ| ((tr Σ⁻¹)²/16 + tr Σ⁻²/8)``: the wide-footprint limit of
    :func:`slope_fourth_moment` divided by the footprint's density (``C = Σ/4``, ``m = 0``).
    Scaling the Gaussian by s divides it by s²."""
    sigma = as_cov(cov)
    inverse = inv_2x2(sigma)
    return float(amplitude) ** 4 * 0.5 * math.pi * math.sqrt(det_2x2(sigma)) * (
        np.trace(inverse) ** 2 / 16.0 + np.trace(inverse @ inverse) / 8.0)


def gaussian_fourth_moment(covariance_matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """``E|s|⁴ = (tr C)² + 2 tr C²`` of a zero-mean Gaussian slope of covariance C."""
    trace = np.trace(covariance_matrix, axis1=-2, axis2=-1)
    return trace * trace + 2.0 * np.sum(covariance_matrix * covariance_matrix, axis=(-2, -1))


def spot_slope_excess(own_second: ArrayLike, covariance_matrix: ArrayLike, fourth: ArrayLike
                      ) -> NDArray[np.float64]:
    """How far one spot's slopes inside a footprint are from a Gaussian: ``G(C)(1/a - 1)``.

    Model: the spot's hidden covariance C is a Gaussian of covariance C/a on a share a of the
    footprint and the slopes are flat elsewhere, so its fourth moment is a G(C/a) = G(C)/a,
    G(C) = (tr C)² + 2 tr C² being a Gaussian's E|s|⁴. The share is found from the same model:
    on it |∇k|⁴ averages G(M/a), so ``a = G(M) / E_P|∇k|⁴`` with ``M = E_P[∇k∇kᵀ]``
    (``own_second``, (..., 2, 2)) and ``fourth`` = E_P|∇k|⁴, both summed over the kernel's
    Gaussians without their cross terms (a signed kernel's cancel where it has slope, and a
    measures where that is); clipped to [1e-6, 1] (a point footprint gives G(M) = 3|∇k|⁴).
    """
    own = gaussian_fourth_moment(np.asarray(own_second, np.float64))
    fourth = np.asarray(fourth, np.float64)
    share = np.clip(own / np.maximum(fourth, 1e-300), 1e-6, 1.0)
    return gaussian_fourth_moment(np.asarray(covariance_matrix, np.float64)) * (1.0 / share - 1.0)


def lobe_share(covariance_matrix: ArrayLike, excess: ArrayLike) -> NDArray[np.float64]:
    """The share q of a footprint that carries its hidden slope covariance C in the two-part
    lobe ``(1 - q) N(m, B) + q N(m, B + C/q)`` (B the base roughness): the lobe keeps the
    covariance B + C and its slopes' fourth moment is G(C)/q, matched to G(C) plus the spots'
    excess (:func:`spot_slope_excess`, summed), the fourth moment of a sum of independently
    placed spots (a shot noise's fourth cumulant is the sum of its spots'):
    ``q = G(C) / (G(C) + Σ_i excess_i)``. One isolated spot gives its share a; N spots of
    share a give N a / (N a + 1 - a): dense, overlapping spots q → 1 (one Gaussian), sparse
    ones q → their coverage."""
    g = gaussian_fourth_moment(np.asarray(covariance_matrix, np.float64))
    excess = np.maximum(np.asarray(excess, np.float64), 0.0)
    return np.where(g > 0.0, g / np.maximum(g + excess, 1e-300), 1.0)


def stationary_slope_excess_unit(preset: Preset) -> float:
    """The far field's Σ_i excess_i per unit impulse intensity (kernel units, at the preset's
    scale 1; divide by the local scale squared): ``E[w⁴] E[s⁻²] Q4 G(E)/G(E')``.

    Far from the camera (footprint much wider than a spot) spot i hides C_i ≈ k_P(d_i) w² E,
    E = ∫∇k∇kᵀ with the kernel's cross terms; M_i ≈ k_P(d_i) w² E' and E_P|∇k_i|⁴ ≈ k_P(d_i)
    w⁴ Q4 / s², with E' = Σ_j ∫∇g_j∇g_jᵀ and Q4 = Σ_j ∫|∇g_j|⁴ (cross terms left out as the
    shader's share leaves them), so its share a_i = k_P(d_i) G(E') s² / Q4 ≪ 1 and excess_i ≈
    G(C_i)/a_i = k_P(d_i) w⁴ G(E) Q4 / (G(E') s²); Σ_i k_P(d_i) → ρ, the intensity. G is
    rotation invariant, so random rotations change nothing.
    """
    low, high = preset.weights
    # E[w⁴] of w uniform on [low, high]; E[2^(-2 r U)] of U uniform on [-1, 1].
    if high > low:
        fourth_weight = (high**5 - low**5) / (5.0 * (high - low))
    else:
        fourth_weight = high**4
    r = preset.scale_randomness
    inverse_scale_square = (
        (2.0 ** (2.0 * r) - 2.0 ** (-2.0 * r)) / (4.0 * r * math.log(2.0)) if r > 0 else 1.0)
    quartic = sum(quartic_slope_energy(g.amplitude, g.covariance()) for g in preset.kernel)
    own = sum(slope_energy(g.amplitude, g.covariance()) for g in preset.kernel)
    energy = kernel_slope_energy(preset.kernel)
    return float(fourth_weight * inverse_scale_square * quartic
                 * gaussian_fourth_moment(energy) / gaussian_fourth_moment(own))


def _pair_product(mean_a, cov_a, mean_b, cov_b):
    """``g_a g_b / (λ_a λ_b) = c exp(-½ (y - μ_ab)ᵀ S⁻¹ (y - μ_ab))``: (c, μ_ab, S, A, B).

    ``A = Σ_a⁻¹``, ``B = Σ_b⁻¹``; completing the square gives the precision ``S⁻¹ = A + B``,
    ``μ_ab = S (A μ_a + B μ_b)`` and ``c = exp(-½ δᵀ (Σ_a + Σ_b)⁻¹ δ)``, ``δ = μ_a - μ_b``.
    """
    a = inv_2x2(as_cov(cov_a, "cov_a"))
    b = inv_2x2(as_cov(cov_b, "cov_b"))
    mean_a = np.asarray(mean_a, dtype=np.float64)
    mean_b = np.asarray(mean_b, dtype=np.float64)
    product_cov = inv_2x2(a + b)
    product_mean = product_cov @ (a @ mean_a + b @ mean_b)
    delta = mean_a - mean_b
    c = math.exp(-0.5 * float(delta @ inv_2x2(as_cov(cov_a) + as_cov(cov_b)) @ delta))
    return c, product_mean, product_cov, a, b, mean_a, mean_b


def slope_cross_moment(
    x: ArrayLike,
    amplitude_a: float, mean_a: ArrayLike, cov_a: ArrayLike,
    amplitude_b: float, mean_b: ArrayLike, cov_b: ArrayLike,
    footprint_cov: ArrayLike,
) -> NDArray[np.float64]:
    """``E_P[∇g_a ∇g_bᵀ](x)`` for two Gaussians, shape (..., 2, 2), points ``x`` (..., 2).

    ``∇g_a ∇g_bᵀ = g_a g_b A (y - μ_a)(y - μ_b)ᵀ B`` and ``g_a g_b`` is one Gaussian
    (:func:`_pair_product`), so the footprint mean is that of :func:`slope_second_moment`
    with ``S`` the product's covariance: with ``W = S + Σ_P``, ``d = x - μ_ab``, the posterior
    of ``y`` has covariance ``C = S W⁻¹ Σ_P`` and mean ``m = μ_ab + S W⁻¹ d``, and

        E_P[∇g_a ∇g_bᵀ] = λ_a λ_b c √(|S|/|W|) exp(-½ dᵀ W⁻¹ d) A (C + (m - μ_a)(m - μ_b)ᵀ) B

    With ``a = b`` it is :func:`slope_second_moment`. A spot's hidden covariance needs these
    cross terms between its own Gaussians: for a difference of Gaussians (a ring) they cancel
    most of the per-Gaussian terms.
    """
    c, product_mean, product_cov, a, b, mean_a, mean_b = _pair_product(
        mean_a, cov_a, mean_b, cov_b)
    footprint = as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    widened = product_cov + footprint
    w_inv = inv_2x2(widened)
    d = point_offset(x, product_mean)
    quad = np.sum(d * (d @ w_inv), axis=-1)
    gain = product_cov @ w_inv  # S W⁻¹
    posterior_cov = gain @ footprint  # S - S W⁻¹ S, in the form that does not cancel
    posterior_cov = 0.5 * (posterior_cov + posterior_cov.T)
    m = product_mean + d @ gain.T
    ea = (m - mean_a) @ a  # A (m - μ_a), A symmetric
    eb = (m - mean_b) @ b
    scale = (float(amplitude_a) * float(amplitude_b) * c
             * math.sqrt(det_2x2(product_cov) / det_2x2(widened)))
    inner = a @ posterior_cov @ b + ea[..., :, None] * eb[..., None, :]
    return (scale * np.exp(-0.5 * quad))[..., None, None] * inner


def slope_cross_energy(
    amplitude_a: float, mean_a: ArrayLike, cov_a: ArrayLike,
    amplitude_b: float, mean_b: ArrayLike, cov_b: ArrayLike,
) -> NDArray[np.float64]:
    """``∫ ∇g_a ∇g_bᵀ dx`` over the plane, (2, 2).

    ``λ_a λ_b c 2π √|S| A (S + (μ_ab - μ_a)(μ_ab - μ_b)ᵀ) B`` (notation of
    :func:`slope_cross_moment`): the Gaussian ``g_a g_b`` integrated with the polynomial's
    mean and covariance. With ``a = b`` it is :func:`slope_energy`.
    """
    c, product_mean, product_cov, a, b, mean_a, mean_b = _pair_product(
        mean_a, cov_a, mean_b, cov_b)
    ea = a @ (product_mean - mean_a)
    eb = b @ (product_mean - mean_b)
    weight = float(amplitude_a) * float(amplitude_b) * c * 2.0 * math.pi * math.sqrt(
        det_2x2(product_cov))
    return weight * (a @ product_cov @ b + np.outer(ea, eb))


def _gaussians(kernel) -> list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]:
    """``(λ, μ, Σ)`` of each Gaussian of a preset's kernel, or of such triples."""
    out = []
    for g in kernel:
        if isinstance(g, tuple):
            amplitude, mean, cov = g
        else:
            amplitude, mean, cov = g.amplitude, g.offset, g.covariance()
        out.append((float(amplitude), np.asarray(mean, np.float64), as_cov(cov)))
    return out


def kernel_slope_covariance(
    x: ArrayLike, kernel, footprint_cov: ArrayLike
) -> NDArray[np.float64]:
    """``Cov_P[∇k](x)`` of a whole kernel ``k = Σ_j g_j``, cross terms included, (..., 2, 2).

    ``Σ_j Σ_k E_P[∇g_j ∇g_kᵀ] - ∇(k ⊛ k_P) ∇(k ⊛ k_P)ᵀ``. ``kernel`` is a preset's kernel
    or a list of ``(λ, μ, Σ)``.
    """
    gaussians = _gaussians(kernel)
    footprint = as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    second = 0.0
    gradient = 0.0
    for j, (la, ma, ca) in enumerate(gaussians):
        gradient = gradient + filtered_gaussian_gradient(x, la, ma, ca, footprint)
        second = second + slope_second_moment(x, la, ma, ca, footprint)
        for lb, mb, cb in gaussians[j + 1:]:
            cross = slope_cross_moment(x, la, ma, ca, lb, mb, cb, footprint)
            second = second + cross + np.swapaxes(cross, -1, -2)
    return second - gradient[..., :, None] * gradient[..., None, :]


def kernel_slope_energy(kernel) -> NDArray[np.float64]:
    """``∫ ∇k ∇kᵀ dx`` of a whole kernel, cross terms between its Gaussians included, (2, 2)."""
    gaussians = _gaussians(kernel)
    total = np.zeros((2, 2))
    for j, (la, ma, ca) in enumerate(gaussians):
        total += slope_energy(la, ca)
        for lb, mb, cb in gaussians[j + 1:]:
            cross = slope_cross_energy(la, ma, ca, lb, mb, cb)
            total += cross + cross.T
    return total


def spot_gaussians(preset: Preset, spots: dict[str, np.ndarray]) -> list[list[tuple]]:
    """Each spot's Gaussians in noise space, ``[(w λ_j, x_i + s R μ_j, s² R Σ_j Rᵀ), …]`` per
    spot, for :func:`stylize.engine.reference.spots`' output (docs/MATH.md, "The kernel, rotated and
    scaled per impulse")."""
    out = []
    for position, weight, angle, scale in zip(spots["position"], spots["weight"],
                                              spots["angle"], spots["scale"], strict=True):
        c, s = math.cos(angle), math.sin(angle)
        rotation = np.array([[c, -s], [s, c]])
        out.append([(weight * g.amplitude, position + scale * rotation @ np.asarray(g.offset),
                     scale * scale * rotation @ g.covariance() @ rotation.T)
                    for g in preset.kernel])
    return out


def noise_slope_covariance(
    preset: Preset, x: ArrayLike, footprint_cov: ArrayLike, between_spots: bool = True
) -> NDArray[np.float64]:
    """The noise's slope covariance inside the footprint ``N(x, Σ_P)``, (2, 2), noise space.

    ``between_spots`` True: exact, ``Cov_P[Σ_i ∇k_i]`` with the cross terms of every pair of
    Gaussians of every pair of spots that reach ``x``; False: ``Σ_i Cov_P[∇k_i]``, each spot's
    own cross terms only (what ``lcsn.glsl`` accumulates). Spots are those of the cells within
    reach of ``x`` (no control maps); pairs of spots that do not overlap contribute under e⁻¹⁰
    of their peak and are skipped.
    """
    from ..engine.kernel_pack import pack_kernel
    from ..engine.model import REACH_SIGMAS
    from ..engine.reference import spots as reference_spots

    x = np.asarray(x, dtype=np.float64)
    footprint = as_cov(footprint_cov, "footprint_cov", allow_zero=True)
    kernel_reach = pack_kernel(preset, dtype=np.float64).kernel_reach
    largest = preset.scale * 2.0 ** preset.scale_randomness
    extent = largest * kernel_reach + REACH_SIGMAS * math.sqrt(np.linalg.eigvalsh(footprint)[-1])
    first = (int(math.floor(x[0] - extent)) - 1, int(math.floor(x[1] - extent)) - 1)
    last = (int(math.floor(x[0] + extent)) + 1, int(math.floor(x[1] + extent)) + 1)
    found = reference_spots(preset, first, last)
    reach = found["scale"] * kernel_reach
    near = np.hypot(*(found["position"] - x).T) <= reach + extent - largest * kernel_reach
    found = {key: value[near] for key, value in found.items()}
    gaussians = spot_gaussians(preset, found)
    positions, reach = found["position"], reach[near]
    # Cov = Σ_ik E_P[∇k_i ∇k_kᵀ] - ḡ ḡᵀ, ḡ the filtered slope of the whole noise: the mean
    # parts -ḡ_i ḡ_kᵀ of every pair stay, overlapping or not.
    second = np.zeros((2, 2))
    mean = np.zeros(2)
    own = np.zeros((2, 2))
    for i, spot in enumerate(gaussians):
        gradient = sum(filtered_gaussian_gradient(x, *g, footprint) for g in spot)
        covariance = kernel_slope_covariance(x, spot, footprint)
        own += covariance
        second += covariance + np.outer(gradient, gradient)
        mean += gradient
        if not between_spots:
            continue
        for k in range(i + 1, len(gaussians)):
            if np.hypot(*(positions[i] - positions[k])) > reach[i] + reach[k]:
                continue
            cross = sum(slope_cross_moment(x, *a, *b, footprint)
                        for a in spot for b in gaussians[k])
            second += cross + cross.T
    return second - np.outer(mean, mean) if between_spots else own


def kernel_pair_constants(preset: Preset, size: int) -> tuple[NDArray[np.float64], ...]:
    """Per pair a < b of the kernel's Gaussians, as ``lcsn_spot.glsl`` reads them at index
    ``a·size + b`` (``size`` = LCSN_MAX_GAUSSIANS): ``(S xx, xy, yy, c)`` and ``(μ_ab, 0, 0)``,
    both (size², 4), of :func:`_pair_product`, computed once in float64 rather than per
    spot. ``c`` is 0 for pairs whose product peaks under e^(-½·4.5²) of ``λ_a λ_b`` (means
    4.5 standard deviations of Σ_a + Σ_b apart), the reach the engine culls Gaussians at: the
    shader skips them.
    """
    from ..engine.kernel_pack import pack_kernel
    from ..engine.model import REACH_SIGMAS

    pack = pack_kernel(preset, dtype=np.float64)
    product = np.zeros((size * size, 4))
    mean = np.zeros((size * size, 4))
    for a in range(pack.count):
        for b in range(a + 1, pack.count):
            cov_a = np.array([[pack.cov[a, 0], pack.cov[a, 1]], [pack.cov[a, 1], pack.cov[a, 2]]])
            cov_b = np.array([[pack.cov[b, 0], pack.cov[b, 1]], [pack.cov[b, 1], pack.cov[b, 2]]])
            c, product_mean, product_cov, *_ = _pair_product(
                pack.mean_amp[a, :2], cov_a, pack.mean_amp[b, :2], cov_b)
            if c < math.exp(-0.5 * REACH_SIGMAS**2):
                c = 0.0
            product[a * size + b] = (product_cov[0, 0], product_cov[0, 1], product_cov[1, 1], c)
            mean[a * size + b, :2] = product_mean
    return product, mean
