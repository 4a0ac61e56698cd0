"""``stylize video --ray``: a clip cut into chunks of frames, stylized by the workers of a Ray
cluster, put back together by this process.

The coherent stylizer (:mod:`stylize.video.coherent`) carries state from frame to frame: the
advected noise coordinates (all the motion since the layer was laid), the renewal schedule
and the control maps smoothed along the flow. A chunk that started from nothing would show
another stroke pattern than the frame before it, a jump at every seam. So each chunk
rebuilds that state before its first frame:

* **Tracking** (frames 0 to first - warm-up): the frames are decoded and the flow estimated
  and followed (:meth:`ClipStylizer.skip`), without rendering. The layers' coordinates,
  generations and fades are then exactly the local run's: the same frames through the same
  deterministic numpy and OpenCV steps. This costs :data:`~.chunks.TRACKING_COST` of a stylized
  frame per frame, which the chunk plan accounts for.
* **Warm-up** (``warmup`` frames before the first): stylized and discarded, so that the
  control maps' smoothing S_t = a S_(t-1) + (1 - a) C_t, which tracking restarts, forgets
  its start: what is left of it is a^warmup (a = 0.6: 5e-6 after 24 frames, under 1/800 of
  an 8-bit level).

A chunk's frames are written as a frame sequence, each frame atomically: straight into the
output pattern or folder, or for a video output into a hidden folder beside it from which
this process encodes the video (audio copied) once every chunk is in, then removes it. With
``--gather`` the workers send the encoded frames back and this process writes them. A
manifest records each chunk done (JSON lines, a :class:`~.pool.Manifest`, as for photos), so
``--resume`` does only the chunks missing; a dead worker is restarted by Ray and its chunk
done again (its frames overwrite themselves whole, each at most ``MAX_ATTEMPTS`` times).

Example:

>>> from stylize.cli import main
>>> from stylize.cluster.chunks import WARMUP
>>> WARMUP, 0.6 ** WARMUP < 1 / 800 / 255  # the smoothing's start left after the warm-up
(24, True)
>>> main(["video", "clip.mp4", "-o", "styled.mp4", "--ray",
...       "--gather"])  # not run: it starts a Ray cluster  # doctest: +SKIP
0
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shutil
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import TYPE_CHECKING

from ..base.errors import StylizeError, cli_message
from ..io.stderr import native_stderr_dropped
from .chunks import (
    CHUNK_FOLDER,
    CHUNK_FRAME,
    TRACKING_COST,
    chunk_key,
    clip_digest,
    plan_chunks,
    previous_plan,
)
from .pool import (
    MANIFEST_NAME,
    MAX_ATTEMPTS,
    TEST_DELAY_VARIABLE,
    Manifest,
    RendererWorker,
    connect,
    import_ray,
    start_pool,
    stop_pool,
    worker_count,
    worker_lost,
)

if TYPE_CHECKING:
    from ..engine.model import Preset
    from ..video.io import FrameSource
    from ..video.jobs import VideoOutput

# -- the worker ------------------------------------------------------------------------------
class VideoWorker(RendererWorker):
    """A chunk of a clip at a time."""

    def run(self, chunk: dict, gather: bool, tally=None) -> dict:
        """Stylize frames [first, end) of the clip (``end`` None: to its end) after tracking
        and warming up from frame ``warm``; write them, or with ``gather`` return them as
        (output path, encoded bytes). A bad frame is reported, not raised."""
        from ..io.images import write_image
        from ..video.io import FrameSource, write_frame
        from ..video.jobs import video_params
        from ..video.pipeline import ClipStylizer

        o = self.options
        started = time.perf_counter()
        first, end, warm = chunk["first"], chunk["end"], chunk["warm"]
        limit = end if end is not None else o.frames
        result = {"number": chunk["number"], "status": "done", "error": None, "frames": 0,
                  "targets": [], "data": [], "track_seconds": 0.0}
        written = 0

        def decoded(pixels):
            with native_stderr_dropped():
                return pixels()

        try:
            with native_stderr_dropped():
                source = FrameSource(o.input, fps=o.fps, start=o.start, limit=limit)
            fps = source.info.fps
            with ClipStylizer(self.renderer, self.preset, o.size, o.flow) as clip:
                for frame, pixels in source.frames():
                    if frame.index < warm:
                        clip.skip(lambda pixels=pixels: decoded(pixels))
                        continue
                    if frame.index == warm:
                        result["track_seconds"] = time.perf_counter() - started
                    if frame.index >= first and self.delay:
                        time.sleep(self.delay)
                    rgb = clip.stylize(decoded(pixels))
                    if frame.index < first:
                        continue  # warm-up: discarded
                    if o.kind == "video":
                        target = Path(o.chunks) / CHUNK_FRAME.format(index=frame.index)
                    else:
                        target = o.output.frame_path(frame.name, frame.number)
                    where = Path(self._scratch) / target.name if gather else target
                    try:
                        if o.kind == "video":
                            write_image(where, rgb, bits=8)
                        else:
                            params = video_params(self.preset, o.size, fps, o.flow,
                                                  o.source_name, source.start, frame.number)
                            write_frame(where, rgb, params, o.output.bits)
                        if gather:
                            result["data"].append(where.read_bytes())
                    finally:
                        if gather and where.exists():
                            where.unlink()
                    result["targets"].append(str(target))
                    written += 1
                    if tally is not None:
                        tally.report.remote(chunk["number"], chunk["attempt"], written)
        except StylizeError as exc:
            result.update(status="failed", error=cli_message(exc))
        except Exception as exc:  # noqa: BLE001 - reported as the chunk's failure
            result.update(status="failed", error=f"{o.input}: {type(exc).__name__}: {exc}")
        result["frames"] = written
        result["seconds"] = round(time.perf_counter() - started, 4)
        return result


class _Tally:
    """A small actor the workers tell how far their chunk is, frame by frame (fire and
    forget), so that the driver's progress moves within chunks."""

    def __init__(self):
        self.frames: dict[int, tuple[int, int]] = {}

    def report(self, chunk: int, attempt: int, frames: int) -> None:
        self.frames[chunk] = (attempt, frames)

    def snapshot(self) -> dict[int, tuple[int, int]]:
        return dict(self.frames)


