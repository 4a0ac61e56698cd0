"""``stylize evaluate photos``: the metrics (SSIM against scikit-image's, tone error, the blur,
crushed shadows and dimmed highlights), the sheets and tables, and one small run end to end
on the session's renderer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stylize.cli.command_line import build_parser, main
from stylize.cli.commands import evaluate
from stylize.io.images import read_image, write_image
from stylize.photo import evaluation as ev
from stylize.photo import evaluation_report as report


def natural(height: int = 96, width: int = 128, seed: int = 0) -> np.ndarray:
    """A grey picture with shapes at several scales, 0..255 float."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width]
    picture = 128 + 80 * np.sin(x / 9.0) * np.cos(y / 13.0) + 20 * rng.standard_normal(
        (height, width))
    picture[20:50, 30:70] += 40
    return np.clip(picture, 0, 255)


def test_ssim_of_an_image_with_itself_is_one():
    picture = natural()
    assert ev.ssim(picture, picture) == pytest.approx(1.0, abs=1e-12)


def test_ssim_of_an_image_and_its_negative_is_low():
    picture = natural()
    assert ev.ssim(picture, 255 - picture) < 0.0


def test_ssim_matches_scikit_image():
    metrics = pytest.importorskip("skimage.metrics")
    a = natural(seed=1)
    rng = np.random.default_rng(2)
    for b in (np.clip(a + 25 * rng.standard_normal(a.shape), 0, 255), 0.6 * a + 40,
              ev.blurred(a, 2.0), natural(seed=3)):
        ours = ev.ssim(a, b)
        theirs = metrics.structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
                                               use_sample_covariance=False, data_range=255)
        assert ours == pytest.approx(theirs, abs=1e-3)


def test_ssim_needs_two_grey_images_of_one_shape():
    with pytest.raises(ValueError):
        ev.ssim(np.zeros((8, 8)), np.zeros((8, 9)))


def test_tone_error_of_a_shift_is_the_shift():
    picture = natural().astype(np.uint8) // 2 + 40  # room above for the shift
    assert ev.tone_error(picture, picture + 12) == pytest.approx(12.0)
    rgb = np.repeat(picture[..., None], 3, axis=2)
    metrics = ev.photo_metrics(rgb, rgb + 12)  # through grey and the blur as well
    assert metrics.tone_error == pytest.approx(12.0, abs=1e-3)
    assert metrics.ssim > 0.95


def test_the_blur_hides_strokes_and_keeps_tone():
    # A one-pixel checkerboard of black and white reads as mid-grey from a little way off:
    # against flat grey its tone error is under a grey level once blurred, 127 without.
    y, x = np.mgrid[0:64, 0:64]
    checker = np.where((x + y) % 2 == 0, 0, 255).astype(np.uint8)
    grey = np.full_like(checker, 128)
    assert ev.tone_error(checker, grey) == pytest.approx(127.5, abs=0.01)
    metrics = ev.photo_metrics(grey, checker)
    assert metrics.tone_error < 1.0
    assert metrics.ssim > 0.99


def test_the_blur_keeps_flat_borders_flat_and_sigma_zero_is_none():
    flat = np.full((40, 30), 200, np.uint8)
    assert np.allclose(ev.blurred(flat), 200.0)
    picture = natural()
    assert np.array_equal(ev.blurred(picture, 0), picture.astype(np.float32))
    assert ev.blurred(picture).std() < picture.std()


def test_black_lifted_and_white_dimmed():
    photo = np.zeros((64, 128, 3), np.uint8)
    photo[:, 64:] = 255
    grey = np.full_like(photo, 128)
    metrics = ev.photo_metrics(photo, grey)
    assert metrics.black_lifted == 1.0 and metrics.white_dimmed == 1.0
    assert 0.3 < metrics.black_share < 0.5 and 0.3 < metrics.white_share < 0.5
    assert ev.photo_metrics(photo, photo).black_lifted == 0.0
    assert ev.photo_metrics(photo, photo).white_dimmed == 0.0
    none = ev.photo_metrics(grey, grey)
    assert none.black_lifted is None and none.white_dimmed is None


def test_opencv_filters_keep_the_size():
    rgb8 = np.repeat(natural(32, 48).astype(np.uint8)[..., None], 3, axis=2)
    for name, apply in ev.OPENCV_FILTERS.items():
        out = apply(rgb8)
        assert out.shape == rgb8.shape and out.dtype == np.uint8, name


def test_tiles_and_sheets():
    assert report.tile_size((1024, 683)) == (512, 342)
    assert report.tile_size((48, 32)) == (48, 32)
    tiles = [report.labelled_tile(np.zeros((64, 96, 3), np.uint8), f"t{i}", "x", (48, 32))
             for i in range(5)]
    assert len({t.shape for t in tiles}) == 1 and tiles[0].shape[1] == 48
    sheet = report.contact_sheet(tiles, columns=4, gap=4)
    height = tiles[0].shape[0]
    assert sheet.shape == (2 * height + 3 * 4, 4 * 48 + 5 * 4, 3)


