"""Brute-force checks of every closed form in :mod:`stylize.engine.gaussmath`.

docs/MATH.md asks for each formula to be checked against brute force, because a printed formula
can be wrong (the paper's Section 6 filtered slope is). The references here are written
independently of the module (``numpy.linalg`` inverses and determinants, explicit sums).

How the tolerances are derived
------------------------------
Quadrature. Every integral here is ``∫ f(t) w(t) dt`` where ``w`` is a Gaussian and ``f``
is bounded (another Gaussian or its derivative). It is summed on a uniform 801×801 grid
over ``±8`` marginal standard deviations of ``w``. Three error sources:

* truncation: the mass of a normalised Gaussian outside the ±8σ box is at most
  ``2·erfc(8/√2) ≈ 2.4e-15`` (union bound over the two axes), so the part of the integral
  outside the box is at most ``sup|f| · ∫w · 2.4e-15``; the grid sum's own tail beyond the
  box is the same size again (``h ≪ σ``), hence a factor 2.
* discretisation: by Poisson summation, the uniform-grid sum of a Gaussian with marginal
  standard deviation ``σ`` (along a grid axis with step ``h``) has relative error
  ``2 exp(-2π² σ²/h²)``, times ``(1 + 2πσ/h)`` when a degree-one polynomial multiplies it
  (the Fourier transform gains a factor ``iω``). The integrand ``f·w`` is such a Gaussian
  (its covariance is ``(Σ_f⁻¹ + Σ_w⁻¹)⁻¹``); every grid below has ``h ≤ σ/4``, where this
  is below 1e-130: the trapezoid rule is spectrally accurate on Gaussians.
* rounding: pairwise summation (:func:`grid_sum`) of 641,601 terms errs by ``log2(n)·ε ≈ 20ε``
  relative to ``∫|f w|``, plus a few ε per evaluated term; ``1000 ε`` covers both.

The tolerance is 4 times the sum of these bounds, about 1e-12 of the integral's scale, so
these tests check the closed forms to near machine precision.

Finite differences. A central difference with step ``h`` errs by ``h²/6 · sup|f'''|`` plus
rounding ``3ε·sup|f|/h``. Along a grid axis ``e`` a 2-D Gaussian restricts to a 1-D
Gaussian of peak ``≤ λ`` and standard deviation ``s = 1/√((Σ⁻¹)_ee)``, and
``max |He₃(u) e^{-u²/2}| = 1.3801`` (at ``u² = 3 - √6``), so ``sup|f'''| ≤ 1.3801 λ/s³``.
Tolerance: 4 times the bound.

Simulation. Noise samples are taken at points one unit apart, where the kernels of two
samples overlap by under 1e-16 of the variance, so they are independent; the tolerance
is 4 standard errors of the sample mean and of the sample variance (the latter from the
sample fourth central moment), and the seed is fixed, so the test is deterministic (a
fresh seed would fail with probability below 1e-4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stylize.engine.gaussmath import (
    covariance,
    filtered_gaussian,
    filtered_gaussian_gradient,
    gaussian,
    gaussian_gradient,
    gaussian_integral,
    inverse_coefficients,
    mean_square_scale,
    noise_mean,
    noise_variance,
    pair_integral,
    paper_filtered_gradient_printed,
)

EPS = float(np.finfo(np.float64).eps)
N_GRID = 801
BOX = 8.0
BOX_TAIL = 2.0 * math.erfc(BOX / math.sqrt(2.0))
ROUNDING = 1000.0 * EPS
HE3_MAX = 1.3801

# docs/MATH.md's worked case for the filtered slope ("Slopes and normals").
CASE_COV = np.array([[0.02, 0.01], [0.01, 0.05]])
CASE_MEAN = np.array([0.1, -0.05])
CASE_AMP = 1.3
CASE_FOOTPRINT = np.array([[0.03, -0.005], [-0.005, 0.01]])
CASE_X = np.array([0.2, 0.1])

# Kernel Gaussians and footprints, rotated and anisotropic, for the generic checks.
KERNELS = [
    (CASE_AMP, CASE_MEAN, CASE_COV),
    (0.8, np.array([-0.03, 0.07]), covariance(0.6, 0.12, 0.04)),
    (-0.5, np.array([0.0, 0.0]), covariance(-1.1, 0.05, 0.09)),
]
FOOTPRINTS = [CASE_FOOTPRINT, covariance(-0.3, 0.08, 0.02), covariance(0.9, 0.03, 0.03)]


def ref_inv(cov: np.ndarray) -> np.ndarray:
    return np.linalg.inv(cov)


def ref_gaussian(x: np.ndarray, lam: float, mu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    d = x - mu
    inv = ref_inv(cov)
    return lam * np.exp(-0.5 * ((d @ inv) * d).sum(axis=-1))


def ref_gradient(x: np.ndarray, lam: float, mu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    d = x - mu
    inv_d = d @ ref_inv(cov)
    return -lam * np.exp(-0.5 * (inv_d * d).sum(axis=-1))[..., None] * inv_d


def footprint_density(t: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """The normalised footprint N(0, Σ_P) of Cavalier et al. 2019 Eq. 5."""
    return ref_gaussian(t, 1.0 / (2.0 * math.pi * math.sqrt(np.linalg.det(cov))), 0.0, cov)


def box_grid(center: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Points (N_GRID, N_GRID, 2) over center ± 8 marginal σ of ``cov``, cell area, steps."""
    half = BOX * np.sqrt(np.diag(cov))
    axes = [np.linspace(center[i] - half[i], center[i] + half[i], N_GRID) for i in range(2)]
    # The step from the box width, not as axes[1] - axes[0]: that difference of two numbers
    # ~400 steps in size would carry a relative error of ~400 ε into every integral.
    steps = 2.0 * half / (N_GRID - 1)
    points = np.stack(np.meshgrid(axes[0], axes[1], indexing="ij"), axis=-1)
    return points, float(steps[0] * steps[1]), steps


