"""Benchmarks that reproduce the paper's performance figures (Cavalier et al. 2019, §7).

* **Fig. 5**: time against Gaussians per pixel at 1920×1080 for Pavie et al.'s homogeneous
  parameterization and the paper's covariance one, with and without the analytic filter and
  the partial derivatives (slopes). The sweep's presets are built here (:func:`sweep_preset`).
* **Table 1**: the bundled presets ``hive``, ``fiber`` and ``sparkles`` at 2048² (paper: 3.3,
  10.7 and 19.4 ms on a GTX 2080).
* **floor**: ``shaders/bench_floor.frag`` evaluates as many Gaussians per pixel with no hash and no
  cell logic; every row's ``ratio_to_floor`` is its time over ``floor_ms``, the floor's time
  for the row's ``gaussians_per_pixel`` (filtered windows are a little wider, so the filtered
  variants' floor evaluates a few more).

Definitions (also in BENCHMARKS.md):

* ``gaussians_per_pixel``: the mean over the image of the Gaussians ``lcsn_evaluate`` evaluates
  per pixel with culling off (``LCSN_COUNT``), i.e. window cells × kept impulses × Gaussians
  per kernel: the nominal count of the paper's 3×3-cell evaluation. The sweep's kernels make the
  window exactly 3×3 cells and keep every impulse, so there it is 9 × N for N Gaussians.
* ``evaluated_per_pixel``: the same mean for the row's own settings (with culling, what was
  really evaluated); for the floor, its loop count.

Timing: a full-image draw into a framebuffer of the benchmark size, never a readback: GL timer
queries (``GL_TIME_ELAPSED``) on hardware; on software rasterizers the query does not cover
the deferred rasterization (llvmpipe: 12 ms reported for a 236 ms draw), so ``finish()`` and a
wall clock. Warm-up draws first (llvmpipe compiles a shader on its first draw), then the
median, minimum and maximum of at least five samples; a sample is the time per draw of as many
consecutive draws as last ``sample_ms`` together (one draw when it is 0).

Only the renderer (and the :class:`FrameTimer` it lends its context to) touches the GPU; the
scene descriptions, targets, tables and the plot are plain Python and numpy.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import moderngl
import numpy as np

from . import gl
from .errors import StylizeError
from .images import srgb_decode
from .model import MAX_GAUSSIANS, REACH_SIGMAS, Preset, load_preset, preset_from_dict
from .renderer import Renderer, TextureResult, bind_view, noise_defines

MIN_REPEATS = 5
DEFAULT_SAMPLE_MS = 25.0
"""A timed sample repeats a draw until it lasts this long (FrameTimer.measure)."""
TIMERS = ("auto", "query", "clock")


@dataclass(frozen=True)
class Variant:
    """One curve of the paper's Fig. 5."""

    name: str
    label: str
    parameterization: str
    filter: str
    slopes: bool


VARIANTS = (
    Variant("pavie", "Pavie et al.", "pavie", "none", False),
    Variant("ours", "Ours", "covariance", "none", False),
    Variant("ours_filtered", "Ours (Filtered)", "covariance", "analytic", False),
    Variant("ours_partials", "Ours + Partials", "covariance", "none", True),
    Variant("ours_partials_filtered", "Ours + Partials (Filtered)", "covariance", "analytic",
            True),
)
VARIANT_NAMES = tuple(v.name for v in VARIANTS)
FLOOR = "floor"
FULL_MODEL = "ours_partials_filtered"
"""The variant Table 1 is compared on: everything the engine computes by default."""

TABLE1_SCENES = ("hive", "fiber", "sparkles")
PAPER_TABLE1_MS = {"hive": 3.3, "fiber": 10.7, "sparkles": 19.4}
"""Paper Table 1, GTX 2080, 2048×2048."""
PAPER_TABLE1_SIZE = (2048, 2048)
PAPER_FIG5_SIZE = (1920, 1080)

