"""The paper's Fig. 5 from a report, drawn with matplotlib (``pip install stylize[bench]``).

Three panels, log-log: the sweep's time per draw against Gaussians per pixel with culling off
(the paper's evaluation of every Gaussian of the 3×3 cells) and on, one curve per variant and
the floor dashed; then the Table 1 scenes, this run's full model beside the paper's Table 1.
The paper's text gives Fig. 5 only as a plot, with no data point (see :mod:`.paper`), so
Table 1's times are the paper's series here.

matplotlib is imported only to draw, through its object interface (``Figure`` on an Agg
canvas): no pyplot, no global state, no display.
"""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import numpy as np

from ..base.errors import StylizeError
from ..io.images import srgb_decode, write_image
from .config import BenchConfig
from .paper import PAPER_TABLE1_GAUSSIANS_PER_CELL, PAPER_TABLE1_MS_BY_GPU, PAPER_TABLE1_SIZE
from .scenes import FLOOR, FULL_MODEL, VARIANT_NAMES, VARIANTS

PLOT_COLORS = {  # sRGB, 0-255
    "pavie": (214, 39, 40), "ours": (31, 119, 180), "ours_filtered": (44, 160, 44),
    "ours_partials": (255, 127, 14), "ours_partials_filtered": (148, 103, 189),
    FLOOR: (110, 110, 110),
}
PAPER_COLORS = {"GTX 2080": (20, 20, 20), "GTX 1080Ti": (140, 86, 75)}  # sRGB, 0-255
PAPER_MARKERS = {"GTX 2080": "s", "GTX 1080Ti": "^"}
PLOT_SIZE = (1500, 560)
"""Width and height of the plot, pixels."""
_DPI = 100
MISSING_MATPLOTLIB = "the Fig. 5 plot needs matplotlib: pip install stylize[bench]"


def _matplotlib():
    try:
        from matplotlib import ticker
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise StylizeError(MISSING_MATPLOTLIB) from None
    return Figure, FigureCanvasAgg, ticker


def check_plot_request(path: str | os.PathLike, config: BenchConfig) -> None:
    """Fail before a run whose plot cannot be drawn: not a PNG name, no sweep, no matplotlib.

    Example:

    >>> from stylize.benchmark import QUICK_CONFIG, check_plot_request
    >>> check_plot_request("fig5.png", QUICK_CONFIG)  # a PNG, a sweep: the run may start
    >>> check_plot_request("fig5.jpg", QUICK_CONFIG)
    Traceback (most recent call last):
    ...
    stylize.base.errors.StylizeError: fig5.jpg: the plot is written as PNG (use a .png name)
    """
    if Path(path).suffix.lower() != ".png":
        raise StylizeError(f"{path}: the plot is written as PNG (use a .png name)")
    if not config.sweep_kernels:
        raise StylizeError("--plot: the Fig. 5 sweep was not run (--kernels none)")
    if importlib.util.find_spec("matplotlib") is None:
        raise StylizeError(MISSING_MATPLOTLIB)


def _rgb(color: tuple[int, int, int]) -> tuple[float, float, float]:
    return tuple(c / 255.0 for c in color)


def _log_axis(axis, values: list[float], ticker) -> None:
    """A log scale labelled in plain numbers: at 1, 2, 5 × 10^k, or every integer multiple
    where the data spans less than a factor of 4."""
    spread = max(values) / min(values) if values and min(values) > 0 else 10.0
    subs = (1.0, 2.0, 5.0) if spread >= 4 else tuple(float(k) for k in range(1, 10))
    axis.set_major_locator(ticker.LogLocator(subs=subs))
    axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_locator(ticker.LogLocator(subs="all"))
    axis.set_minor_formatter(ticker.NullFormatter())