def grid_sum(values: np.ndarray) -> np.ndarray:
    """Sum over the two grid axes (the leading ones), pairwise.

    numpy sums pairwise (error ~ log2(n) ε) only along one contiguous axis; a reduction over
    axes (0, 1) of an (n, n, 2) array, or an einsum, accumulates naively with error ~ n² ε,
    which measured ~2600 ε here. So the grid axes are moved last and flattened first.
    """
    moved = np.moveaxis(values, (0, 1), (-2, -1))
    flat = np.ascontiguousarray(moved).reshape(moved.shape[:-2] + (-1,))
    return flat.sum(axis=-1)


def alias_bound(steps: np.ndarray, integrand_cov: np.ndarray) -> float:
    """Poisson-summation bound on the relative grid error (module docstring), h ≤ σ/4."""
    ratio = np.sqrt(np.diag(integrand_cov)) / steps
    assert np.all(ratio >= 4.0), f"grid too coarse for the bound: σ/h = {ratio}"
    return float(np.sum(2.0 * (1.0 + 2.0 * math.pi * ratio) * np.exp(-2.0 * math.pi**2 * ratio**2)))


def quadrature_tol(sup_f: float, weight_mass: float, abs_mass: float, alias: float) -> float:
    """4 × (truncation + discretisation + rounding) bounds from the module docstring."""
    return 4.0 * (2.0 * sup_f * weight_mass * BOX_TAIL + abs_mass * (alias + ROUNDING))


def product_cov(cov1: np.ndarray, cov2: np.ndarray) -> np.ndarray:
    """Covariance of the product of two Gaussians (Appendix Eq. 12)."""
    return ref_inv(ref_inv(cov1) + ref_inv(cov2))


def sup_partial(lam: float, cov: np.ndarray) -> np.ndarray:
    """Bound on sup |∂g/∂x_e| per axis: λ e^{-1/2}/s_e with s_e = 1/√((Σ⁻¹)_ee)."""
    return abs(lam) * math.exp(-0.5) * np.sqrt(np.diag(ref_inv(cov)))


# --- covariance and inverse coefficients ---------------------------------------------------


@pytest.mark.parametrize("angle,sx,sy", [(0.0, 0.3, 0.1), (0.7, 0.3, 0.1), (-2.3, 0.05, 0.2)])
def test_covariance_is_the_second_moment_of_the_rotated_gaussian(angle, sx, sy):
    # Brute force from the geometric definition: a density that is exp(-u1²/2sx² - u2²/2sy²)
    # in rotated coordinates u = R(θ)ᵀ x, and its second moment by quadrature on a grid
    # over ±8 σmax (which contains the whole 8σ ellipse).
    s_max = max(sx, sy)
    box = np.diag([s_max**2, s_max**2])
    points, area, steps = box_grid(np.zeros(2), box)
    c, s = math.cos(angle), math.sin(angle)
    u1 = c * points[..., 0] + s * points[..., 1]
    u2 = -s * points[..., 0] + c * points[..., 1]
    density = np.exp(-0.5 * (u1**2 / sx**2 + u2**2 / sy**2))
    mass = grid_sum(density) * area
    moments = points[..., :, None] * points[..., None, :] * density[..., None, None]
    second = grid_sum(moments) * area / mass
    # The polynomial x_i x_j is unbounded, so the truncation term uses the second-moment tail
    # of a 2-D standard Gaussian beyond radius 8: ∫_8^∞ r³ e^{-r²/2} dr = 66 e^{-32}.
    # Discretisation uses σmin (the density's narrowest marginal is at least σmin), degree two
    # in the polynomial, so (1 + 2πσ/h)² instead of (1 + 2πσ/h).
    ratio = min(sx, sy) / steps.max()
    assert ratio >= 4.0
    alias = 4.0 * (1.0 + 2.0 * math.pi * ratio) ** 2 * math.exp(-2.0 * math.pi**2 * ratio**2)
    tol = 4.0 * s_max**2 * (2.0 * 66.0 * math.exp(-32.0) + 2.0 * (alias + ROUNDING))
    cov = covariance(angle, sx, sy)
    np.testing.assert_allclose(cov, second, rtol=0, atol=tol)
    np.testing.assert_array_equal(cov, cov.T)
    # Eigen-decomposition: variances sx², sy² along (cosθ, sinθ) and (-sinθ, cosθ); the
    # symmetric eigensolver is backward stable, so 16 ε ‖Σ‖ covers it.
    axis1 = np.array([c, s])
    axis2 = np.array([-s, c])
    scale = 16.0 * EPS * s_max**2
    assert abs(axis1 @ cov @ axis1 - sx**2) <= scale
    assert abs(axis2 @ cov @ axis2 - sy**2) <= scale
    assert abs(axis1 @ cov @ axis2) <= scale
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvalsh(cov)), np.sort([sx**2, sy**2]), atol=scale
    )


@pytest.mark.parametrize(
    "angle,sx,sy", [(0.0, 0.3, 0.1), (0.7, 0.3, 0.1), (-2.3, 0.05, 0.2), (1.2, 0.1, 0.1)]
)
def test_inverse_coefficients_match_the_numerical_inverse(angle, sx, sy):
    a, b, c = inverse_coefficients(angle, sx, sy)
    reference = np.linalg.inv(covariance(angle, sx, sy))
    # Σ is built with relative error ~4ε, which inversion amplifies by the condition number
    # κ = (σmax/σmin)²; LU inversion adds κ·O(ε). 32 κ ε ‖Σ⁻¹‖ bounds both.
    kappa = (max(sx, sy) / min(sx, sy)) ** 2
    tol = 32.0 * kappa * EPS / min(sx, sy) ** 2
    np.testing.assert_allclose(np.array([[a, b], [b, c]]), reference, rtol=0, atol=tol)


def test_gaussian_matches_the_definition_in_rotated_coordinates():
    angle, sx, sy = 0.7, 0.3, 0.1
    mean = np.array([0.2, -0.1])
    x = np.random.default_rng(1).uniform(-1.0, 1.0, (50, 40, 2))
    c, s = math.cos(angle), math.sin(angle)
    d = x - mean
    u1 = c * d[..., 0] + s * d[..., 1]
    u2 = -s * d[..., 0] + c * d[..., 1]
    expected = 1.7 * np.exp(-0.5 * (u1**2 / sx**2 + u2**2 / sy**2))
    got = gaussian(x, 1.7, mean, covariance(angle, sx, sy))
    assert got.shape == (50, 40)
    # exp(-q/2) has relative error ≈ ε·(1 + q/2); q ≤ (2/0.1)² = 400 here, so 1000 ε·λ.
    np.testing.assert_allclose(got, expected, rtol=1000 * EPS, atol=1e-300)
    assert gaussian(mean, 1.7, mean, covariance(angle, sx, sy)) == pytest.approx(1.7, abs=0)


# --- gradients by finite differences ------------------------------------------------------


def central_difference(func, x: np.ndarray, h: float) -> np.ndarray:
    grads = []
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        grads.append((func(x + step) - func(x - step)) / (2.0 * h))
    return np.stack(grads, axis=-1)


def fd_tol(lam: float, cov: np.ndarray, h: float) -> np.ndarray:
    s = 1.0 / np.sqrt(np.diag(ref_inv(cov)))
    return 4.0 * (h * h / 6.0 * HE3_MAX * abs(lam) / s**3 + 3.0 * EPS * abs(lam) / h)


FD_POINTS = np.array([[0.2, 0.1], [0.0, 0.0], [-0.15, 0.05], [0.1, -0.3], [0.31, 0.02]])


@pytest.mark.parametrize("kernel", KERNELS)
def test_gaussian_gradient_matches_finite_differences(kernel):
    lam, mu, cov = kernel
    h = 1e-5
    got = gaussian_gradient(FD_POINTS, lam, mu, cov)
    numeric = central_difference(lambda p: gaussian(p, lam, mu, cov), FD_POINTS, h)
    assert got.shape == FD_POINTS.shape
    assert np.all(np.abs(got - numeric) <= fd_tol(lam, cov, h))


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_filtered_gradient_matches_finite_differences_of_filtered_gaussian(kernel, footprint):
    lam, mu, cov = kernel
    h = 1e-5
    got = filtered_gaussian_gradient(FD_POINTS, lam, mu, cov, footprint)
    numeric = central_difference(
        lambda p: filtered_gaussian(p, lam, mu, cov, footprint), FD_POINTS, h
    )
    # The filtered Gaussian has covariance Σ+Σ_P and peak λ√(|Σ|/|Σ+Σ_P|) ≤ λ.
    assert np.all(np.abs(got - numeric) <= fd_tol(lam, cov + footprint, h))


# --- filtering: convolution with the footprint by quadrature ------------------------------


def convolve(func, x: np.ndarray, footprint: np.ndarray):
    """∫ func(x - t) k_P(t) dt on the footprint's ±8σ grid; also ∫|func(x-t)| k_P(t) dt."""
    points, area, steps = box_grid(np.zeros(2), footprint)
    k = footprint_density(points, footprint)
    values = func(x - points)
    if values.ndim == 3:
        k = k[..., None]
    return grid_sum(values * k) * area, grid_sum(np.abs(values) * k) * area, steps


CONV_POINTS = [CASE_X, np.array([0.0, 0.0]), np.array([-0.12, 0.2])]


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_filtered_gaussian_matches_quadrature_of_the_convolution(kernel, footprint):
    lam, mu, cov = kernel
    for x in CONV_POINTS:
        value, abs_mass, steps = convolve(lambda y: ref_gaussian(y, lam, mu, cov), x, footprint)
        alias = alias_bound(steps, product_cov(cov, footprint))
        tol = quadrature_tol(abs(lam), 1.0, abs_mass, alias)
        assert abs(filtered_gaussian(x, lam, mu, cov, footprint) - value) <= tol


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_filtered_gradient_matches_quadrature_of_convolved_gradient(kernel, footprint):
    lam, mu, cov = kernel
    sup = sup_partial(lam, cov)
    for x in CONV_POINTS:
        value, abs_mass, steps = convolve(lambda y: ref_gradient(y, lam, mu, cov), x, footprint)
        alias = alias_bound(steps, product_cov(cov, footprint))
        tol = np.array([quadrature_tol(sup[i], 1.0, abs_mass[i], alias) for i in range(2)])
        got = filtered_gaussian_gradient(x, lam, mu, cov, footprint)
        assert np.all(np.abs(got - value) <= tol)