SWEEP_KERNELS = (1, 2, 3, 4, 6, 8, 11)
"""Gaussians per kernel of the Fig. 5 sweep: 9 to 99 Gaussians per pixel (9 cells, 1 impulse)."""
SWEEP_FREQUENCY = 16.0
"""Cells per unit of u in the sweep's presets."""
SWEEP_PIXELS_PER_CELL = 120.0
"""The sweep's scale at every size: 16 cells across 1920 pixels, as a full-size run; a smaller
--size renders a corner of that image, so the footprint (σ_P = 1/240 cell) stays the same."""
SWEEP_SIGMAS = (0.15, 0.05)
"""Standard deviations of each sweep Gaussian, cells."""
WINDOW_MARGIN = 1e-3
"""The sweep kernel's reach |μ| + 4.5σmax is 1 - WINDOW_MARGIN cells: floor(p ± reach) spans 3
cells per axis except on a 1e-3 fraction of pixels, so the unfiltered window is 3×3 cells (the
filtered one adds 4.5σ_P, about 1/50 cell, so about 3.04² cells)."""


@dataclass(frozen=True)
class BenchScene:
    """A preset rendered at one size over one uv window; ``group`` is "fig5" or "table1"."""

    name: str
    group: str
    preset: Preset
    size: tuple[int, int]
    uv: tuple[float, float, float, float]

    @property
    def gaussians_per_kernel(self) -> int:
        return len(self.preset.kernel)


@dataclass(frozen=True)
class BenchConfig:
    sweep_size: tuple[int, int] = PAPER_FIG5_SIZE
    scene_size: tuple[int, int] = PAPER_TABLE1_SIZE
    sweep_kernels: tuple[int, ...] = SWEEP_KERNELS
    scenes: tuple[str, ...] = TABLE1_SCENES
    variants: tuple[str, ...] = VARIANT_NAMES
    repeats: int = MIN_REPEATS
    warmup: int = 2
    timer: str = "auto"
    sample_ms: float = DEFAULT_SAMPLE_MS
    quick: bool = False

    def validate(self) -> None:
        if self.repeats < MIN_REPEATS:
            raise StylizeError(f"--repeats: at least {MIN_REPEATS} draws are timed "
                               f"(got {self.repeats})")
        if self.warmup < 1:
            raise StylizeError("--warmup: at least one warm-up draw (the first draw compiles)")
        if not 0 <= self.sample_ms <= 10_000:
            raise StylizeError(f"--sample-ms: {self.sample_ms:g} is out of range (0 to 10000)")
        if self.timer not in TIMERS:
            raise StylizeError(f"--timer: {self.timer!r} is not one of {', '.join(TIMERS)}")
        for n in self.sweep_kernels:
            if not 1 <= n <= MAX_GAUSSIANS:
                raise StylizeError(f"--kernels: {n} Gaussians per kernel is out of range "
                                   f"(1 to {MAX_GAUSSIANS})")
        for name in self.variants:
            if name not in VARIANT_NAMES:
                raise StylizeError(f"--variants: {name!r} is not one of "
                                   f"{', '.join(VARIANT_NAMES)}")
        if not self.scenes and not self.sweep_kernels:
            raise StylizeError("nothing to time: no sweep kernels and no scenes")


QUICK_CONFIG = BenchConfig(sweep_size=(64, 36), scene_size=(64, 64), sweep_kernels=(1, 4, 11),
                           warmup=1, sample_ms=0.0, quick=True)
"""Every variant and scene, culling on and off, at sizes that run in about 5 s on llvmpipe."""


def sweep_preset(gaussians_per_kernel: int) -> Preset:
    """The Fig. 5 preset with ``gaussians_per_kernel`` Gaussians.

    One impulse per cell, always kept (density 1); N Gaussians of standard deviations
    SWEEP_SIGMAS, the j-th at radius r and angle 2πj/N, turned by πj/N, with r + 4.5σmax = 1 -
    WINDOW_MARGIN. Without culling every pixel then evaluates 3×3 cells × 1 impulse × N
    Gaussians, Pavie et al.'s evaluation; with culling, the pixels an impulse's kernel cannot
    reach (about 2/3 of the window) and the Gaussians farther than 4.5σ are skipped.
    """
    radius = 1.0 - WINDOW_MARGIN - REACH_SIGMAS * max(SWEEP_SIGMAS)
    n = gaussians_per_kernel
    kernel = []
    for j in range(n):
        around = 2.0 * math.pi * j / n
        kernel.append({
            "amplitude": 1.0,
            "offset": [radius * math.cos(around), radius * math.sin(around)],
            "scale": list(SWEEP_SIGMAS),
            "angle": math.pi * j / n,
        })
    return preset_from_dict({
        "name": f"sweep{n}",
        "description": f"stylize bench Fig. 5 sweep, {n} Gaussians per kernel",
        "frequency": SWEEP_FREQUENCY,
        "impulses_per_cell": 1,
        "density": 1.0,
        "jitter": 1.0,
        "weights": [0.5, 1.0],
        "seed": 5,
        "rotation_randomness": 1.0,
        "color": [0.8, 0.6, 0.3],
        "kernel": kernel,
    })


