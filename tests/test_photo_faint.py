"""The faint-structure measure of ``stylize evaluate photos`` (:func:`evaluation.faint_structure`)
on pictures whose answer is known by construction: thin low-contrast lines on a smooth ground
with grain, kept, redrawn darker, inverted or erased."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from stylize.photo import evaluation as ev

HEIGHT, WIDTH = 96, 128


def ground(seed: int) -> np.ndarray:
    """A smooth gradient (60 levels over the width) with a grain of 2 levels, 0..255 float."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, WIDTH)[None, :]
    return 130.0 + 60.0 * x + 2.0 * rng.standard_normal((HEIGHT, WIDTH))


def line_mask() -> np.ndarray:
    """Anti-aliased lines 2 px wide: three dark ones and a light one, in [0, 1]."""
    mask = np.zeros((HEIGHT * 4, WIDTH * 4), np.uint8)
    for (x0, y0), (x1, y1) in [((10, 5), (60, 90)), ((70, 10), (120, 40)),
                               ((20, 70), (125, 80))]:
        cv2.line(mask, (x0 * 4, y0 * 4), (x1 * 4, y1 * 4), 255, 8, cv2.LINE_AA)
    dark = cv2.resize(mask.astype(np.float32) / 255.0, (WIDTH, HEIGHT),
                      interpolation=cv2.INTER_AREA)
    mask[:] = 0
    cv2.line(mask, (90 * 4, 50 * 4), (100 * 4, 95 * 4), 255, 8, cv2.LINE_AA)
    light = cv2.resize(mask.astype(np.float32) / 255.0, (WIDTH, HEIGHT),
                       interpolation=cv2.INTER_AREA)
    return dark, light


@pytest.fixture(scope="module")
def photo() -> np.ndarray:
    dark, light = line_mask()
    # 12 grey levels on a ground of 130-190: 6-9 % contrast, the faint lines of a photo.
    return ground(0) - 12.0 * dark + 12.0 * light


def test_a_picture_keeps_all_of_its_own_lines(photo):
    assert ev.faint_structure(photo, photo) == pytest.approx(1.0, abs=1e-9)


def test_lines_drawn_darker_on_a_shifted_ground_still_count_as_kept(photo):
    # Blur and top-hats commute with x -> a x + b for a > 0 (the top-hats scale by a), so a
    # drawing that doubles the lines' contrast and moves the tone has the response times 2:
    # a correlation of exactly 1 (float32 rounding aside).
    drawn = 2.0 * photo - 100.0
    assert ev.faint_structure(photo, drawn) == pytest.approx(1.0, abs=1e-5)


def test_inverted_lines_correlate_negatively(photo):
    # The white top-hat of -x is the black top-hat of x: the signed response flips sign.
    assert ev.faint_structure(photo, 255.0 - photo) == pytest.approx(-1.0, abs=1e-5)


def test_erased_lines_score_near_zero(photo):
    # The same ground with its own grain, no lines: the response is the grain's, independent
    # of the photo's. A response pixel depends on a 9 x 9 window (the ellipse), so the
    # picture holds at least 128 x 96 / 81 = 151 independent samples and the correlation of
    # two independent fields has a standard deviation of at most 1 / sqrt(151) = 0.081:
    # 3 of those is 0.25.
    erased = ground(1)
    assert abs(ev.faint_structure(photo, erased)) < 3 / math.sqrt(WIDTH * HEIGHT / 81)


def test_even_strokes_without_the_lines_score_near_zero(photo):
    # A pen texture far stronger than the lines (ink lines of 80 levels every 4 px, across
    # the picture) but blind to them: what it shares with the photo's lines is only where
    # they happen to cross, the same bound as above.
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    hatched = 160.0 - 80.0 * ((x + y) % 4 == 0)
    assert abs(ev.faint_structure(photo, hatched)) < 3 / math.sqrt(WIDTH * HEIGHT / 81)


def test_a_flat_result_has_nothing_to_correlate():
    assert ev.faint_structure(ground(0), np.full((HEIGHT, WIDTH), 128.0)) == 0.0


def test_the_measure_is_in_the_metrics(photo):
    rgb8 = np.repeat(np.clip(photo, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    assert ev.photo_metrics(rgb8, rgb8).faint == pytest.approx(1.0, abs=1e-9)
    flat = np.full_like(rgb8, 160)
    assert ev.photo_metrics(rgb8, flat).faint == 0.0
