"""Brute-force checks of the noise statistics in :mod:`stylize.engine.gaussmath`: the far field's
mean and variance against a simulated Poisson spot noise, and the mean square of a random
scale against numerical integration. How the tolerances are derived is in
tests/test_gaussmath.py's docstring ("Simulation")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stylize.engine.gaussmath import (
    covariance,
    gaussian_integral,
    mean_square_scale,
    noise_mean,
    noise_variance,
    pair_integral,
)

from .test_gaussmath import EPS, ref_inv

# --- far field: simulation of a Poisson spot noise -----------------------------------------


def simulate_spot_noise(rng, intensity, amps, means, covs, cells):
    """Noise of Poisson impulses on a ``cells``×``cells`` torus of unit cells, sampled at
    every cell centre; weights w ~ U[0, 1).

    Each impulse adds ``w k(p - x_i)`` to the centres p of its own cell and the 8 around it
    (with wrap-around). Impulses farther than one cell from p are left out: the kernel
    below reaches max|μ| + 8σmax < 0.82 < 1, so what they add is below e^{-32} relative.
    """
    size = float(cells)
    count = rng.poisson(intensity * size * size)
    pos = rng.uniform(0.0, size, (count, 2))
    weights = rng.uniform(0.0, 1.0, count)
    cell = np.minimum(np.floor(pos).astype(np.int64), cells - 1)
    frac = pos - cell
    invs = [ref_inv(c) for c in covs]
    noise = np.zeros(cells * cells)
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            target = ((cell[:, 0] + ox) % cells) * cells + (cell[:, 1] + oy) % cells
            dx = ox + 0.5 - frac[:, 0]
            dy = oy + 0.5 - frac[:, 1]
            kernel = np.zeros(count)
            for lam, mu, inv in zip(amps, means, invs, strict=True):
                ex = dx - mu[0]
                ey = dy - mu[1]
                q = inv[0, 0] * ex * ex + 2.0 * inv[0, 1] * ex * ey + inv[1, 1] * ey * ey
                kernel += lam * np.exp(-0.5 * q)
            noise += np.bincount(target, weights=weights * kernel, minlength=cells * cells)
    return noise


@pytest.mark.slow
def test_noise_mean_and_variance_match_poisson_simulation():
    amps = [1.0, -0.6]
    means = [np.array([0.08, 0.0]), np.array([-0.05, 0.06])]
    covs = [covariance(0.3, 0.09, 0.05), covariance(-0.8, 0.06, 0.04)]
    sigma_max = max(math.sqrt(np.linalg.eigvalsh(c)[-1]) for c in covs)
    reach = max(np.hypot(*m) for m in means) + 8.0 * sigma_max
    assert reach < 1.0
    intensity = 20.0
    rng = np.random.default_rng(20191001)
    noise = simulate_spot_noise(rng, intensity, amps, means, covs, cells=200)
    # Samples one unit apart are independent for this purpose: their covariance is
    # ρE[w²]∫k(y)k(y+e)dy, which for neighbours (e = (1, 0), the worst) is 7e-17 of the
    # variance, so the standard errors below are those of independent samples.
    n = noise.size
    sample_mean = noise.mean()
    sample_var = noise.var(ddof=1)
    fourth = np.mean((noise - sample_mean) ** 4)
    se_mean = math.sqrt(sample_var / n)
    se_var = math.sqrt((fourth - sample_var**2) / n)
    # Uniform weights on [0, 1): E[w] = 1/2, E[w²] = 1/3.
    predicted_mean = noise_mean(intensity, 0.5, amps, covs)
    predicted_var = noise_variance(intensity, 1.0 / 3.0, amps, means, covs)
    assert abs(sample_mean - predicted_mean) <= 4 * se_mean
    assert abs(sample_var - predicted_var) <= 4 * se_var
    # The check has power: the tolerance is below 5% of each value, and below the cross term
    # 2ρE[w²]∫g1g2, so a variance that dropped the cross terms would fail.
    assert 4 * se_mean < 0.05 * abs(predicted_mean)
    assert 4 * se_var < 0.05 * predicted_var
    cross_integral = pair_integral(amps[0], means[0], covs[0], amps[1], means[1], covs[1])
    cross = 2.0 * intensity / 3.0 * cross_integral
    assert 4 * se_var < abs(cross)


def test_noise_formulas_are_sums_of_gaussian_and_pair_integrals():
    amps = [1.0, -0.6, 0.3]
    means = [np.zeros(2), np.array([0.1, 0.0]), np.array([0.0, -0.2])]
    covs = [covariance(0.1, 0.1, 0.05), covariance(1.0, 0.05, 0.05), covariance(-0.4, 0.2, 0.1)]
    integrals = [gaussian_integral(a, c) for a, c in zip(amps, covs, strict=True)]
    expected_mean = 3.0 * 0.25 * sum(integrals)
    expected_var = (
        3.0
        * 0.5
        * sum(
            pair_integral(amps[j], means[j], covs[j], amps[k], means[k], covs[k])
            for j in range(3)
            for k in range(3)
        )
    )
    assert noise_mean(3.0, 0.25, amps, covs) == pytest.approx(expected_mean, rel=16 * EPS)
    assert noise_variance(3.0, 0.5, amps, means, covs) == pytest.approx(expected_var, rel=16 * EPS)


# --- random scale --------------------------------------------------------------------------


def gauss_legendre_error_bound(nodes: int, t: float, scale: float) -> float:
    """Gauss-Legendre error on [0, 1] for f(r) = scale² e^{t(2r-1)}:
    (n!)⁴ / ((2n+1) ((2n)!)³) · max|f^{(2n)}|, and f^{(2n)} = (2t)^{2n} f ≤ (2t)^{2n} scale² e^{t}.
    """
    log_bound = (
        4 * math.lgamma(nodes + 1)
        - math.log(2 * nodes + 1)
        - 3 * math.lgamma(2 * nodes + 1)
        + 2 * nodes * math.log(max(2 * t, 1e-300))
        + t
    )
    return scale * scale * math.exp(log_bound)


@pytest.mark.parametrize("randomness", [0.0, 1e-9, 1e-5, 1e-3, 0.3, 1.0, 2.5])
@pytest.mark.parametrize("scale", [1.0, 0.37, 3.0])
def test_mean_square_scale_matches_numerical_integration(scale, randomness):
    nodes = 30
    r, w = np.polynomial.legendre.leggauss(nodes)
    r = 0.5 * (r + 1.0)
    w = 0.5 * w
    s = scale * 2.0 ** (randomness * (2.0 * r - 1.0))
    numeric = float(np.sum(w * s * s))
    t = randomness * math.log(4.0)
    # Quadrature bound (≈1e-60 or less here) plus rounding of 30 terms, each with a few ε
    # from the power: 64 ε times the integrand's maximum scale² e^{t}.
    tol = 4.0 * (gauss_legendre_error_bound(nodes, t, scale) + 64 * EPS * scale**2 * math.exp(t))
    assert abs(mean_square_scale(scale, randomness) - numeric) <= tol
    if randomness == 0.0:
        assert mean_square_scale(scale, randomness) == scale**2
    else:
        closed = scale**2 * (4.0**randomness - 4.0**-randomness) / (2 * randomness * math.log(4.0))
        # The textbook form 4^ρ - 4^-ρ cancels for small ρ: its relative error is ~ε/t.
        assert mean_square_scale(scale, randomness) == pytest.approx(closed, rel=8 * EPS / t)


def test_mean_square_scale_broadcasts():
    got = mean_square_scale(np.array([1.0, 2.0])[:, None], np.array([0.0, 0.5, 1.0]))
    assert got.shape == (2, 3)
    for i, s in enumerate([1.0, 2.0]):
        for j, rho in enumerate([0.0, 0.5, 1.0]):
            assert got[i, j] == pytest.approx(mean_square_scale(s, rho), rel=4 * EPS)
