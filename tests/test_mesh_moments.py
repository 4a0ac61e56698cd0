"""Brute-force checks of the slope-moment closed forms in :mod:`stylize.mesh.moments`.

These formulas feed ``lcsn.glsl``'s ``LCSN_MOMENTS`` (filtered normal shading, past the paper),
so they are checked like the engine's own (tests/test_gaussmath.py), by quadrature written
independently of the module (``numpy.linalg``, explicit sums).

Quadrature tolerance. ``E_P[f](x) = ∫ f(x + L z) φ(z) dz`` with ``L Lᵀ = Σ_P`` is summed on a
uniform grid of step ``h`` over ``z ∈ [-8, 8]²``. The integrand is a polynomial of degree ≤ 2
times a Gaussian in z whose smallest standard deviation is ``s_min`` (computed per case from
the product of φ with ``g²``); the grid keeps ``h ≤ s_min / 4``, where the trapezoid rule's
Poisson-summation error ``2 exp(-2π² s²/h²) (1 + 2πs/h)²`` is below 1e-130, and the ±8 box
loses under ``2.4e-15`` of the mass. What remains is float64 rounding of ~10⁶ terms
(≈ 20 ε relative): ``rtol = 1e-9`` leaves four orders of magnitude of margin.

Simulation tolerance (stationary variance). Samples are taken 2 cells apart, farther than any
kernel reaches (4σ = 0.32 cell), so they are independent; the bound is 4 standard errors of the
sample mean plus 3% for the Poisson approximation of a jittered grid (docs/MATH.md, "Far field").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stylize import preset_from_dict
from stylize.engine.gaussmath import covariance
from stylize.engine.reference import evaluate
from stylize.mesh.moments import (
    filtered_slope_covariance,
    kernel_pair_constants,
    kernel_slope_covariance,
    kernel_slope_energy,
    noise_slope_covariance,
    slope_cross_energy,
    slope_cross_moment,
    slope_energy,
    slope_second_moment,
    stationary_slope_variance_unit,
)

from .helpers import RINGS

CASES = [
    # docs/MATH.md's worked case ("Slopes and normals"): Σ1, μ1, λ1, footprint Σ2, point x.
    (np.array([[0.02, 0.01], [0.01, 0.05]]), np.array([0.1, -0.05]), 1.3,
     np.array([[0.03, -0.005], [-0.005, 0.01]]), np.array([0.2, 0.1])),
    # Isotropic Gaussian, footprint a tenth of its size, off centre.
    (np.eye(2) * 0.04, np.zeros(2), 0.7, np.eye(2) * 0.004, np.array([0.15, -0.1])),
    # The hive's elongated spot, a footprint longer than it along another axis.
    (covariance(0.6, 0.16, 0.05), np.array([0.02, 0.01]), -1.1,
     covariance(-0.3, 0.2, 0.03), np.array([-0.1, 0.12])),
]


def _gradient(y: np.ndarray, amplitude, mean, cov) -> np.ndarray:
    inverse = np.linalg.inv(cov)
    e = y - mean
    g = amplitude * np.exp(-0.5 * np.einsum("...i,ij,...j->...", e, inverse, e))
    return -g[..., None] * (e @ inverse)


def _whitened_grid(footprint, sharpest_cov):
    """(L, z grid, trapezoid weights times φ(z)) over z ∈ [-8, 8]², L Lᵀ = Σ_P, the step a
    quarter of the smallest standard deviation of φ(z) times a Gaussian of covariance
    ``sharpest_cov`` at x + L z (at most 0.02)."""
    lower = np.linalg.cholesky(footprint)
    precision = np.eye(2) + lower.T @ np.linalg.inv(sharpest_cov) @ lower
    step = min(1.0 / math.sqrt(np.linalg.eigvalsh(precision).max()) / 4.0, 0.02)
    n = int(math.ceil(16.0 / step)) + 1
    assert n <= 2401, "case too sharp for the test grid"
    z = np.linspace(-8.0, 8.0, n)
    h = z[1] - z[0]
    zz = np.stack(np.meshgrid(z, z, indexing="ij"), -1)
    return lower, zz, np.exp(-0.5 * np.sum(zz * zz, -1)) / (2 * math.pi) * h * h


def _quadrature_moments(amplitude, mean, cov, footprint, x):
    """(E_P[∇g∇gᵀ], E_P[∇g]) by the trapezoid rule in the footprint's whitened coordinates."""
    # g² in z has precision Lᵀ (Σ/2)⁻¹ L; times φ's identity, the product's smallest std.
    lower, zz, weight = _whitened_grid(footprint, 0.5 * cov)
    gradient = _gradient(x + zz @ lower.T, amplitude, mean, cov)
    second = np.einsum("ij,ija,ijb->ab", weight, gradient, gradient)
    first = np.einsum("ij,ija->a", weight, gradient)
    return second, first


