"""Brute-force checks of the fourth slope moments in :mod:`stylize.mesh.moments` and of the
two-part lobe's share they give (:mod:`stylize.mesh.plane_slopes` for the far field), by the
quadrature and simulation of tests/test_mesh_moments.py (its docstring derives the
tolerances)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stylize import load_preset, preset_from_dict
from stylize.engine.reference import evaluate
from stylize.engine.reference import spots as reference_spots
from stylize.mesh.moments import (
    filtered_slope_covariance,
    kernel_slope_covariance,
    lobe_share,
    quartic_slope_energy,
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

from .test_mesh_moments import CASES, _gradient, _plane_gradient, _whitened_grid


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


@pytest.mark.slow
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


@pytest.mark.slow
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
    points = np.random.default_rng(3).uniform(20.0, 40.0, (8, 2))
    # Every spot is evaluated at the 8 points at once. The cells reach 10 past the outermost
    # points, 4 footprint sigmas: the footprint's mass beyond is exp(-8) = 3e-4, far below
    # the tolerance.
    first = tuple(int(v) - 10 for v in points.min(axis=0))
    last = tuple(int(v) + 10 for v in points.max(axis=0))
    sums = np.zeros(len(points))
    for spot in spot_gaussians(preset, reference_spots(preset, first, last)):
        own = sum(slope_second_moment(points, *g, footprint) for g in spot)
        fourth = sum(slope_fourth_moment(points, *g, footprint) for g in spot)
        hidden = kernel_slope_covariance(points, spot, footprint)
        sums += spot_slope_excess(own, hidden, fourth)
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
