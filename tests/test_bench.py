"""``stylize bench``: the quick run's JSON and plot, and the pieces its numbers rest on.

Benchmarks are not timed tests: nothing here asserts a speed. What is asserted is
that the rows are well formed and self-consistent, that the sweep really evaluates the
Gaussians per pixel it claims, that the floor shader really computes what it is timed for,
and that ``LCSN_SLOPES=0`` removes only the slopes.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from stylize.base.errors import StylizeError
from stylize.benchmark import QUICK_CONFIG, VARIANT_NAMES, plot_from_report, sweep_preset
from stylize.benchmark.plot import PAPER_COLORS, PLOT_COLORS, PLOT_SIZE
from stylize.benchmark.scenes import FLOOR, WINDOW_MARGIN, BenchScene
from stylize.benchmark.timing import (
    FLOOR_STEP,
    FrameTimer,
    choose_timer,
    floor_program,
    fullscreen_draw,
)
from stylize.cli import command_line as cli
from stylize.engine.kernel_pack import pack_kernel
from stylize.engine.presets import load_preset
from stylize.io.images import read_image, srgb_encode

REQUIRED_KEYS = {"scene", "variant", "culling", "width", "height", "gaussians_per_pixel",
                 "evaluated_per_pixel", "ms_median", "ms_min", "ms_max", "renderer"}
SCENES = [f"sweep{n}" for n in QUICK_CONFIG.sweep_kernels] + list(QUICK_CONFIG.scenes)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One ``stylize bench --quick`` in its own process (it makes its own GL context)."""
    folder = tmp_path_factory.mktemp("bench")
    json_path, plot_path = folder / "bench.json", folder / "fig5.png"
    done = subprocess.run(
        [sys.executable, "-m", "stylize", "bench", "--quick", "--json", str(json_path),
         "--plot", str(plot_path)],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(json_path.read_text()), plot_path, done.stdout


@pytest.mark.slow
def test_quick_json_has_every_row(quick_run):
    report, _, stdout = quick_run
    rows = report["rows"]
    # Every scene: one floor row, and each of the five variants with culling off and on.
    expected = {(s, FLOOR, False) for s in SCENES} | {
        (s, v, c) for s in SCENES for v in VARIANT_NAMES for c in (False, True)}
    assert {(r["scene"], r["variant"], r["culling"]) for r in rows} == expected
    assert len(rows) == len(expected)
    for row in rows:
        assert REQUIRED_KEYS <= set(row), row
        assert row["renderer"] == report["renderer"] and row["renderer"]
        assert 0 < row["ms_min"] <= row["ms_median"] <= row["ms_max"]
        assert len(row["ms_samples"]) >= 5  # the benchmark's rule: median of at least five
        assert row["draws_per_sample"] == 1  # --quick times single draws
        # Each row's ratio is to the floor timed at the row's own Gaussians per pixel.
        assert row["ratio_to_floor"] == pytest.approx(row["ms_median"] / row["floor_ms"])
        assert row["evaluated_per_pixel"] <= row["gaussians_per_pixel"] * (1 + 1e-6) + 0.5
    assert report["renderer"] in stdout  # the tables name the renderer too


@pytest.mark.slow
def test_quick_counts_follow_their_definitions(quick_run):
    report, _, _ = quick_run
    for row in report["rows"]:
        if row["variant"] == FLOOR:
            # The floor loops round(nominal) times: within half a Gaussian of the nominal.
            assert abs(row["evaluated_per_pixel"] - row["gaussians_per_pixel"]) <= 0.5
        elif not row["culling"]:
            # Without culling, everything in the window is evaluated.
            assert row["evaluated_per_pixel"] == pytest.approx(row["gaussians_per_pixel"])
        if row["scene"].startswith("sweep") and row["variant"] in ("pavie", "ours", FLOOR):
            # Unfiltered sweep window: floor(p ± (1 - m)) spans 3 cells except on a fraction
            # m of each axis, so (3 - 2m)² cells × 1 impulse × N Gaussians on average; the
            # image is a few cells, so allow 2% for where the pixels happen to fall.
            n = row["gaussians_per_kernel"]
            assert row["gaussians_per_pixel"] == pytest.approx((3 - 2 * WINDOW_MARGIN) ** 2 * n,
                                                               rel=0.02)


def test_quick_agreement_and_targets_are_reported(quick_run):
    report, _, _ = quick_run
    pairs = {(a["scene"], a["filter"]) for a in report["agreement"]}
    assert pairs == {(s, f) for s in SCENES for f in ("none", "analytic")}
    for a in report["agreement"]:
        for key in ("height", "albedo", "slope"):
            # Culling drops Gaussians beyond 4.5σ (exp(-10.1) = 4e-5 of an amplitude each): the
            # difference is small but not zero, and never more than the whole output.
            assert 0.0 <= a[key] < 0.05, a
    names = [t["target"] for t in report["targets"]]
    assert len(names) == 7
    for target in report["targets"]:
        assert target["pass"] in (True, False, None)
        if target["worst"] is not None:
            assert math.isfinite(target["worst"]) and target["cases"] > 0


def _plot_pixels(path) -> np.ndarray:
    image = read_image(path)
    assert image.size == PLOT_SIZE
    return np.round(srgb_encode(image.rgb()) * 255).astype(int)


def _color_hits(pixels: np.ndarray, color) -> int:
    return int(np.all(np.abs(pixels - np.array(color)) <= 2, axis=2).sum())


def test_quick_plot_draws_every_curve(quick_run):
    _, plot_path, _ = quick_run
    pixels = _plot_pixels(plot_path)
    for name, color in PLOT_COLORS.items():
        # Each curve's colour is drawn (markers are solid discs, so exact pixels exist).
        assert _color_hits(pixels, color) > 50, f"{name} is not in the plot"
    for gpu, color in PAPER_COLORS.items():
        # The paper's Table 1 is drawn beside this run's scenes, one series per GPU.
        assert _color_hits(pixels, color) > 50, f"paper's {gpu} is not in the plot"
    assert (pixels > 250).all(axis=2).mean() > 0.6  # mostly white paper, not a blank fill


def _saved(report: dict, folder) -> str:
    path = folder / "bench.json"
    path.write_text(json.dumps(report))
    return str(path)


@pytest.mark.slow
def test_plot_from_a_saved_report(quick_run, tmp_path):
    report, plot_path, _ = quick_run
    out = plot_from_report(_saved(report, tmp_path), tmp_path / "again.png")
    # The same report draws the same plot (matplotlib's Agg output is deterministic).
    assert np.abs(_plot_pixels(out) - _plot_pixels(plot_path)).max() <= 1


def test_plot_without_matplotlib_names_the_extra(quick_run, tmp_path, monkeypatch):
    report, _, _ = quick_run
    for name in ("matplotlib", "matplotlib.figure", "matplotlib.ticker",
                 "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    with pytest.raises(StylizeError, match=r"pip install stylize\[bench\]"):
        plot_from_report(_saved(report, tmp_path), tmp_path / "fig5.png")
    # The command fails before it times anything, so nothing is written.
    argv = ["bench", "--quick", "--plot", str(tmp_path / "fig5.png")]
    assert cli.main(argv) == 2
    assert not (tmp_path / "fig5.png").exists()


def test_timer_follows_the_device(renderer):
    method, why = choose_timer(renderer, "auto")
    assert method in ("query", "clock") and why
    assert choose_timer(renderer, "clock") == ("clock", "asked for")
    # Asked for queries, the renderer's timer query is the probe (llvmpipe has them too).
    assert choose_timer(renderer, "query") == ("query", "GL_TIME_ELAPSED")


def test_sweep_kernel_reaches_one_cell():
    # |μ| + 4.5σmax = 1 - WINDOW_MARGIN: the window is 3×3 cells for every kernel size.
    for n in (1, 4, 11):
        pack = pack_kernel(sweep_preset(n))
        assert pack.count == n
        assert pack.kernel_reach == pytest.approx(1.0 - WINDOW_MARGIN, abs=1e-12)


def test_floor_computes_its_gaussians(renderer):
    # The floor must really evaluate `count` Gaussians (no pass folded away), so compare its
    # height and albedo with float64: q starts at the pixel's offset from its cell centre and
    # moves by FLOOR_STEP (wrapped into the cell) after each pass over the kernel. float32
    # terms err by about 1e-6 of their size (the exponent is below 50 where a term exceeds
    # 1e-20), so 1e-4 of the largest value covers 13 terms with a wide margin.
    preset = sweep_preset(3)
    size, uv, count = (8, 6), (0.1, 0.2, 0.15, 0.24), 13
    scene = BenchScene("t", "fig5", preset, size, uv)
    pack = pack_kernel(preset, dtype=np.float64)
    with FrameTimer(renderer, size, "clock") as timer:
        program = floor_program(renderer, scene, count)
        # A sample of at least 20 ms: an 8×6 draw takes well under that, so it is repeated.
        samples, draws = timer.measure([fullscreen_draw(renderer, program)], warmup=1,
                                       repeats=5, sample_ms=20.0)
        data = timer.framebuffer.read(components=4, attachment=0, dtype="f4")
    assert draws[0] > 1 and len(samples[0]) == 5
    assert all(0 < ms < 20.0 for ms in samples[0])  # time per draw, not per sample
    gpu = np.frombuffer(data, np.float32).reshape(size[1], size[0], 4)
    cols, rows = np.meshgrid(np.arange(size[0]) + 0.5, np.arange(size[1]) + 0.5)
    p = np.stack([(uv[0] + cols * (uv[2] - uv[0]) / size[0]) * preset.frequency,
                  (uv[1] + rows * (uv[3] - uv[1]) / size[1]) * preset.frequency], axis=-1)
    q = p - np.floor(p) - 0.5
    height = np.zeros(cols.shape)
    albedo = np.zeros((*cols.shape, 3))
    for i in range(count):
        j = i % pack.count
        e = q - pack.mean_amp[j, :2]
        a, b, c = pack.inv[j, :3]
        g = pack.mean_amp[j, 2] * np.exp(-0.5 * (a * e[..., 0] ** 2 + 2 * b * e[..., 0]
                                                 * e[..., 1] + c * e[..., 1] ** 2))
        height += g
        albedo += g[..., None] * pack.color[j, :3]
        if j == pack.count - 1:
            q = q + np.array(FLOOR_STEP) + 0.5
            q = q - np.floor(q) - 0.5
    assert height.max() > 0.1  # the window sees real Gaussians, not only tails
    assert np.abs(gpu[..., 3] - height).max() < 1e-4 * height.max()
    assert np.abs(gpu[..., :3] - albedo).max() < 1e-4 * albedo.max()


def test_slopes_off_changes_only_the_slopes(renderer):
    # LCSN_SLOPES=0 removes the gradient arithmetic and nothing else: height and albedo are the
    # same sums (1e-5 of the peak allows a different fused-multiply-add contraction), slopes 0.
    preset = load_preset("hive")
    for filter_ in ("analytic", "none"):
        full = renderer.render_texture(preset, size=(20, 16), filter=filter_)
        bare = renderer.render_texture(preset, size=(20, 16), filter=filter_, slopes=False)
        peak = np.abs(full.height).max()
        assert np.abs(bare.height - full.height).max() < 1e-5 * peak
        assert np.abs(bare.albedo - full.albedo).max() < 1e-5 * np.abs(full.albedo).max()
        assert not bare.dhdu.any() and not bare.dhdv.any()
        assert np.abs(full.dhdu).max() > 0  # the default still has them


@pytest.mark.parametrize("args, message", [
    (["--repeats", "3"], "at least 5"),
    (["--kernels", "0"], "out of range"),
    (["--variants", "fast"], "is not one of"),
    (["--plot", "{tmp}/fig.jpg"], "PNG"),
])
def test_bad_options_fail_before_any_output(tmp_path, capsys, args, message):
    out = tmp_path / "bench.json"
    argv = ["bench", "--quick", "--json", str(out)] + [a.format(tmp=tmp_path) for a in args]
    assert cli.main(argv) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