@pytest.mark.parametrize("cov, mean, amplitude, footprint, x", CASES)
def test_second_moment_and_covariance_match_quadrature(cov, mean, amplitude, footprint, x):
    second, first = _quadrature_moments(amplitude, mean, cov, footprint, x)
    scale = np.abs(second).max()
    closed = slope_second_moment(x, amplitude, mean, cov, footprint)
    np.testing.assert_allclose(closed, second, rtol=1e-9, atol=1e-9 * scale)
    hidden = filtered_slope_covariance(x, amplitude, mean, cov, footprint)
    np.testing.assert_allclose(hidden, second - np.outer(first, first), rtol=1e-9,
                               atol=1e-9 * scale)
    # A covariance: symmetric, positive semi-definite (to rounding).
    assert np.allclose(hidden, hidden.T, atol=1e-14 * scale)
    assert np.linalg.eigvalsh(hidden).min() >= -1e-12 * scale


def test_a_point_footprint_hides_nothing():
    cov, mean, amplitude, _, x = CASES[0]
    gradient = _gradient(x, amplitude, mean, cov)
    second = slope_second_moment(x, amplitude, mean, cov, np.zeros((2, 2)))
    np.testing.assert_allclose(second, np.outer(gradient, gradient), rtol=1e-13)
    hidden = filtered_slope_covariance(x, amplitude, mean, cov, np.zeros((2, 2)))
    assert np.abs(hidden).max() <= 1e-13 * np.abs(second).max()


def test_a_wide_footprint_hides_the_spots_whole_slope_energy():
    # Σ_P ≫ Σ: the footprint density is flat over the spot, k_P(y - x) ≈ k_P(0), so
    # E_P[∇g∇gᵀ](x) → k_P(0) ∫∇g∇gᵀ and the mean slope → 0 (relative error O(|Σ|/|Σ_P|),
    # here ~(0.16/10)² ≈ 3e-4): links the local form to the one the far field uses.
    cov, mean, amplitude = CASES[2][:3]
    footprint = np.eye(2) * 100.0
    density_at_centre = 1.0 / (2 * math.pi * math.sqrt(np.linalg.det(footprint)))
    hidden = filtered_slope_covariance(mean, amplitude, mean, cov, footprint)
    np.testing.assert_allclose(hidden, density_at_centre * slope_energy(amplitude, cov),
                               rtol=2e-3)


def _plane_gradient(amplitude, cov, power_scale):
    """(∇g on a grid, the grid's cell area) over ±8 standard deviations of g along its widest
    axis, the step a quarter of the narrowest standard deviation of the power of g being
    integrated (covariance ``power_scale`` Σ: ½ for g², ¼ for g⁴)."""
    eigenvalues = np.linalg.eigvalsh(cov)
    step = math.sqrt(power_scale * eigenvalues.min()) / 4.0
    half = 8.0 * math.sqrt(eigenvalues.max())
    n = int(math.ceil(2 * half / step)) + 1
    t = np.linspace(-half, half, n)
    h = t[1] - t[0]
    grid = np.stack(np.meshgrid(t, t, indexing="ij"), -1)
    return _gradient(grid, amplitude, np.zeros(2), cov), h * h


