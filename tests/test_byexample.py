"""The by-example noise (Heitz and Neyret 2018): its tables in float64, the GPU against the
float64 reference, the exemplar's histogram kept and no repetition. Tolerances are derived in
the comments."""

from __future__ import annotations

import numpy as np
import pytest

from stylize import load_preset
from stylize.engine import byexample
from stylize.engine.composite_render import render_composite
from stylize.engine.model import preset_from_dict

EXEMPLARS = ("moss", "gravel", "fur_light", "rust")


def exemplar_only(name: str, tiles: float = 1.0, seed: int = 9):
    """A composite that shows the by-example layer alone: a second layer whose threshold the
    mask never reaches (its weight is exactly 0, Φ of -10³/σ or a point test)."""
    data = load_preset("hive").to_dict()
    data["composite"] = {"layers": [
        {"exemplar": name, "tiles": tiles, "seed": seed},
        {"color": [1.0, 0.0, 0.0], "mask": {"transfer": "threshold", "at": 1000.0}}]}
    return preset_from_dict(data)


def pixel_centres(size, uv):
    (width, height), (u0, v0, u1, v1) = size, uv
    cols = u0 + (np.arange(width) + 0.5) * (u1 - u0) / width
    rows = v0 + (np.arange(height) + 0.5) * (v1 - v0) / height
    return np.stack(np.meshgrid(cols, rows), -1).reshape(-1, 2)


@pytest.mark.parametrize("name", byexample.exemplar_names())
def test_gaussianization_and_inverse_table_round_trip(name):
    tables = byexample.bundled_tables(name)
    values = tables.decorrelated(byexample.load_exemplar(name).reshape(-1, 3))
    gaussian = tables.mips[0].reshape(-1, 3)
    # The Gaussianized histogram is the sampled N(½, 1/36): ranks (r + ½)/n through Φ⁻¹, whose
    # sample mean is ½ exactly by symmetry and whose std falls short of ⅙ by the tails' cut
    # (under 0.1 % for n = 65536).
    np.testing.assert_allclose(gaussian.mean(axis=0), 0.5, atol=1e-12)
    np.testing.assert_allclose(gaussian.std(axis=0), 1 / 6, rtol=1e-3)
    # Level 0's table read back at each texel's Gaussianized value gives its value again, to
    # within one step of the table (linear interpolation between two values of a monotone
    # function is within their difference of it), wherever x lies between the first and last
    # entries; beyond them (the outer 0.14 % of ranks, |z| > 2.99) the table clamps.
    back = byexample.lut_lookup(tables, gaussian, np.zeros(len(gaussian)))
    lut = tables.lut[0]
    step = np.diff(lut, axis=0)
    x = (np.arange(byexample.LUT_SIZE) + 0.5) / byexample.LUT_SIZE
    inside = (gaussian > x[0]) & (gaussian < x[-1])
    for c in range(3):
        index = np.clip(np.searchsorted(x, gaussian[inside[:, c], c]) - 1, 0, len(step) - 1)
        error = np.abs(back[inside[:, c], c] - values[inside[:, c], c])
        assert np.all(error <= np.abs(step[index, c]) + 1e-12)
        assert inside[:, c].mean() > 0.997
    # The table is monotone, as an inverse CDF must be.
    assert np.all(step >= -1e-12)


def test_prefiltered_tables_tend_to_the_exemplar_mean():
    # Row l holds E[T⁻¹(x + √v_l Z)]; at the 1x1 level the value is the mean of the Gaussianized
    # exemplar (½) and v_l all of its variance, so the row at ½ is E[T⁻¹(½ + Z/6)], the mean of
    # the exemplar's values up to the 32-node quadrature of a function with kinks where the
    # tails clamp: 1e-3 of the exemplar's colour range, in RGB.
    for name in EXEMPLARS:
        tables = byexample.bundled_tables(name)
        top = byexample.lut_lookup(tables, np.full((1, 3), tables.mips[-1][0, 0]),
                                   np.array([tables.levels - 1.0]))
        rgb = byexample.load_exemplar(name).reshape(-1, 3)
        assert np.abs(tables.rgb(top[0]) - rgb.mean(axis=0)).max() <= 1e-3 * np.ptp(rgb)


