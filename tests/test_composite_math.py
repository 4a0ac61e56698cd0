"""The joint filter of composite textures: the mask's filtered second moment and the expected
transfer functions against brute force, in float64 and on the GPU, and the composite against
an 8 x 8 supersampled reference. Tolerances are derived in the comments."""

from __future__ import annotations

import numpy as np
import pytest

from stylize import load_preset
from stylize.engine.composite import Transfer, expected_transfer, mask_moments, normal_pdf
from stylize.engine.composite_render import render_composite, render_composite_reference
from stylize.engine.model import preset_from_dict
from stylize.engine.reference import evaluate, texture_points


def black_and_white(name: str, mask: dict):
    """The preset's spot noise as the mask between black and white: the albedo is the layer's
    weight, the quantity the filters disagree on."""
    data = load_preset(name).to_dict()
    data.pop("composite", None)
    data["composite"] = {"layers": [{"color": [0.0, 0.0, 0.0]},
                                    {"color": [1.0, 1.0, 1.0], "mask": mask}]}
    return preset_from_dict(data)


# Gauss-Hermite rule for E over N(0, 1) in each axis: 40 nodes integrate polynomials to degree
# 79; h² under a footprint as wide as a Gaussian of the kernel is smooth on that scale.
_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(40)
_WEIGHTS = _WEIGHTS / _WEIGHTS.sum()


@pytest.mark.slow
@pytest.mark.parametrize(("name", "sigma"), [("cobblestones", (0.05, 0.08)),
                                             ("leopard", (0.03, 0.03)),
                                             ("hive", (0.12, 0.04))])
def test_filtered_second_moment_against_brute_force(name, sigma):
    # E_P[h] and E_P[h²] in closed form (products of Gaussians filtered by Eq. 6) against the
    # point-sampled float64 noise integrated over the footprint N(p, Σ_P) by the tensor
    # Hermite rule. Both are float64; the quadrature's error on these smooth integrands is
    # far below 1e-6 of h²'s scale.
    preset = load_preset(name)
    footprint = np.diag(np.square(sigma))
    rng = np.random.default_rng(1)
    points = rng.uniform(1.0, 4.0, (6, 2))
    mean, second = mask_moments(preset, points, footprint)
    zx, zy = np.meshgrid(_NODES, _NODES)
    w = np.outer(_WEIGHTS, _WEIGHTS).ravel()
    for point, m1, m2 in zip(points, mean, second, strict=True):
        samples = point + np.stack([zx.ravel() * sigma[0], zy.ravel() * sigma[1]], -1)
        h = evaluate(preset, samples, culling=False)["height"]
        scale = max(float(np.max(h * h)), 1e-3)
        assert abs(m1 - np.sum(w * h)) < 1e-6 * np.sqrt(scale)
        assert abs(m2 - np.sum(w * h * h)) < 1e-6 * scale
        assert m2 - m1 * m1 >= -1e-12  # a variance


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cobblestones", "leopard"])
def test_gpu_mask_variance_matches_float64(renderer, name):
    # Footprints inside the far field's limit (no clamping), so the GPU's variance is the
    # window's E_P[h²] - E_P[h]², against the float64 closed form, which culls nothing. The
    # GPU drops Gaussians beyond 4.5σ of the filtered support (each under e^-10.125 = 4e-5 of
    # its amplitude; a dozen at most reach that far here): 5e-4 on the mean. In the variance
    # the culled tails, nearly constant over a footprint, cancel, leaving float32's error:
    # each of the ~100 terms carries a relative error of a few 1e-7 (exponent up to 20,
    # ε = 6e-8), cancelling down from E_P[h²] ~ h_max²: 1e-5 of h_max² absolute.
    preset = black_and_white(name, {"transfer": "threshold", "at": 0.4})
    size, uv = (12, 10), (0.3, 0.2, 0.3 + 12 * 0.004, 0.2 + 10 * 0.006)
    gpu = render_composite(renderer, preset, size, uv)
    points, footprints = texture_points(size, uv, preset.frequency)
    footprint = np.array([[footprints[0, 0, 0], 0.0], [0.0, footprints[0, 0, 2]]])
    mean, second = mask_moments(preset, points.reshape(-1, 2), footprint)
    variance = (second - mean * mean).reshape(size[1], size[0])
    scale = float(np.max(second))
    assert np.abs(gpu.height - mean.reshape(size[1], size[0])).max() < 5e-4
    assert np.abs(gpu.mask_variance - variance).max() < 1e-5 * scale
    assert variance.max() > 1e-3 * scale  # the test sees a variance, not only zeros