def bench_scenes(config: BenchConfig) -> list[BenchScene]:
    """The sweep scenes (SWEEP_PIXELS_PER_CELL, square pixels), then the Table 1 scenes."""
    scenes = []
    width, height = config.sweep_size
    cells = SWEEP_FREQUENCY * SWEEP_PIXELS_PER_CELL
    uv = (0.0, 0.0, width / cells, height / cells)
    for n in config.sweep_kernels:
        scenes.append(BenchScene(f"sweep{n}", "fig5", sweep_preset(n), config.sweep_size, uv))
    for name in config.scenes:
        preset = load_preset(name)
        scenes.append(BenchScene(name, "table1", preset, config.scene_size,
                                 preset.uv or (0.0, 0.0, 1.0, 1.0)))
    return scenes


def choose_timer(ctx: moderngl.Context, requested: str) -> tuple[str, str]:
    """("query" or "clock", why)."""
    if requested == "clock":
        return "clock", "asked for"
    renderer = gl.context_info(ctx)["renderer"]
    if requested == "auto" and gl.is_software(renderer):
        return "clock", ("software rasterizer: its GL_TIME_ELAPSED misses the deferred "
                         "rasterization")
    try:
        ctx.query(time=True)
    except Exception as exc:  # moderngl raises plain Exception when the driver lacks queries
        if requested == "query":
            raise StylizeError(f"--timer query: this driver has no timer queries ({exc})") from None
        return "clock", "the driver has no timer queries"
    return "query", "GL_TIME_ELAPSED"


Draw = Callable[[], None]
"""One full-image draw, as FrameTimer times it."""


class FrameTimer:
    """A framebuffer of one benchmark size (the two rgba32f targets of texture.frag) and a
    timer query, made on ``renderer``'s context; times full-image draws into it. Release
    explicitly or use ``with``."""

    def __init__(self, renderer: Renderer, size: tuple[int, int], method: str):
        self.renderer = renderer
        self.method = method
        self._gpu = renderer.resources()
        self.framebuffer = self._gpu.framebuffer([self._gpu.texture(size) for _ in range(2)])
        self.query = renderer.timer_query() if method == "query" else None

    def __enter__(self) -> FrameTimer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        self._gpu.release()

    def _draw_ms(self, draw: Draw, count: int = 1) -> float:
        """Milliseconds per draw of ``count`` consecutive draws, timed together."""
        if self.query is not None:
            with self.query:
                for _ in range(count):
                    draw()
            return self.query.elapsed / 1e6 / count
        self.renderer.finish()
        start = time.perf_counter()
        for _ in range(count):
            draw()
        self.renderer.finish()
        return (time.perf_counter() - start) * 1e3 / count

    def measure(self, draws: list[Draw], warmup: int, repeats: int, sample_ms: float = 0.0,
                on_round: Callable[[], None] | None = None,
                ) -> tuple[list[list[float]], list[int]]:
        """``repeats`` samples of each of ``draws``, milliseconds per draw, after ``warmup``
        untimed draws; and the draws per sample of each.

        A sample times as many consecutive draws as last at least ``sample_ms`` together (from
        one more timed draw after the warm-up): a draw of a few milliseconds is otherwise lost
        in the wall clock's and the driver's per-call noise. Round-robin: each round samples
        every program once, so a burst of other work on the machine slows one sample of each
        row rather than every sample of one row, and the ratios between rows stay fair.
        """
        self.framebuffer.use()
        for draw in draws:
            for _ in range(warmup):
                draw()
        self.renderer.finish()
        counts = [1] * len(draws)
        if sample_ms > 0:
            counts = [max(1, math.ceil(sample_ms / max(self._draw_ms(draw), 1e-3)))
                      for draw in draws]
        samples: list[list[float]] = [[] for _ in draws]
        for _ in range(repeats):
            for draw, count, out in zip(draws, counts, samples, strict=True):
                out.append(self._draw_ms(draw, count))
            if on_round:
                on_round()
        return samples, counts


