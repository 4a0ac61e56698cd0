"""The Mesh and Live tabs' work on the render thread: built-in meshes orbited, shaded with
the spot noise (:mod:`stylize.mesh`), and a moving scene post-processed through the
framebuffer API (:class:`stylize.live.FramePostProcessor`). The requests themselves are the
core's :class:`~stylize.mesh.jobs.MeshViewJob` and :class:`~stylize.mesh.jobs.LiveViewJob`.

Meshes are the built-in ones and uploaded GLB files (:func:`read_upload`: the strict glTF
reader of :mod:`stylize.mesh.gltf`, then trimesh, on bytes kept by content digest; the file
is written to a private temporary folder only for trimesh to read it).

Every function here that touches GL runs on the render thread, inside a job; GPU objects
kept between requests (the mesh renderer, one frame post-processor) are worker resources,
released before the worker's renderer.
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import moderngl
import numpy as np

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..mesh.jobs import (
    LIVE_BACKGROUND,
    LiveViewJob,
    MeshViewJob,
    live_material,
    shaded_image,
)
from .caches import ByteLRU, release_value
from .config import ServerConfig
from .jobs import Checkpoint, Rendered


class SceneUnavailable(StylizeError):
    """The mesh or live feature is not installed (HTTP 503)."""


@dataclass(frozen=True)
class MeshUpload:
    """An uploaded GLB file, checked: its bytes, the name it was sent with (shown in
    messages, never used as a path), its camera and lights, its triangle count."""

    name: str
    data: bytes
    mesh: str  # stylize.mesh.jobs.upload_name of its digest
    view: object  # stylize.mesh.gltf.GltfView
    triangles: int

    def summary(self) -> dict:
        camera = self.view.camera
        return {"mesh": self.mesh, "name": self.name, "bytes": len(self.data),
                "triangles": self.triangles, "camera": None if camera is None else camera.kind,
                "lights": [light.kind for light in self.view.lights]}


def _display_name(filename: str | None) -> str:
    base = (filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    return "".join(ch for ch in base if ch.isprintable())[:80] or "the upload"


def _load_upload(data: bytes, name: str):
    """The MeshScene of GLB bytes (as :func:`stylize.mesh.scene.load_scene` makes it),
    messages naming ``name`` instead of the temporary file."""
    scene_module, _, _, _ = mesh_modules()
    with tempfile.TemporaryDirectory(prefix="stylize-upload-") as folder:
        path = Path(folder) / "upload.glb"
        path.write_bytes(data)
        try:
            loaded = scene_module.load_scene(str(path), "front")
        except StylizeError as exc:
            raise scene_module.MeshError(str(exc).replace(str(path), name)) from None
    return replace(loaded, name=name)


def read_upload(data: bytes, filename: str | None) -> MeshUpload:
    """Check an uploaded mesh (no GL: any thread): a GLB container, its camera and lights,
    triangles trimesh can load. :class:`stylize.mesh.errors.MeshError` names the problem."""
    from ..mesh.jobs import upload_name

    scene_module, _, _, _ = mesh_modules()
    from ..mesh.gltf import GLB_MAGIC, read_gltf

    name = _display_name(filename)
    if data[:4] != GLB_MAGIC:
        raise scene_module.MeshError(f"{name}: not a GLB file (the app takes binary glTF "
                                     f"only: a .gltf text file refers to other files)")
    view = read_gltf(data, name)
    loaded = _load_upload(data, name)
    return MeshUpload(name, data, upload_name(hashlib.sha256(data).hexdigest()), view,
                      int(len(loaded.mesh.indices)))


@dataclass
class _UploadedScene:
    """A loaded upload: its scene and the switch between its own and the file's view."""

    loaded: object  # MeshScene
    view: object  # stylize.mesh.file_view.FileView

    @property
    def mesh(self):
        return self.loaded.mesh


def mesh_modules():
    """(scene, shading, settings, live) modules, or :class:`SceneUnavailable`."""
    try:  # pyrender and trimesh are an optional extra: the server runs without them
        from ..live import postprocess as live
        from ..mesh import scene, settings, shading
    except ImportError as exc:
        raise SceneUnavailable(f"meshes are not available in this installation ({exc})") from None
    return scene, shading, settings, live


def _scene_bytes(loaded) -> int:
    """A loaded scene's weight: its arrays, held about three times (trimesh, pyrender, the
    interleaved copy uploaded to the GPU)."""
    mesh = loaded.mesh
    arrays = (mesh.positions, mesh.normals, mesh.tangents, mesh.uvs, mesh.indices)
    return 3 * sum(int(a.nbytes) for a in arrays)


