"""Tests for stylize.photo.lines on synthetic drawings with known lines."""

from dataclasses import fields

import cv2
import numpy as np
import pytest

from stylize.photo import analysis as A
from stylize.photo.lines import RANGES, LineSettings, line_coverage

# Supersampling factor of the synthetic drawings: lines are drawn at this many times the
# resolution and area-averaged down, so every pixel holds the exact fraction of it that the
# pen covers (anti-aliased, sub-pixel positions to 1/8 pixel).
SUPER = 8

PAPER = 0.5  # lightness of the grey background (L*/100)
PEN = 0.15  # lightness of the drawn lines

# Ink pixels are those with coverage above one half.
INK = 0.5

# The tolerance band, in pixels (chessboard distance). With the default width (the DoG's
# centre sigma, 1 pixel) a stroke's ink is the DoG's centre lobe above the threshold, about
# three pixels wide around a 1-pixel stroke: it reaches one pixel past each side of it. So an
# ink pixel counts as correct (precision) within BAND pixels of a drawn pixel, and a drawn
# pixel as found (recall) when an ink pixel lies within BAND of it (a stroke that straddles
# two pixels has its ink centred between them).
BAND = 1

# A pixel is "drawn" where the pen covers at least a quarter of it: a 1-pixel stroke
# centred between two pixel centres covers half of each.
DRAWN = 0.25

# Borders excluded from the scores: the DoG and the flow analysis reflect at the border.
MARGIN = 8

# (centre x, centre y, angle in degrees, stroke width in pixels) of 60-pixel segments.
SEGMENTS = [
    (40, 75, 0, 1.0), (120, 75, 17, 1.5), (200, 75, 45, 1.0), (280, 75, 73, 2.0),
    (40, 225, 90, 1.0), (120, 225, 112, 2.0), (200, 225, 135, 1.5), (280, 225, 160, 1.0),
]
# (centre x, centre y, radius, stroke width) of circles.
CIRCLES = [(380, 70, 40, 1.0), (490, 70, 30, 1.5), (380, 220, 20, 1.0), (490, 220, 10, 1.5)]
SIZE = (560, 300)  # (width, height)


def quantise(light, rng, noise=0.002):
    """A little sensor noise, then 8-bit quantisation, as in an 8-bit photograph."""
    noisy = light + rng.normal(0.0, noise, light.shape)
    return (np.round(np.clip(noisy, 0.0, 1.0) * 255.0) / 255.0).astype(np.float32)


def pen_mask(segments=SEGMENTS, circles=CIRCLES, size=SIZE):
    """Fraction of each pixel covered by the pen, in [0, 1]."""
    w, h = size
    big = np.zeros((h * SUPER, w * SUPER), np.uint8)
    for x, y, angle, width in segments:
        dx, dy = 30 * np.cos(np.deg2rad(angle)), 30 * np.sin(np.deg2rad(angle))
        p = (round((x - dx) * SUPER), round((y - dy) * SUPER))
        q = (round((x + dx) * SUPER), round((y + dy) * SUPER))
        cv2.line(big, p, q, 255, thickness=round(width * SUPER))
    for x, y, radius, width in circles:
        cv2.circle(big, (x * SUPER, y * SUPER), radius * SUPER, 255,
                   thickness=round(width * SUPER))
    return cv2.resize(big.astype(np.float32) / 255.0, size, interpolation=cv2.INTER_AREA)


def luminance_from_lightness(light):
    """Inverse of A.lightness on its cube-root branch (L*/100 > 0.08)."""
    return (((np.asarray(light, np.float64) + 0.16) / 1.16) ** 3).astype(np.float32)


def coverage_of(light, settings=None):
    """The line layer as the pipeline computes it: flow from the photo, then coverage."""
    angle, coherence = A.orientation_field(luminance_from_lightness(light), max_side=None)
    return line_coverage(light, angle, coherence, settings)


def near(mask, radius):
    """Pixels within ``radius`` (chessboard distance) of a True pixel of ``mask``."""
    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), kernel) > 0


def interior(shape):
    inside = np.zeros(shape, bool)
    inside[MARGIN:-MARGIN, MARGIN:-MARGIN] = True
    return inside


def precision_recall(coverage, pen):
    drawn = pen >= DRAWN
    ink = coverage > INK
    inside = interior(pen.shape)
    precision = np.mean(near(drawn, BAND)[ink & inside])
    recall = np.mean(near(ink, BAND)[drawn & inside])
    return float(precision), float(recall)


@pytest.fixture(scope="module")
def drawing():
    pen = pen_mask()
    light = quantise(PAPER + (PEN - PAPER) * pen, np.random.default_rng(7))
    return pen, light, coverage_of(light)


def test_thin_lines_and_circles_are_found_and_nothing_else(drawing):
    pen, _, coverage = drawing
    precision, recall = precision_recall(coverage, pen)
    assert precision >= 0.8, precision
    assert recall >= 0.8, recall