def fullscreen_draw(renderer: Renderer, program: moderngl.Program, **uniforms) -> Draw:
    """A full-image draw of ``program`` that sets ``uniforms`` first: programs are cached and
    shared, so two rows may draw one program with different values (the two floors)."""
    vao = renderer.fullscreen(program)

    def draw() -> None:
        for name, value in uniforms.items():
            program[name].value = value
        vao.render(moderngl.TRIANGLES, vertices=3)

    return draw


def _bind_view(program: moderngl.Program, scene: BenchScene) -> None:
    """texture.frag's (and bench_floor.frag's) pixel layout for the whole image in one draw."""
    bind_view(program, scene.preset, scene.size, scene.uv)
    program["u_tile_origin"].value = (0.0, 0.0)


FLOOR_STEP = (0.37, 0.21)
"""bench_floor.frag's u_floor_step: cells the point moves after each pass over the kernel."""


def floor_program(renderer: Renderer, scene: BenchScene, count: int) -> moderngl.Program:
    """bench_floor.frag bound to ``scene``'s kernel and view, evaluating ``count`` Gaussians."""
    program = renderer.program("fullscreen.vert", "bench_floor.frag",
                               {"LCSN_MAX_GAUSSIANS": MAX_GAUSSIANS})
    renderer.bind_noise(program, scene.preset)
    _bind_view(program, scene)
    program["u_floor_count"].value = count
    program["u_floor_step"].value = FLOOR_STEP
    return program


def _peak_error(culled: np.ndarray, unculled: np.ndarray) -> float:
    """max |culled - unculled| / max |unculled| (0 for an all-zero output)."""
    peak = float(np.abs(unculled).max())
    return float(np.abs(culled - unculled).max()) / peak if peak > 0 else 0.0


def culling_agreement(culled: TextureResult, unculled: TextureResult) -> dict[str, float]:
    """Issue 6's equal-output test, per output: max |culled − unculled| / peak."""
    return {
        "height": _peak_error(culled.height, unculled.height),
        "albedo": _peak_error(culled.albedo, unculled.albedo),
        "slope": _peak_error(np.dstack([culled.dhdu, culled.dhdv]),
                             np.dstack([unculled.dhdu, unculled.dhdv])),
    }


def _load_average() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):  # not on every platform
        return None


def _summary(samples: list[float], draws: int) -> dict:
    return {"ms_median": statistics.median(samples), "ms_min": min(samples),
            "ms_max": max(samples), "ms_samples": [round(s, 4) for s in samples],
            "draws_per_sample": draws}


