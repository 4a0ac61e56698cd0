"""The render thread: the one owner of the server's GL context.

A ModernGL context is current on one thread only, so every GL call the server makes runs on
the thread of a :class:`RenderWorker`. Request handlers hand it jobs (functions of the
:class:`~stylize.engine.renderer.Renderer`) and await their futures. Two kinds of job share one
first-in, first-out line:

* ordinary jobs (downloads, thumbnails, photos) each run once, in order;
* *latest-wins* jobs carry a key (one per browser tab): a new job under a key that is still
  waiting replaces the waiting one, whose future fails with :class:`Superseded`. Dragging a
  slider sends a job per mouse move, but at most one per tab ever waits, so no backlog builds
  up however slow the renderer is.

*Background* jobs (gallery thumbnails) wait in a second line that runs only when the first is
empty, so they never delay what a person is looking at.

After every job the thread releases the GL objects Python dropped (``gc_mode="context_gc"``
defers them to this thread, see :func:`stylize.engine.gl.collect`) and binds framebuffer 0.

Bounds: requests *reserve* the pixels of their work before they decode or queue anything
(:meth:`RenderWorker.reserve`); beyond ``max_queued_pixels`` in flight a request is refused
with :class:`Busy` (HTTP 503 with ``Retry-After``), so queued work and the memory it holds
(decoded uploads wait as float32) stay bounded. A job whose client has gone is *cancelled*:
dropped if it has not started, else stopped at its next :meth:`RenderWorker.checkpoint` (the
progress callback the renderers call between tiles and layers).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import itertools
import logging
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

from ..base.errors import StylizeError
from ..engine import gl

log = logging.getLogger("stylize.server")

RenderJob = Callable[[Any], Any]
"""A function of the worker's :class:`~stylize.engine.renderer.Renderer`, run on the render
thread."""


class Superseded(Exception):
    """A latest-wins job was replaced by a newer one from the same client before it started."""


class WorkerStopped(StylizeError):
    """The render thread has stopped (the server is shutting down)."""


class Busy(StylizeError):
    """More pixels are queued than the server accepts (HTTP 503); ``retry_after`` is the
    estimated wait in whole seconds."""

    def __init__(self, message: str, retry_after: int):
        super().__init__(message)
        self.retry_after = retry_after


class Cancelled(Exception):
    """Raised inside a job at a checkpoint once its client has gone or the server stops."""


GUESSED_SECONDS_PER_PIXEL = 8e-6
"""Wait estimated per queued pixel before any job has been timed (a painterly photo on a
two-core CPU renderer: about 8 s per megapixel)."""


class Reservation:
    """Pixels of work counted against the worker's queue bound until :meth:`release` (or the
    end of a ``with`` block). Idempotent; safe from any thread."""

    def __init__(self, worker: RenderWorker, pixels: int, key: Hashable | None):
        self.worker, self.pixels, self.key = worker, int(pixels), key
        self.released = False

    def release(self) -> None:
        self.worker._release(self)

    def __enter__(self) -> Reservation:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


@dataclass
class _Job:
    fn: RenderJob
    future: concurrent.futures.Future
    pixels: int = 0
    cancel: threading.Event = field(default_factory=threading.Event)


def _settle(future: concurrent.futures.Future, result=None, exception=None) -> None:
    """Complete ``future`` unless :meth:`RenderWorker.begin_stop` already failed it."""
    try:
        if exception is not None:
            future.set_exception(exception)
        else:
            future.set_result(result)
    except concurrent.futures.InvalidStateError:
        pass


def _default_renderer():
    from .rendering import ServerRenderer  # waits for the GPU with the GIL released

    return ServerRenderer()


class RenderWorker:
    """One thread, one :class:`~stylize.engine.renderer.Renderer`, a queue of jobs.

    ``renderer_factory`` runs on the thread (the context must be made where it is used); if it
    raises (no OpenGL), every job fails with that error and :attr:`error` holds it.

    Example:

    >>> from stylize import load_preset
    >>> from stylize.server import RenderWorker
    >>> hive = load_preset("hive")
    >>> with RenderWorker() as worker:  # its thread makes a GL context of its own
    ...     future = worker.submit(lambda own: own.render_texture(hive, size=(16, 8)))
    ...     print(future.result(timeout=60).albedo.shape, worker.stats()["done"])
    (8, 16, 3) 1
    """

    def __init__(self, renderer_factory: Callable[[], Any] = _default_renderer,
                 max_queued_pixels: int | None = None):
        self._factory = renderer_factory
        self.max_queued_pixels = max_queued_pixels
        """Pixels reserved at once beyond which :meth:`reserve` refuses (None: no bound)."""
        self._reservations: set[Reservation] = set()
        self.reserved_pixels = 0
        self._current: _Job | None = None
        self._timed_pixels = 0
        self._timed_seconds = 0.0
        self.jobs_started = 0
        self.jobs_cancelled = 0
        """Jobs dropped before they started (their client went away) or stopped mid-way."""
        self.jobs_aborted = 0
        """Of those, the ones stopped while running, at a checkpoint."""
        self.jobs_superseded = 0
        self.jobs_refused = 0
        self._jobs: OrderedDict[Hashable, _Job] = OrderedDict()
        self._background: OrderedDict[Hashable, _Job] = OrderedDict()
        self._ordinary_keys = itertools.count()
        self._wake = threading.Condition()
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self.renderer = None
        self._resources: dict[Hashable, Any] = {}
        self.error: Exception | None = None
        self.info: dict[str, str] = {}
        self.jobs_submitted = 0
        self.jobs_done = 0
        self.busy_seconds = 0.0

    # -- lifetime -------------------------------------------------------------------------
    def start(self, wait: bool = True) -> RenderWorker:
        """Start the thread; with ``wait``, return once the GL context exists (or failed)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._main, name="stylize-render",
                                            daemon=True)
            self._thread.start()
        if wait:
            self._ready.wait()
        return self

    def begin_stop(self) -> None:
        """Refuse new jobs, drop the waiting ones and tell the running one to stop at its
        next checkpoint; returns at once (Ctrl+C calls it before the HTTP side winds down, so
        requests waiting on jobs are answered instead of waited for). The running job's
        request is answered now too: its next checkpoint may be far off (a large photo's
        analysis has none)."""
        with self._wake:
            self._stopping = True
            waiting = [*self._jobs.values(), *self._background.values()]
            self._jobs.clear()
            self._background.clear()
            running = self._current
            if running is not None:
                running.cancel.set()
            self._wake.notify_all()
        # Failed, not cancelled: a cancelled future cancels the request task awaiting it,
        # which the HTTP server then reports as a crash; WorkerStopped is answered with 503.
        for job in [*waiting, *([running] if running is not None else [])]:
            # One exception each: an exception raised in several tasks would gather all
            # their tracebacks.
            _settle(job.future, exception=WorkerStopped("the server is shutting down"))
        self.jobs_cancelled += len(waiting)

    def stop(self, timeout: float = 2.0) -> None:
        """:meth:`begin_stop`, then wait up to ``timeout`` seconds for the thread to release
        the renderer. A job that never reaches a checkpoint is left to the (daemon) thread
        rather than hold up the process's exit."""
        self.begin_stop()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.warning("the render thread is still in a job after %.0f s; leaving it",
                            timeout)
            self._thread = None

    def __enter__(self) -> RenderWorker:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def waiting(self) -> int:
        """Jobs queued and not yet started."""
        with self._wake:
            return len(self._jobs) + len(self._background)

    def stats(self) -> dict:
        """Counters for ``/healthz``: jobs by fate, the pixels reserved and the bound."""
        with self._wake:
            return {
                "submitted": self.jobs_submitted, "started": self.jobs_started,
                "done": self.jobs_done, "cancelled": self.jobs_cancelled,
                "aborted": self.jobs_aborted, "superseded": self.jobs_superseded,
                "refused": self.jobs_refused, "waiting": len(self._jobs) + len(self._background),
                "running": self._current is not None,
                "reserved_pixels": self.reserved_pixels,
                "max_queued_pixels": self.max_queued_pixels,
                "busy_seconds": round(self.busy_seconds, 3),
            }

    # -- the bound on queued work ---------------------------------------------------------
    def reserve(self, pixels: int, key: Hashable | None = None) -> Reservation:
        """Count ``pixels`` of work against ``max_queued_pixels`` until the reservation is
        released, or raise :class:`Busy`. With nothing reserved any one job is accepted (so
        a bound below the largest job delays it, never refuses it for ever). Reservations
        under the same ``key`` (one latest-wins client) do not count against each other: the
        newer one replaces the older one's waiting job."""
        pixels = max(0, int(pixels))
        with self._wake:
            if self._stopping:
                raise WorkerStopped("the server is shutting down")
            others = self.reserved_pixels
            if key is not None:
                others -= sum(r.pixels for r in self._reservations if r.key == key)
            bound = self.max_queued_pixels
            if bound is not None and others > 0 and others + pixels > bound:
                self.jobs_refused += 1
                wait = self._estimated_seconds(self.reserved_pixels)
                raise Busy(f"the server is busy: {self.reserved_pixels} pixels of work are "
                           f"queued (limit {bound}); retry in {wait} s", wait)
            reservation = Reservation(self, pixels, key)
            self._reservations.add(reservation)
            self.reserved_pixels += pixels
            return reservation

    def _release(self, reservation: Reservation) -> None:
        with self._wake:
            if reservation.released:
                return
            reservation.released = True
            self._reservations.discard(reservation)
            self.reserved_pixels -= reservation.pixels

    def _estimated_seconds(self, pixels: int) -> int:
        rate = (self._timed_seconds / self._timed_pixels if self._timed_pixels > 0
                else GUESSED_SECONDS_PER_PIXEL)
        return int(min(300, max(1, math.ceil(pixels * rate))))

    # -- submitting -----------------------------------------------------------------------
    def submit(self, fn: RenderJob, latest_key: Hashable | None = None,
               background: bool = False, pixels: int = 0) -> concurrent.futures.Future:
        """Queue ``fn(renderer)``; with ``latest_key``, replace that key's waiting job; with
        ``background``, run it only when no other job waits. ``pixels`` (what the job
        renders) times the job, for the wait that :class:`Busy` announces."""
        job = _Job(fn, concurrent.futures.Future(), int(pixels))
        replaced = None
        with self._wake:
            if self._stopping:
                raise WorkerStopped("the server is shutting down")
            line = self._background if background else self._jobs
            if latest_key is None:
                key: Hashable = ("job", next(self._ordinary_keys))
            else:
                key = ("latest", latest_key)
                replaced = line.pop(key, None)
            # A replacement goes to the back of the line: other clients' work waiting since
            # before it runs first, so one busy tab cannot starve the rest.
            line[key] = job
            self.jobs_submitted += 1
            self._wake.notify()
        if replaced is not None:
            self.jobs_superseded += 1
            replaced.future.set_exception(Superseded())
        return job.future

    def cancel(self, future: concurrent.futures.Future) -> None:
        """The client of ``future``'s job has gone: drop the job if it waits (and the memory
        its closure holds), else stop it at its next checkpoint."""
        with self._wake:
            for line in (self._jobs, self._background):
                for key, job in line.items():
                    if job.future is future:
                        del line[key]
                        if future.cancel():
                            self.jobs_cancelled += 1
                        return
            if self._current is not None and self._current.future is future:
                self._current.cancel.set()

    async def run(self, fn: RenderJob, latest_key: Hashable | None = None,
                  background: bool = False, pixels: int = 0):
        """``await`` form of :meth:`submit`; cancelling the awaiting task (a closed browser
        tab, a dropped connection) cancels the job (:meth:`cancel`)."""
        future = self.submit(fn, latest_key, background, pixels)
        try:
            return await asyncio.wrap_future(future)
        except asyncio.CancelledError:
            self.cancel(future)
            raise

    # -- cancellation points, on the render thread ------------------------------------------
    def checkpoint(self, *progress) -> None:
        """Raise :class:`Cancelled` if the running job was cancelled. Takes and ignores a
        progress callback's ``(done, total)``, so jobs pass it as ``progress=``."""
        job = self._current
        if job is not None and job.cancel.is_set():
            raise Cancelled()

    # -- GPU objects that outlive one job ----------------------------------------------------
    def resource(self, key: Hashable, factory: Callable[[], Any]):
        """The object kept under ``key`` (made by ``factory`` the first time), for jobs that
        reuse GPU objects across requests (a mesh renderer, a frame post-processor). Only on
        the render thread; each is released (``release()``) before the renderer at stop."""
        if threading.current_thread() is not self._thread:
            raise RuntimeError("RenderWorker.resource is for jobs, on the render thread")
        if key not in self._resources:
            self._resources[key] = factory()
        return self._resources[key]

    def drop_resource(self, key: Hashable) -> None:
        """Release the object under ``key`` now, if there is one (render thread only)."""
        if threading.current_thread() is not self._thread:
            raise RuntimeError("RenderWorker.drop_resource is for jobs, on the render thread")
        item = self._resources.pop(key, None)
        if item is not None:
            item.release()

    def resource_keys(self) -> list[Hashable]:
        return list(self._resources)

    def peek_resource(self, key: Hashable):
        """The object under ``key`` or None, from any thread, for reading its statistics
        only (its GPU objects are the render thread's)."""
        return self._resources.get(key)

    # -- the thread -----------------------------------------------------------------------
    def _main(self) -> None:
        try:
            self.renderer = self._factory()
            self.info = dict(self.renderer.info)
            # Framebuffer 0 (always a valid name) is bound after each job: moderngl re-binds
            # the last bound framebuffer when it creates one, and a job that released its
            # framebuffer while bound would make the next job's first one fail with
            # GL_INVALID_OPERATION (Renderer.unbind avoids it for its own).
            self._default_framebuffer = self.renderer.ctx.detect_framebuffer(0)
        except Exception as exc:  # no EGL/GL: report it on every job instead of dying
            log.error("cannot create the renderer: %s", exc)
            self.error = exc if isinstance(exc, StylizeError) else StylizeError(str(exc))
        self._ready.set()
        try:
            while True:
                with self._wake:
                    while not (self._jobs or self._background) and not self._stopping:
                        self._wake.wait()
                    if self._stopping:
                        break
                    _, job = (self._jobs or self._background).popitem(last=False)
                    if job.future.set_running_or_notify_cancel():
                        self._current = job
                    else:
                        self.jobs_cancelled += 1
                        continue
                try:
                    self._execute(job)
                finally:
                    with self._wake:
                        self._current = None
        finally:
            for key in reversed(list(self._resources)):
                self._resources.pop(key).release()
            if self.renderer is not None:
                self.renderer.release()
                self.renderer = None

    def _execute(self, job: _Job) -> None:
        if self.error is not None:
            _settle(job.future, exception=self.error)
            return
        started = time.perf_counter()
        self.jobs_started += 1
        finished = False
        try:
            result = job.fn(self.renderer)
        except Cancelled:
            self.jobs_cancelled += 1
            self.jobs_aborted += 1
            _settle(job.future, exception=WorkerStopped(
                "the server is shutting down" if self._stopping else "the job was cancelled"))
        except BaseException as exc:  # handed to the awaiting request, which reports it
            _settle(job.future, exception=exc)
        else:
            finished = True
            _settle(job.future, result=result)
        finally:
            self._tidy()
            seconds = time.perf_counter() - started
            self.busy_seconds += seconds
            if finished and job.pixels >= 4096:  # tiny jobs time the overhead, not pixels
                self._timed_pixels += job.pixels
                self._timed_seconds += seconds
            self.jobs_done += 1

    def _tidy(self) -> None:
        ctx = self.renderer.ctx
        gl.collect(ctx)
        self._default_framebuffer.use()
        error = ctx.error  # reading the flag also clears it, so one bad job cannot taint
        if error != "GL_NO_ERROR":  # the next request's render
            log.warning("GL error left after a job: %s", error)
