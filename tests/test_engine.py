"""The GPU engine against the float64 reference, brute-force filtering, finite differences,
and the far field. Tolerances are derived in the comments."""

from __future__ import annotations

import numpy as np
import pytest

from stylize import ControlMaps, load_preset
from stylize.engine.kernel_pack import analytic_mean
from stylize.engine.model import preset_from_dict
from stylize.engine.reference import evaluate_texture

from .helpers import rms

# float32 GPU vs float64 reference: each Gaussian's exponent carries a few ulps of relative
# error (|quadratic| ≤ 4.5² ≈ 20 inside the reach, ε32 = 6e-8 → ~1e-6 relative per term) and
# sums of ≤ a few hundred terms accumulate it: well under the 1e-4 of the peak allowed here.
REFERENCE_TOLERANCE = 1e-4

CASES = [
    ("hive", "analytic", (0.1, 0.2, 0.7, 0.6)),
    ("hive", "none", (0.1, 0.2, 0.7, 0.6)),
    ("fiber", "analytic", (-0.3, 0.1, 0.2, 0.5)),
    ("sparkles", "analytic", (0.0, 0.0, 1.0, 1.0)),
    ("leopard", "none", (2.0, 3.0, 2.5, 3.4)),
    ("terrazzo", "analytic", (0.0, 0.0, 4.0, 3.0)),
]


def relative_error(gpu: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(gpu - ref).max() / max(np.abs(ref).max(), 1e-12))


