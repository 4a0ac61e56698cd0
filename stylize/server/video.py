"""The Video tab's routes: a clip uploaded once and kept by its digest, previews of a few of
its frames stylized both ways (strokes following the optical flow, and fixed to the screen),
and render jobs for the whole clip that report progress, can be cancelled and end in an MP4
to download. The contract is in :mod:`stylize.server.app`; the stylization is
:class:`stylize.video.pipeline.ClipStylizer`, decoding and encoding :mod:`stylize.video.io`.

Bounds (README, "Safety and limits"): an upload is at most ``max_upload_bytes``; it must start
like an MP4/MOV (``ftyp``) or Matroska/WebM (EBML) file before PyAV reads it; its frames are
at most ``max_video_frame_pixels`` each and ``max_video_frames`` in all (a longer clip is
413, from its declared length when it has one, else while its frames are counted). A render
job is admitted by the pixels of the frames it will draw against ``max_queued_pixels`` (503
with ``Retry-After`` beyond, as any request); it then sends its frames to the render thread
one at a time, each reserved while in flight, so the other tabs' requests take turns with it.
At most ``max_video_jobs`` renders are under way at once; one whose page stops asking for its
progress for :data:`ABANDONED_S` seconds is cancelled.

Clips and results are files in a private temporary folder, in byte-budget caches that delete
the files they drop.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import secrets
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response

from ..base.errors import NotFound, StylizeError
from .caches import ByteLRU
from .clips import (
    Clip,
    check_clip,
    decode_frames,
    fitted_size,
    remove_quietly,
    video_modules,
)
from .imaging import encode_image
from .params import resolve_preset
from .request_bodies import file_field, read_form, read_json
from .worker import Busy, WorkerStopped

PREVIEW_FRAMES = 4
"""Frames a preview shows by default: consecutive ones, so the strokes' motion shows."""
MAX_PREVIEW_FRAMES = 8
PREVIEW_SIDE = 320
"""Default long side of preview frames; at most :data:`MAX_PREVIEW_SIDE`."""
MAX_PREVIEW_SIDE = 640
ABANDONED_S = 60.0
"""A render whose progress nobody asked for in this long is cancelled (a closed page)."""
KEPT_JOBS = 32
"""Finished jobs remembered (their state; their results live as long as the cache keeps
them)."""
PREVIEW_ROWS = ("source", "auto", "none")


def _whole(body: dict, key: str, default: int, low: int, high: int) -> int:
    value = body.get(key, default)
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise StylizeError(f"{key}: expected a whole number from {low} to {high}, not "
                           f"{str(value)[:40]}")
    return value


def _seconds(body: dict, key: str) -> float:
    value = body.get(key, 0)
    if value is None:
        return 0.0
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value < 1e6:
        raise StylizeError(f"{key}: expected seconds, 0 or more, not {str(value)[:40]}")
    return float(value)


@dataclass
class VideoRender:
    """One render job: its request, its progress and its fate."""

    id: str
    clip: Clip
    preset: object
    size: tuple[int, int]
    flow: str
    first: int  # the first frame's index in the clip
    total: int
    state: str = "queued"  # queued, running, done, failed, cancelled
    done: int = 0
    error: str | None = None
    started: float = field(default_factory=time.monotonic)
    finished: float | None = None
    seen: float = field(default_factory=time.monotonic)
    cancelled: bool = False
    task: asyncio.Task | None = None

    @property
    def active(self) -> bool:
        return self.state in ("queued", "running")

    def summary(self) -> dict:
        elapsed = (self.finished or time.monotonic()) - self.started
        rate = self.done / elapsed if self.done and elapsed > 0 else None
        left = (self.total - self.done) / rate if rate and self.active else None
        return {"job": self.id, "video": self.clip.id, "state": self.state, "done": self.done,
                "total": self.total, "width": self.size[0], "height": self.size[1],
                "flow": self.flow, "error": self.error, "elapsed_s": round(elapsed, 2),
                "fps": None if rate is None else round(rate, 3),
                "left_s": None if left is None else round(left, 1),
                "result": f"/api/video/jobs/{self.id}/result.mp4" if self.state == "done"
                else None}