@pytest.mark.parametrize("cov, amplitude", [(CASES[0][0], 1.3), (CASES[2][0], -1.1)])
def test_slope_energy_matches_quadrature(cov, amplitude):
    # g² has covariance Σ/2.
    gradient, area = _plane_gradient(amplitude, cov, 0.5)
    energy = np.einsum("ija,ijb->ab", gradient, gradient) * area
    np.testing.assert_allclose(slope_energy(amplitude, cov), energy, rtol=1e-9,
                               atol=1e-9 * np.abs(energy).max())


def assert_stationary_variance_matches_simulation(preset, seed: int) -> None:
    """Mean per-axis slope energy of the float64 reference at 40 000 random points, one per
    2 x 2 cells, against the stationary closed form: within four standard errors of the mean
    plus the 3 % the jittered grid's departure from a Poisson process allows."""
    rng = np.random.default_rng(seed)
    cells = np.stack(np.meshgrid(np.arange(200), np.arange(200)), -1).reshape(-1, 2)
    points = 2.0 * cells + rng.random(cells.shape)
    slope = evaluate(preset, points)["slope"]
    per_axis = 0.5 * np.sum(slope * slope, axis=1)
    predicted = preset.impulses_per_cell * preset.density * stationary_slope_variance_unit(preset)
    error = 4.0 * per_axis.std() / math.sqrt(len(per_axis)) + 0.03 * predicted
    assert abs(per_axis.mean() - predicted) < error


def test_stationary_slope_variance_matches_simulation():
    preset = preset_from_dict({
        "frequency": 1, "impulses_per_cell": 3, "density": 1.0, "jitter": 1.0,
        "weights": [0.5, 1.5], "seed": 7, "rotation_randomness": 1.0,
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.08, 0.048], "angle": 0.4}],
    })
    assert_stationary_variance_matches_simulation(preset, seed=1)


def _random_covariance(rng, low=0.03, high=0.2):
    return covariance(rng.uniform(0, math.pi), rng.uniform(low, high), rng.uniform(low, high))


def _pair_quadrature(spots, footprint, x):
    """(E_P[∇g_a∇g_bᵀ] for every pair, E_P[∇g_a] for each) by the trapezoid rule, as
    :func:`_quadrature_moments`, the grid fine enough for the sharpest product g_a g_b."""
    lower = np.linalg.cholesky(footprint)
    precision = max(np.linalg.eigvalsh(np.eye(2) + lower.T @ (
        np.linalg.inv(a[2]) + np.linalg.inv(b[2])) @ lower).max() for a in spots for b in spots)
    step = min(1.0 / math.sqrt(precision) / 4.0, 0.02)
    n = int(math.ceil(16.0 / step)) + 1
    assert n <= 2401, "case too sharp for the test grid"
    z = np.linspace(-8.0, 8.0, n)
    h = z[1] - z[0]
    zz = np.stack(np.meshgrid(z, z, indexing="ij"), -1)
    weight = np.exp(-0.5 * np.sum(zz * zz, -1)) / (2 * math.pi) * h * h
    y = x + zz @ lower.T
    gradients = [_gradient(y, amplitude, mean, cov) for amplitude, mean, cov in spots]
    second = [[np.einsum("ij,ija,ijb->ab", weight, ga, gb) for gb in gradients]
              for ga in gradients]
    first = [np.einsum("ij,ija->a", weight, g) for g in gradients]
    return second, first


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_cross_moments_of_overlapping_gaussians_match_quadrature(seed):
    # Three Gaussians of random covariances, means, signed amplitudes and a random footprint,
    # overlapping (means within one standard deviation of each other): every pair's
    # E_P[∇g_a∇g_bᵀ], and the whole kernel's hidden covariance.
    rng = np.random.default_rng(seed)
    spots = [(rng.uniform(-1.5, 1.5), rng.uniform(-0.1, 0.1, 2), _random_covariance(rng))
             for _ in range(3)]
    footprint = _random_covariance(rng, 0.02, 0.12)
    x = rng.uniform(-0.15, 0.15, 2)
    second, first = _pair_quadrature(spots, footprint, x)
    scale = max(np.abs(m).max() for row in second for m in row)
    for i, a in enumerate(spots):
        for j, b in enumerate(spots):
            closed = slope_cross_moment(x, *a, *b, footprint)
            np.testing.assert_allclose(closed, second[i][j], rtol=1e-9, atol=1e-9 * scale)
    total_first = sum(first)
    expected = sum(m for row in second for m in row) - np.outer(total_first, total_first)
    hidden = kernel_slope_covariance(x, spots, footprint)
    np.testing.assert_allclose(hidden, expected, rtol=1e-9, atol=1e-9 * scale)
    assert np.linalg.eigvalsh(hidden).min() >= -1e-12 * scale


