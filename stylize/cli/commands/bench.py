"""``stylize bench``: time the paper's Fig. 5 sweep and Table 1 scenes (see stylize.benchmark).

The adapter only: it parses the options into a :class:`~stylize.benchmark.BenchConfig`
(defaults, ranges and rules are the package's) and presents the report.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ...base.errors import StylizeError
from ...base.progress import Progress
from ...io.files import FileUse, write_text_atomic
from ._common import add_overwrite_argument, check_output, check_writes, preset_read

if TYPE_CHECKING:
    from ...benchmark import BenchConfig


def _size(size: tuple[int, int], square_as_n: bool = False) -> str:
    return str(size[0]) if square_as_n and size[0] == size[1] else f"{size[0]}x{size[1]}"


def _list(values) -> str:
    return ",".join(map(str, values))


def register(subparsers) -> None:
    subparsers.add_parser("bench", help="time the paper's Fig. 5 sweep and Table 1 scenes",
                          add_arguments=_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    # The defaults are the benchmark package's (it loads the GPU stack): only for `bench`.
    from ...benchmark import (
        DEFAULT_SAMPLE_MS,
        MIN_REPEATS,
        QUICK_CONFIG,
        TIMERS,
        VARIANT_NAMES,
        BenchConfig,
    )

    quick = QUICK_CONFIG
    defaults = BenchConfig()
    p.description = (f"Time every Fig. 5 variant ({', '.join(VARIANT_NAMES)}) with culling off "
                     "and on, and a floor shader that evaluates as many Gaussians with no "
                     "hashing or cell logic, over a sweep of Gaussians per pixel and the "
                     "Table 1 scenes. Prints Markdown tables.")
    p.add_argument("--size", help=f"Fig. 5 sweep size, WxH (default {_size(defaults.sweep_size)}"
                                  f"; --quick {_size(quick.sweep_size)})")
    p.add_argument("--scene-size", help="Table 1 scene size, N or WxH (default "
                                        f"{_size(defaults.scene_size, True)}; --quick "
                                        f"{_size(quick.scene_size, True)})")
    p.add_argument("--json", metavar="FILE", help="write every row, the culling agreement and "
                                                  "the targets as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the Fig. 5 plot (PNG)")
    p.add_argument("--quick", action="store_true",
                   help="every variant and scene at small sizes (about 5 s on 2 CPU cores)")
    p.add_argument("--kernels", help="sweep Gaussians per kernel, comma separated (default "
                                     f"{_list(defaults.sweep_kernels)}; --quick "
                                     f"{_list(quick.sweep_kernels)}; 'none' skips)")
    p.add_argument("--scenes", help="Table 1 presets, comma separated (default "
                                    f"{_list(defaults.scenes)}; 'none' skips)")
    p.add_argument("--variants", help=f"comma separated subset of {_list(VARIANT_NAMES)}")
    p.add_argument("--repeats", type=int, help=f"timed draws per row, at least {MIN_REPEATS} "
                                               f"(default {defaults.repeats})")
    p.add_argument("--warmup", type=int, help=f"untimed draws first (default {defaults.warmup}"
                                              f"; --quick {quick.warmup})")
    p.add_argument("--sample-ms", type=float,
                   help="each timed sample repeats a draw until it lasts this long, and "
                        f"reports the time per draw (default {DEFAULT_SAMPLE_MS:g}; --quick "
                        f"{quick.sample_ms:g}: one draw)")
    p.add_argument("--timer", choices=TIMERS, default=defaults.timer,
                   help="GL timer queries, or finish() and a wall clock; auto picks the clock "
                        "on software rasterizers, whose queries miss the rasterization")
    add_overwrite_argument(p)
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


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """The run the options ask for: only the options given change the package's defaults."""
    from ...benchmark import bench_config
    from ...engine.model import parse_size

    changes: dict = {"timer": args.timer}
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
    return bench_config(args.quick, **changes)


def _check_json_output(path: str) -> Path:
    out = Path(path)
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise StylizeError(f"{path}: the folder {folder} does not exist")
    if out.is_dir():
        raise StylizeError(f"{path}: is a folder")
    return out


def run(args: argparse.Namespace) -> int:
    from ...benchmark import check_plot_request, format_report, report_json, run_bench, write_plot
    from ...engine.renderer import Renderer

    config = config_from_args(args)
    json_out = _check_json_output(args.json) if args.json else None
    plot_out = None
    if args.plot:
        plot_out = check_output(args.plot)
        check_plot_request(args.plot, config)
    reads = [use for name in config.scenes for use in preset_read(name, "a --scenes preset")]
    writes = [FileUse(path, flag) for path, flag in ((json_out, "--json"), (plot_out, "--plot"))
              if path is not None]
    check_writes(args, reads, writes)
    with Renderer() as renderer, Progress("bench", 1, quiet=args.quiet) as bar:
        report = run_bench(renderer, config, progress=None if args.quiet else bar)
    if plot_out is not None:
        write_plot(report, plot_out)
    if json_out is not None:
        write_text_atomic(json_out, report_json(report))
    if not args.quiet:
        sys.stdout.write(format_report(report))
    return 0