@pytest.mark.parametrize(("name", "filter_", "uv"), CASES)
def test_gpu_matches_float64_reference(renderer, name, filter_, uv):
    preset = load_preset(name)
    size = (24, 18)
    gpu = renderer.render_texture(preset, size=size, uv=uv, filter=filter_)
    ref = evaluate_texture(preset, size, uv=uv, filter=filter_)
    assert relative_error(gpu.height, ref["height"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.albedo, ref["albedo"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.dhdu, ref["dhdu"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.dhdv, ref["dhdv"]) < REFERENCE_TOLERANCE


@pytest.mark.parametrize("culling", [False, True])
def test_windows_of_several_128_impulse_chunks_match_the_reference(renderer, culling):
    # lcsn_evaluate tests a window's impulses 128 at a time and then evaluates the ones it
    # marked. 13 impulses per cell with a kernel scaled to reach up to 1.95 cells make windows
    # of 5x5 to 6x6 cells, 325 to 468 impulses: several chunks, with cells split across chunk
    # boundaries and whole cells skipped across them when culling. Same tolerance as above.
    data = load_preset("sparkles").to_dict()
    data.update(impulses_per_cell=13, density=0.6, scale=2.2, scale_randomness=0.3)
    preset = preset_from_dict(data)
    size, uv = (16, 12), (0.05, 0.1, 0.45, 0.4)
    gpu = renderer.render_texture(preset, size=size, uv=uv, filter="analytic", culling=culling)
    ref = evaluate_texture(preset, size, uv=uv, filter="analytic", culling=culling)
    assert relative_error(gpu.height, ref["height"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.albedo, ref["albedo"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.dhdu, ref["dhdu"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.dhdv, ref["dhdv"]) < REFERENCE_TOLERANCE


def test_reference_match_with_control_maps(renderer):
    preset = load_preset("fiber")
    size = (20, 16)
    rng = np.random.default_rng(4)
    controls = ControlMaps(
        rotation=rng.uniform(-1.5, 1.5, (7, 9)).astype(np.float32),
        scale=rng.uniform(0.6, 1.5, (7, 9)).astype(np.float32),
        density=rng.uniform(0.0, 1.0, (7, 9)).astype(np.float32),
        randomness=rng.uniform(0.0, 0.3, (7, 9)).astype(np.float32),
        color=rng.uniform(0.2, 1.0, (7, 9, 3)).astype(np.float32),
        jitter=rng.uniform(0.0, 1.0, (7, 9)).astype(np.float32),
    )
    uv = (0.2, 0.1, 0.9, 0.6)
    gpu = renderer.render_texture(preset, size=size, uv=uv, controls=controls)
    ref = evaluate_texture(preset, size, uv=uv, controls=controls)
    assert relative_error(gpu.height, ref["height"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.albedo, ref["albedo"]) < REFERENCE_TOLERANCE
    assert relative_error(gpu.dhdu, ref["dhdu"]) < REFERENCE_TOLERANCE


def test_pavie_parameterization_is_the_same_function(renderer):
    # Same Gaussians through the homogeneous 3x3 form: only float32 rounding differs.
    preset = load_preset("sparkles")
    ours = renderer.render_texture(preset, size=(32, 32), filter="none")
    pavie = renderer.render_texture(preset, size=(32, 32), filter="none",
                                    parameterization="pavie")
    assert relative_error(pavie.height, ours.height) < REFERENCE_TOLERANCE
    assert relative_error(pavie.dhdu, ours.dhdu) < REFERENCE_TOLERANCE


@pytest.mark.parametrize("name", ["hive", "fiber", "sparkles"])
def test_culling_changes_nothing_visible(renderer, name):
    # Culling drops only Gaussians beyond 4.5σ of the (filtered) spot: each is below
    # exp(-10.125) = 4e-5 of its amplitude, and few such tails overlap a pixel; the test asks
    # for 1e-3 of the peak.
    preset = load_preset(name)
    on = renderer.render_texture(preset, size=(64, 64), culling=True)
    off = renderer.render_texture(preset, size=(64, 64), culling=False)
    peak = np.abs(off.height).max()
    assert np.abs(on.height - off.height).max() < 1e-3 * peak


# Supersampled reference (Renderer.render_texture_reference, docs/MATH.md): render
# 8x larger with point sampling, then a Gaussian of σ = 4 large pixels (= the 0.5-pixel
# footprint) centred on each small pixel. The window is chosen so the 8x image is itself well
# sampled (the thinnest Gaussian, σ = 0.012 cells, spans ~1 large pixel) while the small image
# is not (0.12 of its pixel), so point sampling aliases badly and the comparison is meaningful.


@pytest.mark.parametrize("name", ["fiber", "sparkles"])
def test_analytic_filter_matches_supersampled_reference(renderer, name):
    preset = load_preset(name)
    small = 32
    pixel_uv = 0.1 / preset.frequency  # 0.1 cells per small pixel
    u0, v0 = 0.3, 0.2
    uv = (u0, v0, u0 + small * pixel_uv, v0 + small * pixel_uv)
    analytic = renderer.render_texture(preset, size=(small, small), uv=uv)
    point = renderer.render_texture(preset, size=(small, small), uv=uv, filter="none")
    brute = renderer.render_texture_reference(preset, size=(small, small), uv=uv, factor=8)
    for channel in ("height", "dhdu", "dhdv"):
        reference = getattr(brute, channel)
        spread = float(np.std(reference))
        error_analytic = rms(getattr(analytic, channel) - reference)
        error_point = rms(getattr(point, channel) - reference)
        # Residual error: the reference's own quadrature of the footprint (8 samples per σ of
        # 4 on a signal whose thinnest Gaussian spans ~1 large pixel: aliasing of its highest
        # frequencies dominates, measured 1e-4 of the spread for heights and 1e-3 for slopes,
        # which differentiate and so amplify them) and the 6σ cut of its weights (2e-9).
        # 0.5% of the signal's spread leaves room for both.
        assert error_analytic < 0.005 * spread, (channel, error_analytic, spread)
        # Point sampling is a different image altogether at this scale (error ~ the spread).
        assert error_point > 100 * error_analytic, (channel, error_point, error_analytic)
    assert rms(analytic.albedo - brute.albedo) < 0.005 * np.std(brute.albedo)


def test_slopes_match_finite_differences_of_the_height(renderer):
    # Point-sampled at 0.002 cells per pixel: central differences err by Δ²/6·h''' ≈ 1e-4 of
    # the slope scale for σ ≥ 0.05 cells, and float32 heights add ε·h/(2Δu) ≈ 1e-5 of it.
    preset = load_preset("hive")
    n = 64
    step = 0.002 / preset.frequency
    uv = (0.41, 0.37, 0.41 + n * step, 0.37 + n * step)
    r = renderer.render_texture(preset, size=(n, n), uv=uv, filter="none")
    fd_u = (r.height[:, 2:] - r.height[:, :-2]) / (2 * step)
    fd_v = (r.height[2:, :] - r.height[:-2, :]) / (2 * step)
    scale = max(np.abs(r.dhdu).max(), np.abs(r.dhdv).max())
    assert scale > 0
    assert np.abs(fd_u - r.dhdu[:, 1:-1]).max() < 1e-3 * scale
    assert np.abs(fd_v - r.dhdv[1:-1, :]).max() < 1e-3 * scale


def test_no_seams_at_cell_borders(renderer):
    # Across every pair of neighbouring pixels the height changes as its slope says; a seam
    # would be a jump with no slope behind it. The window straddles cell borders at u = 1/8 and
    # v = 1/8. What remains: the trapezoid rule's error, Δ³/12 times the third derivative (1e-6
    # of the peak at 0.001 cells per pixel), and spots cut at 4.5σ where a pixel's window ends,
    # each at most exp(-4.5²/2)·|λ|·w_max; two such tails may meet, hence the factor 2.
    from stylize.engine.model import REACH_SIGMAS

    preset = load_preset("fiber")
    n = 96
    step = 0.001 / preset.frequency
    u0 = 1.0 / preset.frequency - n / 2 * step
    uv = (u0, u0, u0 + n * step, u0 + n * step)
    r = renderer.render_texture(preset, size=(n, n), uv=uv, filter="none")
    jump_u = r.height[:, 1:] - r.height[:, :-1] - 0.5 * step * (r.dhdu[:, 1:] + r.dhdu[:, :-1])
    jump_v = r.height[1:, :] - r.height[:-1, :] - 0.5 * step * (r.dhdv[1:, :] + r.dhdv[:-1, :])
    peak = np.abs(r.height).max()
    largest_tail = np.exp(-0.5 * REACH_SIGMAS**2) * max(abs(g.amplitude) for g in preset.kernel)
    tolerance = 2 * largest_tail * max(np.abs(preset.weights)) + 1e-6 * peak
    assert np.abs(jump_u).max() < tolerance
    assert np.abs(jump_v).max() < tolerance


@pytest.mark.parametrize("span", [40.0, 200.0, 5000.0])
def test_far_field_converges_to_the_analytic_mean(renderer, span):
    # Footprints of 0.6 to 80 cells: far beyond the window (σ_c = 0.375 cells). The result
    # must stay at the analytic mean ρ E[w] E[s²] Σ λ 2π√|Σ| instead of darkening as missing
    # cells would make it. The pixel mean's spread is the residual std over √pixels.
    preset = load_preset("sparkles")
    size = (48, 48)
    r = renderer.render_texture(preset, size=size, uv=(0.0, 0.0, span, span))
    mean_height, mean_albedo = analytic_mean(preset)
    assert abs(r.height.mean() - mean_height) < 0.03 * mean_height
    assert np.all(np.abs(r.albedo.mean(axis=(0, 1)) - mean_albedo) < 0.03 * mean_albedo + 1e-4)
    assert r.height.std() < 0.35 * mean_height


def test_far_field_contrast_falls_with_the_footprint(renderer):
    preset = load_preset("hive")
    spreads = [renderer.render_texture(preset, size=(48, 48), uv=(0, 0, s, s)).height.std()
               for s in (2.0, 8.0, 32.0, 128.0)]
    assert all(a > b for a, b in zip(spreads, spreads[1:], strict=False)), spreads


def test_mean_scales_with_density(renderer):
    # 400 cells x 10 impulses: the image mean's relative error is ~1/sqrt(4000 spots) ≈ 1.6%.
    preset = load_preset("sparkles")
    half = load_preset("sparkles", ["density=0.175"])
    size, uv = (160, 160), (0.0, 0.0, 20 / 6, 20 / 6)
    full = renderer.render_texture(preset, size=size, uv=uv).height.mean()
    low = renderer.render_texture(half, size=size, uv=uv).height.mean()
    assert low / full == pytest.approx(0.5, rel=0.1)
    mean_height, _ = analytic_mean(preset)
    assert full == pytest.approx(mean_height, rel=0.1)


def test_same_seed_same_bytes_other_seed_other_image(renderer):
    preset = load_preset("terrazzo")
    a = renderer.render_texture(preset, size=(40, 40))
    b = renderer.render_texture(preset, size=(40, 40))
    c = renderer.render_texture(load_preset("terrazzo", ["seed=22"]), size=(40, 40))
    assert a.albedo.tobytes() == b.albedo.tobytes()
    assert a.height.tobytes() == b.height.tobytes()
    assert rms(a.height - c.height) > 0.3 * a.height.std()


def reach_in_pixels(preset, size, uv=(0.0, 0.0, 1.0, 1.0)) -> int:
    """How far (pixels along u) a filtered spot of ``preset`` can reach from its impulse:
    s_max·max_j(|μ_j| + 4.5σ_j) + 4.5σ_P (lcsn.glsl's window bound), plus the impulse's own
    cell, since a control map is read at the impulse and the impulse may sit anywhere in it."""
    from stylize.engine.kernel_pack import pack_kernel
    from stylize.engine.model import REACH_SIGMAS

    cells_per_pixel = (uv[2] - uv[0]) * preset.frequency / size[0]
    footprint_sigma = 0.5 * cells_per_pixel
    s_max = preset.scale * 2.0**preset.scale_randomness
    reach = s_max * pack_kernel(preset).kernel_reach + REACH_SIGMAS * footprint_sigma
    return int(np.ceil((reach + 1.0) / cells_per_pixel))


def _halves(shape, left, right):
    out = np.full(shape, left, dtype=np.float32)
    out[:, shape[1] // 2 :] = right
    return out


def test_density_map_switches_impulses_off_where_it_says(renderer):
    preset = load_preset("sparkles")
    size = (64, 32)
    controls = ControlMaps(density=_halves((8, 16), 0.0, 1.0))
    r = renderer.render_texture(preset, size=size, controls=controls)
    # Beyond a spot's reach from the border (plus a cell: the map is read at the impulse and
    # the border cell's impulses may sit anywhere in it), the left half has no spot at all.
    reach_px = reach_in_pixels(preset, size)
    assert reach_px < size[0] // 2
    left = r.height[:, : size[0] // 2 - reach_px]
    assert np.all(left == 0.0)
    assert r.height[:, size[0] // 2 :].mean() > 0.5 * analytic_mean(preset)[0]


def test_rotation_and_color_maps_act_where_they_say(renderer):
    preset = load_preset("fiber")
    size = (64, 32)
    rotation = _halves((4, 8), 0.0, 1.2)
    color = np.ones((4, 8, 3), dtype=np.float32)
    color[:, 4:] = (1.0, 0.2, 0.2)
    r = renderer.render_texture(preset, size=size,
                                controls=ControlMaps(rotation=rotation, color=color))
    plain = renderer.render_texture(preset, size=size)
    turned = renderer.render_texture(load_preset("fiber", [f"rotation={0.5 + 1.2}"]), size=size)
    tinted_preset = load_preset("fiber", ["kernel.1.color=[0.55,0.14,0.18]",
                                          "color=[0.25,0.09,0.14]", f"rotation={0.5 + 1.2}"])
    tinted = renderer.render_texture(tinted_preset, size=size)
    reach_px = reach_in_pixels(preset, size)
    assert reach_px < size[0] // 2
    inner_left = slice(0, size[0] // 2 - reach_px)
    inner_right = slice(size[0] // 2 + reach_px, size[0])
    np.testing.assert_allclose(r.height[:, inner_left], plain.height[:, inner_left], atol=1e-5)
    np.testing.assert_allclose(r.height[:, inner_right], turned.height[:, inner_right],
                               atol=1e-5)
    np.testing.assert_allclose(r.albedo[:, inner_right], tinted.albedo[:, inner_right],
                               atol=1e-4)


def test_control_maps_are_validated(renderer):
    from stylize.base.errors import StylizeError

    preset = load_preset("hive")
    bad = [
        ControlMaps(jitter=np.full((2, 2), 1.5, np.float32)),  # impulses would leave cells
        ControlMaps(scale=np.zeros((2, 2), np.float32)),
        ControlMaps(density=np.full((2, 2), np.nan, np.float32)),
        ControlMaps(rotation=np.zeros((2, 2), np.float32), scale=np.ones((3, 3), np.float32)),
    ]
    for controls in bad:
        with pytest.raises(StylizeError, match="control map"):
            renderer.render_texture(preset, size=(8, 8), controls=controls)