def test_cross_moment_of_a_gaussian_with_itself_is_its_second_moment():
    cov, mean, amplitude, footprint, x = CASES[0]
    np.testing.assert_allclose(
        slope_cross_moment(x, amplitude, mean, cov, amplitude, mean, cov, footprint),
        slope_second_moment(x, amplitude, mean, cov, footprint), rtol=1e-12)
    np.testing.assert_allclose(slope_cross_energy(amplitude, mean, cov, amplitude, mean, cov),
                               slope_energy(amplitude, cov), rtol=1e-12)


def test_kernel_slope_energy_of_a_ring_matches_quadrature():
    # A ring (helpers.RINGS): a difference of two concentric Gaussians and a small off-centre
    # highlight.
    # The cross terms cancel most of the per-Gaussian energies (2.2 against 15.8 per axis),
    # which is why they may not be dropped.
    preset = preset_from_dict(RINGS)
    gaussians = [(g.amplitude, np.asarray(g.offset), g.covariance()) for g in preset.kernel]
    step = min(math.sqrt(0.5 * np.linalg.eigvalsh(c).min()) for _, _, c in gaussians) / 4.0
    half = 8.0 * max(math.sqrt(np.linalg.eigvalsh(c).max()) for _, _, c in gaussians) + 0.2
    n = int(math.ceil(2 * half / step)) + 1
    t = np.linspace(-half, half, n)
    h = t[1] - t[0]
    grid = np.stack(np.meshgrid(t, t, indexing="ij"), -1)
    gradient = sum(_gradient(grid, a, m, c) for a, m, c in gaussians)
    energy = np.einsum("ija,ijb->ab", gradient, gradient) * h * h
    closed = kernel_slope_energy(preset.kernel)
    np.testing.assert_allclose(closed, energy, rtol=1e-9, atol=1e-9 * np.abs(energy).max())
    apart = sum(slope_energy(a, c) for a, _, c in gaussians)
    assert np.trace(closed) < 0.2 * np.trace(apart)