def test_goals_mark_the_cells_that_miss():
    row = {"photo": "p", "method": "m", "kind": "preset", "seconds": 0.5, "peak_bytes": 2e6,
           "metrics": {"tone_error": 20.0, "ssim": 0.9, "black_lifted": None,
                       "white_dimmed": 0.25, "faint": 0.3}}
    cells = report.table_cells([row], report.Goals(tone=15, ssim=0.8, faint=0.45))[0]
    assert cells[2] == f"20.0 {report.MISS}" and cells[3] == "0.900"
    assert cells[4] == f"0.30 {report.MISS}"
    assert cells[5] == "–" and cells[6] == "25%" and cells[8] == "2"
    assert report.MISS not in "".join(report.table_cells([row], report.Goals())[0])
    entry = report.summary([row], report.Goals(faint=0.45))[0]
    assert entry["faint"] == entry["faint_least"] == 0.3 and entry["misses"] == 1
    assert "---:" in report.markdown_table(report.HEADER, [cells])


def photo(path, seed: int):
    rng = np.random.default_rng(seed)
    y = np.linspace(0.02, 0.95, 48)[None, :, None].repeat(32, axis=0)
    write_image(path, np.clip(y + 0.08 * rng.standard_normal((32, 48, 3)), 0, 1))
    return path


