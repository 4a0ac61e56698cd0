"""Tone reproduction (stylize.photo.tone, stylize.photo.calibration): the measured response is
monotone and cached, its inverse drives the layers, and every photo preset reproduces a step
wedge and a ramp, solid blacks and clean whites included. Renders are small (≤ 240 x 160)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stylize.engine.presets import load_preset
from stylize.io.images import srgb_decode
from stylize.photo import analysis, calibration, evaluation, photo_style, stylize_photo
from stylize.photo.tone import ToneCurve, contrast, fill_weight, tone_of, with_tone

from .test_photo import SHIPPED, orientation_error

TONE_BOUND = 15.0
"""Mean absolute tone error allowed, 8-bit grey levels, on images blurred with σ = 4 px: about
6 % of the range, what a viewer at a few strokes' distance reads as the same tone."""


def grey8(rgb: np.ndarray) -> np.ndarray:
    """8-bit display grey of a linear-RGB image, blurred with σ = 4 px: the tone the
    evaluation (stylize.photo.evaluation) compares."""
    return evaluation.blurred(evaluation.grey8(evaluation.to_srgb8(np.clip(rgb, 0.0, 1.0))))


def wedge_and_ramp(width: int = 240, height: int = 160) -> np.ndarray:
    """Six steps of display grey 0, 51, ..., 255 over the top half, a ramp below."""
    steps = np.repeat(np.linspace(0.0, 1.0, 6), width // 6)
    ramp = np.linspace(0.0, 1.0, width)
    encoded = np.vstack([np.tile(steps, (height // 2, 1)), np.tile(ramp, (height // 2, 1))])
    return np.repeat(srgb_decode(encoded.astype(np.float32))[..., None], 3, axis=2)


# -- the curve ---------------------------------------------------------------------------------

def test_measured_curves_are_monotone_least_squares_fits():
    noisy = [0.1, 0.3, 0.25, 0.5, 0.45, 0.44, 0.9]
    curve = ToneCurve.measured(np.linspace(0, 1, 7), noisy)
    assert np.all(np.diff(curve.outputs) >= 0)
    # Pool-adjacent-violators keeps each pooled block's mean: the sum is unchanged.
    assert sum(curve.outputs) == pytest.approx(sum(noisy))
    assert curve.outputs[1] == curve.outputs[2] == pytest.approx(0.275)


def test_drive_inverts_the_response():
    x = np.linspace(0.0, 1.0, 16)
    curve = ToneCurve.measured(x, 0.15 + 0.8 * x**1.7)
    target = np.linspace(curve.darkest, curve.lightest, 101)
    # Piecewise linear both ways: the inverse is exact at every target.
    np.testing.assert_allclose(curve.response(curve.drive(target)), target, atol=1e-6)
    assert curve.drive(np.array([0.0]))[0] == 0.0  # below the darkest: full strength
    assert curve.drive(np.array([1.0]))[0] == 1.0  # above paper: nothing


def test_with_tone_sets_the_tone_and_keeps_the_chromaticity():
    rng = np.random.default_rng(4)
    rgb = rng.uniform(0.05, 0.6, (8, 8, 3)).astype(np.float32)
    target = rng.uniform(0.2, 0.7, (8, 8)).astype(np.float32)
    out = with_tone(rgb, target)
    unclipped = out.max(axis=2) < 1.0
    np.testing.assert_allclose(tone_of(out)[unclipped], target[unclipped], atol=1e-5)
    ratio = out / rgb
    np.testing.assert_allclose(ratio[..., 0], ratio[..., 1], rtol=1e-5)
    black = with_tone(np.zeros((2, 2, 3), np.float32), np.full((2, 2), 0.5, np.float32))
    np.testing.assert_allclose(black, srgb_decode(np.float32(0.5)), rtol=1e-6)


def test_contrast_keeps_the_mean_and_stretches_to_the_nearer_end():
    tone = np.linspace(0.4, 0.6, 1001).astype(np.float32)  # mean 0.5, 1 %..99 %: 0.402..0.598
    stretched = contrast(tone, 1.0)
    assert stretched.mean() == pytest.approx(0.5, abs=2e-3)
    assert np.percentile(stretched, 1) == pytest.approx(0.0, abs=2e-3)
    assert contrast(tone, 0.0) is tone
    half = contrast(tone, 0.5)
    assert np.ptp(half) == pytest.approx(0.5 * (np.ptp(stretched) + np.ptp(tone)), rel=2e-2)


def test_fill_weight_reaches_the_target_below_the_darkest_strokes():
    canvas = np.full(5, 0.3, np.float32)
    target = np.array([0.0, 0.1, 0.2, 0.3, 0.5], np.float32)
    weight = fill_weight(target, canvas, ink_tone=0.0, darkest=0.3)
    mixed = (1 - weight) * canvas  # ink of tone 0
    np.testing.assert_allclose(mixed[:3], target[:3], atol=1e-6)  # at or below the darkest
    assert weight[4] == 0.0  # mid-tones keep their strokes


# -- the measurement ---------------------------------------------------------------------------

def test_response_is_measured_once_and_cached(renderer, tmp_path, monkeypatch):
    monkeypatch.setenv("STYLIZE_CACHE_DIR", str(tmp_path))
    calibration._MEMORY.clear()
    style = photo_style(load_preset("stipple"))
    curve = calibration.tone_curve(renderer, style, 64)
    assert np.all(np.diff(curve.outputs) >= 0)
    assert curve.outputs[-1] - curve.outputs[0] > 0.5  # ink to paper
    files = list((tmp_path / "tone").glob("*.json"))
    assert len(files) == 1
    calibration._MEMORY.clear()
    assert calibration.tone_curve(renderer, style, 64) == curve  # read back from disk
    other = photo_style(load_preset("stipple", ["photo.opacity=2"]))
    calibration.tone_curve(renderer, other, 64)
    assert len(list((tmp_path / "tone").glob("*.json"))) == 2  # another preset, another key


def test_nearly_equal_sizes_share_a_measurement():
    style = photo_style(load_preset("hatching"))
    assert calibration.calibration_scale(500, style) == calibration.calibration_scale(512, style)
    assert calibration.calibration_scale(64, style) < calibration.calibration_scale(300, style)
    assert calibration.calibration_scale(4000, style) == calibration.RESOLVED_PIXELS


# -- every preset reproduces tone --------------------------------------------------------------

@pytest.fixture(scope="module")
def wedge_results(renderer):
    photo = wedge_and_ramp()
    return photo, {name: stylize_photo(renderer, photo, load_preset(name))
                   for name in sorted(SHIPPED)}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_presets_reproduce_a_step_wedge_and_a_ramp(wedge_results, name):
    photo, results = wedge_results
    expected, got = grey8(photo), grey8(results[name])
    # 12 px from the picture's edges the blur sees no border; the steps are compared away
    # from their edges (a blur of 4 px mixes 8 px across each).
    inner = np.s_[12:-12, 12:-12]
    error = np.abs(expected - got)[inner]
    assert error.mean() <= TONE_BOUND, f"{name}: mean tone error {error.mean():.1f}"
    band = 240 // 6
    for step in range(6):
        rows, cols = np.s_[12:68], np.s_[step * band + 10:(step + 1) * band - 10]
        step_error = abs(expected[rows, cols].mean() - got[rows, cols].mean())
        assert step_error <= TONE_BOUND, f"{name}: step {step} is off by {step_error:.1f}"


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_black_stays_ink_and_white_stays_paper(wedge_results, name):
    photo, results = wedge_results
    expected, got = grey8(photo), grey8(results[name])
    # Inside the black and the white step, 10 px from the steps beside them (strokes that
    # start there reach a few pixels across).
    inner = np.zeros_like(expected, bool)
    band = 240 // 6
    inner[12:68, 10:band - 10] = inner[12:68, 5 * band + 10:-10] = True
    black = inner & (expected <= 10)
    white = inner & (expected >= 245)
    assert black.sum() > 100 and white.sum() > 100
    assert got[black].max() <= 30, f"{name}: black became {got[black].max():.0f}"
    assert got[white].min() >= 230, f"{name}: white became {got[white].min():.0f}"


def test_calibration_can_be_turned_off(renderer):
    photo = wedge_and_ramp(120, 80)
    raw = stylize_photo(renderer, photo, load_preset("stipple", ['photo.tone="none"']))
    calibrated = stylize_photo(renderer, photo, load_preset("stipple"))
    assert np.abs(grey8(raw) - grey8(photo)).mean() > np.abs(
        grey8(calibrated) - grey8(photo)).mean()


# -- orientation where the photo is flat -------------------------------------------------------

def test_flat_patch_beside_an_edge_takes_the_edge_direction():
    # A strong straight edge at 30° across the left of the picture, flat (slightly noisy)
    # grey to its right: the flat side's strokes run along the edge, not along its noise.
    n = 192
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    angle = np.deg2rad(30.0)
    across = -np.sin(angle) * (x - 40) + np.cos(angle) * (y - 96)
    rng = np.random.default_rng(2)
    lum = np.where(np.abs(across) < 6, 0.05, 0.4) + rng.normal(0, 0.002, (n, n))
    tangent, _ = analysis.orientation_field(lum.astype(np.float32))
    flat = (np.abs(across) > 30) & (x > 100)
    assert np.rad2deg(np.median(orientation_error(tangent, angle)[flat])) < 10.0


def test_structure_flat_turns_flat_areas_to_the_flat_angle():
    n = 128
    rng = np.random.default_rng(3)
    lum = np.full((n, n), 0.3) + rng.normal(0, 0.002, (n, n))
    lum[:, :8] = 0.9  # a little structure, so the energy has a 99th percentile
    own, _ = analysis.orientation_field(lum.astype(np.float32))
    even, _ = analysis.orientation_field(lum.astype(np.float32), flat_level=0.5,
                                         flat_angle=np.pi / 4)
    far = np.s_[:, 64:]
    assert np.rad2deg(np.median(orientation_error(even[far], np.pi / 4))) < 2.0
    assert np.rad2deg(np.median(orientation_error(own[far], np.pi / 4))) > 10.0


# -- the line layer in a preset ----------------------------------------------------------------

def test_lines_key_parses_and_names_bad_fields():
    from stylize.base.errors import PresetError

    assert photo_style(load_preset("painterly")).lines is None
    assert photo_style(load_preset("hatching")).lines is not None
    style = photo_style(load_preset("painterly", ['photo.lines={"width": 2, "strength": 0.5}']))
    assert style.lines.settings.width == 2.0 and style.lines.strength == 0.5
    with pytest.raises(PresetError, match=r"photo\.lines\.wdth: unknown key"):
        photo_style(load_preset("painterly", ['photo.lines={"wdth": 2}']))
    with pytest.raises(PresetError, match=r"photo\.lines\.width"):
        photo_style(load_preset("painterly", ['photo.lines={"width": 99}']))


def test_line_layer_inks_thin_lines_that_strokes_alone_lose(renderer):
    # One-pixel dark lines on mid-grey: at 120 px high, painterly's strokes (3 px per cell)
    # smear them; with the line layer the ink lies on them.
    photo = np.full((120, 160, 3), srgb_decode(np.float32(0.5)), np.float32)
    photo[30, 20:140] = photo[60:100, 80] = srgb_decode(np.float32(0.1))
    lined = stylize_photo(renderer, photo, load_preset("painterly", ["photo.lines=true"]))
    plain = stylize_photo(renderer, photo, load_preset("painterly"))
    on_line = np.zeros((120, 160), bool)
    on_line[30, 25:135] = on_line[65:95, 80] = True
    darker = tone_of(plain)[on_line].mean() - tone_of(lined)[on_line].mean()
    assert darker > 0.15


def test_contour_density_is_high_on_lines_and_zero_on_flat_paper():
    from stylize.photo.maps import PhotoAnalysis

    photo = np.full((96, 128, 3), srgb_decode(np.float32(0.6)), np.float32)
    photo[48, 10:118] = srgb_decode(np.float32(0.1))
    work = PhotoAnalysis(photo, photo_style(load_preset("mosaic")))
    near = work.density_source("contours", pixels_per_cell=4.0)
    assert near[46:51, 20:108].max() == 1.0
    assert near[:30].max() < 0.05 and near[70:].max() < 0.05


def test_stipple_dots_are_evenly_spaced_on_flat_grey(renderer):
    # Flat mid-grey at 8 px per cell, so that every dot is resolved; a dot's centre is its
    # darkest pixel (the tone's minimum over a 5 x 5 window, dark: touching dots still have
    # one each, a dot is about 6 px across). The coefficient of variation of nearest-neighbour
    # distances is 0.23 here (random thinning with full jitter: 0.31, lower than its 0.4 for
    # impulse positions because dots that touch merge and hide the closest pairs; Poisson
    # points: 0.52); the bound is the one stippling asks for.
    photo = np.full((256, 256, 3), srgb_decode(np.float32(0.55)), np.float32)
    out = stylize_photo(renderer, photo, load_preset("stipple", ["frequency=32"]))
    tone = tone_of(out)
    darkest = cv2.erode(tone, np.ones((5, 5), np.uint8))
    rows, cols = np.nonzero((tone == darkest) & (tone < 0.3))
    centres = np.stack([cols, rows], axis=1).astype(np.float64)
    inner = centres[np.all((centres > 16) & (centres < 240), axis=1)]
    assert len(inner) > 120  # about a fifth of the 784 cells
    distance = np.hypot(*(inner[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    distance[distance == 0] = np.inf
    nearest = distance.min(axis=1)
    assert nearest.std() / nearest.mean() <= 0.35


def test_progress_between_stages_lets_a_caller_stop_before_any_render(renderer):
    # The server cancels a job by raising from its progress callback; a photo reports
    # progress before measuring its tone curve and before each layer's analysis, so a job
    # whose client has gone stops before the long work instead of after it.
    class Stop(Exception):
        pass

    calls = []

    def stop_at_first(done, total):
        calls.append((done, total))
        raise Stop

    calibration._MEMORY.clear()
    photo = wedge_and_ramp(60, 48)
    with pytest.raises(Stop):
        stylize_photo(renderer, photo, load_preset("hatching"), progress=stop_at_first)
    assert calls == [(0, 2)]  # two layers of one tile each, nothing done yet
    assert not calibration._MEMORY  # stopped before the tone curve was measured
