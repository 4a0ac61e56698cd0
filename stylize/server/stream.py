"""The live stream: ``GET /ws``, a WebSocket per browser tab.

Why a WebSocket for the texture tab's preview rather than one HTTP request per change: the
page sends every parameter change, pan and zoom as one small JSON text message, and each
connection is one latest-wins key of the render thread (:class:`RenderWorker`), so while a
frame renders only the newest request waits; frames come back as binary messages on the same
socket, with no per-frame request overhead, and the page measures frames per second from them.
The page's "animate" mode asks for the next frame when one arrives: a continuous stream that
never has more than one frame in flight.

Client -> server (text, JSON):

* ``{"type": "texture", "id": N, "preset": NAME|OBJECT, "overrides": {...}, "size": [W, H],
  "uv": [U0, V0, U1, V1], "filter": "analytic"|"none", "view": "albedo"|"lit"|"normals",
  "quality": 30..95}``: render one frame (``size`` is the view's size in device pixels).
* ``{"type": "mesh", "id": N, "mesh": "sphere"|"torus"|"plane"|"cube"|"upload:HEX",
  "preset": .., "camera": "front"|"grazing"|[AZ, EL, DIST]|"file", "filters": ["analytic",
  "none", "mipmap"], "shade": "lit"|"albedo"|"normals", "uv_scale": S, "mapping":
  "uv"|"triplanar"|"object", "size": [W, H]}``:
  the filter modes side by side, each W / len(filters) wide. ``upload:HEX`` is the ``mesh``
  that ``POST /api/mesh`` answered for an uploaded GLB (lit by its own lights when it has
  some); ``"file"`` sees through that file's camera.
* ``{"type": "live", "id": N, "mesh": .., "preset": PHOTO PRESET, "azimuth": DEGREES,
  "size": [W, H], "strokes": "motion"|"uv"|"screen"}``: the mesh orbited to ``azimuth``,
  shaded plain grey, post-processed through :class:`stylize.live.FramePostProcessor` (the
  framebuffer API), its strokes carried along the orbit's exact motion vectors, drawn in the
  mesh's uv, or fixed to the screen (without ``strokes``).
* ``{"type": "ping", "id": N}`` -> ``{"type": "pong", "id": N}``.

Server -> client:

* binary: ``uint32`` big-endian header length L, L bytes of UTF-8 JSON header
  ``{"type": "frame", "kind": "texture"|"mesh"|"live", "id", "width", "height",
  "render_ms", "encode_ms", ...}`` (texture: "filter", "view", "uv"; mesh: "mesh",
  "filters", "shade", "camera"; live: "mesh", "azimuth", "preset", "strokes"), then the JPEG (sRGB).
* text: ``{"type": "error", "id": N, "error": "..."}`` for a request that failed (``id``
  null when the message itself could not be read: not JSON, too large, nested too deeply,
  an id that is not a number or short text); ``"retry_after": S`` too when the server is
  busy. The connection stays open whatever a message holds.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import struct
import time

from starlette.websockets import WebSocket, WebSocketDisconnect

from ..base.errors import StylizeError
from .http_errors import http_message
from .imaging import encode_jpeg
from .jobs import texture_job
from .params import live_request, mesh_request, parse_json, texture_request
from .scenes import live_job, mesh_job
from .worker import Busy, Superseded

log = logging.getLogger("stylize.server")

MESSAGE_LIMIT = 1 << 16
"""Largest request message in bytes (a 16-Gaussian preset is about 3 kB)."""
JPEG_QUALITY = 80
"""The stream's JPEG quality when a message asks for none (the transport's, not a job's)."""


def pack_frame(header: dict, jpeg: bytes) -> bytes:
    """One binary frame message: header length, JSON header, JPEG bytes."""
    text = json.dumps(header).encode("utf-8")
    return struct.pack(">I", len(text)) + text + jpeg


def unpack_frame(message: bytes) -> tuple[dict, bytes]:
    """Inverse of :func:`pack_frame` (tests and Python clients)."""
    (length,) = struct.unpack(">I", message[:4])
    return json.loads(message[4 : 4 + length].decode("utf-8")), message[4 + length :]


FRAME_KINDS = ("texture", "mesh", "live")


