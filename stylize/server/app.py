"""The Starlette application behind ``stylize serve``: routes, limits and error replies.

HTTP contract (extend, never change: other checks rely on it):

* ``GET /healthz`` -> 200, JSON (version, GL renderer, features, limits, queue length).
* ``GET /api/presets`` -> JSON list of objects, each with ``name`` (plus ``description``,
  ``kind`` "photo" or "texture", ``data``: the preset JSON).
* ``POST /api/stylize``, multipart: ``image`` (the file), optional ``params`` (JSON text
  ``{"preset": NAME, ...overrides}``), optional ``format`` (``png``, default, or ``exr``)
  -> ``image/png`` of the input's size, the parameters in its metadata.
* Every error -> 4xx with JSON ``{"error": "..."}``; an upload over the byte limit -> 413
  before anything decodes it (and over the pixel limit -> 413 from the header alone).

Also: ``GET /api/presets/{name}`` (the JSON), ``GET /api/presets/{name}/thumbnail.png``,
``POST /api/presets/validate``, ``POST /api/texture`` (JSON in, PNG or EXR out),
``GET /api/samples`` (bundled photographs), ``GET /ws`` (the live stream, see
:mod:`stylize.server.stream`) and the page itself from ``stylize.app``.

A request with the header ``X-Stylize-Preview: CLIENT`` is a live preview: it replaces the
waiting preview of the same CLIENT (one id per browser tab), and the replaced request gets
409 ``{"error": "superseded ..."}``, which the page ignores.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import mimetypes
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.types import ASGIApp, Receive, Scope, Send

from .. import __version__
from ..errors import GLUnavailableError, PresetError, StylizeError
from ..images import read_image
from ..model import bundled_preset_names, preset_from_dict
from .imaging import UploadTooLarge, decode_upload, encode_image
from .jobs import (
    PhotoUnavailable,
    Rendered,
    photo_job,
    photo_mapping,
    photo_stylizer,
    texture_job,
)
from .params import (
    DEFAULT_TEXTURE_PRESET,
    NotFound,
    bundled_data,
    parse_params_text,
    resolve_preset,
    texture_request,
)
from .scenes import SceneUnavailable, mesh_modules
from .stream import stream_endpoint
from .worker import RenderWorker, Superseded, WorkerStopped

log = logging.getLogger("stylize.server")

PREVIEW_HEADER = "x-stylize-preview"
DEFAULT_PHOTO_PRESET = "painterly"
DEFAULT_LIVE_PRESET = "stipple"
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")
STATIC_SUFFIXES = {".html", ".js", ".css", ".svg", ".png", ".jpg", ".jpeg", ".webp", ".ico",
                   ".txt", ".json"}
SAMPLE_SUFFIXES = (".jpg", ".jpeg", ".png", ".webp")
THUMBNAIL_SIZE = (96, 96)
JSON_BODY_LIMIT = 1 << 20
"""Largest JSON request body: a preset with 16 Gaussians is about 3 kB."""

mimetypes.add_type("text/javascript", ".js")


@dataclass
class ServerConfig:
    """What one server accepts. Defaults suit one person's machine; ``stylize serve`` flags
    change the upload limits."""

    max_upload_bytes: int = 32 << 20
    max_upload_pixels: int = 25_000_000
    """25 Mpx: a 6000x4000 camera photo. Far below :data:`stylize.limits.MAX_PIXELS`: the
    server holds several float32 copies of every upload while stylizing it."""
    max_texture_pixels: int = 4096 * 4096
    max_stream_pixels: int = 1600 * 1200
    """Live frames: about a full-screen view at a device pixel ratio of 1."""
    allowed_hosts: tuple[str, ...] = LOOPBACK_HOSTS
    """Host names the server answers to; ``("*",)`` for any (``--host 0.0.0.0``)."""
    meshes: bool = True
    """The mesh and live tabs (when stylize.mesh and stylize.live are installed)."""
    photo: object = "auto"
    """The photo stylizer: "auto" imports ``stylize.photo.stylize_photo``; None disables it;
    a callable with its signature replaces it (tests)."""
    default_texture_size: tuple[int, int] = (512, 512)


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


# -- errors -> JSON ----------------------------------------------------------------------
def _status_for(exc: Exception) -> int:
    if isinstance(exc, UploadTooLarge):
        return 413
    if isinstance(exc, NotFound):
        return 404
    if isinstance(exc, PhotoUnavailable | SceneUnavailable | GLUnavailableError | WorkerStopped):
        return 503
    return 400


async def _stylize_error(request: Request, exc: StylizeError) -> JSONResponse:
    return _error(_status_for(exc), str(exc))


async def _http_error(request: Request, exc: HTTPException) -> JSONResponse:
    return _error(exc.status_code, str(exc.detail))


async def _superseded(request: Request, exc: Superseded) -> JSONResponse:
    return _error(409, "superseded by a newer preview from the same client")


async def _internal_error(request: Request, exc: Exception) -> JSONResponse:
    log.exception("internal error on %s %s", request.method, request.url.path)
    return _error(500, f"internal error ({type(exc).__name__}); the server keeps running")


# -- host and origin guard ---------------------------------------------------------------
def _host_name(host: str) -> str:
    """``"127.0.0.1:8000"`` -> ``"127.0.0.1"``; ``"[::1]:80"`` -> ``"[::1]"``."""
    if host.startswith("["):
        return host.split("]")[0] + "]"
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


class GuardMiddleware:
    """Refuses requests whose ``Host`` is not the server's (DNS rebinding: a web page that
    points its own name at 127.0.0.1) and cross-site writes and WebSockets (an ``Origin``
    other than the server's own): a page on the internet must not drive a local server."""

    def __init__(self, app: ASGIApp, allowed_hosts: tuple[str, ...]):
        self.app = app
        self.allowed = {h.lower() for h in allowed_hosts}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        host = headers.get("host", "")
        problem = None
        if "*" not in self.allowed and _host_name(host).lower() not in self.allowed:
            problem = (400, f"host {host[:80]!r} is not served here")
        origin = headers.get("origin")
        writes = scope["type"] == "websocket" or scope.get("method") not in ("GET", "HEAD")
        if problem is None and origin and writes:
            origin_host = origin.split("://", 1)[-1].rstrip("/")
            if origin_host.lower() != host.lower():
                problem = (403, f"requests from {origin[:80]!r} are not accepted")
        if problem is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem[1]})
        else:
            await _error(*problem)(scope, receive, send)