class SceneCache:
    """Loaded built-in scenes, kept because building one costs up to a second (the sphere);
    a request only moves its camera and light. Also the mesh renderer (whose mipmap bakes
    are bounded by ``budgets["bakes"]``) and one Preset object per distinct preset. Render
    thread only."""

    def __init__(self, budgets: dict[str, int] | None = None, bake_size: int | None = None):
        self.budgets = {**ServerConfig().caches(), **(budgets or {})}
        self.bake_size = bake_size  # None: the mesh pass's own (tests bake smaller)
        self._scenes = ByteLRU("scenes", self.budgets["scenes"], self._forget_scene)
        self.meshes = None  # MeshRenderer, made on first use
        self._presets = ByteLRU("presets", self.budgets["presets"])

    def release(self) -> None:
        if self.meshes is not None:
            self.meshes.release()
            self.meshes = None
        self._scenes.clear()
        self._presets.clear()

    def stats(self) -> dict:
        bakes = {"bytes": 0, "budget": self.budgets["bakes"], "entries": 0, "evictions": 0}
        if self.meshes is not None:
            bakes.update(bytes=self.meshes.bake_bytes, entries=self.meshes.bake_count,
                         evictions=self.meshes.bake_evictions)
        return {"scenes": self._scenes.stats(), "presets": self._presets.stats(),
                "bakes": bakes}

    def _forget_scene(self, loaded) -> None:
        # The renderer keeps the scene's vertex buffers by its arrays: drop them with it.
        if self.meshes is not None:
            self.meshes.forget_mesh(loaded.mesh)

    def scene(self, name: str, camera, upload: MeshUpload | None = None,
              file_camera: bool = False):
        """The MeshScene of built-in ``name`` (or of ``upload``) seen from ``camera``, with
        the mesh pass's default light for that camera kind (as
        :func:`stylize.mesh.scene.load_scene`). An upload is seen through its own camera
        with ``file_camera`` (when it has one) and lit by its own lights when it has some."""
        scene_module, _, _, _ = mesh_modules()

        def load():
            if upload is None:
                loaded = scene_module.load_scene(name, "front")
                return loaded, _scene_bytes(loaded)
            from ..mesh.file_view import FileView

            loaded = _load_upload(upload.data, upload.name)
            return _UploadedScene(loaded, FileView(loaded, upload.view)), _scene_bytes(loaded)

        entry = self._scenes.get_or_make(name, load)
        loaded = entry.loaded if upload is not None else entry
        light = scene_module.DEFAULT_LIGHTS[camera.kind]
        pose, far = scene_module.camera_pose(camera, *loaded.mesh.bounds())
        pyscene = loaded.scene
        node = next(n for n in pyscene.camera_nodes if n.name == "camera")
        pyscene.set_pose(node, pose)
        node.camera.znear, node.camera.zfar = far / 20000.0, far * 1.01  # as load_scene
        if upload is not None:
            # The file's camera and lights when it has them; else the orbit's (the light
            # placed relative to the camera in use).
            entry.view.use(file_camera, True, light)
            return replace(loaded, camera=camera, light=light)
        light_node = next(iter(pyscene.directional_light_nodes))
        pyscene.set_pose(light_node,
                         scene_module.light_pose(light, pose, scene_module.view_up(camera)))
        light_node.light.intensity = light.intensity
        return replace(loaded, camera=camera, light=light)

    def same_preset(self, preset: Preset) -> Preset:
        """One Preset object per distinct preset: the mesh renderer keys its mipmap bakes
        by the object, so an orbit with an unchanged preset reuses the bake. (A preset
        dropped here leaves its bakes to age out of the renderer's own budget.)"""
        key = preset.canonical_json()
        return self._presets.get_or_make(key, lambda: (preset, 2 * len(key) + 2048))

    def mesh_renderer(self, renderer):
        if self.meshes is None:
            _, shading, _, _ = mesh_modules()
            size = {} if self.bake_size is None else {"bake_size": self.bake_size}
            self.meshes = shading.MeshRenderer(renderer, bake_budget=self.budgets["bakes"],
                                               **size)
        return self.meshes


