"""Photo stylization (stylize.photo): strokes follow the photo's structure, colour presets keep
its colours, ink follows its tone, small strokes do not alias, control images drive what they
say, and the "photo" section is validated field by field. Renders are small (≤ 300x200)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from stylize.base.errors import PresetError, StylizeError
from stylize.engine.model import preset_from_dict
from stylize.engine.presets import load_preset
from stylize.engine.renderer import TextureResult
from stylize.io.images import read_image, srgb_encode, write_image
from stylize.photo import analysis, photo_preset_names, photo_style, photo_uv, stylize_photo
from stylize.photo.compose import composite_layer, stroke_shading
from stylize.photo.maps import parse_mapping

PHOTOS = Path(__file__).resolve().parent.parent / "samples" / "photos"
SHIPPED = {"painterly", "stipple", "hatching", "mosaic", "pointillism", "sketch"}


def luminance_from_lightness(light: np.ndarray) -> np.ndarray:
    """Inverse of analysis.lightness on its cube-root branch (L*/100 > 0.08)."""
    return ((np.asarray(light, np.float64) + 0.16) / 1.16) ** 3


def grey(luminance: np.ndarray) -> np.ndarray:
    return np.repeat(np.asarray(luminance, np.float32)[..., None], 3, axis=2)


def stripes(tangent_deg: float, shape=(128, 128), period: float = 12.0) -> np.ndarray:
    """Sinusoidal stripes in L* running along ``tangent_deg`` (from +x toward +y, rows down)."""
    t = np.deg2rad(tangent_deg)
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    across = -np.sin(t) * x + np.cos(t) * y
    return grey(luminance_from_lightness(0.5 + 0.3 * np.sin(2 * np.pi * across / period)))


def rings(shape=(128, 128), period: float = 10.0) -> np.ndarray:
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    radius = np.hypot(x - shape[1] / 2 + 0.5, y - shape[0] / 2 + 0.5)
    return grey(luminance_from_lightness(0.5 + 0.3 * np.sin(2 * np.pi * radius / period)))


def line_preset(**photo):
    """Black lines 0.6 x 0.07 cells (6.4 x 0.75 px at 128 px high), 3 per cell, on white."""
    return preset_from_dict({
        "name": "lines", "frequency": 12, "impulses_per_cell": 3, "density": 1.0,
        "jitter": 1.0, "weights": [1.0, 1.0], "seed": 3, "background": [0, 0, 0],
        "color": [0, 0, 0],
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.6, 0.07], "angle": 0}],
        "photo": {"rotation": "structure", "opacity": 3.0, **photo},
    })


def orientation_error(a, b):
    """|a - b| for π-periodic orientations, radians, in [0, π/2]."""
    return np.abs(np.mod(np.asarray(a, np.float64) - b + np.pi / 2, np.pi) - np.pi / 2)


def local_orientation(rgb: np.ndarray, pre_blur: float = 0.0) -> np.ndarray:
    """Edge-tangent angle per pixel from a plain structure tensor (σ = 4 px), no smoothing."""
    light = analysis.lightness(analysis.luminance(rgb))
    if pre_blur:
        light = cv2.GaussianBlur(light, (0, 0), pre_blur)
    j11, j22, j12 = analysis.structure_tensor(light, 4.0)
    return 0.5 * np.arctan2(-2.0 * j12, j22 - j11)


def mean_orientation(rgb: np.ndarray, margin: int, pre_blur: float) -> float:
    """Dominant tangent angle of the interior: the half angle of the mean doubled-angle
    vector of the structure tensor (energy-weighted, so every stroke counts)."""
    light = cv2.GaussianBlur(analysis.lightness(analysis.luminance(rgb)), (0, 0), pre_blur)
    j11, j22, j12 = (m[margin:-margin, margin:-margin]
                     for m in analysis.structure_tensor(light, 4.0))
    return float(0.5 * np.arctan2(-2.0 * j12.mean(), (j22 - j11).mean()))


# -- strokes follow the structure -------------------------------------------------------------

# The output's direction is measured after a 1.5 px blur: the 3x3 Sobel's direction bias on a
# plane wave (test_photo_analysis.sobel_bias_deg) grows from 0.33° at a 12 px period to
# several degrees near 3 px, and the lines (0.75 px wide, 0.9 px after the filter) carry half
# their gradient energy below a 5 px period; after the blur 2 % does, and the energy-weighted
# bias is 0.53° at 30° (2.2° without it). With the input's own 0.33° that is 0.9°; the mean
# over ~1000 segments adds no noise worth counting. Strokes at a wrong angle would show the
# full error: the tolerance is 1.5°.
MEAN_DIRECTION_TOLERANCE_DEG = 1.5


@pytest.mark.parametrize("tangent_deg", [0.0, 30.0, 60.0, 120.0, 165.0])
def test_strokes_follow_straight_stripes(renderer, tangent_deg):
    photo = stripes(tangent_deg)
    out = stylize_photo(renderer, photo, line_preset())
    margin = 16  # Sobel and the 4 px tensor reflect at the border
    got = mean_orientation(out, margin, pre_blur=1.5)
    want = mean_orientation(photo, margin, pre_blur=1.5)
    error = np.rad2deg(orientation_error(got, want))
    assert error < MEAN_DIRECTION_TOLERANCE_DEG, f"strokes at {np.rad2deg(got):.2f}°"
    assert np.rad2deg(orientation_error(want, np.deg2rad(tangent_deg))) < 0.5


@pytest.mark.slow
def test_strokes_follow_concentric_rings(renderer, artifacts):
    # Pixel by pixel the output's orientation is noisier than its mean: a 4 px tensor window
    # holds a few segments, whose ends add gradients along them (measured median 2.9°), and
    # a straight 6 px segment on a ring of radius ≥ 20 px turns by ≤ 9° along its length.
    # The median must stay under 5°, where strokes that ignored the structure (the same
    # render without the rotation map) are off by about 45° (uniform in [0, 90°]).
    photo = rings()
    follows = stylize_photo(renderer, photo, line_preset())
    ignores = stylize_photo(renderer, photo, line_preset(rotation="none"))
    write_image(artifacts / "photo_rings.png", np.hstack([photo, follows, ignores]))
    y, x = np.mgrid[0:128, 0:128]
    radius = np.hypot(x - 63.5, y - 63.5)
    annulus = (radius > 20) & (radius < 56)
    want = local_orientation(photo)
    error = np.rad2deg(orientation_error(local_orientation(follows), want))[annulus]
    baseline = np.rad2deg(orientation_error(local_orientation(ignores), want))[annulus]
    assert np.median(error) < 5.0
    assert np.median(baseline) > 30.0


# -- colour -----------------------------------------------------------------------------------

def _coffee(size=(300, 200)) -> np.ndarray:
    return analysis.resize_map(read_image(PHOTOS / "coffee.png").rgb(), size)


def _blurred_difference(out: np.ndarray, photo: np.ndarray, sigma: float) -> np.ndarray:
    return srgb_encode(cv2.GaussianBlur(out, (0, 0), sigma)) - srgb_encode(
        cv2.GaussianBlur(photo, (0, 0), sigma))


# Deviations the presets make on purpose, switched off to measure how faithfully strokes
# carry the photo's colour: chroma scaling, random brightness and tint per spot, impasto
# shading, paper showing between the spots and contours inked over them.
FAITHFUL = ["photo.saturation=1", "photo.color_variation=0", "photo.tint_variation=0",
            "photo.impasto=0", "photo.base_photo=1", "photo.lines=false"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["painterly", "pointillism", "mosaic"])
def test_colour_presets_keep_the_photo_colours(renderer, name):
    # Each spot takes the (slightly blurred) photo colour at its impulse and spreads it over
    # about a cell; the canvas under it is the blurred photo. Blurred over 3 cells both sides
    # are local means of the photo at that scale and differ only at second order (its
    # curvature times the spots' extent²): measured 0.002 to 0.005. The bound, 0.01 mean and
    # 0.005 per channel in sRGB units (2.5 and 1.3 8-bit steps), would catch a colour cast,
    # a tone shift or spots taking colours from the wrong place.
    photo = _coffee()
    preset = load_preset(name, FAITHFUL)
    difference = _blurred_difference(stylize_photo(renderer, photo, preset), photo,
                                     3 * 200 / preset.frequency)
    assert np.abs(difference).mean() < 0.01
    assert np.all(np.abs(difference.mean(axis=(0, 1))) < 0.005)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["painterly", "mosaic"])
def test_shipped_colour_presets_stay_close(renderer, name):
    # As shipped, saturation 1.05 and the random tints move colours a little (painterly
    # measured 0.009, mosaic 0.007 mean): under 0.02 (5 8-bit steps) mean, no channel off by
    # more than 0.015 on average.
    photo = _coffee()
    preset = load_preset(name)
    difference = _blurred_difference(stylize_photo(renderer, photo, preset), photo,
                                     3 * 200 / preset.frequency)
    assert np.abs(difference).mean() < 0.02
    assert np.all(np.abs(difference.mean(axis=(0, 1))) < 0.015)


# -- tone -------------------------------------------------------------------------------------

def lightness_ramp(width=384, height=192) -> np.ndarray:
    """L* from 0.1 (left) to 0.95 (right), constant down the columns."""
    light = np.linspace(0.1, 0.95, width)[None, :].repeat(height, axis=0)
    return grey(luminance_from_lightness(light))


def ink_per_band(out: np.ndarray, paper, bands: int = 8) -> np.ndarray:
    paper_luminance = float(np.dot(paper, [0.2126, 0.7152, 0.0722]))
    ink = 1.0 - analysis.luminance(out) / paper_luminance
    return np.array([b.mean() for b in np.array_split(ink, bands, axis=1)])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stipple", "hatching"])
def test_darker_regions_get_more_ink(renderer, name):
    # Eight bands, L* steps of 0.106: a tone-following preset puts more ink in each darker
    # band, about 0.1 more in the mid tones, less where the ink nears full cover (the darkest
    # two bands of stipple differ by 0.008). A band holds ≥ 1200 cells with several impulses
    # each, so the coverage's sampling noise is under 1/√1200 ≈ 0.03 of a coverage of 0.5 and
    # far less near full cover: every darker band must carry more ink, the mid-tone bands
    # (3 to 6) at least 0.05 more, and the darkest at least 0.5 more than the lightest.
    preset = load_preset(name)
    ink = ink_per_band(stylize_photo(renderer, lightness_ramp(), preset),
                       photo_style(preset).paper)
    assert np.all(np.diff(ink) < 0.0), ink.round(3)
    assert np.all(np.diff(ink[2:6]) < -0.05), ink.round(3)
    assert ink[0] - ink[-1] > 0.5


def test_tiny_strokes_are_filtered_not_aliased(renderer):
    # Stipple at 3000 cells per 64 px: 47 cells and ~2000 dots per pixel. Point sampling
    # (filter none) hits a dot or misses it: pixels are nearly black or white. The analytic
    # filter averages the footprint: a flat grey, to far better than 10 % of the unfiltered
    # contrast (the far field's residual contrast is ~1/√2000 of it).
    photo = np.full((64, 64, 3), 0.18, np.float32)
    filtered = stylize_photo(renderer, photo, load_preset("stipple", ["frequency=3000"]))
    aliased = stylize_photo(renderer, photo, load_preset("stipple", ["frequency=3000",
                                                                     "filter=\"none\""]))
    assert aliased.std() > 0.2
    assert filtered.std() < 0.1 * aliased.std()


# -- the user's control image (paper Fig. 7) --------------------------------------------------

def test_control_channel_drives_density(renderer):
    # Green 0 on the left half, 1 on the right: no impulse survives on the left (density ×0),
    # all of them on the right. The 8 px control texels are stretched bilinearly, so density
    # ramps up between columns 60 and 68, and a filtered dot reaches 3.3 px (4σ of the dot
    # and of the footprint): columns < 56 get no ink at all, columns ≥ 72 full density.
    photo = np.full((64, 128, 3), 0.18, np.float32)
    control = np.zeros((8, 16, 3), np.float32)
    control[:, 8:, 1] = 1.0
    preset = load_preset("stipple", ["frequency=100", "photo.density=\"none\""])
    out = stylize_photo(renderer, photo, preset, control=control, mapping={"density": "G"})
    ink = 1.0 - analysis.luminance(out) / analysis.luminance(out).max()
    assert ink[:, :56].max() < 1e-3
    assert ink[:, 72:].mean() > 0.3


def test_control_channel_drives_rotation(renderer):
    # Blue 0.25 everywhere: rotation π/4 replaces the photo's structure (a flat photo has
    # none): the strokes' mean direction is 45° to the tolerance of the stripes test.
    photo = np.full((128, 128, 3), 0.5, np.float32)
    control = np.full((4, 4, 3), 0.25, np.float32)
    out = stylize_photo(renderer, photo, line_preset(), control=control,
                        mapping={"rotation": "B"})
    error = orientation_error(mean_orientation(out, 16, pre_blur=1.5), np.pi / 4)
    assert np.rad2deg(error) < MEAN_DIRECTION_TOLERANCE_DEG


@pytest.mark.parametrize(("text", "message"), [
    ("rotation", "expected PARAM=CHANNEL"),
    ("colour=G", "'colour' is not a parameter"),
    ("density=Q", "the channel must be one of"),
    ("", "expected PARAM=CHANNEL pairs"),
])
def test_bad_mappings_are_named(text, message):
    with pytest.raises(StylizeError, match=message):
        parse_mapping(text)


def test_mapping_parses_inversion():
    assert parse_mapping("rotation=b, density=1-g") == {"rotation": "B", "density": "1-G"}


def test_mapping_needs_the_channel_it_names(renderer):
    photo = np.full((16, 16, 3), 0.5, np.float32)
    with pytest.raises(StylizeError, match="no alpha channel"):
        stylize_photo(renderer, photo, line_preset(), control=np.zeros((4, 4, 3), np.float32),
                      mapping={"randomness": "A"})
    with pytest.raises(StylizeError, match="needs a control image"):
        stylize_photo(renderer, photo, line_preset(), mapping={"density": "G"})


# -- presets ----------------------------------------------------------------------------------

def test_photo_presets_are_listed():
    names = set(photo_preset_names())
    assert SHIPPED <= names
    assert all("photo" in load_preset(n).extra for n in names)
    assert "hive" not in names


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_photo_preset_depicts_the_photo(renderer, name):
    # Blurred over ~10 px, the stylized picture's lightness must follow the photo's
    # (correlation > 0.6): whatever the style, it still shows the astronaut's face and suit.
    photo = analysis.resize_map(read_image(PHOTOS / "astronaut.png").rgb(), (160, 160))
    out = stylize_photo(renderer, photo, load_preset(name))
    assert out.shape == photo.shape and out.dtype == np.float32
    assert np.all(np.isfinite(out)) and out.min() >= 0.0

    def light(img):
        return cv2.GaussianBlur(analysis.lightness(analysis.luminance(img)), (0, 0), 5.0)

    correlation = np.corrcoef(light(out).ravel(), light(photo).ravel())[0, 1]
    assert correlation > 0.6


@pytest.mark.parametrize(("section", "field"), [
    ({"density": "sparkle"}, "photo.density"),
    ({"opacity": -1}, "photo.opacity"),
    ({"scale_range": [2.0, 1.0]}, "photo.scale_range"),
    ({"scale_range": [1.0]}, "photo.scale_range"),
    ({"paper": [1, 1]}, "photo.paper"),
    ({"bogus": 1}, "photo.bogus"),
    ({"layers": [{"density_gamma": "x"}]}, "photo.layers.0.density_gamma"),
    ({"layers": [{"noise": {"frequency": -3}}]}, "photo.layers.0.noise.frequency"),
    ({"layers": [{"noise": {"photo": {}}}]}, "photo.layers.0.noise.photo"),
    ({"layers": [{}, {}, {}, {}]}, "photo.layers"),
])
def test_bad_photo_sections_name_the_field(section, field):
    preset = line_preset(**section)
    with pytest.raises(PresetError, match=rf"^{field}: "):
        photo_style(preset)


def test_layers_inherit_and_override():
    style = photo_style(load_preset("hatching"))
    assert len(style.layers) == 2
    first, cross = style.layers
    assert cross.density == first.density == "darkness"
    assert cross.density_gamma > first.density_gamma
    assert abs(style.noise[1].rotation - (style.noise[0].rotation + np.pi / 2)) < 1e-3


# -- compositing ------------------------------------------------------------------------------

def test_composite_is_the_mean_spot_colour_under_beer_lambert_coverage():
    # One pixel covered by spots of total height h = 2 and colour sum (0.8, 0.4, 0.2)·h
    # (background 0.1 added by the engine): stroke colour (0.8, 0.4, 0.2), coverage
    # 1 - exp(-opacity h) = 1 - e^-3 for opacity 1.5.
    style = photo_style(line_preset(opacity=1.5))
    height = np.full((1, 1), 2.0, np.float32)
    albedo = np.array([[[0.1 + 1.6, 0.1 + 0.8, 0.1 + 0.4]]], np.float32)
    zero = np.zeros((1, 1), np.float32)
    noise = TextureResult(albedo=albedo, height=height, dhdu=zero, dhdv=zero)
    canvas = np.ones((1, 1, 3), np.float32)
    out = composite_layer(canvas, noise, (0.1, 0.1, 0.1), style.layers[0], 12.0)
    alpha = 1.0 - np.exp(-3.0)
    np.testing.assert_allclose(out[0, 0], (1 - alpha) + alpha * np.array([0.8, 0.4, 0.2]),
                               rtol=1e-6)


def test_impasto_lights_slopes_facing_the_upper_left():
    # Paint rising toward +x (∂h/∂x > 0) faces -x, toward the light from the upper left:
    # brighter than flat paint; paint falling toward +x faces away: darker; flat: exactly 1.
    slope = np.array([[-10.0, 0.0, 10.0]], np.float32)
    shade = stroke_shading(slope, np.zeros_like(slope), 0.05)
    assert shade[0, 2] > 1.0 > shade[0, 0]
    assert shade[0, 1] == pytest.approx(1.0)


def test_output_size_and_window():
    assert photo_uv(300, 200) == (0.0, 0.0, 1.5, 1.0)


def test_stylize_photo_rejects_bad_arrays(renderer):
    with pytest.raises(StylizeError, match="expected an \\(H, W, 3\\) RGB image"):
        stylize_photo(renderer, np.zeros((4, 4), np.float32), line_preset())