def run_bench(
    renderer: Renderer,
    config: BenchConfig,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Time every scene × variant × culling, plus the floor; return the report (JSON-ready).

    Per scene, four counted renders (filter none/analytic × culling off/on, read back) give
    ``gaussians_per_pixel``, ``evaluated_per_pixel`` and the culling agreement; the timed draws
    then render straight into a framebuffer.
    """
    config.validate()
    variants = [v for v in VARIANTS if v.name in config.variants]
    scenes = bench_scenes(config)
    info = renderer.info
    method, why = choose_timer(renderer.ctx, config.timer)
    load_before = _load_average()
    total = (4 + config.repeats) * len(scenes)  # counted renders, then timing rounds
    done = 0

    def step() -> None:
        nonlocal done
        done += 1
        if progress:
            progress(done, total)

    rows: list[dict] = []
    agreement: list[dict] = []
    for scene in scenes:
        counts: dict[tuple[str, bool], float] = {}
        for filter_ in ("none", "analytic"):
            results = {}
            for culling in (False, True):
                result = renderer.render_texture(scene.preset, scene.size, scene.uv,
                                                 filter=filter_, culling=culling, count=True)
                counts[filter_, culling] = float(result.evaluated.mean())
                results[culling] = result
                step()
            agreement.append({"scene": scene.name, "filter": filter_,
                              **culling_agreement(results[True], results[False])})
        base = {
            "group": scene.group, "scene": scene.name, "width": scene.size[0],
            "height": scene.size[1], "gaussians_per_kernel": scene.gaussians_per_kernel,
            "impulses_per_cell": scene.preset.impulses_per_cell,
            "renderer": info["renderer"], "timer": method,
        }
        # The floor evaluates as many Gaussians per pixel as a variant does with culling off:
        # the filtered window is a little wider (the footprint's reach), so the filtered
        # variants get a floor of their own count, timed with the rest (not a JSON row), when
        # any is timed; the "none" floor is the floor row.
        floor_filters = tuple(dict.fromkeys(["none", *(v.filter for v in variants)]))
        floor_counts = {f: max(1, round(counts[f, False])) for f in floor_filters}
        draws = [fullscreen_draw(renderer, floor_program(renderer, scene, floor_counts[f]),
                                 u_floor_count=floor_counts[f]) for f in floor_filters]
        combos = [(variant, culling) for variant in variants for culling in (False, True)]
        for variant, culling in combos:
            program = renderer.program(
                "fullscreen.vert", "texture.frag",
                noise_defines(variant.filter, variant.parameterization, culling, count=False,
                              slopes=variant.slopes, controls=False),
            )
            renderer.bind_noise(program, scene.preset)  # no control maps: nothing to release
            _bind_view(program, scene)
            draws.append(fullscreen_draw(renderer, program))
        with FrameTimer(renderer, scene.size, method) as timer:
            samples, per_sample = timer.measure(draws, config.warmup, config.repeats,
                                                config.sample_ms, on_round=step)
        floor_ms = {f: statistics.median(samples[i]) for i, f in enumerate(floor_filters)}
        rows.append({**base, "variant": FLOOR, "culling": False,
                     "gaussians_per_pixel": counts["none", False],
                     "evaluated_per_pixel": floor_counts["none"],
                     **_summary(samples[0], per_sample[0]), "floor_ms": floor_ms["none"],
                     "ratio_to_floor": 1.0})
        timed = zip(combos, samples[len(floor_filters):], per_sample[len(floor_filters):],
                    strict=True)
        for (variant, culling), times, count in timed:
            summary = _summary(times, count)
            rows.append({
                **base, "variant": variant.name, "culling": culling,
                "gaussians_per_pixel": counts[variant.filter, False],
                "evaluated_per_pixel": counts[variant.filter, culling],
                **summary, "floor_ms": floor_ms[variant.filter],
                "ratio_to_floor": summary["ms_median"] / floor_ms[variant.filter],
            })
        renderer.check_error(f"bench {scene.name}")
    report = {
        "schema": "stylize-bench/1",
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "device": info,
        "renderer": info["renderer"],
        "software": gl.is_software(info["renderer"]),
        "timer": method,
        "timer_reason": why,
        # Other work on the machine inflates wall-clock times: the 1-minute load average
        # before and after (CPU count for scale) says how much there was.
        "load_average": [load_before, _load_average()],
        "cpu_count": os.cpu_count(),
        "quick": config.quick,
        "repeats": config.repeats,
        "warmup": config.warmup,
        "sample_ms": config.sample_ms,
        "sweep_size": list(config.sweep_size),
        "scene_size": list(config.scene_size),
        "rows": rows,
        "agreement": agreement,
    }
    report["targets"] = evaluate_targets(report)
    return report


# -- targets (issue 6, item 3) --------------------------------------------------------------
def _index(rows: list[dict]) -> dict[tuple[str, str, bool], dict]:
    return {(r["scene"], r["variant"], r["culling"]): r for r in rows}


def _ratio_target(name: str, limit: float, cases: list[tuple[str, float]], at_most: bool = True,
                  note: str = "") -> dict:
    """A target over (where, ratio) cases: all ratios <= limit (or >= when not at_most)."""
    if not cases:
        return {"target": name, "limit": limit, "worst": None, "median": None, "where": "",
                "cases": 0, "pass": None, "note": note or "not measured in this run"}
    where, worst = (max if at_most else min)(cases, key=lambda c: c[1])
    passed = all((r <= limit) if at_most else (r >= limit) for _, r in cases)
    return {"target": name, "limit": limit, "worst": worst,
            "median": statistics.median(r for _, r in cases), "where": where,
            "cases": len(cases), "pass": passed, "note": note}


def evaluate_targets(report: dict) -> list[dict]:
    """Issue 6's targets, as ratios of medians from this one run on one device."""
    rows = report["rows"]
    index = _index(rows)
    scenes = list(dict.fromkeys(r["scene"] for r in rows))

    def pairs(numerator: str, denominator: str, cullings=(False, True)):
        out = []
        for scene in scenes:
            for culling in cullings:
                a, b = index.get((scene, numerator, culling)), index.get((scene, denominator,
                                                                          culling))
                if a and b:
                    where = f"{scene}, culling {'on' if culling else 'off'}"
                    out.append((f"{where}, {numerator}/{denominator}",
                                a["ms_median"] / b["ms_median"]))
        return out

    targets = [
        _ratio_target("ours no slower than pavie (ours / pavie)", 1.0, pairs("ours", "pavie")),
        _ratio_target("filtering costs at most 1.5x (filtered / unfiltered)", 1.5,
                      pairs("ours_filtered", "ours")
                      + pairs("ours_partials_filtered", "ours_partials")),
        _ratio_target("partials add at most 1.3x (with / without slopes)", 1.3,
                      pairs("ours_partials", "ours")
                      + pairs("ours_partials_filtered", "ours_filtered")),
    ]
    culling_cases = []
    for variant in VARIANT_NAMES:
        off, on = index.get(("sparkles", variant, False)), index.get(("sparkles", variant, True))
        if off and on:
            culling_cases.append((f"sparkles, {variant}, off/on",
                                  off["ms_median"] / on["ms_median"]))
    targets.append(_ratio_target("culling makes sparkles at least 2x faster (off / on)", 2.0,
                                 culling_cases, at_most=False))
    agreement_cases = [(f"{a['scene']}, filter {a['filter']}, {key}", a[key])
                       for a in report["agreement"] for key in ("height", "albedo", "slope")]
    targets.append(_ratio_target("culled output within 1e-3 of the peak (max |diff| / peak)",
                                 1e-3, agreement_cases))
    floor_cases = []
    for r in rows:
        if r["variant"] != FLOOR and not r["culling"] and r["gaussians_per_kernel"] >= 4:
            floor_cases.append((f"{r['scene']}, {r['variant']}", r["ratio_to_floor"]))
    targets.append(_ratio_target("within 2x of floor, culling off, kernels of >= 4 Gaussians",
                                 2.0, floor_cases))
    paper_cases = []
    for scene, paper_ms in PAPER_TABLE1_MS.items():
        row = index.get((scene, FULL_MODEL, True))
        if row and (row["width"], row["height"]) == PAPER_TABLE1_SIZE:
            paper_cases.append((f"{scene}, {FULL_MODEL}, culling on",
                                paper_ms / row["ms_median"]))
    note = ""
    if report.get("software"):
        note = "a GPU target; this run is on a software rasterizer"
    elif not paper_cases:
        note = "needs the Table 1 scenes at 2048x2048"
    targets.append(_ratio_target("Table 1 at 2048^2 at least 5x faster than the paper's GTX 2080 "
                                 "(paper ms / ms)", 5.0, paper_cases, at_most=False, note=note))
    return targets


# -- text -----------------------------------------------------------------------------------
def _ms(value: float) -> str:
    return f"{value:.3g}" if value < 100 else f"{value:.0f}"


def format_report(report: dict) -> str:
    """Markdown: the device, the Table 1 and Fig. 5 tables, the agreement and the targets."""
    rows = report["rows"]
    index = _index(rows)
    variants = [v for v in VARIANT_NAMES if any(r["variant"] == v for r in rows)]
    lines = [
        f"- renderer: {report['renderer']} ({report['device'].get('version', '?')})",
        f"- timer: {report['timer']} ({report['timer_reason']}); median of {report['repeats']} "
        f"samples after {report['warmup']} warm-up draws, "
        + (f"each sample the time per draw of draws lasting at least {report['sample_ms']:g} ms"
           if report["sample_ms"] > 0 else "each sample one draw"),
        f"- date: {report['date']}",
    ]
    load = report.get("load_average") or [None, None]
    if load[0] is not None:
        lines.append(f"- load average (1 min) before / after: {load[0]} / {load[1]} on "
                     f"{report.get('cpu_count')} CPUs")
    if report.get("command"):
        lines.append(f"- command: `{report['command']}`")
    lines.append("")
    header = ("| scene | size | G/cell | G/px | evaluated/px (culled) | floor ms (filtered) | "
              + " | ".join(f"{v} off / on" for v in variants) + " |")
    for group, title in (("table1", "Table 1 scenes"), ("fig5", "Fig. 5 sweep")):
        scenes = list(dict.fromkeys(r["scene"] for r in rows if r["group"] == group))
        if not scenes:
            continue
        lines += [f"**{title}** (ms, median; culling off / on)", "", header,
                  "|" + " --- |" * (6 + len(variants))]
        for scene in scenes:
            floor = index[scene, FLOOR, False]
            culled = index.get((scene, variants[0], True)) if variants else None
            filtered_floor = next((index[scene, v.name, False]["floor_ms"] for v in VARIANTS
                                   if v.filter == "analytic" and (scene, v.name, False) in index),
                                  None)
            cells = [
                scene, f"{floor['width']}x{floor['height']}",
                str(floor["gaussians_per_kernel"] * floor["impulses_per_cell"]),
                f"{floor['gaussians_per_pixel']:.1f}",
                f"{culled['evaluated_per_pixel']:.1f}" if culled else "-",
                _ms(floor["ms_median"])
                + (f" ({_ms(filtered_floor)})" if filtered_floor is not None else ""),
            ]
            for v in variants:
                off, on = index.get((scene, v, False)), index.get((scene, v, True))
                cells.append(f"{_ms(off['ms_median'])} / {_ms(on['ms_median'])}"
                             if off and on else "-")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["**Culling agreement** (max |culled - unculled| / peak)", "",
              "| scene | filter | height | albedo | slope |", "| --- | --- | --- | --- | --- |"]
    for a in report["agreement"]:
        lines.append(f"| {a['scene']} | {a['filter']} | {a['height']:.2e} | {a['albedo']:.2e} "
                     f"| {a['slope']:.2e} |")
    lines += ["", "**Targets** (ratios of medians, this run)", "",
              "| target | limit | worst | median | cases | where (worst) | pass |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for t in report["targets"]:
        worst = "-" if t["worst"] is None else f"{t['worst']:.3g}"
        median = "-" if t.get("median") is None else f"{t['median']:.3g}"
        verdict = {True: "yes", False: "no", None: "-"}[t["pass"]]
        if t["note"]:
            verdict += f" ({t['note']})"
        lines.append(f"| {t['target']} | {t['limit']:g} | {worst} | {median} | {t['cases']} "
                     f"| {t['where']} | {verdict} |")
    return "\n".join(lines) + "\n"


# -- the Fig. 5 plot, drawn with OpenCV -----------------------------------------------------
PLOT_COLORS = {  # sRGB, 0-255
    "pavie": (214, 39, 40), "ours": (31, 119, 180), "ours_filtered": (44, 160, 44),
    "ours_partials": (255, 127, 14), "ours_partials_filtered": (148, 103, 189),
    FLOOR: (110, 110, 110),
}
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX; cv2 is imported only to draw (the CLI starts faster)


def _nice_step(span: float, ticks: int = 5) -> float:
    """A 1, 2 or 5 × 10^k step giving about ``ticks`` intervals over ``span``."""
    raw = max(span, 1e-12) / ticks
    power = 10.0 ** math.floor(math.log10(raw))
    return next(m * power for m in (1, 2, 5, 10) if m * power >= raw)


def _dashed(image, points, color, dash: float = 8.0) -> None:
    import cv2

    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:], strict=True):
        length = math.hypot(x1 - x0, y1 - y0)
        pieces = max(1, int(length / dash))
        for k in range(0, pieces, 2):
            a, b = k / pieces, min(1.0, (k + 1) / pieces)
            cv2.line(image, (round(x0 + a * (x1 - x0)), round(y0 + a * (y1 - y0))),
                     (round(x0 + b * (x1 - x0)), round(y0 + b * (y1 - y0))), color, 2,
                     cv2.LINE_AA)