def mesh_job(worker, job: MeshViewJob, budgets: dict[str, int] | None = None,
             checkpoint: Checkpoint | None = None, upload: MeshUpload | None = None
             ) -> Callable:
    """The Mesh view's frame; ``upload`` is the file ``job.mesh`` names when it is one."""
    def run(renderer) -> Rendered:
        cache: SceneCache = worker.resource("scenes", lambda: SceneCache(budgets))
        scene = cache.scene(job.mesh, job.camera, upload, job.file_camera)
        preset = cache.same_preset(job.preset)
        width, height = job.size
        panel = (width // len(job.filters), height)
        started = time.perf_counter()
        panels = []
        for filter_ in job.filters:
            if checkpoint is not None:
                checkpoint(len(panels), len(job.filters))
            result = cache.mesh_renderer(renderer).render(
                scene, preset, panel, filter=filter_,
                shading=job.panel_settings(filter_).shading, progress=checkpoint)
            panels.append(shaded_image(result, job.shade, coverage_weighted=True))
        return Rendered(np.hstack(panels).astype(np.float32),
                        (time.perf_counter() - started) * 1000.0)

    return run


SKY_UV = 64.0
"""uv offset of the Live view's background, which has no surface: screen-fixed coordinates
far from the mesh's (whose uv spans a few frame heights at most)."""


def camera_motion(distance: np.ndarray, world_from_camera: np.ndarray,
                  previous_world_from_camera: np.ndarray, yfov: float) -> np.ndarray:
    """(H, W, 2) exact motion vectors of a still scene seen by a moving perspective camera:
    where each pixel's point (``distance`` along the view axis, 0 where no surface: there the
    vector is 0) was in the frame before, minus where it is, in pixels along the image's
    columns and rows (row 0 at the top, as the frame is uploaded). pyrender's camera: it
    looks along its -z, y up, ``yfov`` the vertical field of view."""
    height, width = distance.shape
    tan = np.tan(0.5 * yfov)
    aspect = width / height
    columns = np.arange(width) + 0.5
    rows = np.arange(height) + 0.5
    x_ndc = np.broadcast_to(columns / width * 2.0 - 1.0, distance.shape)
    y_ndc = np.broadcast_to((1.0 - rows / height * 2.0)[:, None], distance.shape)
    points = np.stack([x_ndc * tan * aspect * distance, y_ndc * tan * distance, -distance,
                       np.ones_like(distance)], axis=-1)
    before = points @ (np.linalg.inv(previous_world_from_camera) @ world_from_camera).T
    depth = -before[..., 2]
    seen = (distance > 0) & (depth > 1e-9)
    depth = np.where(seen, depth, 1.0)
    x = (before[..., 0] / (depth * tan * aspect) + 1.0) * 0.5 * width
    y = (1.0 - before[..., 1] / (depth * tan)) * 0.5 * height
    motion = np.stack([x - columns[None, :], y - rows[:, None]], axis=-1)
    return np.where(seen[..., None], motion, 0.0).astype(np.float32)


def uv_length(mesh) -> float:
    """World length per unit of the mesh's uv: sqrt(surface area / uv area) over its
    triangles (1 where its uv covers no area)."""
    corners = np.asarray(mesh.positions, np.float64)[np.asarray(mesh.indices).reshape(-1, 3)]
    uvs = np.asarray(mesh.uvs, np.float64)[np.asarray(mesh.indices).reshape(-1, 3)]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1).sum()
    du, dv = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]
    uv_area = 0.5 * np.abs(du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0]).sum()
    return float(np.sqrt(area / uv_area)) if uv_area > 1e-12 else 1.0


class _LiveEntry:
    """One post-processor, the textures a scene frame is uploaded into (colour, linear
    depth, motion vectors, uv) and the camera of the frame before."""

    def __init__(self, renderer, live, preset: Preset, size: tuple[int, int]):
        self.post = live.FramePostProcessor(renderer, preset, size)
        try:
            self._gpu = renderer.resources()
            self.frame: moderngl.Texture = self._gpu.texture(size)
            self.depth: moderngl.Texture = self._gpu.texture(size, 1)
            self.motion: moderngl.Texture = self._gpu.texture(size, 2)
            self.uv: moderngl.Texture = self._gpu.texture(size, 2)
        except BaseException:
            self.post.release()
            raise
        self.previous: tuple[str, np.ndarray] | None = None  # (mesh, world_from_camera)

    def nbytes(self) -> int:
        # The processor's float32 RGBA targets: two canvases at the frame's size and nine
        # analysis textures at its control size (stylize.live.FramePostProcessor._build),
        # and, once motion vectors come, two coordinate maps (RGBA) and two distance maps.
        width, height = self.post.size
        control_w, control_h = self.post.control_size
        return (16 * (4 * width * height + 9 * control_w * control_h) + 8 * width * height
                + self._gpu.nbytes())

    def release(self) -> None:
        self.post.release()
        self._gpu.release()


