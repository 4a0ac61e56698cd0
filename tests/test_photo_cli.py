"""``stylize photo`` end to end, in subprocesses (a second EGL context in the test process would
disturb the session's): sizes and EXIF orientation, formats and metadata, every bad input
(exit 2, the file named, nothing written), batches with a bad file among good ones (exit 1)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize.base.limits import MAX_PIXELS
from stylize.io.images import read_image, read_params, write_image

FAST = ["--preset", "stipple", "--set", "frequency=60"]  # cheap to render: one Gaussian


def stylize(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stylize", "photo", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=120)


def photo(path: Path, width: int = 48, height: int = 32, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    y = np.linspace(0.05, 0.9, width)[None, :, None].repeat(height, axis=0)
    write_image(path, np.clip(y + 0.1 * rng.standard_normal((height, width, 3)), 0, 1))
    return path


def png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose header claims width x height, with a few bytes of pixels: the pixel limit
    must be checked from the header alone, before any decoding."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                     + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
    return path


def files_in(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_one_photo_keeps_its_size_and_records_parameters(tmp_path):
    source = photo(tmp_path / "in.png", 48, 32)
    out = tmp_path / "out.png"
    result = stylize(source, "-o", out, *FAST)
    assert result.returncode == 0, result.stderr
    image = read_image(out)
    assert image.size == (48, 32)
    params = read_params(out)
    assert params["name"] == "stipple" and params["frequency"] == 60
    assert params["size"] == [48, 32] and params["uv"] == [0.0, 0.0, 1.5, 1.0]
    assert params["photo"]["source"] == {"input": "in.png"}
    # The recorded parameters are a preset again: `stylize info out > p.json` round-trips.
    again = tmp_path / "again.png"
    preset_file = tmp_path / "p.json"
    info = subprocess.run([sys.executable, "-m", "stylize", "info", str(out)],
                          capture_output=True, text=True, check=True)
    preset_file.write_text(info.stdout)
    assert stylize(source, "-o", again, "--preset", preset_file).returncode == 0
    np.testing.assert_array_equal(read_image(again).pixels, image.pixels)


def test_exif_orientation_is_honoured(tmp_path):
    # Orientation 6: the stored 48x32 picture is shown turned 90° clockwise, 32x48.
    source = tmp_path / "turned.jpg"
    pixels = (np.random.default_rng(1).random((32, 48, 3)) * 255).astype(np.uint8)
    spec = oiio.ImageSpec(48, 32, 3, oiio.UINT8)
    spec.attribute("Orientation", 6)
    out = oiio.ImageOutput.create(str(source))
    assert out.open(str(source), spec) and out.write_image(pixels)
    out.close()
    result = stylize(source, "-o", tmp_path / "out.png", *FAST)
    assert result.returncode == 0, result.stderr
    assert read_image(tmp_path / "out.png").size == (32, 48)


@pytest.mark.parametrize(("size", "want"), [("24x16", (24, 16)), ("96", (96, 64))])
def test_size_option(tmp_path, size, want):
    source = photo(tmp_path / "in.png", 48, 32)
    result = stylize(source, "-o", tmp_path / "out.png", "--size", size, *FAST)
    assert result.returncode == 0, result.stderr
    assert read_image(tmp_path / "out.png").size == want


def test_formats_in_a_folder(tmp_path):
    # A folder of inputs, written as EXR (float, linear) and 16-bit PNG from 16-bit input.
    inputs = tmp_path / "in"
    inputs.mkdir()
    photo(inputs / "a.png")
    write_image(inputs / "b.tif", np.full((32, 48, 3), 0.4, np.float32), bits=16)
    result = stylize(inputs, "-o", tmp_path / "exr", "--format", "exr", *FAST)
    assert result.returncode == 0, result.stderr
    assert files_in(tmp_path / "exr") == {"a.exr", "b.exr"}
    assert read_header_format(tmp_path / "exr" / "a.exr") == oiio.FLOAT
    result = stylize(inputs / "b.tif", "-o", tmp_path / "b.png", *FAST)
    assert result.returncode == 0, result.stderr
    assert read_header_format(tmp_path / "b.png") == oiio.UINT16


def read_header_format(path: Path):
    handle = oiio.ImageInput.open(str(path))
    basetype = handle.spec().format.basetype
    handle.close()
    return basetype


def bad_inputs(folder: Path) -> dict[str, Path]:
    text = folder / "notes.png"
    text.write_text("not an image at all")
    empty = folder / "empty.png"
    empty.write_bytes(b"")
    truncated = folder / "truncated.png"
    whole = photo(folder / "whole.png", 64, 64).read_bytes()
    truncated.write_bytes(whole[: len(whole) // 2])
    side = int(np.sqrt(MAX_PIXELS)) + 1
    huge = png_header_only(folder / "huge.png", side, side)
    dangling = folder / "gone.png"
    dangling.symlink_to(folder / "nowhere.png")
    return {"not an image": text, "empty": empty, "truncated": truncated,
            "over the pixel limit": huge, "missing": dangling}


@pytest.mark.parametrize("case", ["not an image", "empty", "truncated",
                                  "over the pixel limit", "missing"])
def test_bad_input_exits_2_names_the_file_writes_nothing(tmp_path, case):
    source = bad_inputs(tmp_path)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    result = stylize(source, "-o", out_dir / "result.png", *FAST)
    assert result.returncode == 2, result.stderr
    assert str(source) in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert files_in(out_dir) == set()  # no output, no temporary file


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their permissions")
def test_unreadable_input_exits_2(tmp_path):
    source = photo(tmp_path / "locked.png")
    source.chmod(0)
    result = stylize(source, "-o", tmp_path / "out.png", *FAST)
    assert result.returncode == 2 and str(source) in result.stderr
    assert not (tmp_path / "out.png").exists()


def test_batch_skips_a_bad_file_and_exits_1(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for index, name in enumerate(("a.png", "b.jpg", "c.png")):
        photo(inputs / name, seed=index)
    (inputs / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nthis is not a PNG")
    (inputs / "readme.txt").write_text("not a picture: ignored in folders")
    out = tmp_path / "out"
    result = stylize(inputs, "-o", out, *FAST)
    assert result.returncode == 1, result.stderr
    assert files_in(out) == {"a.png", "b.jpg", "c.png"}
    assert "broken.png" in result.stderr and "skipped" in result.stderr
    assert "wrote 3 of 4" in result.stderr
    assert read_image(out / "b.jpg").size == (48, 32)


def test_batch_of_files_into_a_new_folder(tmp_path):
    a, b = photo(tmp_path / "a.png"), photo(tmp_path / "b.png", seed=2)
    result = stylize(a, b, "-o", tmp_path / "new" / "folder", *FAST)
    assert result.returncode == 0, result.stderr
    assert files_in(tmp_path / "new" / "folder") == {"a.png", "b.png"}


@pytest.mark.parametrize(("args", "message"), [
    (["--map", "density=G"], "--map needs --control"),
    (["--set", "photo.density=\"sparkle\""], "photo.density:"),
    (["--preset", "nonexistent"], "unknown preset"),
    (["--size", "40x40"], "keep its aspect ratio"),
    (["--control", "{missing}"], "no such file"),
    (["--control", "{control}", "--map", "shade=G"], "'shade' is not a parameter"),
])
def test_bad_usage_exits_2(tmp_path, args, message):
    source = photo(tmp_path / "in.png")
    control = photo(tmp_path / "control.png")
    args = [a.format(missing=tmp_path / "nope.png", control=control) for a in args]
    result = stylize(source, "-o", tmp_path / "out.png", *FAST, *args)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not (tmp_path / "out.png").exists()


def test_control_image_with_the_fig7_mapping(tmp_path):
    # Green drives density: a control image black on the left, green on the right puts the
    # dots on the right only (the default mapping is the paper's Fig. 7).
    source = tmp_path / "in.png"
    write_image(source, np.full((32, 64, 3), 0.18, np.float32))
    control = np.zeros((8, 16, 3), np.float32)
    control[:, 8:, 1] = 1.0
    write_image(tmp_path / "control.png", control)
    result = stylize(source, "-o", tmp_path / "out.png", *FAST, "--set",
                     "photo.density=\"none\"", "--control", tmp_path / "control.png")
    assert result.returncode == 0, result.stderr
    out = read_image(tmp_path / "out.png").pixels[..., 1]
    assert out[:, :24].min() > 0.5 * out.max()  # paper only
    assert out[:, 40:].mean() < 0.5 * out.max()  # dots
    assert read_params(tmp_path / "out.png")["photo"]["source"]["map"] == "rotation=B,density=G"
