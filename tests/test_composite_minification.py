"""Every bundled composite at strong minification, 24 texture periods (24 units of uv) across
96 pixels, against the 8 x 8 supersampled reference: the joint filter's error must be at most
0.2x point sampling's in each channel, and panning must not make it shimmer
(docs/composites.md, "Strong minification")."""

from __future__ import annotations

import numpy as np
import pytest

from stylize import load_preset
from stylize.engine.composite import mask_footprint_limit, parse_composite, stationary_weights
from stylize.engine.composite_render import render_composite, render_composite_reference
from stylize.engine.presets import bundled_preset_names

COMPOSITES = [name for name in bundled_preset_names()
              if "composite" in load_preset(name).extra]
SIZE, SPAN = (96, 96), 24.0


def channel_rmse(image: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((image - reference) ** 2, axis=(0, 1)))


def test_the_remade_textures_are_measured():
    # The remade textures are composites too, so the measure below covers them.
    assert {"cobblestones", "leopard_fur", "rust_metal", "bubbles", "leopard", "terrazzo",
            "weave"} <= set(COMPOSITES)


@pytest.mark.slow
@pytest.mark.parametrize("name", COMPOSITES)
def test_joint_filter_within_a_fifth_of_point_sampling(renderer, name):
    # 2 to 10 cells a pixel: point sampling aliases to noise of about the texture's spread
    # (0.03-0.25 here), while the joint filter is left with its Gaussian model's error and the
    # reference's own sampling (64 samples a pixel of a pattern uncorrelated beyond a cell: a
    # few 10⁻³). Measured 0.02-0.10x; bound 0.2x.
    preset = load_preset(name)
    uv = (0.1, 0.2, 0.1 + SPAN, 0.2 + SPAN)
    reference = render_composite_reference(renderer, preset, SIZE, uv).albedo
    point_image = render_composite(renderer, preset, SIZE, uv, filter="none").albedo
    point = channel_rmse(point_image, reference)
    joint = render_composite(renderer, preset, SIZE, uv).albedo
    ratio = channel_rmse(joint, reference) / point
    assert np.all(ratio <= 0.2), (name, ratio)
    # No shimmer: a pan by half a pixel changes a filtered image only by what its content
    # holds at that scale (the reference's change), while point sampling jumps to other
    # aliases (a change of about the spread). The joint filter's change beyond the
    # reference's must stay within the same fifth of point sampling's (measured: -0.01 to
    # 0.06 of it).
    shift = 0.5 * SPAN / SIZE[0]
    panned_uv = (uv[0] + shift, uv[1], uv[2] + shift, uv[3])
    change = channel_rmse(render_composite(renderer, preset, SIZE, panned_uv).albedo, joint)
    reference_change = channel_rmse(
        render_composite_reference(renderer, preset, SIZE, panned_uv).albedo, reference)
    point_change = channel_rmse(
        render_composite(renderer, preset, SIZE, panned_uv, filter="none").albedo, point_image)
    assert np.all(change - reference_change <= 0.2 * point_change), (
        name, change, reference_change, point_change)


@pytest.mark.slow
def test_joint_weights_average_to_the_plane_weight_at_the_clamp(renderer):
    # Filtering moves no mass, so over the plane the weights at any footprint average to
    # E[T(h)]; with the bias subtracted the joint filter's do at the clamp too (rust on metal's
    # rust: 0.41 against 0.31 without it). The bias is that average measured on the same
    # 96² window, so what is left is float32 rounding and the clamp of the weight to [0, 1].
    preset = load_preset("rust_metal")
    composite = parse_composite(preset.extra["composite"])
    plane = stationary_weights(preset, composite)[1]
    step = 2.0 * np.sqrt(mask_footprint_limit(preset)) / preset.frequency
    uv = (0.37, 0.61, 0.37 + 96 * step, 0.61 + 96 * step)
    model = float(render_composite(renderer, preset, SIZE, uv, bias=False).weight.mean())
    corrected = float(render_composite(renderer, preset, SIZE, uv).weight.mean())
    assert model - plane > 0.05  # the Gaussian model's overshoot this test is about
    assert abs(corrected - plane) < 0.01
