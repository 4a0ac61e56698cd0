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
* ``{"type": "mesh", "id": N, "mesh": "sphere"|"torus"|"plane"|"cube", "preset": ..,
  "camera": "front"|"grazing"|[AZ, EL, DIST], "filters": ["analytic", "none", "mipmap"],
  "shade": "lit"|"albedo"|"normals", "uv_scale": S, "size": [W, H]}``: the filter modes side
  by side, each
  W / len(filters) wide.
* ``{"type": "live", "id": N, "mesh": .., "preset": PHOTO PRESET, "azimuth": DEGREES,
  "size": [W, H]}``: the mesh orbited to ``azimuth``, shaded plain grey, post-processed
  through :class:`stylize.live.FramePostProcessor` (the framebuffer API).
* ``{"type": "ping", "id": N}`` -> ``{"type": "pong", "id": N}``.

Server -> client:

* binary: ``uint32`` big-endian header length L, L bytes of UTF-8 JSON header
  ``{"type": "frame", "kind": "texture"|"mesh"|"live", "id", "width", "height",
  "render_ms", "encode_ms", ...}`` (texture: "filter", "view", "uv"; mesh: "mesh",
  "filters", "shade", "camera"; live: "mesh", "azimuth", "preset"), then the JPEG (sRGB).
* text: ``{"type": "error", "id": N, "error": "..."}`` for a request that failed; the
  connection stays open.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import struct
import time

from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import StylizeError
from .http_errors import http_message
from .imaging import encode_jpeg
from .jobs import texture_job
from .params import live_request, mesh_request, texture_request
from .scenes import live_job, mesh_job
from .worker import Superseded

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
    """(render job, header fields describing the frame) for a frame request."""
    limit = server.config.max_stream_pixels
    if message["type"] == "texture":
        request = texture_request(message, limit, server.config.default_texture_size)
        return texture_job(request), {"filter": request.filter, "view": request.view,
                                      "uv": list(request.uv)}
    server.require_meshes()
    if message["type"] == "mesh":
        request = mesh_request(message, limit)
        return mesh_job(server.worker, request), {
            "mesh": request.mesh, "filters": list(request.filters), "shade": request.shade,
            "camera": str(request.camera), "uv_scale": request.uv_scale}
    request = live_request(message, limit, server.default_live_preset())
    return live_job(server.worker, request), {"mesh": request.mesh,
                                              "azimuth": request.azimuth,
                                              "preset": request.preset.name}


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

    async def render(message: dict) -> None:
        request_id = message.get("id")
        try:
            job, about = frame_job(server, message)
            quality = _quality(message.get("quality"))
            # One latest-wins key per connection and kind: a tab's texture and live frames
            # do not replace each other.
            rendered = await server.worker.run(job, latest_key=(key, message["type"]))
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
        except StylizeError as exc:
            await send_text({"type": "error", "id": request_id, "error": http_message(exc)})
        except Exception as exc:  # a bug: report it to the tab and keep the stream open
            log.exception("stream frame failed")
            await send_text({"type": "error", "id": request_id,
                             "error": f"internal error ({type(exc).__name__})"})

    try:
        while True:
            event = await websocket.receive()
            if event["type"] == "websocket.disconnect":
                break
            text = event.get("text")
            if text is None:
                await send_text({"type": "error", "id": None,
                                 "error": "send JSON text messages, not binary"})
                continue
            if len(text) > MESSAGE_LIMIT:
                await send_text({"type": "error", "id": None,
                                 "error": f"message over {MESSAGE_LIMIT} bytes"})
                continue
            try:
                message = json.loads(text)
            except json.JSONDecodeError as exc:
                await send_text({"type": "error", "id": None, "error": f"not JSON ({exc})"})
                continue
            kind = message.get("type") if isinstance(message, dict) else None
            if kind == "ping":
                await send_text({"type": "pong", "id": message.get("id")})
            elif kind in FRAME_KINDS:
                task = asyncio.create_task(render(message))
                tasks.add(task)
                task.add_done_callback(tasks.discard)
            else:
                await send_text({"type": "error", "id": None,
                                 "error": f"unknown message type {json.dumps(kind)[:40]}"})
    except WebSocketDisconnect:
        pass
    finally:
        for task in list(tasks):
            task.cancel()
        for task in list(tasks):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