def test_a_small_run_writes_sheets_outputs_and_tables(renderer, tmp_path, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    photo(photos / "a.png", 0)
    photo(photos / "b.png", 1)
    (photos / "notes.txt").write_text("not a picture")
    out = tmp_path / "out"
    args = build_parser().parse_args([
        "evaluate", "photos", str(photos), "-o", str(out), "--preset", "stipple",
        "--set", "frequency=60", "--size", "48", "--goal-tone", "0", "--goal-ssim", "0.5",
        "--no-gmic"])
    assert evaluate.run_with(renderer, args) == 0
    printed = capsys.readouterr().out
    assert "stipple" in printed and "cv2.stylization" in printed

    for name in ("a", "b"):
        sheet = read_image(out / f"{name}-sheet.png")
        assert sheet.size[0] == 4 * 48 + 5 * 4  # input and three filters, then the preset
        assert read_image(out / name / "stipple.png").size == (48, 32)
    results = json.loads((out / "results.json").read_text())
    assert results["presets"] == ["stipple"] and results["photos"] == ["a", "b"]
    assert len(results["rows"]) == 2 * (1 + len(ev.OPENCV_FILTERS))
    preset_rows = [r for r in results["rows"] if r["kind"] == "preset"]
    assert all(r["seconds"] > 0 and r["peak_bytes"] > 0 for r in preset_rows)
    assert all("tone_error" in r["misses"] for r in results["rows"])  # a goal of 0 is missed
    table = (out / "results.md").read_text()
    assert "| a | stipple |" in table and "| b | cv2.xphoto.oilPainting |" in table
    assert report.MISS in table


def test_missing_or_empty_folders_are_refused(tmp_path, capsys):
    # Both fail before a GL context is made, so the command line runs in-process.
    assert main(["evaluate", "photos", str(tmp_path / "none"), "-o", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.txt").write_text("")
    assert main(["evaluate", "photos", str(tmp_path / "empty"), "-o", str(tmp_path / "o")]) == 2
    assert "holds no image files" in capsys.readouterr().err


def test_the_detail_window_finds_the_textured_patch():
    # Flat grey with one patch of noise: the window of the patch's size with the largest mean
    # gradient is the patch itself; the Sobel kernel reaches one pixel past its edges, so a
    # window a pixel or two off sees nearly as much, hence the 2-pixel tolerance.
    rng = np.random.default_rng(4)
    picture = np.full((96, 128, 3), 120, np.uint8)
    picture[40:70, 70:100] = rng.integers(0, 256, (30, 30, 1), dtype=np.uint8)
    x, y = report.detail_window(picture, 30)
    assert abs(x - 70) <= 2 and abs(y - 40) <= 2
    # Wider than the picture: a 96 x 96 window (the picture's height), covering the patch.
    x, y = report.detail_window(picture, 500)
    assert y == 0 and x <= 70 and x + 96 >= 100


def test_the_comparison_sheet_magnifies_the_window_pixel_for_pixel():
    rng = np.random.default_rng(5)
    photo8 = rng.integers(0, 256, (64, 96, 3), dtype=np.uint8)
    other = 255 - photo8
    sheet = report.comparison_sheet(photo8, [("ours", other, "a"), ("theirs", photo8, "b")],
                                "photo", zoom=3, window=(10, 20))
    whole = report.labelled_tile(photo8, "photo", "96x64")
    assert sheet.shape[1] == 3 * 96 + 4 * 4
    # The crops are 96 / 3 = 32 px a side, each pixel drawn as a 3 x 3 block (nearest
    # neighbour), so the magnified tiles repeat the photo's and the result's pixels exactly.
    top = 4 + whole.shape[0] + 4
    expected = np.kron(photo8[20:52, 10:42], np.ones((3, 3, 1), np.uint8))
    assert np.array_equal(sheet[top : top + 96, 4 : 4 + 96], expected)
    expected = np.kron(other[20:52, 10:42], np.ones((3, 3, 1), np.uint8))
    assert np.array_equal(sheet[top : top + 96, 104 : 104 + 96], expected)


GMIC = ev.gmic_executable()
needs_gmic = pytest.mark.skipif(GMIC is None, reason="G'MIC (the gmic program) is not "
                                "installed: scripts/setup.sh --gmic")


@needs_gmic
def test_gmic_filters_keep_the_size_and_are_measured():
    rgb8 = np.repeat(natural(32, 48).astype(np.uint8)[..., None], 3, axis=2)
    for name, look in ev.GMIC_FILTERS.items():
        out = ev.run_gmic(rgb8, look.pipeline(rgb8), GMIC)
        assert out.shape == rgb8.shape and out.dtype == np.uint8, name
        metrics = ev.photo_metrics(rgb8, out)
        assert 0 <= metrics.tone_error <= 255 and -1 <= metrics.ssim <= 1, name
    pencil = ev.run_gmic(rgb8, ev.GMIC_FILTERS["gmic pencilbw"].pipeline(rgb8), GMIC)
    assert np.array_equal(pencil[..., 0], pencil[..., 2])  # a grey drawing


@needs_gmic
def test_gmic_kuwahara_keeps_a_step_edge():
    # Kuwahara gives each pixel the mean of its least-varied quadrant; beside a step edge
    # that quadrant lies on one side, so the step comes back unblurred. Only the columns
    # beside the step may change: there the quadrants share the centre pixel's column and tie.
    picture = np.full((32, 48, 3), 60, np.uint8)
    picture[:, 24:] = 200
    out = ev.run_gmic(picture, ev.GMIC_FILTERS["gmic kuwahara"].pipeline(picture), GMIC)
    changed = np.flatnonzero(np.any(out != picture, axis=(0, 2)))
    assert set(changed) <= {23, 24, 25}


@needs_gmic
def test_a_gmic_error_is_reported_with_its_message():
    with pytest.raises(ev.GmicError, match="no_such_command"):
        ev.run_gmic(np.zeros((8, 8, 3), np.uint8), ["no_such_command", "3"], GMIC)


@needs_gmic
def test_a_small_run_with_gmic_measures_its_filters(renderer, tmp_path):
    photos = tmp_path / "photos"
    photos.mkdir()
    photo(photos / "a.png", 0)
    out = tmp_path / "out"
    args = build_parser().parse_args([
        "evaluate", "photos", str(photos), "-o", str(out), "--preset", "pointillism",
        "--size", "48", "--quiet"])
    assert evaluate.run_with(renderer, args) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["gmic"]["executable"] == GMIC
    gmic_rows = [r for r in results["rows"] if r["kind"] == "gmic"]
    assert [r["method"] for r in gmic_rows] == list(ev.GMIC_FILTERS)
    for row in gmic_rows:
        assert set(row["metrics"]) == set(ev.Metrics.__dataclass_fields__)
        assert row["seconds"] > 0 and row["pipeline"][0] in row["method"]
        assert read_image(out / row["output"]).size == (48, 32)
    # photo, three OpenCV filters, the preset and three G'MIC filters: two rows of four
    assert read_image(out / "a-sheet.png").size[0] == 4 * 48 + 5 * 4
    table = (out / "results.md").read_text()
    assert "## Against G'MIC" in table and "| a | pointillism |" in table
    assert "gmic cartoon" in table.split("## Against G'MIC")[1]


def test_without_gmic_the_run_says_so_once_and_skips_it(renderer, tmp_path, monkeypatch,
                                                        capsys):
    monkeypatch.setattr(ev, "gmic_executable", lambda: None)
    photos = tmp_path / "photos"
    photos.mkdir()
    photo(photos / "a.png", 0)
    photo(photos / "b.png", 1)
    out = tmp_path / "out"
    args = build_parser().parse_args([
        "evaluate", "photos", str(photos), "-o", str(out), "--preset", "stipple",
        "--set", "frequency=60", "--size", "48"])
    assert evaluate.run_with(renderer, args) == 0
    assert capsys.readouterr().err.count("no gmic program found") == 1
    results = json.loads((out / "results.json").read_text())
    assert results["gmic"] is None and {r["kind"] for r in results["rows"]} == {"opencv",
                                                                              "preset"}
    assert "skipped" in (out / "results.md").read_text()