@pytest.mark.parametrize(("name", "filter_", "uv"), [
    ("moss", "none", (0.3, 0.2, 0.3 + 24 / 256, 0.2 + 18 / 256)),
    ("rust", "none", (0.1, 0.2, 3.1, 2.45)),
    ("fur_light", "analytic", (0.1, 0.2, 3.1, 2.45)),
    ("gravel", "analytic", (-2.0, 1.0, 9.0, 4.0)),
    ("grass", "analytic", (0.0, 0.0, 0.3, 4.0)),
])
def test_gpu_matches_the_float64_reference(renderer, name, filter_, uv):
    # The GPU reads float32 copies of the float64 tables (relative error 6e-8) and rounds texel
    # coordinates uv·256 (uv below 10) to float32, off by up to 10·256·6e-8 = 1.5e-4 texel:
    # times a Gaussianized texel-to-texel difference under 1 and an inverse-table slope under
    # ½ (the exemplars' decorrelated ranges are under 0.5 per unit of x), 1e-4 of the colour.
    size = (24, 18)
    preset = exemplar_only(name)
    gpu = render_composite(renderer, preset, size, uv, filter=filter_).albedo
    points = pixel_centres(size, uv)
    tables = byexample.bundled_tables(name)
    if filter_ == "analytic":
        texels = [(uv[2] - uv[0]) / size[0] * tables.size, (uv[3] - uv[1]) / size[1] * tables.size]
        ref = byexample.evaluate_filtered(tables, points, 9, *texels)
    else:
        ref = byexample.evaluate(tables, points, 9)
    ref = ref.reshape(size[1], size[0], 3)
    assert np.abs(gpu - ref).max() < 1e-4


def wasserstein(a: np.ndarray, b: np.ndarray) -> float:
    """1-D Wasserstein distance of two samples: the mean gap between their quantiles."""
    q = (np.arange(1000) + 0.5) / 1000
    return float(np.mean(np.abs(np.quantile(a, q) - np.quantile(b, q))))


@pytest.mark.parametrize("name", EXEMPLARS)
def test_the_histogram_of_the_exemplar_is_kept(renderer, name):
    # 256² pixels, two texels a pixel, pixel centres on texel centres (u0 = -½ texel) and the
    # patch offsets whole texels: every sample reads exemplar texels, blended by the triangle
    # weights. Over 2 x 2 exemplar widths (about 50 vertices of the triangle grid, each a
    # random patch) the per-channel mean and std stay within 5 % of the exemplar's (measured:
    # under 3.5 %, most for rust, whose blotches are large against a patch); the 1-D
    # Wasserstein distance is reported in units of the exemplar's std.
    side = 256
    half = 0.5 / side
    uv = (-half, -half, 2.0 - half, 2.0 - half)
    rgb = render_composite(renderer, exemplar_only(name, seed=3), (side, side), uv,
                           filter="none").albedo.reshape(-1, 3).astype(np.float64)
    exemplar = byexample.load_exemplar(name).reshape(-1, 3)
    mean, std = exemplar.mean(axis=0), exemplar.std(axis=0)
    np.testing.assert_allclose(rgb.mean(axis=0), mean, rtol=0.05)
    np.testing.assert_allclose(rgb.std(axis=0), std, rtol=0.05)
    distances = [wasserstein(rgb[:, c], exemplar[:, c]) / std[c] for c in range(3)]
    print(f"{name}: mean {rgb.mean(axis=0) / mean - 1} std {rgb.std(axis=0) / std - 1} "
          f"W1/std {np.round(distances, 4)}")
    assert max(distances) < 0.15  # measured: at most 0.09 (rust)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).mean() / np.sqrt((a * a).mean() * (b * b).mean()))


def test_no_repetition_at_the_exemplar_period(renderer):
    # One texel a pixel over 2 x 2 exemplar periods. Tiling the exemplar correlates each pixel
    # with the one a period away perfectly (1). Here a pixel a period away lies in another
    # patch of the triangle grid, whose offset is independent: what is left is the estimate's
    # sampling noise, ~1/85 for 256² pixels of gravel (its values decorrelate within ~3
    # texels, so about 85² independent ones); bound 0.15, far from a repetition's 1.
    side = 512
    luminance = render_composite(renderer, exemplar_only("gravel", seed=5), (side, side),
                                 (0.0, 0.0, 2.0, 2.0), filter="none").albedo[..., 1]
    across = correlation(luminance[:, :256], luminance[:, 256:])
    down = correlation(luminance[:256], luminance[256:])
    tiled = np.tile(byexample.load_exemplar("gravel")[..., 1], (2, 2))
    print(f"correlation at the period: {across:.4f} across, {down:.4f} down "
          f"(tiled exemplar: {correlation(tiled[:, :256], tiled[:, 256:]):.3f})")
    assert abs(across) < 0.15 and abs(down) < 0.15