# -- the driver ------------------------------------------------------------------------------
def _stray_pattern(output: VideoOutput, source: FrameSource) -> re.Pattern:
    """Names of the hidden temporaries (:func:`stylize.io.files.reserve_temporary`'s) a killed
    worker may leave beside the frames it writes."""
    from ..video.io import pattern_regex

    suffix = re.escape(output.extension)
    if output.kind == "video":
        stem = r"\d{6}"
        suffix = r"\.png"
    elif output.kind == "pattern":
        stem = pattern_regex(os.fspath(output.path)).pattern.rstrip("$")
        stem = stem[: -len(suffix)] if stem.endswith(suffix) else stem
    elif source.video:
        stem = re.escape(Path(source.spec).stem) + r"\.\d{5,}"
    else:
        stem = "|".join(re.escape(frame.name) for frame in source.info.frames)
    return re.compile(rf"^\.(?:{stem})\.[0-9a-f]{{8}}{suffix}$")


def _remove_strays(folder: Path, pattern: re.Pattern) -> None:
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if name.startswith(".") and pattern.match(name):
            try:
                os.unlink(folder / name)
            except OSError:
                pass


def run_video_cluster(args: argparse.Namespace, source: FrameSource, output: VideoOutput,
                      preset: Preset, size: tuple[int, int], frame_params) -> int:
    """Run ``stylize video`` on the cluster; the exit status (1 when a chunk failed)."""
    from ..base.progress import Progress
    from ..io.files import make_folder, write_bytes_atomic
    from ..io.images import read_image
    from ..video.io import VideoWriter

    ray = import_ray()
    info = source.info
    # Workers may run in another folder: every path they get is absolute.
    output = dataclasses.replace(output, path=Path(os.path.abspath(output.path)))
    spec = os.path.abspath(args.input)
    warmup = args.warmup if args.flow == "auto" else 0
    tracking = TRACKING_COST if args.flow == "auto" else 0.0
    if output.kind == "video":
        parent = output.path.parent if str(output.path.parent) else Path(".")
        chunks_folder = parent / CHUNK_FOLDER.format(name=output.path.name)
        make_folder(chunks_folder)
        frames_folder = chunks_folder
    else:
        chunks_folder = None
        frames_folder = (output.path if output.kind == "folder"
                         else (output.path.parent if str(output.path.parent) else Path(".")))
    manifest = Manifest(frames_folder / MANIFEST_NAME)
    digest = clip_digest(preset, args, size, info.fps, output, source, warmup)
    started = time.perf_counter()
    started_cluster = connect(ray, args.ray)
    pool = None
    tally = None
    failed: list[int] = []
    done_frames = 0
    resumed = 0
    strays = _stray_pattern(output, source)
    try:
        plan = previous_plan(manifest.path, digest) if args.resume else None
        if plan is None or args.chunk_frames:
            plan = plan_chunks(info.count, worker_count(ray, args.workers), warmup, tracking,
                               args.chunk_frames)
        manifest.append({"plan": plan, "digest": digest})
        keys = [chunk_key(output, first, end) for first, end in plan]
        finished = manifest.done_records() if args.resume else {}
        todo = []
        results: dict[int, dict] = {}
        for number in range(len(plan)):
            record = finished.get((spec, keys[number]))
            if record and record.get("digest") == digest and record.get("targets") and all(
                    Path(t).is_file() for t in record["targets"]):
                results[number] = record
                resumed += record["frames"]
            else:
                todo.append(number)
        if not todo and output.kind != "video":
            if not args.quiet:
                print(f"stylize: all {len(plan)} chunks are done already ({manifest.path})",
                      file=sys.stderr)
            return 0
        options = argparse.Namespace(
            input=spec, fps=args.fps, start=args.start, frames=args.frames,
            size=tuple(size), flow=args.flow, kind=output.kind, output=output,
            chunks=os.path.abspath(chunks_folder) if chunks_folder else None,
            source_name=Path(args.input).name)
        delay = float(os.environ.get(TEST_DELAY_VARIABLE) or 0)
        if todo:
            pool = start_pool(ray, args.workers, preset, options, delay, body=VideoWorker)
            tally = ray.remote(_Tally).options(num_cpus=0).remote()
        start_seconds = time.perf_counter() - started
        # Latest chunks first: they track longest, so they finish last otherwise.
        queue = deque(sorted(todo, key=lambda n: -plan[n][0]))
        attempts: Counter = Counter()
        flight: dict = {}
        total = info.count or 0
        with Progress("video", total, quiet=args.quiet) as bar:
            def record(number: int, worker: int | None, outcome: dict) -> None:
                first, end = plan[number]
                who = pool.info[worker] if worker is not None else {"pid": None, "host": None}
                manifest.append({
                    "input": spec, "output": keys[number],
                    "digest": digest, "status": outcome["status"], "chunk": number,
                    "first": first, "end": end, "frames": outcome.get("frames", 0),
                    "targets": outcome.get("targets", []), "worker": worker,
                    "pid": who["pid"], "host": who["host"],
                    "seconds": outcome.get("seconds", 0.0), "error": outcome.get("error"),
                    "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

            while queue or flight:
                busy = {w for w, _ in flight.values()}
                for worker in sorted(pool.live - busy):
                    if not queue:
                        break
                    number = queue.popleft()
                    first, end = plan[number]
                    chunk = {"number": number, "first": first, "end": end,
                             "warm": max(0, first - warmup) if first else 0,
                             "attempt": attempts[number]}
                    flight[pool.actors[worker].run.remote(chunk, args.gather, tally)] = \
                        (worker, number)
                if not flight:
                    break  # every worker is gone: what is left fails below
                ready, _ = ray.wait(list(flight), num_returns=1, timeout=1.0)
                for ref in ready:
                    worker, number = flight.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        worker_lost(ray, pool, worker, exc, bar, what="frames")
                        attempts[number] += 1
                        if attempts[number] >= MAX_ATTEMPTS or not pool.live:
                            error = (f"{args.input}: frames {plan[number][0]} on: its worker "
                                     f"stopped, {attempts[number]} times")
                            bar.write(f"stylize: error: {error}")
                            failed.append(number)
                            record(number, worker, {"status": "failed", "error": error})
                        else:
                            queue.appendleft(number)
                        continue
                    if outcome["status"] == "done" and args.gather:
                        for target, data in zip(outcome["targets"], outcome["data"],
                                                strict=True):
                            write_bytes_atomic(target, data)
                    outcome.pop("data", None)
                    if outcome["status"] == "done":
                        results[number] = outcome
                        done_frames += outcome["frames"]
                        pool.counts[worker] += outcome["frames"]
                        pool.seconds[worker] += outcome["seconds"]
                    else:
                        failed.append(number)
                        bar.write(f"stylize: error: {outcome['error']}")
                    record(number, worker, outcome)
                moving = 0
                if tally is not None:
                    snapshot = ray.get(tally.snapshot.remote())
                    moving = sum(frames for number, (attempt, frames) in snapshot.items()
                                 if number not in results and attempt == attempts[number])
                bar.update(done_frames + moving, max(total, done_frames + moving))
                if pool is not None:
                    bar.label("video " + " ".join(
                        f"w{i}:{pool.counts[i]}" for i in range(len(pool.actors))))
            for number in queue:
                failed.append(number)
                error = f"{args.input}: frames {plan[number][0]} on: no worker left"
                bar.write(f"stylize: error: {error}")
                record(number, None, {"status": "failed", "error": error})
        manifest.close()
        if failed:
            if not args.quiet:
                print(f"stylize: {len(failed)} of {len(plan)} chunks failed; --resume does "
                      f"only those", file=sys.stderr)
            return 1
        if output.kind == "video":
            # Order and count checked against the plan before anything is encoded.
            writer = VideoWriter(output.path, size, info.fps, frame_params(),
                                 audio_from=args.input if source.video and info.audio
                                 and args.fps is None else None, start=source.start)
            try:
                for number in range(len(plan)):
                    first = plan[number][0]
                    count = results[number]["frames"]
                    for index in range(first, first + count):
                        path = chunks_folder / CHUNK_FRAME.format(index=index)
                        with native_stderr_dropped():
                            writer.write(read_image(path).rgb())
                    if number + 1 < len(plan) and first + count != plan[number + 1][0]:
                        raise StylizeError(f"{output.path}: chunk {number} holds {count} "
                                           f"frames, {plan[number + 1][0] - first} planned")
            except BaseException:
                writer.abort()
                raise
            writer.close()
            shutil.rmtree(chunks_folder, ignore_errors=True)
    finally:
        manifest.close()
        stop_pool(ray, pool, started_cluster)
        if frames_folder.is_dir():
            _remove_strays(frames_folder, strays)
        if chunks_folder is not None and chunks_folder.is_dir() and not any(
                chunks_folder.glob("*.png")):
            shutil.rmtree(chunks_folder, ignore_errors=True)  # nothing done to resume
    if not args.quiet:
        elapsed = time.perf_counter() - started
        note = f"; {resumed} done before" if resumed else ""
        print(f"wrote {done_frames} frames to {os.fspath(output.path)} ({size[0]}x{size[1]}, "
              f"{float(info.fps):g} fps, flow {args.flow}, {len(plan)} chunks, warm-up "
              f"{warmup}{note})", file=sys.stderr)
        if pool is not None:
            per_worker = ", ".join(f"{i}: {pool.counts[i]}" for i in range(len(pool.actors)))
            work = max(elapsed - start_seconds, 1e-9)
            print(f"stylize: {len(pool.actors)} worker{'s' if len(pool.actors) != 1 else ''}"
                  f" ({pool.info[0]['renderer']}) in {elapsed:.1f} s, {start_seconds:.1f} s "
                  f"of it starting; {done_frames / work:.2f} frames/s; frames per worker "
                  f"{per_worker}" + (f"; {sum(pool.deaths.values())} worker restarts"
                                     if pool.deaths else ""), file=sys.stderr)
    return 0

