"""Faint thin structure and dark surrounds in photo presets: the fine layer
(:mod:`stylize.photo.fine`) on lines whose answer is known, the photo's blacks kept
(:func:`stylize.photo.compose.keep_black`), and every photo preset on a small picture with a
circular field of view (its surround dark and plain, no bright ring at its rim) and on faint
lines (kept)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stylize.engine.presets import load_preset
from stylize.io.images import srgb_decode
from stylize.photo import evaluation as ev
from stylize.photo import photo_preset_names, stylize_photo
from stylize.photo.compose import BLACK_LOW, keep_black
from stylize.photo.fine import fine_detail, fine_layer, fine_lines

HEIGHT, WIDTH = 96, 128


def lines_tone(contrast: float = 0.06, seed: int = 0, factor: int = 1) -> np.ndarray:
    """Tone 0.55 with a grain of 0.005 and two dark lines and a light one of ``contrast``,
    (H, W) x ``factor`` in [0, 1]; the lines are 2 px wide at the layer's own scale (a 512 px
    picture, ``factor`` 4), 1 px at 128 x 96, where its ellipse is 3 px."""
    rng = np.random.default_rng(seed)
    height, width = HEIGHT * factor, WIDTH * factor
    mask = np.zeros((height * 4, width * 4), np.uint8)
    light = np.zeros_like(mask)
    thick = 8 if factor > 1 else 4  # drawn at 4x: 2 px, or 1 px
    cv2.line(mask, (40 * factor, 20 * factor), (300 * factor, 360 * factor), 255, thick,
             cv2.LINE_AA)
    cv2.line(mask, (20 * factor, 300 * factor), (500 * factor, 250 * factor), 255, thick,
             cv2.LINE_AA)
    cv2.line(light, (380 * factor, 30 * factor), (460 * factor, 370 * factor), 255, thick,
             cv2.LINE_AA)

    def down(m):
        return cv2.resize(m.astype(np.float32) / 255, (width, height),
                          interpolation=cv2.INTER_AREA)

    tone = 0.55 + 0.005 * rng.standard_normal((height, width))
    return (tone - contrast * down(mask) + contrast * down(light)).astype(np.float32)


def test_faint_lines_are_drawn_with_their_sign_and_the_ground_is_left():
    tone = lines_tone(factor=4)
    lines = fine_lines(tone, 1.0)
    response = ev.thin_structure(tone, 1.0, 9)
    # The layer follows the photo's own response with its sign; it is that response clipped
    # at FULL (a third of the lines' contrast) with the grain taken out, about a sign pattern of
    # the lines, which correlates with the response they make less than a copy (1) would.
    assert ev.correlation(lines, response) > 0.5
    assert lines[response < -0.03].max() <= 0 and lines[response > 0.03].min() >= 0
    # Grain alone is mostly left out: its response is within 2 robust deviations (the
    # threshold) in about 95 % of the pixels, a Gaussian's share.
    assert np.mean(fine_lines(lines_tone(0.0, factor=4), 1.0) != 0) < 0.1


def test_strong_lines_are_left_to_the_layers():
    # A line of 0.5 contrast is far above FAINT: the layer adds nothing along it.
    lines = fine_lines(lines_tone(0.5, factor=4), 1.0)
    strong = ev.thin_structure(lines_tone(0.5, factor=4), 1.0, 9) < -0.3
    assert np.all(lines[strong] == 0)


def test_the_detail_keeps_the_mean_tone():
    tone = lines_tone(factor=4)
    detail = fine_detail(tone, np.full_like(tone, 0.5), 1.0)
    # Less its own Gaussian blur (reflected borders keep the sum up to the border's few
    # pixels): the mean over the picture moves by a fraction of its mean magnitude.
    assert abs(float(detail.mean())) < 0.05 * float(np.abs(detail).mean())
    # Drawn on a canvas that has room both ways, the dark lines darken and the light one
    # lightens.
    response = ev.thin_structure(tone, 1.0, 9)
    assert detail[response < -0.03].mean() < 0 < detail[response > 0.03].mean()


def test_the_halo_never_lights_a_black_surround():
    tone = lines_tone()
    tone[:, :20] = 0.0  # a black border beside the lines
    detail = fine_detail(tone, np.full_like(tone, 0.5), 1.0)
    assert np.all(detail[:, :20] <= 0.0)


def test_no_contrast_is_no_change():
    canvas = np.full((HEIGHT, WIDTH, 3), 0.3, np.float32)
    assert fine_layer(canvas, lines_tone(), 0.0) is canvas


def test_keep_black_puts_back_the_photos_blacks_only():
    canvas = np.full((8, 8, 3), 0.5, np.float32)
    photo = np.zeros_like(canvas)
    tone = np.zeros((8, 8), np.float32)
    tone[:, 4:] = 0.5
    photo[:, 4:] = 0.2
    out = keep_black(canvas, photo, tone)
    assert np.all(out[:, :4] == 0.0) and np.all(out[:, 4:] == 0.5)


def field_of_view() -> tuple[np.ndarray, np.ndarray]:
    """A textured, faintly lined picture in a circle of radius 40 px, black outside (an 8-bit
    photo's black, 0): linear RGB and the surround's mask."""
    tone = lines_tone(0.08)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    distance = np.hypot(xx - WIDTH / 2, yy - HEIGHT / 2)
    inside = np.clip(40.5 - distance, 0.0, 1.0).astype(np.float32)
    colour = np.stack([tone * 1.05, tone, tone * 0.9], axis=2)
    rgb = srgb_decode(np.clip(colour, 0, 1)) * inside[..., None]
    return rgb.astype(np.float32), distance > 41


def surround_check(name: str, out: np.ndarray) -> None:
    _, outside = field_of_view()
    # Past the rim the photo is 0, under BLACK_LOW: the result is the photo there, so the
    # bound is the photo's own black plus the 8-bit rounding (half a level) and nothing of
    # the strokes that reach over the rim (they are a stroke long, tens of levels bright).
    ring = outside & (np.hypot(*np.mgrid[0:HEIGHT, 0:WIDTH][::-1]
                               - np.array([WIDTH / 2, HEIGHT / 2])[:, None, None]) < 45)
    grey = ev.grey8(ev.to_srgb8(out)).astype(float)
    assert BLACK_LOW * 255 >= 1.0  # the photo's 0 is well inside what is kept
    assert grey[outside].mean() <= 1.0, name
    assert grey[outside].max() <= 1.0, name
    assert grey[ring].max() <= 1.0, name  # no bright ring just outside the rim
    # and the picture inside is drawn, not blacked out with it
    assert grey[~outside].mean() > 60, name


def test_stipple_keeps_a_dark_surround_dark_and_plain(renderer):
    surround_check("stipple", stylize_photo(renderer, field_of_view()[0],
                                            load_preset("stipple")))


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in photo_preset_names() if n != "stipple"])
def test_every_preset_keeps_a_dark_surround_dark_and_plain(renderer, name):
    # Slow: each preset measures its tone curve at this size first (1-2 s on llvmpipe).
    surround_check(name, stylize_photo(renderer, field_of_view()[0], load_preset(name)))
