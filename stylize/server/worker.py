"""The render thread: the one owner of the server's GL context.

A ModernGL context is current on one thread only, so every GL call the server makes runs on
the thread of a :class:`RenderWorker`. Request handlers hand it jobs (functions of the
:class:`~stylize.renderer.Renderer`) and await their futures. Two kinds of job share one
first-in, first-out line:

* ordinary jobs (downloads, thumbnails, photos) each run once, in order;
* *latest-wins* jobs carry a key (one per browser tab): a new job under a key that is still
  waiting replaces the waiting one, whose future fails with :class:`Superseded`. Dragging a
  slider sends a job per mouse move, but at most one per tab ever waits, so no backlog builds
  up however slow the renderer is.

*Background* jobs (gallery thumbnails) wait in a second line that runs only when the first is
empty, so they never delay what a person is looking at.

After every job the thread releases the GL objects Python dropped (``gc_mode="context_gc"``
defers them to this thread, see :func:`stylize.gl.collect`) and binds framebuffer 0.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import itertools
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

from .. import gl
from ..errors import StylizeError

log = logging.getLogger("stylize.server")

RenderJob = Callable[[Any], Any]
"""A function of the worker's :class:`~stylize.renderer.Renderer`, run on the render thread."""


class Superseded(Exception):
    """A latest-wins job was replaced by a newer one from the same client before it started."""


class WorkerStopped(StylizeError):
    """The render thread has stopped (the server is shutting down)."""


@dataclass
class _Job:
    fn: RenderJob
    future: concurrent.futures.Future


def _default_renderer():
    from ..renderer import Renderer

    return Renderer()


class RenderWorker:
    """One thread, one :class:`~stylize.renderer.Renderer`, a queue of jobs.

    ``renderer_factory`` runs on the thread (the context must be made where it is used); if it
    raises (no OpenGL), every job fails with that error and :attr:`error` holds it.
    """

    def __init__(self, renderer_factory: Callable[[], Any] = _default_renderer):
        self._factory = renderer_factory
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

    def stop(self, timeout: float = 10.0) -> None:
        """Fail the waiting jobs, finish the running one, release the renderer, join."""
        with self._wake:
            self._stopping = True
            waiting = [*self._jobs.values(), *self._background.values()]
            self._jobs.clear()
            self._background.clear()
            self._wake.notify_all()
        for job in waiting:
            job.future.cancel()
        if self._thread is not None:
            self._thread.join(timeout)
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

    # -- submitting -----------------------------------------------------------------------
    def submit(self, fn: RenderJob, latest_key: Hashable | None = None,
               background: bool = False) -> concurrent.futures.Future:
        """Queue ``fn(renderer)``; with ``latest_key``, replace that key's waiting job; with
        ``background``, run it only when no other job waits."""
        job = _Job(fn, concurrent.futures.Future())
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
            replaced.future.set_exception(Superseded())
        return job.future

    async def run(self, fn: RenderJob, latest_key: Hashable | None = None,
                  background: bool = False):
        """``await`` form of :meth:`submit`; cancelling the awaiting task drops a job that has
        not started (a closed browser tab costs nothing)."""
        return await asyncio.wrap_future(self.submit(fn, latest_key, background))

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
                if not job.future.set_running_or_notify_cancel():
                    continue
                self._execute(job)
        finally:
            for key in reversed(list(self._resources)):
                self._resources.pop(key).release()
            if self.renderer is not None:
                self.renderer.release()
                self.renderer = None

    def _execute(self, job: _Job) -> None:
        if self.error is not None:
            job.future.set_exception(self.error)
            return
        started = time.perf_counter()
        try:
            result = job.fn(self.renderer)
        except BaseException as exc:  # handed to the awaiting request, which reports it
            job.future.set_exception(exc)
        else:
            job.future.set_result(result)
        finally:
            self._tidy()
            self.busy_seconds += time.perf_counter() - started
            self.jobs_done += 1

    def _tidy(self) -> None:
        ctx = self.renderer.ctx
        gl.collect(ctx)
        self._default_framebuffer.use()
        error = ctx.error  # reading the flag also clears it, so one bad job cannot taint
        if error != "GL_NO_ERROR":  # the next request's render
            log.warning("GL error left after a job: %s", error)
