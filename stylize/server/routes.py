"""The HTTP handlers of ``stylize serve``: :class:`StylizeServer`, one per app, with its
config, render worker and caches. Which URL reaches which handler, and the contract they
keep (statuses, JSON shapes, the ``X-Stylize-Preview`` header), is in
:mod:`stylize.server.app`.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import logging

import cv2
import numpy as np
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response

from .. import __version__
from ..base.errors import NotFound, PresetError, StylizeError
from ..engine.model import preset_from_dict
from ..engine.presets import bundled_preset_data, bundled_preset_names
from ..io.images import read_image
from ..mesh.jobs import default_live_preset
from ..photo.jobs import default_photo_preset
from .caches import ByteLRU
from .config import ServerConfig
from .http_errors import ClientGone
from .imaging import decode_upload, encode_image, upload_pixels
from .jobs import (
    PhotoUnavailable,
    Rendered,
    photo_job,
    photo_mapping,
    photo_stylizer,
    texture_job,
)
from .page_files import app_root, page_file_response, sample_photos, static_files
from .params import (
    parse_params_text,
    resolve_preset,
    texture_request,
)
from .request_bodies import file_field, read_form, read_json, text_field
from .scenes import SceneUnavailable, mesh_modules, read_upload
from .video import VideoRoutes
from .worker import RenderWorker

log = logging.getLogger("stylize.server")

PREVIEW_HEADER = "x-stylize-preview"
THUMBNAIL_SIZE = (96, 96)


# -- the application ---------------------------------------------------------------------
class StylizeServer:
    """Routes and state of one server: its config, its render worker, its caches."""

    def __init__(self, config: ServerConfig, worker: RenderWorker, owns_worker: bool):
        self.config = config
        self.worker = worker
        self.owns_worker = owns_worker
        self.files = static_files(app_root())
        self.samples = sample_photos(self.files)
        self.thumbnails = ByteLRU("thumbnails", config.thumbnail_cache_bytes)
        # One upload decodes at a time: a decode peaks at about 51 bytes a pixel (1.3 GB for
        # 25 Mpx) against the 12 of the decoded result that waits for the renderer.
        self._decoding = asyncio.Semaphore(1)
        self._thumbnail_source: np.ndarray | None = None
        # Uploaded GLB files by content digest, for the mesh tab's frames that name them.
        self.uploads = ByteLRU("uploads", config.upload_cache_bytes)
        # The Video tab's clips, previews and render jobs.
        self.video = VideoRoutes(self)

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
                "live": meshes, "video": self.video.available()}

    def default_live_preset(self) -> str:
        return default_live_preset()

    def preview_key(self, request: Request, route: str):
        client = request.headers.get(PREVIEW_HEADER)
        return None if not client else (route, client[:64])

    def begin_shutdown(self) -> None:
        """Ctrl+C: fail queued jobs and stop the running one at its next checkpoint, so the
        requests waiting on them are answered while the HTTP side winds down."""
        if self.owns_worker:
            self.worker.begin_stop()

    def mesh_upload(self, mesh: str):
        """The :class:`~.scenes.MeshUpload` an uploaded mesh's name stands for (None for a
        built-in); :class:`NotFound` once it has left the upload cache."""
        from ..mesh.jobs import UPLOAD_PREFIX

        if not mesh.startswith(UPLOAD_PREFIX):
            return None
        upload = self.uploads.get(mesh)
        if upload is None:
            raise NotFound(f"mesh: {mesh} is not on this server (any more): upload the file "
                           f"again")
        return upload

    def cache_stats(self) -> dict:
        stats = {"thumbnails": self.thumbnails.stats(), "uploads": self.uploads.stats(),
                 **self.video.stats()}
        for key in ("scenes", "live"):
            resource = self.worker.peek_resource(key)
            if resource is not None:
                stats.update({key: resource.stats()} if key == "live" else resource.stats())
        return stats

    async def run_job(self, request: Request, job, latest_key=None, pixels: int = 0):
        """``worker.run`` that gives up (and cancels the job) as soon as the client
        disconnects: a closed tab or a dropped upload must not keep the renderer busy."""
        work = asyncio.ensure_future(self.worker.run(job, latest_key, pixels=pixels))
        gone = asyncio.ensure_future(_disconnected(request))
        try:
            await asyncio.wait({work, gone}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            if not work.done():
                work.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await work
            gone.cancel()
        if work.cancelled():
            raise ClientGone()
        return work.result()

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
            "jobs": worker.stats(),
            "caches": self.cache_stats(),
            "limits": {
                "max_upload_bytes": self.config.max_upload_bytes,
                "max_upload_pixels": self.config.max_upload_pixels,
                "max_texture_pixels": self.config.max_texture_pixels,
                "max_stream_pixels": self.config.max_stream_pixels,
                "max_queued_pixels": self.config.max_queued_pixels,
                "header_timeout_s": self.config.header_timeout,
                "body_timeout_s": self.config.body_timeout,
                "max_connections": self.config.max_connections,
                "max_video_frames": self.config.max_video_frames,
                "max_video_frame_pixels": self.config.max_video_frame_pixels,
                "max_video_jobs": self.config.max_video_jobs,
            },
        })

    async def presets(self, request: Request) -> JSONResponse:
        rows = []
        for name in bundled_preset_names():
            try:
                data = bundled_preset_data(name)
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
        return JSONResponse(bundled_preset_data(request.path_params["name"]))

    async def thumbnail(self, request: Request) -> Response:
        """A texture preset rendered over its uv window; a photo preset applied to a crop of
        the first sample photo (when the photo feature is here)."""
        name = request.path_params["name"]
        data = bundled_preset_data(name)
        key = (name, json.dumps(data, sort_keys=True))
        png = self.thumbnails.get(key)
        if png is None:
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
            png = await asyncio.to_thread(encode_image, rendered.pixels, ".png")
            self.thumbnails.put(key, png, len(png) + len(key[1]))
        return Response(png, media_type="image/png",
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
        body = await read_json(request, self.config.body_timeout)
        if not isinstance(body, dict):
            raise PresetError("preset: expected a JSON object")
        preset = resolve_preset(body)
        return JSONResponse({"ok": True, "preset": preset.to_dict()})

    async def texture(self, request: Request) -> Response:
        body = await read_json(request, self.config.body_timeout)
        if not isinstance(body, dict):
            raise StylizeError("expected a JSON object such as {\"preset\": \"hive\"}")
        fmt = body.get("format", "png")
        if fmt not in ("png", "exr"):
            raise StylizeError(f"format: {json.dumps(fmt)} is not one of png, exr")
        body = {k: v for k, v in body.items() if k != "format"}
        req = texture_request(body, self.config.max_texture_pixels,
                              self.config.default_texture_size)
        key = self.preview_key(request, "texture")
        pixels = req.size[0] * req.size[1]
        with self.worker.reserve(pixels, key):
            job = texture_job(req, channels=fmt == "exr", checkpoint=self.worker.checkpoint)
            rendered: Rendered = await self.run_job(request, job, key, pixels)
            return await self._image_response(rendered, req.params(), fmt, req.preset.name)

    async def stylize(self, request: Request) -> Response:
        stylize_photo = self.photo()
        form = await read_form(request, self.config.max_upload_bytes, self.config.body_timeout)
        upload = file_field(form, "image")
        params = parse_params_text(text_field(form, "params"))
        fmt = text_field(form, "format") or "png"
        if fmt not in ("png", "exr"):
            raise StylizeError(f"format: {json.dumps(fmt[:40])} is not one of png, exr")
        spec = params.pop("preset", None)
        mapping = params.pop("mapping", None)
        preset = resolve_preset(spec, params, default=self._default_photo_preset())
        mapping = photo_mapping(mapping)
        control_upload = form.get("control")
        if isinstance(control_upload, str):
            raise StylizeError("the form field 'control' must be an image file")
        if mapping and control_upload is None:
            raise StylizeError("a mapping needs a control image (form field 'control')")
        limit = self.config.max_upload_pixels
        key = self.preview_key(request, "stylize")
        files = [(await upload.read(), upload.filename)]
        if control_upload is not None:
            files.append((await control_upload.read(), control_upload.filename))
        with contextlib.ExitStack() as reserved:
            # The uploads' pixels are reserved from their headers, before anything decodes:
            # a full queue refuses the request (503) before it costs memory or waits.
            for data, filename in files:
                pixels = await asyncio.to_thread(upload_pixels, data, filename, limit)
                reserved.enter_context(self.worker.reserve(pixels, key))
            async with self._decoding:
                rgb = await asyncio.to_thread(decode_upload, *files[0], limit)
                control = None
                if control_upload is not None:
                    control = await asyncio.to_thread(decode_upload, *files[1], limit, True)
            del files, data
            job = photo_job(stylize_photo, rgb, preset, control=control, mapping=mapping,
                            checkpoint=self.worker.checkpoint)
            pixels = rgb.shape[0] * rgb.shape[1]
            del rgb, control  # the job holds them; nothing else should once it is done
            rendered = await self.run_job(request, job, key, pixels)
            del job
            meta = preset.to_dict()
            if mapping:
                meta["mapping"] = mapping
            return await self._image_response(rendered, meta, fmt, preset.name)

    async def upload_mesh(self, request: Request) -> JSONResponse:
        """A GLB file for the mesh tab (multipart field ``mesh``): checked, kept by its
        content digest, answered with its name for stream requests and what it holds."""
        self.require_meshes()
        form = await read_form(request, self.config.max_upload_bytes, self.config.body_timeout,
                               field="mesh")
        upload = file_field(form, "mesh")
        data = await upload.read()
        if not data:
            raise StylizeError("mesh: the file is empty")
        digest = hashlib.sha256(data).hexdigest()
        from ..mesh.jobs import upload_name

        known = self.uploads.get(upload_name(digest))
        if known is None:
            async with self._decoding:  # trimesh holds a few copies of the arrays
                known = await asyncio.to_thread(read_upload, data, upload.filename)
            self.uploads.put(known.mesh, known, len(data) + 4096)
        return JSONResponse(known.summary())

    def _default_photo_preset(self) -> str:
        return default_photo_preset()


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
        return page_file_response(file)


async def _disconnected(request: Request) -> None:
    """Returns once the client has gone (its body is already read: ``receive`` then reports
    only the disconnect)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass
