"""The far field's contrast factors (lcsn.glsl) against Campbell's theorem (docs/MATH.md).

For a kernel of one isotropic Gaussian (variance σk²) and an isotropic footprint (σP²), the
filtered noise's variance is ρE[w²]∫g̃², with g̃ the filtered Gaussian; the shader scales the
deviation from the mean by (|Σk+Σc|/|Σk+ΣP|)^¼ and slopes by its square, which must be the
exact ratios of standard deviations there. Brute force: quadrature of ∫g̃² and ∫|∇g̃|².
"""

import numpy as np
import pytest

from stylize.engine import gaussmath


def quadrature(f, half, n=601):
    axis = np.linspace(-half, half, n)
    h = axis[1] - axis[0]
    x = np.stack(np.meshgrid(axis, axis), -1)
    return float(np.sum(f(x)) * h * h)


def filtered_spreads(kernel_var, footprint_var):
    cov = np.eye(2) * kernel_var
    fp = np.eye(2) * footprint_var
    half = 10 * np.sqrt(kernel_var + footprint_var)
    height = quadrature(lambda x: gaussmath.filtered_gaussian(x, 1.0, (0, 0), cov, fp) ** 2,
                        half)
    slope = quadrature(lambda x: np.sum(
        gaussmath.filtered_gaussian_gradient(x, 1.0, (0, 0), cov, fp) ** 2, axis=-1), half)
    return np.sqrt(height), np.sqrt(slope)


@pytest.mark.parametrize(("kernel_var", "clamped", "wide"),
                         [(0.01, 0.14, 0.5), (0.04, 0.14, 3.0), (0.002, 0.05, 40.0)])
def test_contrast_factors_are_campbell_std_ratios(kernel_var, clamped, wide):
    narrow_h, narrow_s = filtered_spreads(kernel_var, clamped)
    wide_h, wide_s = filtered_spreads(kernel_var, wide)
    ratio = ((kernel_var + clamped) ** 2) / ((kernel_var + wide) ** 2)  # |Σk+Σc| / |Σk+ΣP|
    # Quadrature of smooth Gaussians on a 601² grid over ±10σ: error far below 1e-6.
    assert wide_h / narrow_h == pytest.approx(ratio**0.25, rel=1e-6)
    assert wide_s / narrow_s == pytest.approx(ratio**0.5, rel=1e-6)
