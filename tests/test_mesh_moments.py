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

from stylize import load_preset, preset_from_dict
from stylize.engine.gaussmath import covariance
from stylize.engine.reference import evaluate
from stylize.engine.reference import spots as reference_spots
from stylize.mesh.moments import (
    filtered_slope_covariance,
    kernel_pair_constants,
    kernel_slope_covariance,
    kernel_slope_energy,
    lobe_share,
    noise_slope_covariance,
    quartic_slope_energy,
    slope_cross_energy,
    slope_cross_moment,
    slope_energy,
    slope_fourth_moment,
    slope_second_moment,
    spot_gaussians,
    spot_slope_excess,
    stationary_slope_excess_unit,
    stationary_slope_variance_unit,
)
from stylize.mesh.plane_slopes import (
    _gaussian_ball_probability,
    excess_scale,
    peak_share,
    plane_slope_variance_unit,
)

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
    # Bubbles' ring: a difference of two concentric Gaussians and a small off-centre highlight.
    # The cross terms cancel most of the per-Gaussian energies (2.2 against 15.8 per axis),
    # which is why they may not be dropped.
    preset = load_preset("bubbles")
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


# -- fourth moments and the two-part lobe's share -------------------------------------------
def _quadrature_fourth(amplitude, mean, cov, footprint, x):
    """``E_P|∇g|⁴`` and ``E_P|∇g - E_P∇g|⁴`` by the trapezoid rule of
    :func:`_quadrature_moments`, the step set by g⁴ (covariance Σ/4), the sharpest factor."""
    lower, zz, weight = _whitened_grid(footprint, 0.25 * cov)
    gradient = _gradient(x + zz @ lower.T, amplitude, mean, cov)
    mean_gradient = np.einsum("ij,ija->a", weight, gradient)
    raw = np.sum(weight * np.sum(gradient * gradient, -1) ** 2)
    centred = gradient - mean_gradient
    return raw, np.sum(weight * np.sum(centred * centred, -1) ** 2)


def _gaussian_fourth(c):
    return np.trace(c) ** 2 + 2.0 * np.sum(c * c)


@pytest.mark.parametrize("cov, mean, amplitude, footprint, x", CASES)
def test_fourth_moment_matches_quadrature(cov, mean, amplitude, footprint, x):
    # Same quadrature argument as the second moment's (module docstring): g⁴'s narrowest
    # standard deviation sets the step, the polynomial is of degree 4.
    raw, _ = _quadrature_fourth(amplitude, mean, cov, footprint, x)
    np.testing.assert_allclose(slope_fourth_moment(x, amplitude, mean, cov, footprint), raw,
                               rtol=1e-9)


def test_fourth_moment_of_a_point_footprint_is_the_slope_to_the_fourth():
    cov, mean, amplitude, _, x = CASES[2]
    gradient = _gradient(x, amplitude, mean, cov)
    np.testing.assert_allclose(slope_fourth_moment(x, amplitude, mean, cov, np.zeros((2, 2))),
                               np.sum(gradient * gradient) ** 2, rtol=1e-12)


@pytest.mark.parametrize("cov, amplitude", [(CASES[0][0], 1.3), (CASES[2][0], -1.1)])
def test_quartic_slope_energy_matches_quadrature(cov, amplitude):
    # g⁴ has covariance Σ/4.
    gradient, area = _plane_gradient(amplitude, cov, 0.25)
    energy = np.sum(np.sum(gradient * gradient, -1) ** 2) * area
    np.testing.assert_allclose(quartic_slope_energy(amplitude, cov), energy, rtol=1e-9)


def _one_spot_share(amplitude, mean, cov, footprint, x):
    second = slope_second_moment(x, amplitude, mean, cov, footprint)
    hidden = filtered_slope_covariance(x, amplitude, mean, cov, footprint)
    excess = spot_slope_excess(second, hidden,
                               slope_fourth_moment(x, amplitude, mean, cov, footprint))
    return float(lobe_share(hidden, excess)), hidden


def test_a_point_footprint_keeps_one_lobe():
    # G(∇g∇gᵀ) = 3|∇g|⁴ > |∇g|⁴: the share clips to 1, no excess, q = 1.
    cov, mean, amplitude, _, x = CASES[0]
    share, _ = _one_spot_share(amplitude, mean, cov, np.eye(2) * 1e-12, x)
    assert share == pytest.approx(1.0)


@pytest.mark.parametrize("cov, mean, amplitude, footprint, x", CASES)
def test_one_spot_share_matches_its_fourth_moment_far_away(cov, mean, amplitude, footprint, x):
    """One spot under a footprint much wider than itself: the lobe's share q = G(C)/M4 is
    what a two-part lobe needs to match the slopes' exact central fourth moment M4, found by
    quadrature. With G(M) over E_P|∇g|⁴ for the share, the model's only approximation is
    the raw moments for the centred ones, the mean slope's part, O(|E_P∇g|²/tr C) ~ 1e-5
    here (Σ_P 30 times the spot's largest variance); 1e-3 is the bound."""
    wide = footprint + np.eye(2) * 30.0 * np.linalg.eigvalsh(cov).max()
    share, hidden = _one_spot_share(amplitude, mean, cov, wide, x)
    _, centred = _quadrature_fourth(amplitude, mean, cov, wide, x)
    assert share < 0.2  # a spot fills little of such a footprint
    assert share == pytest.approx(_gaussian_fourth(hidden) / centred, rel=1e-3)