@pytest.mark.parametrize("shape", [*SEGMENTS, *CIRCLES])
def test_every_line_and_circle_survives(drawing, shape):
    # Each stroke on its own: the one-pixel lines and the radius-10 circle as well.
    _, _, coverage = drawing
    alone = pen_mask([shape] if shape in SEGMENTS else [], [shape] if shape in CIRCLES else [])
    drawn = (alone >= DRAWN) & interior(alone.shape)
    assert np.mean(near(coverage > INK, BAND)[drawn]) >= 0.8


def test_coverage_is_anti_aliased():
    # A vertical 1-pixel stroke moved by quarter pixels moves the ink's centroid by
    # quarter pixels (to 0.05 pixel here). Thresholding the response at the pixel centres
    # would snap it to whole pixels: an error of 0.24 pixel for the stroke at +0.25.
    errors = []
    for shift in (0.0, 0.25, 0.5, 0.75):
        # Pixel i spans [i - 1/2, i + 1/2]: the stroke [centre - 1/2, centre + 1/2] starts
        # at column centre * SUPER of the supersampled image.
        centre = 31.5 + shift
        big = np.zeros((64 * SUPER, 64 * SUPER), np.float32)
        left = round(centre * SUPER)
        big[:, left:left + SUPER] = 1.0
        pen = cv2.resize(big, (64, 64), interpolation=cv2.INTER_AREA)
        light = (PAPER + (PEN - PAPER) * pen).astype(np.float32)
        profile = coverage_of(light)[16:48].mean(axis=0)
        errors.append(np.sum(profile * np.arange(64)) / np.sum(profile) - centre)
    assert np.max(np.abs(errors)) < 0.1, errors


def test_flat_image_and_smooth_ramps_give_no_ink():
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:200, 0:300].astype(np.float32)
    images = {
        "flat": np.full((200, 300), 0.5, np.float32),
        "ramp": 0.2 + 0.6 * x / 299.0,  # a strong linear gradient
        "sky": 0.55 + 0.15 * (y / 199.0) ** 2,  # a gently curved gradient, like a sky
        "vignette": 0.7 - 0.3 * ((x - 150) ** 2 + (y - 100) ** 2) / 180.0**2,
    }
    for name, light in images.items():
        coverage = coverage_of(quantise(light, rng))
        assert coverage.max() < 0.05, (name, coverage.max())


@pytest.mark.parametrize("light", [
    np.full((40, 50), 0.3, np.float32),
    np.full((1, 1), 0.5, np.float32),
    np.zeros((3, 1), np.float32),
    np.random.default_rng(1).random((64, 48)).astype(np.float32),
])
def test_coverage_is_finite_and_in_range(light):
    coverage = coverage_of(light)
    assert coverage.shape == light.shape and coverage.dtype == np.float32
    assert np.all(np.isfinite(coverage))
    assert coverage.min() >= 0.0 and coverage.max() <= 1.0


def test_constant_input_gives_paper_whatever_the_flow():
    light = np.full((32, 32), 0.4, np.float32)
    angle = np.random.default_rng(2).uniform(-np.pi, np.pi, light.shape).astype(np.float32)
    assert np.all(line_coverage(light, angle, np.ones_like(light)) == 0.0)


def test_heavy_noise_gives_no_ink():
    # The threshold follows the photo's noise: strong white noise on grey stays paper.
    light = quantise(np.full((128, 128), 0.5, np.float32), np.random.default_rng(4),
                     noise=0.05)
    assert np.mean(coverage_of(light) > INK) < 0.001


def test_texture_gives_few_lines():
    # Fine random texture (blurred white noise, lightness deviation 0.1, like fur or grass
    # seen from afar): the flow's own smoothing leaves a scribble over about 15 % of it; the
    # texture threshold (local activity times incoherence) keeps under 1 %.
    rng = np.random.default_rng(5)
    pattern = cv2.GaussianBlur(rng.normal(0.0, 1.0, (160, 160)).astype(np.float32), (0, 0), 1.5)
    light = quantise(0.5 + 0.1 * pattern / pattern.std(), rng)
    assert np.mean(coverage_of(light, LineSettings(texture=0.0)) > INK) > 0.05
    assert np.mean(coverage_of(light) > INK) < 0.01


def test_larger_width_gives_thicker_lines(drawing):
    _, light, thin = drawing
    thick = coverage_of(light, LineSettings(width=2.0))
    inside = interior(light.shape)
    # About 1.5 times as much ink: wider lobes, though the lobes' peaks on the thinnest
    # strokes drop as 1 / width.
    assert np.sum(thick[inside]) > 1.3 * np.sum(thin[inside])
    assert np.sum((thick > INK) & inside) > 1.3 * np.sum((thin > INK) & inside)


def test_wrong_shapes_are_refused():
    light = np.zeros((8, 8), np.float32)
    with pytest.raises(ValueError):
        line_coverage(light, np.zeros((8, 7), np.float32), np.zeros((8, 8), np.float32))
    with pytest.raises(ValueError):
        line_coverage(np.zeros((8, 8, 3), np.float32), light, light)


def test_ranges_cover_every_setting_and_its_default():
    defaults = LineSettings()
    assert set(RANGES) == {f.name for f in fields(LineSettings)}
    for name, (low, high) in RANGES.items():
        assert low <= getattr(defaults, name) <= high, name