class VideoRoutes:
    """The ``/api/video`` handlers of one :class:`~.routes.StylizeServer`."""

    def __init__(self, server):
        self.server = server
        self.config = server.config
        self._folder = tempfile.mkdtemp(prefix="stylize-video-")
        self.folder = Path(self._folder)
        self.clips = ByteLRU("videos", self.config.video_cache_bytes,
                             lambda clip: remove_quietly(clip.path))
        self.results = ByteLRU("video_results", self.config.video_cache_bytes, remove_quietly)
        self.jobs: dict[str, VideoRender] = {}

    def close(self) -> None:
        """Cancel the renders and delete the folder of clips and results."""
        for job in self.jobs.values():
            job.cancelled = True
        shutil.rmtree(self._folder, ignore_errors=True)

    def require(self) -> None:
        self.server.photo()  # the stylization is the photo feature's, advected
        video_modules()

    def available(self) -> bool:
        try:
            self.require()
        except StylizeError:
            return False
        return True

    def stats(self) -> dict:
        return {"videos": self.clips.stats(), "video_results": self.results.stats()}

    def clip(self, body: dict) -> Clip:
        key = body.get("video")
        if not isinstance(key, str) or not key:
            raise StylizeError("video: expected the id an upload to /api/video answered")
        clip = self.clips.get(key[:80])
        if clip is None or not clip.path.exists():
            raise NotFound(f"video: {key[:80]} is not on this server (any more): upload the "
                           f"file again")
        return clip

    def preset(self, body: dict):
        return resolve_preset(body.get("preset"), body.get("overrides"),
                              default=self.server._default_photo_preset())

    # -- upload ----------------------------------------------------------------------------
    async def upload(self, request: Request) -> JSONResponse:
        self.require()
        form = await read_form(request, self.config.max_upload_bytes, self.config.body_timeout,
                               field="video")
        upload = file_field(form, "video")
        data = await upload.read()
        known = self.clips.get(hashlib.sha256(data).hexdigest())
        if known is None or not known.path.exists():
            async with self.server._decoding:
                known = await asyncio.to_thread(
                    check_clip, data, upload.filename, self.folder,
                    self.config.max_video_frame_pixels, self.config.max_video_frames)
            self.clips.put(known.id, known, known.nbytes)
        return JSONResponse(known.summary())

    # -- preview ---------------------------------------------------------------------------
    async def preview(self, request: Request) -> Response:
        """A PNG of ``frames`` consecutive frames from ``start`` seconds, one column each, in
        three rows: the source, ``--flow auto``, ``--flow none``."""
        self.require()
        body = await read_json(request, self.config.body_timeout)
        if not isinstance(body, dict):
            raise StylizeError("expected a JSON object such as {\"video\": \"...\"}")
        clip = self.clip(body)
        preset = self.preset(body)
        count = _whole(body, "frames", PREVIEW_FRAMES, 1, MAX_PREVIEW_FRAMES)
        side = _whole(body, "size", PREVIEW_SIDE, 16, MAX_PREVIEW_SIDE)
        first = min(clip.frames - 1, int(round(_seconds(body, "start") * float(clip.fps))))
        count = min(count, clip.frames - first)
        size = fitted_size(clip.size, side)
        pixels = len(PREVIEW_ROWS) * count * size[0] * size[1]
        key = self.server.preview_key(request, "video")
        io, pipeline = video_modules()
        with self.server.worker.reserve(pixels, key):
            frames = await asyncio.to_thread(decode_frames, io, clip, first, count, size)
            job = _preview_job(pipeline, frames, preset, size)
            rendered = await self.server.run_job(request, job, key, pixels)
        grid, ms = rendered
        png = await asyncio.to_thread(encode_image, grid, ".png", preset.to_dict())
        return Response(png, media_type="image/png", headers={
            "X-Render-Ms": f"{ms:.1f}", "X-Frames": str(count),
            "X-Frame-Size": f"{size[0]}x{size[1]}", "X-Rows": ",".join(PREVIEW_ROWS),
            "X-First-Frame": str(first), "Cache-Control": "no-store"})

    # -- render jobs -----------------------------------------------------------------------
    async def start_render(self, request: Request) -> JSONResponse:
        self.require()
        body = await read_json(request, self.config.body_timeout)
        if not isinstance(body, dict):
            raise StylizeError("expected a JSON object such as {\"video\": \"...\"}")
        clip = self.clip(body)
        preset = self.preset(body)
        flow = body.get("flow", "auto")
        if flow not in ("auto", "none"):
            raise StylizeError(f"flow: {str(flow)[:40]!r} is not one of auto, none")
        side = _whole(body, "size", max(clip.size), 16, max(clip.size))
        size = fitted_size(clip.size, side)
        first = min(clip.frames - 1, int(round(_seconds(body, "start") * float(clip.fps))))
        total = _whole(body, "frames", clip.frames - first, 1, self.config.max_video_frames)
        total = min(total, clip.frames - first)
        worker = self.server.worker
        active = [job for job in self.jobs.values() if job.active]
        if len(active) >= self.config.max_video_jobs:
            wait = max(1, min(300, round(max(
                (job.summary()["left_s"] or 60) for job in active))))
            raise Busy(f"the server is busy: {len(active)} videos are rendering (limit "
                       f"{self.config.max_video_jobs}); retry in {wait} s", wait)
        # Admitted by the pixels it will draw, as any request (503 beyond the bound).
        worker.reserve(total * size[0] * size[1]).release()
        job = VideoRender(secrets.token_hex(8), clip, preset, size, flow, first, total)
        self._remember(job)
        job.task = asyncio.get_running_loop().create_task(self._render(job))
        return JSONResponse(job.summary(), status_code=202)

    def _remember(self, job: VideoRender) -> None:
        self.jobs[job.id] = job
        finished = [j for j in self.jobs.values() if not j.active]
        for old in finished[: max(0, len(self.jobs) - KEPT_JOBS)]:
            del self.jobs[old.id]
            self.results.pop(old.id)

    def job(self, request: Request) -> VideoRender:
        job = self.jobs.get(request.path_params["job"][:40])
        if job is None:
            raise NotFound(f"no video job {request.path_params['job'][:40]} on this server")
        job.seen = time.monotonic()
        return job

    async def status(self, request: Request) -> JSONResponse:
        return JSONResponse(self.job(request).summary())

    async def cancel(self, request: Request) -> JSONResponse:
        job = self.job(request)
        if job.active:
            job.cancelled = True
            if job.task is not None:
                job.task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await job.task
        return JSONResponse(job.summary())

    async def result(self, request: Request) -> Response:
        job = self.job(request)
        if job.state != "done":
            raise StylizeError(f"video job {job.id} is {job.state}, not done"
                               + (f": {job.error}" if job.error else ""))
        path = self.results.get(job.id)
        if path is None or not Path(path).exists():
            raise NotFound(f"the result of video job {job.id} is no longer kept: render it "
                           f"again")
        stem = "".join(ch for ch in Path(job.clip.name).stem if ch.isalnum() or ch in "-_")
        preset = "".join(ch for ch in job.preset.name if ch.isalnum() or ch in "-_")
        filename = f"{stem[:40] or 'video'}-{preset[:40] or 'stylized'}.mp4"
        return FileResponse(path, media_type="video/mp4", filename=filename,
                            headers={"Cache-Control": "no-store"})

    async def _render(self, job: VideoRender) -> None:
        """The job's frames, one render-thread job each, into an MP4 in the cache."""
        io, pipeline = video_modules()
        from ..video.jobs import video_params

        worker = self.server.worker
        holder = _ClipHolder(pipeline, job.preset, job.size, job.flow)
        out = self.folder / f"{job.id}.mp4"
        writer = frames = None
        try:
            clip = job.clip
            start = job.first / float(clip.fps)
            source = await asyncio.to_thread(io.FrameSource, str(clip.path), None, start,
                                             job.total)
            params = video_params(job.preset, job.size, clip.fps, job.flow, clip.name, start)
            writer = await asyncio.to_thread(
                io.VideoWriter, out, job.size, clip.fps, params,
                str(clip.path) if clip.audio else None, start)
            frames = source.frames()
            job.state = "running"
            pixels = job.size[0] * job.size[1]
            while job.done < job.total:
                self._check(job)
                item = await asyncio.to_thread(next, frames, None)
                if item is None:
                    break
                _, rgb = item
                reservation = await self._reserve(job, pixels)
                with reservation:
                    result = await worker.run(holder.job(rgb()), pixels=pixels)
                await asyncio.to_thread(writer.write, result)
                job.done += 1
            await asyncio.to_thread(writer.close)
            writer = None
            self.results.put(job.id, out, out.stat().st_size)
            job.state = "done"
        except (asyncio.CancelledError, _Stop) as exc:
            job.state = "cancelled"
            job.error = str(exc) if isinstance(exc, _Stop) else "cancelled"
        except WorkerStopped as exc:
            job.state = "cancelled"
            job.error = str(exc)
        except StylizeError as exc:
            job.state = "failed"
            job.error = str(exc).replace(str(job.clip.path), job.clip.name)
        except Exception as exc:  # reported to the page; the server keeps serving
            job.state = "failed"
            job.error = f"internal error ({type(exc).__name__})"
        finally:
            job.finished = time.monotonic()
            if frames is not None:
                await asyncio.to_thread(frames.close)
            if writer is not None:
                await asyncio.to_thread(writer.abort)
            if job.state != "done":
                remove_quietly(out)
            holder.release(worker)

    def _check(self, job: VideoRender) -> None:
        if job.cancelled:
            raise _Stop("cancelled")
        if time.monotonic() - job.seen > ABANDONED_S:
            raise _Stop(f"abandoned: nobody asked for its progress for {ABANDONED_S:.0f} s")

    async def _reserve(self, job: VideoRender, pixels: int):
        """A frame's reservation; while the queue is full the render waits its turn."""
        while True:
            self._check(job)
            try:
                return self.server.worker.reserve(pixels)
            except Busy as busy:
                await asyncio.sleep(min(1.0, busy.retry_after))