TRANSFERS = [Transfer("threshold", (0.4, 0.4)), Transfer("threshold", (0.4, 0.4), below=True),
             Transfer("smoothstep", (0.3, 0.6)), Transfer("smoothstep", (0.6, 0.3))]


@pytest.mark.parametrize("transfer", TRANSFERS)
def test_expected_transfer_against_quadrature(transfer):
    # E[T(X)], X ~ N(μ, σ²), against the midpoint rule on 40001 points over ±10σ: T is
    # bounded by 1 and at most one jump inside, so the rule is within 2 steps' weight,
    # 2 · 20σ/40000 · max φ/σ = 4e-4 at worst for the threshold, far less for the smoothstep.
    # σ spans both branches of the smoothstep (closed form up to τ = ½, quadrature above).
    means = np.linspace(-0.5, 1.5, 21)
    for sigma in (1e-3, 0.03, 0.1, 0.2, 0.5, 2.0):
        z = np.linspace(-10, 10, 40001)
        dz = z[1] - z[0]
        weights = normal_pdf(z) * dz
        brute = np.array([np.sum(weights * transfer(m + sigma * z)) for m in means])
        bound = 5e-4 if transfer.kind == "threshold" else 1e-6
        assert np.abs(expected_transfer(transfer, means, sigma * sigma) - brute).max() < bound
    # No variance: the transfer itself.
    np.testing.assert_array_equal(expected_transfer(transfer, means, 0.0), transfer(means))


@pytest.mark.slow
@pytest.mark.parametrize("mask", [{"transfer": "threshold", "at": 0.45},
                                  {"transfer": "smoothstep", "edges": [0.35, 0.6]},
                                  {"transfer": "smoothstep", "edges": [0.6, 0.35]}])
def test_gpu_expected_transfer_matches_float64(renderer, mask):
    # The GPU's weight against the float64 expectation at the GPU's own mean and variance:
    # erf (Abramowitz and Stegun 7.1.26) within 1.5e-7, float32 arithmetic in the closed form's
    # terms (coefficients up to 3 (1 + 6τ)² for τ ≤ ½, ~50, times ε = 6e-8): 1e-5. The
    # Gaussian model alone, without the bias the joint filter then subtracts.
    preset = black_and_white("cobblestones", mask)
    size, uv = (16, 12), (0.0, 0.0, 1.3, 0.9)
    gpu = render_composite(renderer, preset, size, uv, bias=False)
    from stylize.engine.composite import parse_composite

    transfer = parse_composite(preset.extra["composite"]).layers[1].transfer
    expected = expected_transfer(transfer, gpu.height.astype(np.float64),
                                 gpu.mask_variance.astype(np.float64))
    assert np.abs(gpu.weight - expected).max() < 1e-5
    assert np.abs(gpu.albedo[..., 0] - expected).max() < 1e-5
    assert 0.05 < float(np.mean(gpu.weight)) < 0.95  # both layers show


def relative_rmse(image: np.ndarray, reference: np.ndarray) -> float:
    return float(np.sqrt(np.mean((image - reference) ** 2) / np.mean(reference**2)))


@pytest.mark.slow
@pytest.mark.parametrize("width", [0.5, 2.0, 6.0])
def test_joint_filter_against_the_supersampled_reference(renderer, width):
    # A threshold of the cobblestones' height between black and white, zoomed out from 2 to 24
    # pixels a cell, against 8 x 8 samples a pixel with the same Gaussian pixel filter. Point
    # sampling aliases, the paper's filter (threshold of the filtered mask) keeps a crisp,
    # wrong partition far away, and the joint filter must be within half the paper's error and
    # a quarter of point sampling's (measured: 0.12-0.2 and 0.09-0.2 of them).
    preset = black_and_white("cobblestones", {"transfer": "threshold", "at": 0.5})
    size, uv = (24, 24), (0.1, 0.2, 0.1 + width, 0.2 + width)
    reference = render_composite_reference(renderer, preset, size, uv).albedo[..., 0]
    point = render_composite(renderer, preset, size, uv, filter="none").albedo[..., 0]
    layers = render_composite(renderer, preset, size, uv, hierarchy="layers").albedo[..., 0]
    joint = render_composite(renderer, preset, size, uv).albedo[..., 0]
    errors = {name: relative_rmse(image, reference)
              for name, image in (("point", point), ("layers", layers), ("joint", joint))}
    print(f"width {width}: " + ", ".join(f"{k} {v:.4f}" for k, v in errors.items()))
    assert errors["joint"] <= 0.5 * errors["layers"]
    assert errors["joint"] <= 0.25 * errors["point"]