def test_filtered_gaussian_equals_paper_eq6_and_reduces_to_gaussian():
    # Cavalier et al. 2019 Eq. 6: Σ3 = Σ1+Σ2, μ3 = μ1+μ2 (μ2 = 0 for the footprint),
    # λ3 = 2π |(Σ1⁻¹+Σ2⁻¹)⁻¹|^½ λ1λ2 with the footprint's λ2 = 1/(2π√|Σ2|) (Eq. 5).
    # Same value through different rounding: the exponent q is computed with relative error
    # of a few ε, which exp(-q/2) turns into an absolute ε q/2 relative error of the result;
    # allow 16 ε (1 + q/2) relative, q taken from the reference.
    x = np.random.default_rng(2).uniform(-0.5, 0.5, (30, 2))
    for lam, mu, cov in KERNELS:
        for footprint in FOOTPRINTS:
            lam2 = 1.0 / (2.0 * math.pi * math.sqrt(np.linalg.det(footprint)))
            det3 = np.linalg.det(product_cov(cov, footprint))
            lam3 = 2.0 * math.pi * math.sqrt(det3) * lam * lam2
            expected = ref_gaussian(x, lam3, mu, cov + footprint)
            got = filtered_gaussian(x, lam, mu, cov, footprint)
            q = -2.0 * np.log(expected / lam3)
            assert np.all(np.abs(got - expected) <= 16 * EPS * (1 + q / 2) * np.abs(expected))
        # A point footprint (Σ_P = 0) is no filtering at all.
        zero = np.zeros((2, 2))
        np.testing.assert_allclose(
            filtered_gaussian(x, lam, mu, cov, zero), gaussian(x, lam, mu, cov), rtol=8 * EPS
        )
        np.testing.assert_allclose(
            filtered_gaussian_gradient(x, lam, mu, cov, zero),
            gaussian_gradient(x, lam, mu, cov),
            rtol=8 * EPS,
            atol=1e-300,
        )


# --- the paper's printed Section 6 formula -------------------------------------------------


def test_math_md_case_numbers():
    # docs/MATH.md's worked case, printed to 3 decimals: rounding allows 0.0005.
    exact = filtered_gaussian_gradient(CASE_X, CASE_AMP, CASE_MEAN, CASE_COV, CASE_FOOTPRINT)
    np.testing.assert_allclose(exact, [-0.968, -1.291], rtol=0, atol=0.0005)
    value, abs_mass, steps = convolve(
        lambda y: ref_gradient(y, CASE_AMP, CASE_MEAN, CASE_COV), CASE_X, CASE_FOOTPRINT
    )
    np.testing.assert_allclose(value, exact, rtol=0, atol=1e-12)
    # docs/MATH.md's Monte Carlo value used 2,000,000 footprint samples. Its standard error per
    # component is std(∂g1(x - t)) / √(2e6), t ~ N(0, Σ_P), the std taken by quadrature;
    # allow 4 standard errors plus the 0.0005 of rounding.
    second, _, _ = convolve(
        lambda y: ref_gradient(y, CASE_AMP, CASE_MEAN, CASE_COV) ** 2, CASE_X, CASE_FOOTPRINT
    )
    standard_error = np.sqrt(second - value**2) / math.sqrt(2e6)
    assert np.all(np.abs(np.array([-0.973, -1.290]) - exact) <= 4 * standard_error + 0.0005)
    # The printed formula's numbers, to docs/MATH.md's 3 decimals (to within 0.005).
    printed = paper_filtered_gradient_printed(CASE_X, CASE_AMP, CASE_MEAN, CASE_COV, CASE_FOOTPRINT)
    np.testing.assert_allclose(printed, [0.076, -2.157], rtol=0, atol=0.005)