class _Stop(Exception):
    """A render stopped between frames (cancelled or abandoned)."""


class _ClipHolder:
    """The :class:`ClipStylizer` of one render, made by its first frame's job and released
    on the render thread after its last."""

    def __init__(self, pipeline, preset, size, flow):
        self._pipeline, self._preset, self._size, self._flow = pipeline, preset, size, flow
        self.clip = None

    def job(self, rgb: np.ndarray):
        def run(renderer) -> np.ndarray:
            if self.clip is None:
                self.clip = self._pipeline.ClipStylizer(renderer, self._preset, self._size,
                                                        self._flow)
            return self.clip.stylize(rgb)

        return run

    def release(self, worker) -> None:
        if self.clip is None:
            return
        clip, self.clip = self.clip, None
        with contextlib.suppress(WorkerStopped):
            worker.submit(lambda renderer: clip.release())


def _preview_job(pipeline, frames: list[np.ndarray], preset, size: tuple[int, int]):
    """The preview grid (rows :data:`PREVIEW_ROWS`) and its render time in ms."""
    def run(renderer):
        started = time.perf_counter()
        rows = [np.hstack(frames)]
        for flow in ("auto", "none"):
            with pipeline.ClipStylizer(renderer, preset, size, flow) as clip:
                rows.append(np.hstack([clip.stylize(rgb) for rgb in frames]))
        grid = np.vstack(rows).astype(np.float32)
        return grid, (time.perf_counter() - started) * 1000.0

    return run


__all__ = ["VideoRender", "VideoRoutes"]