def _sweep_panel(ax, rows: list[dict], title: str) -> None:
    """ms (median, bars from min to max) against Gaussians per pixel, one curve per variant."""
    labels = {v.name: v.label for v in VARIANTS}
    labels[FLOOR] = "floor (arithmetic only)"
    for name in (FLOOR, *VARIANT_NAMES):
        curve = sorted((r for r in rows if r["variant"] == name),
                       key=lambda r: r["gaussians_per_pixel"])
        if not curve:
            continue
        x = [r["gaussians_per_pixel"] for r in curve]
        y = np.array([r["ms_median"] for r in curve])
        spread = [y - [r["ms_min"] for r in curve], [r["ms_max"] for r in curve] - y]
        ax.errorbar(x, y, yerr=spread, color=_rgb(PLOT_COLORS[name]), marker="o",
                    markersize=6, linewidth=2, elinewidth=1, capsize=2,
                    linestyle="--" if name == FLOOR else "-", label=labels[name])
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("Gaussians / pixel (window without culling)")
    ax.grid(True, which="major", color="0.88", linewidth=0.8)


def _name_tick(ticks: dict[float, list[str]], gaussians_per_cell: float, scene: str) -> None:
    names = ticks.setdefault(gaussians_per_cell, [])
    if scene not in names:
        names.append(scene)