# -- bodies with limits ------------------------------------------------------------------
async def read_body(request: Request, limit: int, what: str = "request") -> bytes:
    """The body, refused with 413 as soon as it is known to exceed ``limit`` bytes: from
    ``Content-Length`` before reading anything, else while streaming."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise UploadTooLarge(f"{what} of {int(declared)} bytes is over this server's limit "
                             f"of {limit} bytes")
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise UploadTooLarge(f"{what} is over this server's limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def read_json(request: Request) -> object:
    body = await read_body(request, JSON_BODY_LIMIT, "JSON body")
    try:
        return json.loads(body)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StylizeError(f"the body is not JSON ({exc})") from None


async def read_form(request: Request, limit: int):
    """Multipart form data, the whole body bounded by ``limit`` before it is parsed."""
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise StylizeError("expected multipart/form-data with a field 'image'")
    body = await read_body(request, limit, "upload")
    delivered = False

    async def replay() -> dict:
        nonlocal delivered
        if delivered:
            return {"type": "http.disconnect"}
        delivered = True
        return {"type": "http.request", "body": body, "more_body": False}

    return await Request(request.scope, replay).form(max_files=2, max_fields=8)


def _text_field(form, name: str) -> str | None:
    value = form.get(name)
    if value is not None and not isinstance(value, str):
        raise StylizeError(f"the form field {name!r} must be text, not a file")
    return value


# -- static files: a fixed list, so no path in a URL can name any other file --------------
def app_root() -> Path:
    return Path(str(resources.files("stylize.app")))


def static_files(root: Path) -> dict[str, Path]:
    """URL path (no leading slash) -> file, for every servable file of the page."""
    files = {}
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root)
        if (path.is_file() and path.suffix.lower() in STATIC_SUFFIXES
                and not any(part.startswith((".", "_")) for part in relative.parts)
                and path.resolve().is_relative_to(root.resolve())):
            files[relative.as_posix()] = path
    return files


def sample_photos(files: dict[str, Path]) -> list[dict]:
    """The bundled photographs (``app/static/samples``) with their credits."""
    credits = {}
    credits_file = files.get("static/samples/CREDITS.json")
    if credits_file is not None:
        credits = json.loads(credits_file.read_text("utf-8"))
    samples = []
    for url_path in files:
        folder, _, name = url_path.rpartition("/")
        if folder == "static/samples" and name.lower().endswith(SAMPLE_SUFFIXES):
            stem = name.rsplit(".", 1)[0]
            samples.append({"name": stem, "url": "/" + url_path,
                            "credit": credits.get(stem, "")})
    # In the order CREDITS.json lists them: the first is the one the page opens on.
    order = list(credits)
    samples.sort(key=lambda s: order.index(s["name"]) if s["name"] in order else len(order))
    return samples


# -- the application ---------------------------------------------------------------------
class StylizeServer:
    """Routes and state of one server: its config, its render worker, its caches."""

    def __init__(self, config: ServerConfig, worker: RenderWorker, owns_worker: bool):
        self.config = config
        self.worker = worker
        self.owns_worker = owns_worker
        self.files = static_files(app_root())
        self.samples = sample_photos(self.files)
        self.thumbnails: dict[tuple[str, str], bytes] = {}
        self._thumbnail_source: np.ndarray | None = None

    # feature probes
    def photo(self):
        if self.config.photo is None:
            raise PhotoUnavailable("photo stylization is disabled on this server")
        if self.config.photo == "auto":
            return photo_stylizer()
        return self.config.photo

    def require_meshes(self) -> None:
        if not self.config.meshes:
            raise SceneUnavailable("meshes are disabled on this server")
        mesh_modules()

    def features(self) -> dict[str, bool]:
        try:
            self.photo()
            photo = True
        except PhotoUnavailable:
            photo = False
        try:
            self.require_meshes()
            meshes = True
        except SceneUnavailable:
            meshes = False
        return {"texture": True, "photo": photo, "stream": True, "mesh": meshes,
                "live": meshes}

    def default_live_preset(self) -> str:
        """Stippling (the cheapest photo look to keep moving on a software renderer), else
        the photo default."""
        names = bundled_preset_names()
        return DEFAULT_LIVE_PRESET if DEFAULT_LIVE_PRESET in names else \
            self._default_photo_preset()

    def preview_key(self, request: Request, route: str):
        client = request.headers.get(PREVIEW_HEADER)
        return None if not client else (route, client[:64])

    # routes
    async def healthz(self, request: Request) -> JSONResponse:
        worker = self.worker
        return JSONResponse({
            "status": "ok" if worker.error is None else "degraded",
            "version": __version__,
            "gl": worker.info or None,
            "gl_error": None if worker.error is None else str(worker.error),
            "features": self.features(),
            "queue": worker.waiting,
            "jobs_done": worker.jobs_done,
            "limits": {
                "max_upload_bytes": self.config.max_upload_bytes,
                "max_upload_pixels": self.config.max_upload_pixels,
                "max_texture_pixels": self.config.max_texture_pixels,
                "max_stream_pixels": self.config.max_stream_pixels,
            },
        })

    async def presets(self, request: Request) -> JSONResponse:
        rows = []
        for name in bundled_preset_names():
            try:
                data = bundled_data(name)
                preset = preset_from_dict(data, name=name)
            except PresetError as exc:  # a broken bundled file must not hide the others
                log.error("bundled preset %s: %s", name, exc)
                continue
            rows.append({"name": name, "description": preset.description,
                         "kind": "photo" if "photo" in data else "texture",
                         "gaussians_per_cell": len(preset.kernel) * preset.impulses_per_cell,
                         "thumbnail": f"/api/presets/{name}/thumbnail.png", "data": data})
        return JSONResponse(rows)

    async def preset(self, request: Request) -> JSONResponse:
        return JSONResponse(bundled_data(request.path_params["name"]))

    async def thumbnail(self, request: Request) -> Response:
        """A texture preset rendered over its uv window; a photo preset applied to a crop of
        the first sample photo (when the photo feature is here)."""
        name = request.path_params["name"]
        data = bundled_data(name)
        key = (name, json.dumps(data, sort_keys=True))
        if key not in self.thumbnails:
            preset = resolve_preset(data)
            try:
                stylize_photo = self.photo() if "photo" in data and self.samples else None
            except PhotoUnavailable:
                stylize_photo = None
            if stylize_photo is not None:
                crop = await asyncio.to_thread(self._thumbnail_photo)
                job = photo_job(stylize_photo, crop, preset)
            else:
                req = texture_request({"preset": data, "size": list(THUMBNAIL_SIZE)},
                                      self.config.max_texture_pixels, THUMBNAIL_SIZE)
                job = texture_job(req)
            rendered = await self.worker.run(job, background=True)
            self.thumbnails[key] = await asyncio.to_thread(encode_image, rendered.pixels, ".png")
        return Response(self.thumbnails[key], media_type="image/png",
                        headers={"Cache-Control": "max-age=60"})

    def warm_up(self) -> None:
        """Queue tiny renders that compile the texture and photo programs (a second or more
        on a software renderer), so the page's first result does not wait for the compiler.
        Not awaited: the server answers meanwhile, and real work queues behind these."""
        tiny = texture_request({"size": [8, 8]}, self.config.max_texture_pixels, (8, 8))
        self.worker.submit(texture_job(tiny))
        try:
            stylize_photo = self.photo()
        except PhotoUnavailable:
            return
        preset = resolve_preset(None, default=self._default_photo_preset())
        self.worker.submit(photo_job(stylize_photo, np.full((16, 16, 3), 0.5, np.float32),
                                     preset))

    def _thumbnail_photo(self) -> np.ndarray:
        """The centre of the first sample photo, THUMBNAIL_SIZE, linear RGB (cached)."""
        if self._thumbnail_source is None:
            path = self.files[self.samples[0]["url"].lstrip("/")]
            rgb = read_image(path).rgb()
            height, width = rgb.shape[:2]
            side = min(height, width) // 2
            top, left = (height - side) // 2, (width - side) // 2
            crop = rgb[top : top + side, left : left + side]
            self._thumbnail_source = cv2.resize(crop, THUMBNAIL_SIZE, interpolation=cv2.INTER_AREA)
        return self._thumbnail_source

    async def validate(self, request: Request) -> JSONResponse:
        body = await read_json(request)
        if not isinstance(body, dict):
            raise PresetError("preset: expected a JSON object")
        preset = resolve_preset(body)
        return JSONResponse({"ok": True, "preset": preset.to_dict()})

    async def texture(self, request: Request) -> Response:
        body = await read_json(request)
        if not isinstance(body, dict):
            raise StylizeError("expected a JSON object such as {\"preset\": \"hive\"}")
        fmt = body.get("format", "png")
        if fmt not in ("png", "exr"):
            raise StylizeError(f"format: {json.dumps(fmt)} is not one of png, exr")
        body = {k: v for k, v in body.items() if k != "format"}
        req = texture_request(body, self.config.max_texture_pixels,
                              self.config.default_texture_size)
        rendered: Rendered = await self.worker.run(texture_job(req, channels=fmt == "exr"),
                                                   self.preview_key(request, "texture"))
        return await self._image_response(rendered, req.params(), fmt, req.preset.name)

    async def stylize(self, request: Request) -> Response:
        stylize_photo = self.photo()
        form = await read_form(request, self.config.max_upload_bytes)
        upload = form.get("image")
        if upload is None or isinstance(upload, str):
            raise StylizeError("the form has no file field 'image'")
        params = parse_params_text(_text_field(form, "params"))
        fmt = _text_field(form, "format") or "png"
        if fmt not in ("png", "exr"):
            raise StylizeError(f"format: {json.dumps(fmt[:40])} is not one of png, exr")
        spec = params.pop("preset", None)
        mapping = params.pop("mapping", None)
        preset = resolve_preset(spec, params, default=self._default_photo_preset())
        mapping = photo_mapping(mapping)
        limit = self.config.max_upload_pixels
        rgb = await asyncio.to_thread(decode_upload, await upload.read(), upload.filename, limit)
        control = None
        control_upload = form.get("control")
        if isinstance(control_upload, str):
            raise StylizeError("the form field 'control' must be an image file")
        if control_upload is not None:
            control = await asyncio.to_thread(decode_upload, await control_upload.read(),
                                              control_upload.filename, limit, True)
        if mapping and control is None:
            raise StylizeError("a mapping needs a control image (form field 'control')")
        job = photo_job(stylize_photo, rgb, preset, control=control, mapping=mapping)
        rendered = await self.worker.run(job, self.preview_key(request, "stylize"))
        meta = preset.to_dict()
        if mapping:
            meta["mapping"] = mapping
        return await self._image_response(rendered, meta, fmt, preset.name)

    def _default_photo_preset(self) -> str:
        """The first preset made for photos (``painterly`` when it ships), else hive."""
        names = [n for n in bundled_preset_names() if "photo" in bundled_data(n)]
        if DEFAULT_PHOTO_PRESET in names:
            return DEFAULT_PHOTO_PRESET
        return names[0] if names else DEFAULT_TEXTURE_PRESET

    async def _image_response(self, rendered: Rendered, params: dict, fmt: str, name: str
                              ) -> Response:
        suffix = "." + fmt
        pixels, names = rendered.pixels, None
        if fmt == "exr" and rendered.channels is not None:
            pixels, names = rendered.channels
        content = await asyncio.to_thread(encode_image, pixels, suffix, params, names)
        media = "image/png" if fmt == "png" else "image/x-exr"
        safe = "".join(ch for ch in name if ch.isalnum() or ch in "-_")[:40] or "stylize"
        return Response(content, media_type=media, headers={
            "X-Render-Ms": f"{rendered.render_ms:.1f}",
            "Content-Disposition": f'inline; filename="{safe}{suffix}"',
        })

    async def samples_list(self, request: Request) -> JSONResponse:
        return JSONResponse(self.samples)

    async def static(self, request: Request) -> Response:
        path = request.path_params.get("path", "") or "index.html"
        file = self.files.get(path)
        if file is None:
            raise HTTPException(404, f"not found: /{path[:80]}")
        media = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
        return Response(file.read_bytes(), media_type=media, headers=_PAGE_HEADERS)


_PAGE_HEADERS = {
    # The page needs nothing from elsewhere: every script, style and image is served here.
    "Content-Security-Policy": ("default-src 'self'; img-src 'self' blob: data:; "
                                "connect-src 'self'; style-src 'self'; script-src 'self'; "
                                "frame-ancestors 'none'"),
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-cache",
}


def create_app(config: ServerConfig | None = None, worker: RenderWorker | None = None,
               warm: bool = True) -> Starlette:
    """The ASGI app. Without ``worker`` it starts (and at shutdown stops) its own render thread;
    with ``warm`` it compiles the texture program at start-up, so the first preview is fast."""
    config = config or ServerConfig()
    owns = worker is None
    worker = worker or RenderWorker()
    server = StylizeServer(config, worker, owns)

    @contextlib.asynccontextmanager
    async def lifespan(app):
        if owns:
            await asyncio.to_thread(worker.start)
        if warm and worker.error is None:
            server.warm_up()
        yield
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
        Route("/api/samples", server.samples_list),
        WebSocketRoute("/ws", lambda ws: stream_endpoint(ws, server)),
        Route("/", server.static),
        Route("/{path:path}", server.static),
    ]
    app = Starlette(
        routes=routes,
        lifespan=lifespan,
        exception_handlers={
            StylizeError: _stylize_error,
            HTTPException: _http_error,
            Superseded: _superseded,
            Exception: _internal_error,
        },
    )
    app.add_middleware(GuardMiddleware, allowed_hosts=config.allowed_hosts)
    app.state.server = server
    return app
