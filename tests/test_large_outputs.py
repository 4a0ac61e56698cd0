"""Large outputs in bounded memory: ``TextureJob.write`` renders, converts and writes a band of
rows at a time, and the files equal those of one whole-image render and write."""

from __future__ import annotations

import tracemalloc

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize.base.errors import ImageError
from stylize.engine.presets import load_preset
from stylize.io.images import ImageWriter, normals_as_data, write_image
from stylize.texture.jobs import BAND_PIXELS, default_band_rows, texture_job

SMALL = (150, 70)
BAND = 16  # 70 rows: four whole bands and a last one of 6 rows


def _job(size=SMALL, preset="hive"):
    return texture_job(load_preset(preset), size=list(size))


def _one_shot(renderer, job, path, normal_path=None, bits=8):
    """The whole image rendered, then each file written in one call (the unbanded path)."""
    result = job.render(renderer)
    params = job.params()
    if str(path).endswith(".exr"):
        pixels, names = result.channels()
        write_image(path, pixels, names, params)
    else:
        write_image(path, result.albedo, ["R", "G", "B"], params, bits=bits)
    if normal_path is not None:
        normals = result.normals(job.preset.bump)
        if str(normal_path).endswith(".exr"):
            write_image(normal_path, normals, ["X", "Y", "Z"], params)
        else:
            write_image(normal_path, normals_as_data(normals), ["R", "G", "B"], params,
                        bits=bits)


def _contents(path):
    """The stored values (in the file's own type), channel names and metadata of a file;
    DateTime (EXR and TIFF stamp the time of writing) left out."""
    buf = oiio.ImageBuf(str(path))
    spec = buf.spec()
    pixels = buf.get_pixels(spec.format)
    assert pixels is not None, buf.geterror()
    metadata = {a.name: a.value for a in spec.extra_attribs
                if a.name not in ("DateTime", "oiio:SourcePath")}
    return pixels, (spec.width, spec.height, tuple(spec.channelnames), str(spec.format),
                    metadata)


def _assert_same_file(a, b):
    pixels_a, meta_a = _contents(a)
    pixels_b, meta_b = _contents(b)
    assert meta_a == meta_b
    assert pixels_a.dtype == pixels_b.dtype and np.array_equal(pixels_a, pixels_b)


def test_bands_stack_to_the_whole_render(renderer):
    preset = load_preset("fiber")
    whole = renderer.render_texture(preset, size=SMALL, count=True)
    calls = []
    bands = list(renderer.render_texture_bands(preset, SMALL, band_rows=BAND, count=True,
                                               progress=lambda d, t: calls.append((d, t))))
    assert [y for y, _ in bands] == list(range(0, SMALL[1], BAND))
    for name in ("albedo", "height", "dhdu", "dhdv", "evaluated"):
        stacked = np.concatenate([getattr(band, name) for _, band in bands])
        assert np.array_equal(stacked, getattr(whole, name)), name
    assert calls == [(n, len(bands)) for n in range(1, len(bands) + 1)]


@pytest.mark.parametrize(("name", "bits"), [
    ("a.png", 8), ("a.png", 16), ("a.tif", 16), ("a.exr", 8), ("a.jpg", 8),
])
def test_banded_file_equals_the_one_shot_file(renderer, tmp_path, name, bits):
    job = _job()
    banded, whole = tmp_path / "banded" / name, tmp_path / "whole" / name
    banded.parent.mkdir()
    whole.parent.mkdir()
    job.write(renderer, banded, bits=bits, band_rows=BAND)
    _one_shot(renderer, job, whole, bits=bits)
    _assert_same_file(banded, whole)
    if name.endswith(".png"):  # PNG stamps no time: the files are the same bytes
        assert banded.read_bytes() == whole.read_bytes()