def test_stationary_slope_variance_of_a_ring_matches_simulation():
    # The same check as above for a signed two-Gaussian kernel: the cross terms inside one
    # spot are part of the stationary variance.
    preset = preset_from_dict({
        "frequency": 1, "impulses_per_cell": 3, "density": 1.0, "jitter": 1.0,
        "weights": [0.5, 1.5], "seed": 7, "rotation_randomness": 1.0,
        "kernel": [{"amplitude": 2.2, "offset": [0, 0], "scale": [0.07, 0.07], "angle": 0},
                   {"amplitude": -2.2, "offset": [0, 0], "scale": [0.05, 0.05], "angle": 0}],
    })
    assert_stationary_variance_matches_simulation(preset, seed=2)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_noise_slope_covariance_with_overlapping_spots_matches_quadrature(seed):
    # Spots overlapping on purpose (three per cell, reaching 0.5 cell), rotated and scaled at
    # random, two Gaussians each, a footprint of random shape a few spots wide: the exact
    # form, with the cross terms between spots, against the trapezoid rule over the float64
    # reference's point-sampled slopes in the footprint's whitened coordinates (step a quarter
    # of the narrowest spot's std there, ±7: the grid's own error is far below the e⁻¹⁰ the
    # 4.5σ reach leaves out, hence rtol 10⁻³). The per-spot sum is at least 5 times farther off.
    preset = preset_from_dict({
        "frequency": 1, "impulses_per_cell": 3, "density": 1.0, "jitter": 1.0,
        "weights": [0.5, 1.5], "seed": 11 + seed, "rotation_randomness": 1.0,
        "scale_randomness": 0.3,
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.1, 0.05], "angle": 0.2},
                   {"amplitude": -0.4, "offset": [0.04, 0], "scale": [0.04, 0.04], "angle": 0}],
    })
    rng = np.random.default_rng(seed)
    x = rng.uniform(3, 5, 2)
    footprint = _random_covariance(rng, 0.1, 0.25)
    lower = np.linalg.cholesky(footprint)
    narrowest = 0.04 * 2.0 ** -0.3 / math.sqrt(np.linalg.eigvalsh(footprint).max())
    step = narrowest / 4.0
    z = np.arange(-7.0, 7.0 + step / 2, step)
    zz = np.stack(np.meshgrid(z, z, indexing="ij"), -1).reshape(-1, 2)
    weight = np.exp(-0.5 * np.sum(zz * zz, -1)) / (2 * math.pi) * step * step
    slope = evaluate(preset, x + zz @ lower.T, culling=False)["slope"]
    mean = weight @ slope
    expected = np.einsum("i,ia,ib->ab", weight, slope, slope) - np.outer(mean, mean)
    scale = np.abs(expected).max()
    exact = noise_slope_covariance(preset, x, footprint)
    np.testing.assert_allclose(exact, expected, rtol=1e-3, atol=1e-3 * scale)
    per_spot = noise_slope_covariance(preset, x, footprint, between_spots=False)
    assert np.abs(exact - expected).max() < 0.2 * np.abs(per_spot - expected).max()


def test_pair_constants_are_the_product_of_two_gaussians():
    # What lcsn_spot.glsl reads per pair: g_a g_b = λ_a λ_b c exp(-½ (y - μ_ab)ᵀ S⁻¹ (y - μ_ab))
    # at random points, against the two Gaussians multiplied; the pairs with the far
    # highlight (means over 4.5 standard deviations of Σ_a + Σ_b apart) are marked 0.
    preset = preset_from_dict({
        "frequency": 1, "impulses_per_cell": 1, "density": 1.0, "jitter": 1.0,
        "weights": [1, 1], "seed": 1,
        "kernel": [{"amplitude": 1.3, "offset": [0.02, 0], "scale": [0.1, 0.05], "angle": 0.4},
                   {"amplitude": -0.7, "offset": [0.05, 0.03], "scale": [0.04, 0.07],
                    "angle": 1.1},
                   {"amplitude": 0.5, "offset": [-0.4, 0], "scale": [0.03, 0.03], "angle": 0}],
    })
    size = 16
    product, mean = kernel_pair_constants(preset, size)
    gaussians = [(g.amplitude, np.asarray(g.offset), g.covariance()) for g in preset.kernel]
    y = np.random.default_rng(3).uniform(-0.2, 0.2, (200, 2))

    def value(amplitude, mu, cov):
        e = y - mu
        return amplitude * np.exp(-0.5 * np.einsum("ni,ij,nj->n", e, np.linalg.inv(cov), e))

    (la, ma, ca), (lb, mb, cb), _ = gaussians
    s = product[1]
    cov = np.array([[s[0], s[1]], [s[1], s[2]]])
    expected = value(la, ma, ca) * value(lb, mb, cb)
    np.testing.assert_allclose(value(la * lb * s[3], mean[1, :2], cov), expected, rtol=1e-10)
    assert product[2, 3] == 0.0 and product[size + 2, 3] == 0.0
    assert np.count_nonzero(product[:, 3]) == 1
