"""``stylize video``: stylize a clip with a photo preset, the strokes following what moves.

INPUT is a video file (mp4, mov, mkv, webm), a folder of frames or a printf pattern
(``shots/a.%04d.exr``); OUTPUT is a video file, a folder (made if missing) or a pattern, by
its form. Bad input exits 2 with one line naming the file or the frame.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ...base.errors import StylizeError
from ...base.progress import Progress
from ...io.files import FileUse
from ...io.stderr import native_stderr_dropped
from ._common import (
    add_cluster_arguments,
    add_overwrite_argument,
    add_set_argument,
    check_cluster_options,
    check_writes,
    preset_read,
    whole_number,
)


def register(subparsers) -> None:
    from ...cluster.chunks import WARMUP  # plain Python: Ray is imported only by a --ray run

    p = subparsers.add_parser(
        "video", help="stylize a video or a sequence of frames",
        description="Stylize a clip with a photo preset. With --flow auto (the default) the "
                    "strokes follow the optical flow, so they move with what they paint; "
                    "--flow none stylizes each frame as a photo, the strokes fixed to the "
                    "screen.",
    )
    p.add_argument("input", metavar="INPUT",
                   help="a video file (mp4, mov, mkv, webm), a folder of frames, or a "
                        "printf pattern such as shots/a.%%04d.exr")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="a video file (H.264, or MPEG-4 / VP9 by extension), a folder, or a "
                        "pattern of frames (EXR linear float, PNG 8/16 bit)")
    p.add_argument("--preset", help="photo preset name or JSON file (default painterly; "
                                    "see `stylize presets`)")
    p.add_argument("--flow", default="auto", choices=("auto", "none"),
                   help="auto: strokes follow the optical flow (default); none: fixed to "
                        "the screen")
    add_set_argument(p)
    p.add_argument("--seed", type=int, help="replace the preset's seed")
    p.add_argument("--size", help="output WxH (the input's aspect ratio) or N for the longer "
                                  "side (default: the input's size)")
    p.add_argument("--fps", type=_positive_number, metavar="F",
                   help="frame rate of a frame-sequence input (default 24), or of the output "
                        "instead of the input video's")
    p.add_argument("--start", type=_non_negative, default=0.0, metavar="S",
                   help="start S seconds into the clip")
    p.add_argument("--frames", type=whole_number(1), metavar="N",
                   help="stylize at most N frames")
    p.add_argument("--format", dest="extension", metavar="EXT",
                   help="frame format in an OUTPUT folder (exr, png, tif, jpg; default the "
                        "input frames' when writable, else png)")
    p.add_argument("--bits", type=int, choices=(8, 16),
                   help="bits per channel of PNG and TIFF frames (default 8)")
    p.add_argument("--resume", action="store_true",
                   help="frame outputs: keep the frames already written and do the rest")
    add_overwrite_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    cluster = add_cluster_arguments(
        p, "; --resume then applies to video outputs too, by chunk",
        "cut the clip into chunks stylized by a Ray cluster's workers", "; one chunk each",
        "frames")
    cluster.add_argument("--warmup", type=whole_number(0), metavar="N",
                         help="frames stylized and discarded before each chunk, so that "
                              "the smoothed control maps match the unchunked run's "
                              f"(default {WARMUP})")
    cluster.add_argument("--chunk-frames", type=whole_number(1), metavar="N",
                         help="chunks of N frames instead of one per worker")
    p.set_defaults(run=run)


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, not {text!r}")
    return value


def _positive_number(text: str) -> float:
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number above 0, not {text}")
    return value


def _non_negative(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected 0 or more, not {text}")
    return value


def run(args: argparse.Namespace) -> int:
    from ...base.fields import requested
    from ...engine.model import parse_size
    from ...engine.presets import parse_assignment
    from ...photo.jobs import default_photo_preset, output_size, photo_preset
    from ...video.io import FrameSource
    from ...video.jobs import even_size, plan_video_output, video_params

    check_cluster_options(args, ("workers", "gather", "warmup", "chunk_frames"))
    if args.preset is None:
        args.preset = default_photo_preset()
    preset = photo_preset(args.preset, [parse_assignment(t) for t in args.overrides],
                          seed=args.seed)
    if args.size:
        requested("size", parse_size, args.size)
    with native_stderr_dropped():
        source = FrameSource(args.input, fps=args.fps, start=args.start, limit=args.frames)
    info = source.info
    size = output_size(info.size, args.size, args.input)
    first_extension = info.frames[0].path.suffix if info.frames else None
    output = plan_video_output(args.output, first_extension, args.extension, args.bits)
    if output.kind == "video":
        size = even_size(size)
    if args.resume and output.kind == "video" and getattr(args, "ray", None) is None:
        raise StylizeError("--resume applies to frame outputs (a folder or a pattern); a "
                           "video is written whole")
    check_writes(args, _reads(args, source), _writes(output, source))

    def params(frame: int | None = None) -> dict:
        return video_params(preset, size, info.fps, args.flow, Path(args.input).name,
                            source.start, frame)

    if getattr(args, "ray", None) is not None:
        from ...cluster.chunks import WARMUP
        from ...cluster.video import run_video_cluster

        if args.warmup is None:
            args.warmup = WARMUP
        return run_video_cluster(args, source, output, preset, size, params)
    done, skipped = _run(args, source, output, preset, size, params)
    if not args.quiet:
        rate = float(info.fps)
        note = f", {skipped} already there" if skipped else ""
        print(f"wrote {done} frames to {os.fspath(output.path)} ({size[0]}x{size[1]}, "
              f"{rate:g} fps, flow {args.flow}{note})", file=sys.stderr)
    return 0


def _reads(args, source) -> list[FileUse]:
    reads = preset_read(args.preset, "the --preset file")
    if source.video:
        return reads + [FileUse(Path(args.input), "the input")]
    return reads + [FileUse(frame.path, f"input frame {frame.path}", frame.index)
                    for frame in source.info.frames]


def _writes(output, source) -> list[FileUse]:
    if output.kind == "video":
        # Renamed into place after the last frame is read.
        last = len(source.info.frames) if source.info.frames else 1 << 30
        return [FileUse(output.path, "-o", last)]
    if source.video:
        return []  # names are known only as frames are decoded; a video is no frame file
    return [FileUse(output.frame_path(frame.name, frame.number),
                    f"the output of {frame.path}", frame.index)
            for frame in source.info.frames]


def _run(args, source, output, preset, size, frame_params) -> tuple[int, int]:
    from ...engine.renderer import Renderer
    from ...video.io import VideoWriter, write_frame
    from ...video.pipeline import ClipStylizer

    info = source.info
    done = skipped = 0
    with Renderer() as renderer, ClipStylizer(renderer, preset, size, args.flow) as clip, \
            Progress("video", info.count or 0, quiet=args.quiet) as bar:
        writer = None
        if output.kind == "video":
            same_rate = args.fps is None
            writer = VideoWriter(output.path, size, info.fps, frame_params(),
                                 audio_from=args.input if source.video and info.audio
                                 and same_rate else None, start=source.start)
            if writer.audio_dropped and not args.quiet:
                bar.write(f"stylize: note: {output.extension} cannot hold the input's "
                          f"{writer.audio_dropped} audio; the video has none")

        def decoded(pixels):
            with native_stderr_dropped():
                return pixels()

        try:
            for frame, pixels in source.frames():
                if writer is None:
                    target = output.frame_path(frame.name, frame.number)
                    if args.resume and target.is_file():
                        clip.skip(lambda pixels=pixels: decoded(pixels))
                        skipped += 1
                        bar.update(done + skipped)
                        continue
                result = clip.stylize(decoded(pixels))
                if writer is not None:
                    writer.write(result)
                else:
                    write_frame(target, result, frame_params(frame.number), output.bits)
                done += 1
                bar.update(done + skipped, info.count or done + skipped)
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
        if writer is not None:
            writer.close()
    return done, skipped