def frame_job(server, message: dict):
    """(render job, header fields describing the frame, pixels) for a frame request."""
    limit = server.config.max_stream_pixels
    checkpoint = server.worker.checkpoint
    if message["type"] == "texture":
        request = texture_request(message, limit, server.config.default_texture_size)
        return texture_job(request, checkpoint=checkpoint), {
            "filter": request.filter, "view": request.view, "uv": list(request.uv)
        }, _pixels(request.size)
    server.require_meshes()
    budgets = server.config.caches()
    if message["type"] == "mesh":
        request = mesh_request(message, limit)
        upload = server.mesh_upload(request.mesh)
        if request.file_camera and upload.view.camera is None:
            raise StylizeError(f'camera: "file", but {upload.name} has no camera')
        camera = "file" if request.file_camera else str(request.camera)
        return mesh_job(server.worker, request, budgets, checkpoint, upload), {
            "mesh": request.mesh, "filters": list(request.filters), "shade": request.shade,
            "camera": camera, "uv_scale": request.uv_scale, "mapping": request.mapping
        }, _pixels(request.size)
    request = live_request(message, limit, server.default_live_preset())
    return live_job(server.worker, request, budgets, checkpoint), {
        "mesh": request.mesh, "azimuth": request.azimuth, "preset": request.preset.name,
        "strokes": request.strokes}, _pixels(request.size)


def _pixels(size) -> int:
    width, height = size
    return int(width) * int(height)


def message_id(message: dict):
    """The request id to echo: a number, short text or null (anything else is refused, so a
    reply can always be written)."""
    value = message.get("id")
    if value is None or isinstance(value, bool | int) or (
            isinstance(value, float) and math.isfinite(value)) or (
            isinstance(value, str) and len(value) <= 64):
        return value
    raise StylizeError("id: expected a number or text of at most 64 characters")


def _quality(value) -> int:
    if value is None:
        return JPEG_QUALITY
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise StylizeError("quality: expected a number from 30 to 95")
    return int(min(95, max(30, value)))


async def stream_endpoint(websocket: WebSocket, server) -> None:
    await websocket.accept()
    key = ("stream", id(websocket))
    send_lock = asyncio.Lock()
    tasks: set[asyncio.Task] = set()

    async def send_text(payload: dict) -> None:
        # A tab that closed mid-render is not an error worth more than dropping the reply.
        with contextlib.suppress(WebSocketDisconnect, RuntimeError):
            async with send_lock:
                await websocket.send_text(json.dumps(payload))

    async def render(message: dict, request_id) -> None:
        try:
            job, about, pixels = frame_job(server, message)
            quality = _quality(message.get("quality"))
            # One latest-wins key per connection and kind: a tab's texture and live frames
            # do not replace each other.
            latest = (key, message["type"])
            with server.worker.reserve(pixels, latest):
                rendered = await server.worker.run(job, latest_key=latest, pixels=pixels)
                started = time.perf_counter()
                jpeg = await asyncio.to_thread(encode_jpeg, rendered.pixels, quality)
            height, width = rendered.pixels.shape[:2]
            header = {
                "type": "frame", "kind": message["type"], "id": request_id, "width": width,
                "height": height, "render_ms": round(rendered.render_ms, 2),
                "encode_ms": round((time.perf_counter() - started) * 1000.0, 2), **about,
            }
            with contextlib.suppress(WebSocketDisconnect, RuntimeError):
                async with send_lock:
                    await websocket.send_bytes(pack_frame(header, jpeg))
        except Superseded:
            return  # a newer request from this tab took its place
        except Busy as exc:
            await send_text({"type": "error", "id": request_id, "error": str(exc),
                             "retry_after": exc.retry_after})
        except StylizeError as exc:
            await send_text({"type": "error", "id": request_id, "error": http_message(exc)})
        except Exception as exc:  # a bug: report it to the tab and keep the stream open
            log.exception("stream frame failed")
            await send_text({"type": "error", "id": request_id,
                             "error": f"internal error ({type(exc).__name__})"})

    async def handle(text: str) -> None:
        """One text message: answered, or its frame's render started."""
        if len(text) > MESSAGE_LIMIT:
            raise StylizeError(f"message over {MESSAGE_LIMIT} bytes")
        message = parse_json(text, "message")
        if not isinstance(message, dict):
            raise StylizeError("message: expected a JSON object with a \"type\"")
        request_id = message_id(message)
        kind = message.get("type")
        if kind == "ping":
            await send_text({"type": "pong", "id": request_id})
        elif kind in FRAME_KINDS:
            task = asyncio.create_task(render(message, request_id))
            tasks.add(task)
            task.add_done_callback(tasks.discard)
        else:
            shown = kind if isinstance(kind, str | None) else type(kind).__name__
            raise StylizeError(f"unknown message type {json.dumps(shown)[:40]}")

    try:
        while True:
            event = await websocket.receive()
            if event["type"] == "websocket.disconnect":
                break
            text = event.get("text")
            try:
                if text is None:
                    raise StylizeError("send JSON text messages, not binary")
                await handle(text)
            except StylizeError as exc:
                await send_text({"type": "error", "id": None, "error": http_message(exc)})
            except Exception as exc:  # a bug: say so, and keep reading the next message
                log.exception("stream message failed")
                await send_text({"type": "error", "id": None,
                                 "error": f"internal error ({type(exc).__name__})"})
    except WebSocketDisconnect:
        pass
    finally:
        for task in list(tasks):
            task.cancel()
        for task in list(tasks):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
