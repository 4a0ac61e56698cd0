"""``stylize bench``: time the paper's Fig. 5 sweep and Table 1 scenes (see stylize.bench)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from ..bench import QUICK_CONFIG, TIMERS, VARIANT_NAMES, BenchConfig
from ..errors import StylizeError
from ..files import write_text_atomic
from ..model import parse_size
from ..progress import Progress
from ._common import check_output


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench", help="time the paper's Fig. 5 sweep and Table 1 scenes",
        description="Time every Fig. 5 variant (pavie, ours, ours_filtered, ours_partials, "
                    "ours_partials_filtered) with culling off and on, and a floor shader that "
                    "evaluates as many Gaussians with no hashing or cell logic, over a sweep of "
                    "Gaussians per pixel and the Table 1 scenes. Prints Markdown tables.",
    )
    p.add_argument("--size", help="Fig. 5 sweep size, WxH (default 1920x1080; --quick 64x36)")
    p.add_argument("--scene-size", help="Table 1 scene size, N or WxH (default 2048; "
                                        "--quick 64)")
    p.add_argument("--json", metavar="FILE", help="write every row, the culling agreement and "
                                                  "the targets as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the Fig. 5 plot (PNG)")
    p.add_argument("--quick", action="store_true",
                   help="every variant and scene at small sizes (about 5 s on 2 CPU cores)")
    p.add_argument("--kernels", help="sweep Gaussians per kernel, comma separated "
                                     "(default 1,2,3,4,6,8,11; --quick 1,4,11; 'none' skips)")
    p.add_argument("--scenes", help="Table 1 presets, comma separated (default "
                                    "hive,fiber,sparkles; 'none' skips)")
    p.add_argument("--variants", help=f"comma separated subset of {','.join(VARIANT_NAMES)}")
    p.add_argument("--repeats", type=int, help="timed draws per row, at least 5 (default 5)")
    p.add_argument("--warmup", type=int, help="untimed draws first (default 2; --quick 1)")
    p.add_argument("--sample-ms", type=float,
                   help="each timed sample repeats a draw until it lasts this long, and "
                        "reports the time per draw (default 25; --quick 0: one draw)")
    p.add_argument("--timer", choices=TIMERS, default="auto",
                   help="GL timer queries, or finish() and a wall clock; auto picks the clock "
                        "on software rasterizers, whose queries miss the rasterization")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no tables")
    p.set_defaults(run=run)


def _names(text: str, where: str) -> tuple[str, ...]:
    if text.strip().lower() == "none":
        return ()
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    if not names:
        raise StylizeError(f"{where}: expected a comma separated list, got {text!r}")
    return names


def _kernels(text: str) -> tuple[int, ...]:
    values = []
    for part in _names(text, "--kernels"):
        if not part.isdigit():
            raise StylizeError(f"--kernels: {part!r} is not a whole number")
        values.append(int(part))
    return tuple(values)


def bench_config(args: argparse.Namespace) -> BenchConfig:
    config = QUICK_CONFIG if args.quick else BenchConfig()
    changes: dict = {}
    if args.size:
        changes["sweep_size"] = parse_size(args.size, "--size")
    if args.scene_size:
        changes["scene_size"] = parse_size(args.scene_size, "--scene-size")
    if args.kernels is not None:
        changes["sweep_kernels"] = _kernels(args.kernels)
    if args.scenes is not None:
        changes["scenes"] = _names(args.scenes, "--scenes")
    if args.variants is not None:
        changes["variants"] = _names(args.variants, "--variants")
    for key in ("repeats", "warmup", "sample_ms"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    changes["timer"] = args.timer
    config = dataclasses.replace(config, **changes)
    config.validate()
    return config


def command_line(config: BenchConfig) -> str:
    """The command that repeats this run, every setting spelled out."""
    kernels = ",".join(map(str, config.sweep_kernels)) or "none"
    scenes = ",".join(config.scenes) or "none"
    return (f"stylize bench --size {config.sweep_size[0]}x{config.sweep_size[1]} "
            f"--scene-size {config.scene_size[0]}x{config.scene_size[1]} "
            f"--kernels {kernels} --scenes {scenes} --variants {','.join(config.variants)} "
            f"--repeats {config.repeats} --warmup {config.warmup} "
            f"--sample-ms {config.sample_ms:g} --timer {config.timer}")


def _check_json_output(path: str) -> Path:
    out = Path(path)
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise StylizeError(f"{path}: the folder {folder} does not exist")
    if out.is_dir():
        raise StylizeError(f"{path}: is a folder")
    return out


def run(args: argparse.Namespace) -> int:
    from ..bench import draw_sweep_plot, format_report, run_bench
    from ..images import write_image
    from ..renderer import Renderer

    config = bench_config(args)
    json_out = _check_json_output(args.json) if args.json else None
    plot_out = None
    if args.plot:
        plot_out = check_output(args.plot)
        if plot_out.suffix.lower() != ".png":
            raise StylizeError(f"{args.plot}: the plot is written as PNG (use a .png name)")
        if not config.sweep_kernels:
            raise StylizeError("--plot: the Fig. 5 sweep was not run (--kernels none)")
    with Renderer() as renderer, Progress("bench", 1) as bar:
        report = run_bench(renderer, config, progress=None if args.quiet else bar)
    report["command"] = command_line(config)
    if plot_out is not None:
        write_image(plot_out, draw_sweep_plot(report), ["R", "G", "B"],
                    {"command": report["command"], "renderer": report["renderer"]})
    if json_out is not None:
        write_text_atomic(json_out, json.dumps(report, indent=1) + "\n")
    if not args.quiet:
        sys.stdout.write(format_report(report))
    return 0
