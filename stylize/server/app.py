"""The Starlette application behind ``stylize serve``: :func:`create_app` wires the routes
(handlers in :mod:`.routes`), the error replies (:mod:`.http_errors`), the Host/Origin guard
(:mod:`.host_guard`) and the render worker.

HTTP contract (extend, never change: other checks rely on it):

* ``GET /healthz`` -> 200, JSON (version, GL renderer, features, limits, queue length;
  ``jobs``: counts of jobs submitted, started, done, cancelled, refused and the pixels
  reserved; ``caches``: bytes, budget and entries of every cache).
* ``GET /api/presets`` -> JSON list of objects, each with ``name`` (plus ``description``,
  ``kind`` "photo" or "texture", ``data``: the preset JSON).
* ``POST /api/stylize``, multipart: ``image`` (the file), optional ``params`` (JSON text
  ``{"preset": NAME, ...overrides}``), optional ``format`` (``png``, default, or ``exr``)
  -> ``image/png`` of the input's size, the parameters in its metadata.
* Every error -> 4xx with JSON ``{"error": "..."}``; an upload over the byte limit -> 413
  before anything decodes it (and over the pixel limit -> 413 from the header alone); a body
  slower than the body timeout -> 408; more work queued than ``max_queued_pixels`` -> 503
  with ``Retry-After`` (seconds); a feature or OpenGL missing -> 503.

Also: ``GET /api/presets/{name}`` (the JSON), ``GET /api/presets/{name}/thumbnail.png``,
``POST /api/presets/validate``, ``POST /api/texture`` (JSON in, PNG or EXR out),
``POST /api/mesh`` (multipart: ``mesh``, a GLB file within the upload byte limit ->
JSON ``{"mesh": "upload:HEX", "name", "bytes", "triangles", "camera": "perspective" |
"orthographic" | null, "lights": [KIND, ...]}``; the file is checked and kept by its content
digest, and ``mesh`` names it in the stream's mesh requests; 400 for a file that is not a
usable GLB), ``GET /api/samples`` (bundled photographs), ``GET /ws`` (the live stream, see
:mod:`stylize.server.stream`) and the page itself from ``stylize.app``.

The Video tab (:mod:`stylize.server.video`; 503 without PyAV or the photo feature):

* ``POST /api/video``, multipart: ``video`` (MP4, MOV, WebM or Matroska, within the upload
  byte limit) -> JSON ``{"video": ID, "name", "width", "height", "fps", "frames",
  "duration", "audio", "bytes"}``; the clip is checked with PyAV (every frame decoded) and
  kept by its content digest ID. 400 for a file that is not a readable video (truncated,
  damaged, another format); 413 over the byte limit, for frames over
  ``max_video_frame_pixels`` or more than ``max_video_frames`` frames.
* ``POST /api/video/preview`` (JSON: ``video``, ``preset``, ``overrides``, optional
  ``frames`` 1..8 (4), ``start`` seconds (0), ``size`` long side 16..640 (320)) ->
  ``image/png``: that many consecutive frames side by side, in three rows: the source,
  ``--flow auto``, ``--flow none``; headers ``X-Frames``, ``X-Frame-Size: WxH``,
  ``X-Rows: source,auto,none``, ``X-First-Frame``, ``X-Render-Ms``. A live preview with
  ``X-Stylize-Preview``. 404 when ``video`` has left the cache (upload it again).
* ``POST /api/video/render`` (JSON: ``video``, ``preset``, ``overrides``, optional
  ``flow`` auto/none, ``size`` long side, ``start`` seconds, ``frames``) -> 202, JSON job
  ``{"job": ID, "state": "queued"|"running"|"done"|"failed"|"cancelled", "done", "total",
  "width", "height", "flow", "error", "elapsed_s", "fps", "left_s", "result"}``; 503 with
  ``Retry-After`` beyond ``max_video_jobs`` renders or ``max_queued_pixels`` (the clip's
  frames times their pixels).
* ``GET /api/video/jobs/{job}`` -> that JSON (asking keeps the job alive: one nobody asks
  about for 60 s is cancelled); ``POST /api/video/jobs/{job}/cancel`` -> it, cancelled;
  ``GET /api/video/jobs/{job}/result.mp4`` -> ``video/mp4`` (attachment) once done, 400
  before, 404 once the result has left its cache.

A request with the header ``X-Stylize-Preview: CLIENT`` is a live preview: it replaces the
waiting preview of the same CLIENT (one id per browser tab), and the replaced request gets
409 ``{"error": "superseded ..."}``, which the page ignores.
"""

from __future__ import annotations

import asyncio
import contextlib

from starlette.applications import Starlette
from starlette.routing import Route, WebSocketRoute

from .config import ServerConfig
from .host_guard import GuardMiddleware
from .http_errors import exception_handlers
from .routes import StylizeServer
from .stream import stream_endpoint
from .worker import RenderWorker

__all__ = ["create_app"]


def create_app(config: ServerConfig | None = None, worker: RenderWorker | None = None,
               warm: bool = True) -> Starlette:
    """The ASGI app. Without ``worker`` it starts (and at shutdown stops) its own render thread;
    with ``warm`` it compiles the texture program at start-up, so the first preview is fast.

    Example:

    >>> from stylize.server import create_app
    >>> app = create_app(warm=False)  # its render thread starts with the app's lifespan
    >>> [route.path for route in app.routes][:4]
    ['/healthz', '/api/presets', '/api/presets/validate', '/api/presets/{name}']
    >>> import uvicorn
    >>> uvicorn.run(app, port=8000)  # not run: it serves until stopped  # doctest: +SKIP
    """
    config = config or ServerConfig()
    owns = worker is None
    worker = worker or RenderWorker(max_queued_pixels=config.max_queued_pixels)
    server = StylizeServer(config, worker, owns)

    @contextlib.asynccontextmanager
    async def lifespan(app):
        if owns:
            await asyncio.to_thread(worker.start)
        if warm and worker.error is None:
            server.warm_up()
        yield
        server.video.close()
        if owns:
            await asyncio.to_thread(worker.stop)

    routes = [
        Route("/healthz", server.healthz),
        Route("/api/presets", server.presets),
        Route("/api/presets/validate", server.validate, methods=["POST"]),
        Route("/api/presets/{name}", server.preset),
        Route("/api/presets/{name}/thumbnail.png", server.thumbnail),
        Route("/api/texture", server.texture, methods=["POST"]),
        Route("/api/stylize", server.stylize, methods=["POST"]),
        Route("/api/mesh", server.upload_mesh, methods=["POST"]),
        Route("/api/samples", server.samples_list),
        Route("/api/video", server.video.upload, methods=["POST"]),
        Route("/api/video/preview", server.video.preview, methods=["POST"]),
        Route("/api/video/render", server.video.start_render, methods=["POST"]),
        Route("/api/video/jobs/{job}", server.video.status),
        Route("/api/video/jobs/{job}/cancel", server.video.cancel, methods=["POST"]),
        Route("/api/video/jobs/{job}/result.mp4", server.video.result),
        WebSocketRoute("/ws", lambda ws: stream_endpoint(ws, server)),
        Route("/", server.static),
        Route("/{path:path}", server.static),
    ]
    app = Starlette(
        routes=routes,
        lifespan=lifespan,
        exception_handlers=exception_handlers(),
    )
    app.add_middleware(GuardMiddleware, allowed_hosts=config.allowed_hosts)
    app.state.server = server
    # Called by the uvicorn server of stylize.server.background on Ctrl+C.
    app.state.begin_shutdown = server.begin_shutdown
    return app
