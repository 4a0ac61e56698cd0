"""Photographs in bands: the reader decodes a band of scanlines at a time and says where a
truncated file's data stops, before anything is written; every layer's render is laid on
the canvas a band at a time, with the same pixels as one whole render. Images are tiny."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize.base.errors import ImageError
from stylize.engine.presets import load_preset
from stylize.io import images
from stylize.io.images import read_image, srgb_decode, write_image
from stylize.photo import layers, photo_style, pipeline, stylize_photo

from .test_faults_cli import HELD_WRITE


def noise_photo(width: int = 96, height: int = 64, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    smooth = 0.5 + 0.4 * np.sin(x / 7.0)[..., None] * np.cos(y / 9.0)[..., None]
    return np.clip(smooth + 0.1 * rng.random((height, width, 3)), 0, 1).astype(np.float32)


def written(path: Path, pixels: np.ndarray, **spec_attributes) -> Path:
    """``pixels`` (8-bit values) written by OpenImageIO itself, without stylize's writer."""
    height, width, channels = pixels.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.UINT8)
    for key, value in spec_attributes.items():
        spec.attribute(key, value)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels))
    out.close()
    return path


# -- reading in bands ------------------------------------------------------------------------
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_banded_decoding_equals_decoding_the_whole(tmp_path, monkeypatch, channels):
    # 8 rows a band over 37 rows: bands end inside the image and one is short. The decoding
    # is per pixel, so the bands give exactly what decoding all stored values at once does.
    monkeypatch.setattr(images, "READ_BAND_ROWS", 8)
    rng = np.random.default_rng(channels)
    stored = rng.integers(0, 256, (37, 21, channels), dtype=np.uint8)
    path = written(tmp_path / "a.png", stored)
    handle = oiio.ImageInput.open(str(path))
    values = np.asarray(handle.read_image(oiio.FLOAT), np.float32).reshape(stored.shape)
    handle.close()
    colour = min(channels, 3) if channels != 2 else 1
    want = values.copy()
    want[..., :colour] = srgb_decode(values[..., :colour])
    assert np.array_equal(read_image(path).pixels, want)
    assert np.array_equal(read_image(path, raw=True).pixels, values)


def truncated(tmp_path: Path, ext: str, rows: int = 300) -> Path:
    """A 200 x ``rows`` picture of random values cut after half its bytes: its header is
    whole, its pixel data stops about half way down (random values do not compress)."""
    rng = np.random.default_rng(1)
    stored = rng.integers(0, 256, (rows, 200, 3), dtype=np.uint8)
    attributes = {"compression": "zip"} if ext == ".tif" else {}
    whole = written(tmp_path / f"whole{ext}", stored, **attributes)
    data = whole.read_bytes()
    path = tmp_path / f"cut{ext}"
    path.write_bytes(data[: len(data) // 2])
    return path


@pytest.mark.parametrize("ext", [".png", ".jpg", ".tif"])
def test_a_truncated_file_names_the_rows_where_its_data_stops(tmp_path, ext):
    path = truncated(tmp_path, ext)
    images.read_header(path)  # the header is whole: the file opens
    with pytest.raises(ImageError) as caught:
        read_image(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: cannot decode, the file is truncated or damaged: its "
                              f"data ends or breaks in rows "), message
    assert "\n" not in message
    first, last = (int(v) for v in message.split("rows ")[1].split(" of")[0].split("-"))
    # Half the bytes of incompressible rows: the data stops near row 150, in one band.
    assert last - first == images.READ_BAND_ROWS - 1
    assert first <= 150 <= last + images.READ_BAND_ROWS, message
    read_image(tmp_path / f"whole{ext}")  # the whole file reads


@pytest.mark.slow
def test_photo_of_a_truncated_tiff_writes_nothing(tmp_path):
    path = truncated(tmp_path, ".tif", rows=120)
    out = tmp_path / "out.png"
    done = subprocess.run([sys.executable, "-m", "stylize", "photo", str(path), "-o", str(out),
                           "--preset", "stipple"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "cut.tif: cannot decode" in lines[0] and "rows" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.tif", "whole.tif"]


# -- rendering in bands ----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["stipple", "painterly", "hatching"])
def test_layers_laid_in_bands_equal_one_whole_render(renderer, monkeypatch, name):
    # Each pixel of a render depends on its position only, and compositing, toning and
    # inking are per pixel, so bands of 24 rows (one short) give the whole image's result bit
    # for bit. painterly has a residual layer, which reads the canvas the bands laid before
    # it; stipple and hatching an ink fill, whose blur each band reads beyond its rows;
    # hatching a line drawing.
    photo, preset = noise_photo(), load_preset(name)
    whole = stylize_photo(renderer, photo, preset)
    monkeypatch.setattr(layers, "band_rows", lambda width: 24)
    monkeypatch.setattr(pipeline, "band_rows", lambda width: 24)
    # The fill's blur reaches 4 grid cells' worth of sigma and 2 rows: under the band's 24
    # rows at these frequencies, so the finishing stage runs in 3 bands too.
    assert math.ceil(4.0 * 64 / photo_style(preset).noise[0].frequency) + 2 <= 24
    steps = []
    banded = stylize_photo(renderer, photo, preset, progress=lambda d, t: steps.append((d, t)))
    assert np.array_equal(whole, banded)
    # One step per tile of every layer: 96 px is one tile wide, 64 rows are 3 bands of 24.
    assert {total for _, total in steps} == {3 * len(photo_style(preset).layers)}
    assert steps[-1][0] == steps[-1][1]
    assert [d for d, _ in steps] == sorted(d for d, _ in steps)  # progress never goes back


def test_band_rows_hold_about_a_tile(monkeypatch):
    assert layers.band_rows(1024) == 1024 and layers.band_rows(4000) == 262
    assert layers.band_rows(100) == 1024  # never taller than a tile
    assert layers.progress_steps((4000, 3000), 2) == 2 * 4 * 12


def test_written_output_equals_the_array(tmp_path):
    # The write itself was banded before; a photo's output is its array in the file.
    pixels = noise_photo()
    path = write_image(tmp_path / "o.png", pixels)
    assert np.abs(read_image(path).pixels - pixels).max() < 0.02  # 8-bit sRGB steps


@pytest.mark.slow
def test_ctrl_c_while_a_photo_is_written_keeps_the_previous_output(tmp_path):
    # Ctrl-C with the finished temporary on disk: it goes, the old output stays as it was.
    source = write_image(tmp_path / "in.png", noise_photo())
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous output")
    child = subprocess.Popen(
        [sys.executable, "-c", HELD_WRITE, "photo", str(source), "-o", str(out), "--preset",
         "stipple", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline()  # blocks until the temporary is complete
        assert line.startswith("writing "), child.communicate()[1]
        temporary = Path(line.split(" ", 1)[1].strip())
        assert temporary.exists() and temporary.name.startswith(".out.")
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 128 + signal.SIGINT, err
    assert out.read_bytes() == b"the previous output"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.png", "out.png"]