def _panel(image, origin: tuple[int, int], size: tuple[int, int], rows: list[dict],
           title: str) -> None:
    import cv2

    left, top = origin
    width, height = size
    x0, y0, x1, y1 = left + 60, top + 30, left + width - 10, top + height - 45
    widest = max(r["gaussians_per_pixel"] for r in rows)
    x_max = 100.0 if widest <= 100.0 else widest * 1.05  # the paper's axis: 0 to 100
    y_max = max(r["ms_median"] for r in rows) * 1.08
    y_step = _nice_step(y_max)
    y_max = math.ceil(y_max / y_step) * y_step

    def to_px(x: float, y: float) -> tuple[int, int]:
        return (round(x0 + (x1 - x0) * x / x_max), round(y1 - (y1 - y0) * y / y_max))

    black, grid = (20, 20, 20), (225, 225, 225)
    for k in range(int(round(y_max / y_step)) + 1):
        y = k * y_step
        _, py = to_px(0, y)
        cv2.line(image, (x0, py), (x1, py), grid, 1)
        label = f"{y:g}"
        cv2.putText(image, label, (x0 - 8 - 9 * len(label), py + 5), _FONT, 0.42, black, 1,
                    cv2.LINE_AA)
    x_step = _nice_step(x_max, ticks=6)
    for k in range(int(x_max / x_step) + 1):
        px, _ = to_px(k * x_step, 0)
        cv2.line(image, (px, y1), (px, y1 + 5), black, 1)
        label = f"{k * x_step:g}"
        cv2.putText(image, label, (px - 4 * len(label), y1 + 20), _FONT, 0.42, black, 1,
                    cv2.LINE_AA)
    cv2.rectangle(image, (x0, y0), (x1, y1), black, 1)
    cv2.putText(image, "Gaussians / pixel", ((x0 + x1) // 2 - 70, y1 + 40), _FONT, 0.5, black, 1,
                cv2.LINE_AA)
    cv2.putText(image, "ms", (left + 8, y0 - 10), _FONT, 0.5, black, 1, cv2.LINE_AA)
    cv2.putText(image, title, (x0, top + 20), _FONT, 0.55, black, 1, cv2.LINE_AA)
    for name in (FLOOR, *VARIANT_NAMES):
        curve = sorted((r for r in rows if r["variant"] == name),
                       key=lambda r: r["gaussians_per_pixel"])
        if not curve:
            continue
        color = PLOT_COLORS[name]
        points = [to_px(r["gaussians_per_pixel"], r["ms_median"]) for r in curve]
        if name == FLOOR:
            _dashed(image, points, color)
        else:
            cv2.polylines(image, [np.array(points, np.int32)], False, color, 2, cv2.LINE_AA)
        for p in points:
            cv2.circle(image, p, 4, color, -1, cv2.LINE_AA)


def _legend(image, top: int, names: list[str]) -> None:
    """One line per three entries under the panels."""
    import cv2

    labels = {v.name: v.label for v in VARIANTS}
    labels[FLOOR] = "floor (arithmetic only, dashed)"
    for k, name in enumerate(names):
        x, y = 70 + (k % 3) * 400, top + 18 + (k // 3) * 22
        color = PLOT_COLORS[name]
        cv2.line(image, (x, y - 5), (x + 28, y - 5), color, 3, cv2.LINE_AA)
        cv2.putText(image, labels[name], (x + 36, y), _FONT, 0.5, (20, 20, 20), 1, cv2.LINE_AA)


def draw_sweep_plot(report: dict, panel_size: tuple[int, int] = (640, 480)) -> np.ndarray:
    """The paper's Fig. 5 from the sweep rows: ms against Gaussians per pixel, culling off
    (the paper's setting) left, culling on right, the floor dashed. (H, W, 3) float32 linear."""
    import cv2

    sweep = [r for r in report["rows"] if r["group"] == "fig5"]
    if not sweep:
        raise StylizeError("--plot: the Fig. 5 sweep was not run (no --kernels)")
    width, height = panel_size
    legend_top = 30 + height
    image = np.full((legend_top + 56, 2 * width, 3), 255, np.uint8)
    floor = [r for r in sweep if r["variant"] == FLOOR]
    size = f"{sweep[0]['width']}x{sweep[0]['height']}"
    panels = (("culling off (the paper's 3x3 cells)", False), ("culling on", True))
    for k, (title, culling) in enumerate(panels):
        rows = floor + [r for r in sweep if r["variant"] != FLOOR and r["culling"] == culling]
        _panel(image, (k * width, 30), panel_size, rows, f"{title}, {size}")
    present = [n for n in (FLOOR, *VARIANT_NAMES) if any(r["variant"] == n for r in sweep)]
    _legend(image, legend_top, present)
    caption = f"stylize bench: {report['renderer']}, timer {report['timer']}, {report['date']}"
    cv2.putText(image, caption[:110], (12, 20), _FONT, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return srgb_decode(image.astype(np.float32) / 255.0)

