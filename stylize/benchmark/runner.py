"""One benchmark run: every scene × variant × culling, plus the floor, timed on one renderer,
with the culling agreement; the report (JSON-ready) that the tables and the plot read."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from ..engine import gl
from ..engine.noise_defines import noise_defines
from ..engine.presets import load_preset
from ..engine.renderer import Renderer
from ..engine.texture_result import TextureResult
from .config import BenchConfig
from .report import evaluate_targets
from .scenes import (
    FLOOR,
    SWEEP_FREQUENCY,
    SWEEP_PIXELS_PER_CELL,
    VARIANTS,
    BenchScene,
    sweep_preset,
)
from .timing import FrameTimer, bind_scene_view, choose_timer, floor_program, fullscreen_draw

SCHEMA = "stylize-bench/1"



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


def _peak_error(culled: np.ndarray, unculled: np.ndarray) -> float:
    """max |culled - unculled| / max |unculled| (0 for an all-zero output)."""
    peak = float(np.abs(unculled).max())
    return float(np.abs(culled - unculled).max()) / peak if peak > 0 else 0.0


def culling_agreement(culled: TextureResult, unculled: TextureResult) -> dict[str, float]:
    """The benchmark's equal-output test, per output: max |culled − unculled| / peak."""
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

    Example:

    >>> from stylize.benchmark import bench_config, run_bench
    >>> config = bench_config(quick=True, sweep_size=(16, 8), sweep_kernels=(4,), scenes=(),
    ...                       variants=("ours",))
    >>> report = run_bench(renderer, config)  # 3x3 cells x 1 impulse x 4 Gaussians a pixel
    >>> sorted({(row["variant"], row["gaussians_per_pixel"]) for row in report["rows"]})
    [('floor', 36.0), ('ours', 36.0)]
    """
    config.validate()
    variants = [v for v in VARIANTS if v.name in config.variants]
    scenes = bench_scenes(config)
    info = renderer.info
    method, why = choose_timer(renderer, config.timer)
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
            bind_scene_view(program, scene)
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
        "schema": SCHEMA,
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
    report["command"] = config.command_line()
    return report