@pytest.mark.slow
def test_far_field_weights_tend_to_the_plane_average(renderer):
    # Footprints thousands of cells wide: the far field's contrast is below 10⁻³, every pixel
    # takes the weight measured over the plane (float32 of the same number), and that number
    # is the average of the supersampled reference over a 64-cell-wide window within the
    # sampling error of both (16384 points and 64² pixels x 64 samples of a pattern correlated
    # over a cell: a few 10⁻³; bound 0.02).
    from stylize.engine.composite import parse_composite, stationary_weights

    preset = black_and_white("cobblestones", {"transfer": "threshold", "at": 0.5})
    plane = stationary_weights(preset, parse_composite(preset.extra["composite"]))[1]
    far = render_composite(renderer, preset, (8, 8), (0.0, 0.0, 4000.0, 4000.0))
    np.testing.assert_allclose(far.weight, plane, atol=1e-6)
    reference = render_composite_reference(renderer, preset, (64, 64), (0.0, 0.0, 10.7, 10.7),
                                           factor=4)
    assert abs(float(reference.weight.mean()) - plane) < 0.02


@pytest.mark.slow
def test_mask_footprint_limit_keeps_the_gathered_count_under_the_cap():
    """composite.mask_footprint_limit against a count of the Gaussians the mask's window
    gathers (composite_mask.glsl's test: a Gaussian j of a spot of scale s, mean μ, is kept
    where |μ - p|² <= (4.5 σ_j s)² + R², R = 4.5 σ_c) at 400 random points of leopard fur with
    a mesh's filter_reach 4, where the cap binds. The expected count is E = (√132 - 2)² ≈ 90
    at the limit (E + 4√E = 128) for spots of the largest scale. Spots are smaller on average
    (scale randomness 0.25: E[s²]/s_max² = 0.72 on the kernel's part of the area, the
    footprint's part is the same for all), so the mean count is below E: measured 88.7
    against 90.0, held within (0.85 E, E]. 99 % of points stay within the cap (measured 107,
    at most 114)."""
    from stylize.engine.composite import MAX_MASK_TERMS, mask_footprint_limit
    from stylize.engine.model import REACH_SIGMAS
    from stylize.engine.reference import spots as reference_spots
    from stylize.mesh.moments import spot_gaussians

    preset = load_preset("leopard_fur", ["filter_reach=4"])
    reach2 = REACH_SIGMAS**2 * mask_footprint_limit(preset)
    assert reach2 < preset.filter_reach**2  # the cap binds
    found = reference_spots(preset, (0, 0), (40, 40))
    means, sigma2 = [], []
    for spot, scale in zip(spot_gaussians(preset, found), found["scale"], strict=True):
        for (_, mean, _), g in zip(spot, preset.kernel, strict=True):
            means.append(mean)
            sigma2.append((REACH_SIGMAS * scale) ** 2
                          * float(np.linalg.eigvalsh(g.covariance()).max()))
    means, sigma2 = np.array(means), np.array(sigma2)
    points = np.random.default_rng(3).uniform(10.0, 30.0, (400, 2))
    distance2 = np.sum((means[None] - points[:, None]) ** 2, axis=-1)
    counts = np.sum(distance2 <= sigma2[None] + reach2, axis=1)
    expected = (np.sqrt(MAX_MASK_TERMS + 4.0) - 2.0) ** 2
    assert 0.85 * expected < counts.mean() <= expected
    assert np.quantile(counts, 0.99) <= MAX_MASK_TERMS