def test_an_output_that_fits_one_band_is_written_as_before(renderer, tmp_path):
    job = _job()
    assert default_band_rows(job.size) == job.size[1]
    job.write(renderer, tmp_path / "a.png", tmp_path / "n.png")
    _one_shot(renderer, job, tmp_path / "b.png", tmp_path / "m.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert (tmp_path / "n.png").read_bytes() == (tmp_path / "m.png").read_bytes()


@pytest.mark.parametrize("normal_name", ["n.png", "n.exr"])
def test_the_normal_map_streams_alongside(renderer, tmp_path, monkeypatch, normal_name):
    job = _job()
    rows_written: dict[str, list[int]] = {}
    write = ImageWriter.write

    def spy(self, pixels):
        rows_written.setdefault(self.path.name, []).append(len(pixels))
        write(self, pixels)

    monkeypatch.setattr(ImageWriter, "write", spy)
    job.write(renderer, tmp_path / "a.png", tmp_path / normal_name, band_rows=BAND)
    monkeypatch.undo()
    bands = [BAND] * (SMALL[1] // BAND) + [SMALL[1] % BAND]
    assert rows_written == {"a.png": bands, normal_name: bands}
    _one_shot(renderer, job, tmp_path / "b.png", tmp_path / ("m" + normal_name[1:]))
    _assert_same_file(tmp_path / "a.png", tmp_path / "b.png")
    _assert_same_file(tmp_path / normal_name, tmp_path / ("m" + normal_name[1:]))


def test_peak_memory_is_bounded_by_the_band_not_the_image(renderer, tmp_path):
    # Bytes held per pixel of a band, at the worst moment (8-bit PNG plus a PNG normal map):
    # the band's float32 albedo, height and slopes (24); the normals and their 0.5 + 0.5 n
    # data copy (24); the sRGB encoding's float32 temporaries and the quantised copies (about
    # 63). About 111 in all; 160 leaves room for numpy's choice of temporaries. The render's
    # own read-back (two RGBA float32 targets, 32, plus one tile, 16) is freed before it.
    # OIIO's and the GL driver's buffers are outside tracemalloc (measured by max RSS).
    bytes_per_band_pixel = 160
    size, rows = (1024, 1024), 128
    job = _job(size)
    _job((8, 8)).write(renderer, tmp_path / "warm.png", band_rows=4)  # compile outside

    def peak(band_rows):
        tracemalloc.start()
        try:
            job.write(renderer, tmp_path / "a.png", tmp_path / "n.png", band_rows=band_rows)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    banded = peak(rows)
    bound = bytes_per_band_pixel * rows * size[0] + (1 << 20)  # + 1 MiB for Python objects
    assert banded < bound, f"{banded / 2**20:.1f} MiB"
    # The whole image as one band holds at least its 56 bytes a pixel of render read-back.
    whole = peak(size[1])
    assert whole > 56 * size[0] * size[1]
    assert banded < whole / 4, (banded, whole)


def test_a_failed_write_leaves_the_targets_as_they_were(renderer, tmp_path):
    target = tmp_path / "a.png"
    target.write_bytes(b"earlier")

    def fail(done, total):
        if done == 2:
            raise RuntimeError("stopped")

    with pytest.raises(RuntimeError, match="stopped"):
        _job().write(renderer, target, tmp_path / "n.exr", band_rows=BAND, progress=fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]  # no temporaries
    assert target.read_bytes() == b"earlier"


@pytest.mark.parametrize(("name", "bits"), [
    ("a.png", 8), ("a.png", 16), ("a.tif", 8), ("a.exr", 8), ("a.jpg", 8), ("a.webp", 8),
])
def test_write_image_converts_in_bands_to_the_same_file(tmp_path, monkeypatch, name, bits):
    pixels = np.random.default_rng(3).random((70, 150, 3), dtype=np.float32) * 1.2 - 0.1
    whole, banded = tmp_path / "whole" / name, tmp_path / "banded" / name
    whole.parent.mkdir()
    banded.parent.mkdir()
    write_image(whole, pixels, ["R", "G", "B"], {"seed": 1}, bits=bits)  # one call
    monkeypatch.setattr("stylize.io.images.WRITE_BAND_PIXELS", 150 * BAND)
    calls = []
    write = ImageWriter.write
    monkeypatch.setattr(ImageWriter, "write", lambda self, rows: (calls.append(len(rows)),
                                                                  write(self, rows)))
    write_image(banded, pixels, ["R", "G", "B"], {"seed": 1}, bits=bits)
    assert calls == [BAND] * 4 + [6]
    _assert_same_file(banded, whole)


def test_the_writer_refuses_rows_that_do_not_fit(tmp_path):
    band = np.zeros((4, 10, 3), np.float32)
    with pytest.raises(ValueError, match="do not fit"):
        with ImageWriter(tmp_path / "a.png", (10, 6), 3) as writer:
            writer.write(band)
            writer.write(band)  # 8 rows of 6
    with pytest.raises(ImageError, match="2 of 6 rows missing"):
        with ImageWriter(tmp_path / "a.png", (10, 6), 3) as writer:
            writer.write(band)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("size", "rows"), [
    ((150, 70), 70), ((1024, 1024), 1024), ((2048, 2048), 512), ((8192, 8192), 128),
    ((8192, 100), 100), ((1, 8192), 8192),
])
def test_default_bands_hold_at_most_one_tile_of_pixels(size, rows):
    assert default_band_rows(size) == rows
    assert rows * size[0] <= BAND_PIXELS