def test_paper_printed_formula_disagrees_with_brute_force():
    brute, _, _ = convolve(
        lambda y: ref_gradient(y, CASE_AMP, CASE_MEAN, CASE_COV), CASE_X, CASE_FOOTPRINT
    )
    printed = paper_filtered_gradient_printed(CASE_X, CASE_AMP, CASE_MEAN, CASE_COV, CASE_FOOTPRINT)
    # Brute force is exact to ~1e-12 (above); the printed formula misses by ~1 in x and
    # ~0.87 in y, far beyond any numerical error.
    assert np.all(np.abs(printed - brute) > 0.5)
    # As the docstring says, its amplitude λ3 2π|Σ3|^½ is the filtered Gaussian at the
    # footprint's centre x = 0, independent of x: check via a direction where the linear
    # factor is known, x - (μ1+μ3) = Σ1 e_x, which makes the result (-amp, 0).
    inv1 = ref_inv(CASE_COV)
    inv2 = ref_inv(CASE_FOOTPRINT)
    mu3 = ref_inv(inv1 + inv2) @ (inv1 @ CASE_MEAN)
    probe = CASE_MEAN + mu3 + CASE_COV @ np.array([1.0, 0.0])
    amp = filtered_gaussian(np.zeros(2), CASE_AMP, CASE_MEAN, CASE_COV, CASE_FOOTPRINT)
    got = paper_filtered_gradient_printed(probe, CASE_AMP, CASE_MEAN, CASE_COV, CASE_FOOTPRINT)
    np.testing.assert_allclose(got, [-amp, 0.0], rtol=0, atol=64 * EPS * amp)


# --- integrals ----------------------------------------------------------------------------


@pytest.mark.parametrize("kernel", KERNELS)
def test_gaussian_integral_matches_quadrature(kernel):
    lam, mu, cov = kernel
    points, area, steps = box_grid(mu, cov)
    values = ref_gaussian(points, lam, mu, cov)
    value = grid_sum(values) * area
    # Here w = g/λ itself (mass 2π√|Σ|) and f = λ.
    mass = 2.0 * math.pi * math.sqrt(np.linalg.det(cov))
    tol = quadrature_tol(abs(lam), mass, grid_sum(np.abs(values)) * area, alias_bound(steps, cov))
    assert abs(gaussian_integral(lam, cov) - value) <= tol


PAIRS = [
    (KERNELS[0], KERNELS[1]),
    (KERNELS[1], KERNELS[2]),
    (KERNELS[0], (2.0, np.array([0.15, 0.1]), covariance(0.4, 0.07, 0.2))),
    (KERNELS[2], KERNELS[2]),
]


@pytest.mark.parametrize("first,second", PAIRS)
def test_pair_integral_matches_quadrature(first, second):
    lam1, mu1, cov1 = first
    lam2, mu2, cov2 = second
    points, area, steps = box_grid(mu2, cov2)
    values = ref_gaussian(points, lam1, mu1, cov1) * ref_gaussian(points, lam2, mu2, cov2)
    value = grid_sum(values) * area
    # w = g2 (mass |λ2| 2π√|Σ2|), f = g1 bounded by |λ1|.
    mass = abs(lam2) * 2.0 * math.pi * math.sqrt(np.linalg.det(cov2))
    alias = alias_bound(steps, product_cov(cov1, cov2))
    tol = quadrature_tol(abs(lam1), mass, grid_sum(np.abs(values)) * area, alias)
    assert abs(pair_integral(lam1, mu1, cov1, lam2, mu2, cov2) - value) <= tol
    assert pair_integral(lam1, mu1, cov1, lam2, mu2, cov2) == pytest.approx(
        pair_integral(lam2, mu2, cov2, lam1, mu1, cov1), rel=8 * EPS
    )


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


# --- input checks -------------------------------------------------------------------------


def test_rejects_invalid_covariances():
    x = np.zeros(2)
    with pytest.raises(ValueError):
        gaussian(x, 1.0, x, np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(ValueError):
        gaussian(x, 1.0, x, np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError):
        gaussian(x, 1.0, x, np.eye(3))
    with pytest.raises(ValueError):
        filtered_gaussian(x, 1.0, x, np.eye(2), -np.eye(2))
    with pytest.raises(ValueError):
        covariance(0.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        gaussian(np.zeros(3), 1.0, x, np.eye(2))