def test_stationary_excess_matches_the_sum_over_spots_far_away():
    """The far field's excess per unit intensity (``u_slope_excess_unit``) against the sum of
    every spot's excess under a footprint 2.5 cells wide, at 8 points: Σ_i k_P(d_i) f_i
    estimates ρ E[f] with ~150 spots in reach, ~10 % relative spread each for these random
    weights and scales, ~4 % over 8 points; 12 % leaves 3 standard errors."""
    preset = preset_from_dict({
        "frequency": 4, "impulses_per_cell": 2, "density": 1.0, "jitter": 1.0,
        "weights": [0.5, 1.0], "seed": 5, "rotation_randomness": 1.0, "scale_randomness": 0.3,
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.12, 0.06], "angle": 0.0},
                   {"amplitude": 0.6, "offset": [0.1, 0], "scale": [0.05, 0.05], "angle": 0.0}],
    })
    footprint = np.eye(2) * 2.5**2
    rng = np.random.default_rng(3)
    sums = []
    for x in rng.uniform(20.0, 40.0, (8, 2)):
        first = tuple(int(v) - 12 for v in x)
        last = tuple(int(v) + 12 for v in x)
        total = 0.0
        for spot in spot_gaussians(preset, reference_spots(preset, first, last)):
            own = sum(slope_second_moment(x, *g, footprint) for g in spot)
            fourth = sum(slope_fourth_moment(x, *g, footprint) for g in spot)
            hidden = kernel_slope_covariance(x, spot, footprint)
            total += float(spot_slope_excess(own, hidden, fourth))
        sums.append(total)
    intensity = preset.impulses_per_cell * preset.density
    expected = intensity * stationary_slope_excess_unit(preset) / preset.scale**2
    assert np.mean(sums) == pytest.approx(expected, rel=0.12)


def test_gaussian_ball_probability_matches_closed_form_and_sampling():
    # Isotropic: P(|x|² < t) = 1 - exp(-t / 2v) exactly; anisotropic against 400,000 samples
    # (binomial error 8e-4 at 4 sigma).
    assert _gaussian_ball_probability(np.array([0.3, 0.3]), 0.5) == pytest.approx(
        1.0 - math.exp(-0.5 / 0.6), rel=1e-12)
    variances = np.array([0.05, 2.0])
    x = np.random.default_rng(3).normal(size=(400_000, 2)) * np.sqrt(variances)
    sampled = np.mean(np.sum(x * x, axis=1) < 0.4)
    assert _gaussian_ball_probability(variances, 0.4) == pytest.approx(sampled, abs=3e-3)


def test_peak_share_recovers_the_mixture_it_models():
    """Slopes drawn from the two-part lobe itself, (1 - q) flat facets and q a Gaussian of
    covariance K/q, give back q: 40,000 samples and a base far narrower than K, so the only
    error is sampling (~1 %). One Gaussian gives 1."""
    rng = np.random.default_rng(5)
    wide = np.array([[3.0, 0.8], [0.8, 1.0]])
    for q in (0.15, 0.5, 0.9):
        spread = rng.random(40_000) < q
        slopes = np.where(spread[:, None],
                          rng.multivariate_normal([0, 0], wide / q, 40_000), 0.0)
        assert peak_share(slopes, 1e-3) == pytest.approx(q, rel=0.05, abs=0.01)
    assert peak_share(rng.multivariate_normal([0, 0], wide, 40_000), 1e-3) == 1.0
    assert peak_share(slopes, 1e3) is None  # a base roughness that hides them all


def test_excess_scale_makes_the_far_field_share_the_peak_share():
    """The far field's share with the scaled excess, G(C)/(G(C) + scale ρ excess_unit / s²),
    is the peak share of the slopes it was measured on, whatever they are."""
    from stylize.mesh.moments import gaussian_fourth_moment as _gaussian_fourth

    preset = load_preset("sparkles")
    rng = np.random.default_rng(6)
    slopes = np.where((rng.random(20_000) < 0.3)[:, None],
                      rng.normal(0.0, 2.0, (20_000, 2)), 0.0)
    scale = excess_scale(preset, slopes, 0.01)
    g = _gaussian_fourth(np.cov(slopes.T, bias=True))
    far = scale * stationary_slope_excess_unit(preset) * preset.impulses_per_cell * (
        preset.density) / preset.scale**2
    assert g / (g + far) == pytest.approx(peak_share(slopes, 0.01), rel=1e-9)
    assert excess_scale(preset, slopes, math.inf) == 1.0  # no bump: nothing to calibrate


def test_plane_slope_variance_is_campbells_where_spots_do_not_overlap():
    """Sparse, isolated spots: no cross terms between spots, so the variance measured over the
    plane is Campbell's (4,096 samples of a heavy-tailed slope: ~6 % sampling error at 3
    sigma, and 3 % for the jittered grid's count per cell). On hive, whose spots overlap,
    the measured variance is 1.2 to 1.5 times Campbell's: the cross terms it leaves out."""
    sparse = preset_from_dict({
        "frequency": 1, "impulses_per_cell": 1, "density": 1.0, "jitter": 0.4,
        "weights": [1, 1], "seed": 3,
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.12, 0.07], "angle": 0.3}],
    })
    points = np.random.default_rng(2).uniform(0.0, 64.0, (4096, 2))
    slopes = evaluate(sparse, points)["slope"]
    assert plane_slope_variance_unit(sparse, slopes) == pytest.approx(
        stationary_slope_variance_unit(sparse), rel=0.09)
    hive = load_preset("hive")
    ratio = (plane_slope_variance_unit(hive, evaluate(hive, points)["slope"])
             / stationary_slope_variance_unit(hive))
    assert 1.2 < ratio < 1.5


def test_no_impulses_leave_nothing_to_measure():
    """Density 0 (a slider at its end in the app): a flat plane, no variance, no calibration."""
    empty = load_preset("hive", ["density=0"])
    flat = np.zeros((64, 2))
    assert plane_slope_variance_unit(empty, flat) == 0.0
    assert excess_scale(empty, flat, 0.5) == 1.0