def _table1_panel(ax, report: dict, ticker) -> None:
    """This run's Table 1 scenes (the full model, culling off and on) and the paper's."""
    rows = [r for r in report["rows"] if r["group"] == "table1"]
    timed = [v for v in VARIANT_NAMES if any(r["variant"] == v for r in rows)]
    variant = FULL_MODEL if FULL_MODEL in timed else (timed[-1] if timed else None)
    label = next((v.label for v in VARIANTS if v.name == variant), "")
    ticks: dict[float, list[str]] = {}
    size = ""
    for culling, style, marker in ((False, "-", "o"), (True, ":", "D")):
        curve = sorted((r for r in rows if r["variant"] == variant and r["culling"] == culling),
                       key=lambda r: r["gaussians_per_kernel"] * r["impulses_per_cell"])
        if not curve:
            continue
        size = f"{curve[0]['width']}x{curve[0]['height']}"
        x = [r["gaussians_per_kernel"] * r["impulses_per_cell"] for r in curve]
        for gpc, r in zip(x, curve, strict=True):
            _name_tick(ticks, gpc, r["scene"])
        ax.plot(x, [r["ms_median"] for r in curve], color=_rgb(PLOT_COLORS[variant]),
                linestyle=style, marker=marker, markersize=6, linewidth=2,
                label=f"this run {size}: {label}, culling {'on' if culling else 'off'}")
    # Paper, Table 1 (§7, "Performance of 2D LCSN evaluations in Fig 6 for 2048*2048
    # textures"): Gauss/cell 5, 20, 40 and ms 5.1, 15.7, 28.8 (GTX 1080Ti), 3.3, 10.7, 19.4
    # (GTX 2080), as .paper keeps them. No other number of the paper is drawn.
    paper_size = f"{PAPER_TABLE1_SIZE[0]}x{PAPER_TABLE1_SIZE[1]}"
    for gpu, times in PAPER_TABLE1_MS_BY_GPU.items():
        x = [PAPER_TABLE1_GAUSSIANS_PER_CELL[scene] for scene in times]
        for gpc, scene in zip(x, times, strict=True):
            _name_tick(ticks, gpc, scene)
        ax.plot(x, list(times.values()), color=_rgb(PAPER_COLORS[gpu]), linestyle="-",
                linewidth=1, marker=PAPER_MARKERS[gpu], markersize=8,
                label=f"paper Table 1 {paper_size}: {gpu}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(sorted(ticks), [f"{gpc:g}\n{', '.join(ticks[gpc])}" for gpc in sorted(ticks)])
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    ms = [float(y) for line in ax.get_lines() for y in line.get_ydata()]
    _log_axis(ax.yaxis, ms, ticker)
    # Room above the data for the legend: a third of the panel's height, in log space.
    low, high = min(ms) / 1.25, max(ms) * 1.25
    ax.set_ylim(low, high * (high / low) ** 0.5)
    ax.set_xlabel("Gaussians / cell (Table 1's column)")
    ax.set_ylabel("time per draw, ms")
    ax.set_title(f"Table 1 scenes: this run {size or '(not run)'}, paper {paper_size}\n"
                 "(the paper's text gives Table 1's times, no Fig. 5 data point)", fontsize=10)
    ax.grid(True, which="major", color="0.88", linewidth=0.8)
    ax.legend(fontsize=8, loc="upper left")


def draw_sweep_plot(report: dict) -> np.ndarray:
    """The paper's Fig. 5 from the sweep rows: ms against Gaussians per pixel, culling off
    (the paper's setting) left, culling on in the middle, the floor dashed; the Table 1
    scenes beside the paper's Table 1 right. (H, W, 3) float32 linear, PLOT_SIZE."""
    sweep = [r for r in report["rows"] if r["group"] == "fig5"]
    if not sweep:
        raise StylizeError("--plot: the Fig. 5 sweep was not run (no --kernels)")
    Figure, FigureCanvasAgg, ticker = _matplotlib()
    fig = Figure(figsize=(PLOT_SIZE[0] / _DPI, PLOT_SIZE[1] / _DPI), dpi=_DPI,
                 layout="constrained")
    canvas = FigureCanvasAgg(fig)
    off_ax, on_ax, table_ax = fig.subplots(1, 3, width_ratios=(1.0, 1.0, 0.9))
    on_ax.sharey(off_ax)
    floor = [r for r in sweep if r["variant"] == FLOOR]
    size = f"{sweep[0]['width']}x{sweep[0]['height']}"
    panels = ((off_ax, "culling off (the paper's 3x3 cells)", False),
              (on_ax, "culling on", True))
    ms: list[float] = []
    for ax, title, culling in panels:
        rows = floor + [r for r in sweep if r["variant"] != FLOOR and r["culling"] == culling]
        _sweep_panel(ax, rows, f"Fig. 5 sweep, {title}, {size}")
        ms += [r[key] for r in rows for key in ("ms_min", "ms_max")]
        ax.set_xscale("log")
        ax.set_yscale("log")
        _log_axis(ax.xaxis, [r["gaussians_per_pixel"] for r in sweep], ticker)
    _log_axis(off_ax.yaxis, ms, ticker)
    off_ax.set_ylabel("time per draw, ms (median; bars: min to max)")
    _table1_panel(table_ax, report, ticker)
    handles, labels = off_ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    fig.suptitle(f"stylize bench: {report['renderer']}, timer {report['timer']}, "
                 f"{report['date']}", fontsize=10)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return srgb_decode(rgba[..., :3].astype(np.float32) / 255.0)


def write_plot(report: dict, path: str | os.PathLike) -> Path:
    """Draw the plot and write it as a PNG that names the command and renderer it shows.

    Example:

    >>> from stylize.benchmark import bench_config, run_bench, write_plot
    >>> config = bench_config(quick=True, sweep_size=(16, 8), scenes=(), variants=("ours",))
    >>> report = run_bench(renderer, config)
    >>> write_plot(report, "fig5.png")  # not run: matplotlib draws it in 4 s  # doctest: +SKIP
    PosixPath('fig5.png')
    """
    return write_image(path, draw_sweep_plot(report), ["R", "G", "B"],
                       {"command": report.get("command", ""), "renderer": report["renderer"]})


def plot_from_report(json_path: str | os.PathLike, png_path: str | os.PathLike) -> Path:
    """The plot of a report saved by ``stylize bench --json``.

    Example:

    >>> from stylize.benchmark import plot_from_report
    >>> plot_from_report("bench.json", "fig5.png")  # not run: 4 s of matplotlib  # doctest: +SKIP
    PosixPath('fig5.png')
    >>> plot_from_report("no-such-report.json", "fig5.png")
    Traceback (most recent call last):
    ...
    stylize.base.errors.StylizeError: no-such-report.json: cannot read the report (...)
    """
    try:
        report = json.loads(Path(json_path).read_text("utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise StylizeError(f"{json_path}: cannot read the report ({exc})") from None
    return write_plot(report, png_path)
