"""``stylize evaluate photos DIR -o OUTDIR``: how well each photo preset keeps the tones and
shapes of a set of photographs, against OpenCV's own stylization filters and, when the
``gmic`` program is installed, G'MIC's pencil, Kuwahara and cartoon filters.

For every preset and every picture in DIR: the stylization (the ``photo`` command's core
calls), its tone error and SSIM against the photo (:mod:`stylize.photo.evaluation`), its
time and peak memory; OUTDIR gets a contact sheet per photo, each preset's (and G'MIC
filter's) full-size result, results.json and results.md. A picture that cannot be read is
reported and skipped (exit status 1).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ...base.errors import cli_message
from ...io.files import FileUse, make_folder
from ...io.stderr import native_stderr_dropped
from ._common import (
    add_overwrite_argument,
    add_set_argument,
    check_writes,
    preset_read,
)

_METRICS_HELP = (
    "Both pictures become 8-bit sRGB grey blurred by a Gaussian of 4 px; tone error is their "
    "mean absolute difference (grey levels, 0-255), SSIM their mean structural similarity "
    "(Wang et al. 2004, window sigma 1.5). Faint is the correlation of the two sharp greys' "
    "thin-structure responses (white minus black top-hat, 9 px ellipse): 1 when the result "
    "keeps the photo's thin lines, 0 when they are gone. Time is the stylization's wall time "
    "(shaders are compiled beforehand, on a small warm-up render); peak MB is tracemalloc's "
    "peak during it: the Python objects and NumPy arrays it allocated, not OpenCV's internal "
    "buffers nor GPU memory."
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate", help="measure presets against the pictures they stylize",
        description="Measurement tools for presets.")
    what = p.add_subparsers(dest="what", metavar="WHAT", required=True)
    q = what.add_parser(
        "photos", help="measure photo presets on a folder of photographs",
        description="Stylize every picture of DIR with every photo preset and measure how "
                    "far each result strays from its photo. " + _METRICS_HELP + " OUTDIR "
                    "gets PHOTO-sheet.png (the photo, cv2.stylization, cv2.pencilSketch, "
                    "cv2.xphoto.oilPainting, every preset and, when the gmic program is "
                    "installed, G'MIC's pencilbw, kuwahara and cartoon, labelled), "
                    "PHOTO/PRESET.png and PHOTO/gmic-FILTER.png (each result at full size), "
                    "results.json and results.md (the table, the OpenCV and G'MIC filters "
                    "among its rows, and each preset beside its G'MIC rival); the table is "
                    "printed too.")
    q.add_argument("folder", metavar="DIR", help="folder of photographs")
    q.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                   help="folder for the results (made if missing)")
    q.add_argument("--preset", metavar="A,B",
                   help="photo presets, names or JSON files, comma-separated (default: "
                        "every bundled photo preset)")
    add_set_argument(q)
    q.add_argument("--seed", type=int, help="replace every preset's seed")
    q.add_argument("--size", default="512", metavar="N",
                   help="longer side of the outputs in pixels (default 512)")
    q.add_argument("--goal-tone", type=float, metavar="E",
                   help="mark tone errors above E (grey levels) with ✗")
    q.add_argument("--goal-ssim", type=float, metavar="S",
                   help="mark SSIM values below S with ✗")
    q.add_argument("--goal-faint", type=float, metavar="F",
                   help="mark faint-structure correlations below F with ✗")
    q.add_argument("--sheet-format", choices=("png", "jpg"), default="png",
                   help="format of the contact sheets (default png)")
    q.add_argument("--no-gmic", action="store_true",
                   help="leave G'MIC's filters out even when the gmic program is installed "
                        "(without it they are skipped, with a note)")
    add_overwrite_argument(q)
    q.add_argument("--quiet", action="store_true",
                   help="no progress bar and no printed table (the files are still written)")
    q.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ...engine.renderer import Renderer

    plan = _plan(args)  # every user error before a GL context is made
    with Renderer() as renderer:
        return _evaluate(renderer, plan, args)


def run_with(renderer, args: argparse.Namespace) -> int:
    """:func:`run` on a renderer the caller owns (the tests' session renderer)."""
    return _evaluate(renderer, _plan(args), args)


def _plan(args: argparse.Namespace):
    from ...base.errors import StylizeError
    from ...base.fields import requested
    from ...engine.model import parse_size
    from ...engine.presets import parse_assignment, photo_preset_names
    from ...photo.evaluation import gmic_executable
    from ...photo.evaluation_report import Goals
    from ...photo.jobs import is_picture_name, photo_preset

    requested("size", parse_size, args.size)
    overrides = [parse_assignment(text) for text in args.overrides]
    specs = ([s.strip() for s in args.preset.split(",") if s.strip()] if args.preset
             else photo_preset_names())
    if not specs:
        raise StylizeError("--preset: no preset named" if args.preset
                           else "no bundled photo presets")
    presets = {}
    for spec in specs:
        label = Path(spec).stem if spec.lower().endswith(".json") else spec
        if label in presets:
            continue
        presets[label] = photo_preset(spec, overrides, seed=args.seed)

    folder = Path(args.folder)
    if not folder.exists():
        raise StylizeError(f"{args.folder}: no such folder")
    if not folder.is_dir():
        raise StylizeError(f"{args.folder}: is not a folder")
    photos = sorted(p for p in folder.iterdir()
                    if p.is_file() and not p.name.startswith(".") and is_picture_name(p))
    if not photos:
        raise StylizeError(f"{args.folder}: the folder holds no image files")

    out = make_folder(args.output)
    named = _named(photos)
    gmic = None if args.no_gmic else gmic_executable()
    check_writes(args, _reads(specs, named),
                 _writes(out, named, presets, args.sheet_format, gmic is not None))
    return presets, named, out, Goals(args.goal_tone, args.goal_ssim, args.goal_faint), gmic


def _reads(specs: list[str], photos: list[tuple[str, Path]]) -> list[FileUse]:
    """The preset files, read first, then photo by photo."""
    reads = [use for spec in specs for use in preset_read(spec, "a --preset file")]
    return reads + [FileUse(source, "a photograph of DIR", step)
                    for step, (_, source) in enumerate(photos)]


def _writes(out: Path, photos: list[tuple[str, Path]], presets: dict,
            sheet_format: str, gmic: bool) -> list[FileUse]:
    """Each photo's results and contact sheet once it is read; the tables at the end."""
    from ...photo.evaluation import GMIC_FILTERS

    labels = list(presets) + ([_gmic_stem(name) for name in GMIC_FILTERS] if gmic else [])
    writes = []
    for step, (name, _) in enumerate(photos):
        writes += [FileUse(out / name / f"{label}.png", f"the result of {label} on {name}", step)
                   for label in labels]
        writes.append(FileUse(out / f"{name}-sheet.{sheet_format}", f"the sheet of {name}",
                              step))
    return writes + [FileUse(out / f"results.{ext}", f"results.{ext}", len(photos))
                     for ext in ("json", "md")]


def _gmic_stem(name: str) -> str:
    """A G'MIC filter's file name: "gmic pencilbw" -> gmic-pencilbw."""
    return name.replace(" ", "-")


def _named(photos: list[Path]) -> list[tuple[str, Path]]:
    """Each photo with the name its outputs take: the stem, or stem_ext when two share it."""
    stems = [p.stem for p in photos]
    return [(p.stem if stems.count(p.stem) == 1 else f"{p.stem}_{p.suffix.lstrip('.').lower()}",
             p) for p in photos]


def _evaluate(renderer, plan, args: argparse.Namespace) -> int:
    import json

    from ... import __version__
    from ...base.errors import StylizeError
    from ...base.progress import Progress
    from ...io.files import write_text_atomic
    from ...photo import evaluation as ev
    from ...photo import evaluation_report as report

    presets, photos, out, goals, gmic = plan
    rows: list[dict] = []
    failed: list[dict] = []
    warmed: set[str] = set()
    gmic_info = None
    if gmic is not None:
        gmic_info = {"executable": gmic, "version": ev.gmic_version(gmic),
                     "startup_s": _gmic_startup(gmic), "pipelines": {}}
    elif not args.no_gmic:
        print("stylize: note: no gmic program found; G'MIC's filters (pencilbw, kuwahara, "
              "cartoon) are skipped (install it with `apt-get install gmic`)", file=sys.stderr)
    steps = len(presets) + 1 + (gmic is not None)
    with Progress("evaluate", len(photos) * steps, quiet=args.quiet) as bar:
        for index, (name, source) in enumerate(photos, start=1):
            try:
                _one_photo(renderer, name, source, presets, out, goals, args, rows, failed,
                           warmed, bar, gmic_info)
            except StylizeError as exc:
                failed.append({"photo": name, "method": None, "error": cli_message(exc)})
                bar.write(f"stylize: error: {cli_message(exc)} (skipped)")
            bar.update(index * steps)

    results = {
        "stylize": __version__,
        "renderer": renderer.info.get("renderer", "unknown"),
        "size": int(args.size) if str(args.size).strip().isdigit() else args.size,
        "blur_sigma": ev.BLUR_SIGMA,
        "goals": {"tone": goals.tone, "ssim": goals.ssim, "faint": goals.faint},
        "presets": list(presets),
        "filters": list(ev.OPENCV_FILTERS),
        "gmic": gmic_info,
        "photos": [name for name, _ in photos if any(r["photo"] == name for r in rows)],
        "rows": rows,
        "summary": report.summary(rows, goals),
        "failed": failed,
    }
    write_text_atomic(out / "results.json", json.dumps(results, indent=2) + "\n")
    write_text_atomic(out / "results.md", report.results_markdown(results))
    if not args.quiet:
        print(report.text_table(report.HEADER, report.table_cells(rows, goals)))
        print(report.text_table(report.SUMMARY_HEADER,
                                report.summary_cells(results["summary"], goals)),
              end="")
        done = len(photos) - len({f["photo"] for f in failed})
        print(f"evaluated {done} of {len(photos)} photos with {len(presets)} presets; "
              f"wrote {os.fspath(out)}/results.md and results.json", file=sys.stderr)
    return 1 if failed else 0


def _gmic_startup(executable: str) -> float | None:
    """Seconds of an empty ``gmic`` run: the share of each G'MIC filter's time that is the
    program starting and loading its command library, not filtering (None if it fails)."""
    import subprocess
    import time

    start = time.perf_counter()
    try:
        subprocess.run([executable, "-v", "-"], capture_output=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return time.perf_counter() - start


def _one_photo(renderer, name, source, presets, out, goals, args, rows, failed, warmed,
               bar, gmic_info=None) -> None:
    import numpy as np

    from ...base.errors import StylizeError
    from ...io.images import read_image, srgb_decode, write_image
    from ...photo import evaluation as ev
    from ...photo import evaluation_report as report
    from ...photo import stylize_photo
    from ...photo.analysis import resize_map
    from ...photo.jobs import output_size, photo_params

    with native_stderr_dropped():
        rgb = read_image(source).rgb()
    size = output_size((rgb.shape[1], rgb.shape[0]), args.size, str(source))
    photo8 = ev.to_srgb8(resize_map(rgb, size))
    tile = report.tile_size(size)
    tiles = [report.labelled_tile(photo8, f"{name} (input)", f"{size[0]}x{size[1]}", tile)]

    def record(method: str, kind: str, result8, cost, output: str | None, **extra) -> None:
        metrics = ev.photo_metrics(photo8, result8)
        rows.append({"photo": name, "method": method, "kind": kind,
                     "metrics": metrics.to_dict(), "seconds": cost.seconds,
                     "peak_bytes": cost.peak_bytes if kind == "preset" else None,
                     "output": output,
                     "misses": goals.misses(metrics.tone_error, metrics.ssim, metrics.faint),
                     **extra})
        missed = bool(rows[-1]["misses"])
        tiles.append(report.labelled_tile(
            result8, method, f"tone {metrics.tone_error:.1f}  SSIM {metrics.ssim:.3f}"
                             f"  faint {metrics.faint:.2f}  {cost.seconds:.2f}s", tile,
            flagged=missed))

    for method, apply in ev.OPENCV_FILTERS.items():
        result8, cost = ev.measured(lambda apply=apply: apply(photo8))
        record(method, "opencv", result8, cost, None)
    bar.update()

    folder = make_folder(out / name)
    for label, preset in presets.items():
        try:
            if label not in warmed:
                # Compile the preset's shaders on a small render so the timing below is the
                # stylization's alone.
                small = output_size(size, "32", str(source))
                stylize_photo(renderer, rgb, preset, size=small)
                warmed.add(label)
            result, cost = ev.measured(
                lambda preset=preset: stylize_photo(renderer, rgb, preset, size=size))
            target = folder / f"{label}.png"
            write_image(target, result, ["R", "G", "B"],
                        photo_params(preset, size, source.name))
            record(label, "preset", ev.to_srgb8(result), cost,
                   os.fspath(target.relative_to(out)))
        except StylizeError as exc:
            failed.append({"photo": name, "method": label, "error": cli_message(exc)})
            bar.write(f"stylize: error: {name}, {label}: {cli_message(exc)}")
            tiles.append(report.labelled_tile(np.zeros((tile[1], tile[0], 3), np.uint8), label,
                                          "failed", tile, flagged=True))
        bar.update()

    if gmic_info is not None:
        for method, look in ev.GMIC_FILTERS.items():
            pipeline = look.pipeline(photo8)
            gmic_info["pipelines"].setdefault(method, pipeline)
            try:
                result8, cost = ev.measured(
                    lambda look=pipeline: ev.run_gmic(photo8, look, gmic_info["executable"]))
            except ev.GmicError as exc:
                failed.append({"photo": name, "method": method, "error": str(exc)})
                bar.write(f"stylize: error: {name}, {method}: {exc}")
                tiles.append(report.labelled_tile(np.zeros((tile[1], tile[0], 3), np.uint8),
                                              method, "failed", tile, flagged=True))
                continue
            target = folder / f"{_gmic_stem(method)}.png"
            write_image(target, srgb_decode(result8.astype(np.float32) / 255.0),
                        ["R", "G", "B"])
            record(method, "gmic", result8, cost, os.fspath(target.relative_to(out)),
                   pipeline=pipeline)
        bar.update()

    sheet = report.contact_sheet(tiles)
    write_image(out / f"{name}-sheet.{args.sheet_format}",
                srgb_decode(sheet.astype(np.float32) / 255.0), ["R", "G", "B"])