class LiveFrames:
    """The GPU objects of the Live tab: post-processors by preset and frame size, least
    recently used dropped beyond ``budget`` bytes. Render thread only."""

    def __init__(self, budget: int | None = None):
        self.material = live_material()
        budget = ServerConfig().live_cache_bytes if budget is None else budget
        self._entries = ByteLRU("live", budget, release_value)

    def release(self) -> None:
        self._entries.clear()

    def stats(self) -> dict:
        return self._entries.stats()

    def prepare(self, renderer, preset: Preset, size: tuple[int, int]):
        _, _, _, live = mesh_modules()
        key = (preset.canonical_json(), tuple(size))

        def make():
            entry = _LiveEntry(renderer, live, preset, size)
            return entry, entry.nbytes()

        return self._entries.get_or_make(key, make)


def live_job(worker, job: LiveViewJob, budgets: dict[str, int] | None = None,
             checkpoint: Checkpoint | None = None) -> Callable:
    budgets = {**ServerConfig().caches(), **(budgets or {})}

    def run(renderer) -> Rendered:
        _, _, settings_module, _ = mesh_modules()
        scenes: SceneCache = worker.resource("scenes", lambda: SceneCache(budgets))
        frames: LiveFrames = worker.resource("live", lambda: LiveFrames(budgets["live"]))
        started = time.perf_counter()
        camera = job.camera()
        scene = scenes.scene(job.mesh, camera)
        material = scenes.same_preset(frames.material)
        settings = settings_module.resolve(material, {"camera": str(camera)})
        # The caller's side of the framebuffer API: a frame drawn by another program (here
        # the mesh pass with a plain material), handed over as a colour texture.
        shaded = scenes.mesh_renderer(renderer).render(scene, material, job.size,
                                                       shading=settings.shading,
                                                       progress=checkpoint)
        colour = shaded.image("lit", background=LIVE_BACKGROUND)
        entry = frames.prepare(renderer, job.preset, job.size)
        rgba = np.dstack([colour, np.ones(colour.shape[:2], np.float32)])
        entry.frame.write(np.ascontiguousarray(rgba, np.float32).tobytes())
        process_live(entry, scene, shaded, job)
        post = entry.post
        width, height = job.size
        out = np.frombuffer(post.output_texture.read(), np.float32).reshape(height, width, -1)
        return Rendered(np.ascontiguousarray(out[..., :3]), (time.perf_counter() - started)
                        * 1000.0)

    return run


def process_live(entry: _LiveEntry, scene, shaded, job: LiveViewJob) -> None:
    """Post-process the uploaded frame as an engine would: with the depth (linear, 0 to 1 of
    the camera's far plane) and, as ``job.strokes`` asks, the exact motion vectors of the
    orbit since the frame before (the scene is still, only the camera moves) or the mesh's
    uv, scaled so that one unit is a frame height at the orbit's distance (strokes of the
    size they have on the screen)."""
    node = next(n for n in scene.scene.camera_nodes if n.name == "camera")
    pose = np.array(scene.scene.get_pose(node), np.float64)  # a copy: the node's moves on
    camera = node.camera
    distance = np.asarray(shaded.depth, np.float32)
    covered = distance > 0
    entry.depth.write(np.ascontiguousarray(
        np.where(covered, distance / camera.zfar, 1.0), np.float32).tobytes())
    extra = {}
    if job.strokes == "motion":
        previous = entry.previous
        if previous is None or previous[0] != job.mesh:
            entry.post.restart_motion()  # another mesh: no motion joins the two frames
            before = pose
        else:
            before = previous[1]
        entry.motion.write(camera_motion(distance, pose, before, camera.yfov).tobytes())
        extra["motion_texture"] = entry.motion
    elif job.strokes == "uv":
        lo, hi = scene.mesh.bounds()
        centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
        frame_height = 2.0 * np.linalg.norm(pose[:3, 3] - centre) * np.tan(0.5 * camera.yfov)
        height, width = distance.shape
        grid = np.stack(np.meshgrid((np.arange(width) + 0.5) / height,
                                    (np.arange(height) + 0.5) / height), axis=-1)
        uv = np.where(covered[..., None], shaded.uv * (uv_length(scene.mesh) / frame_height),
                      grid + SKY_UV)
        entry.uv.write(np.ascontiguousarray(uv, np.float32).tobytes())
        extra["uv_texture"] = entry.uv
    entry.previous = (job.mesh, pose) if job.strokes == "motion" else None
    entry.post.process(entry.frame, depth_texture=entry.depth, **extra)
