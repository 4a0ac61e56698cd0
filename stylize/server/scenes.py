"""The mesh and live tabs' work: built-in meshes orbited, shaded with the spot noise
(:mod:`stylize.mesh`), and a moving scene post-processed through the framebuffer API
(:class:`stylize.live.FramePostProcessor`).

Only the built-in meshes are offered: the server never parses a mesh file from a request.
Every function here that touches GL runs on the render thread, inside a job; GPU objects kept
between requests (the mesh renderer, one frame post-processor) are worker resources, released
before the worker's renderer.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from ..errors import StylizeError
from ..model import Preset, load_preset_data, parse_size, preset_from_dict
from .jobs import Rendered
from .params import preset_request_data, resolve_preset

ORBIT_ELEVATION = (-85.0, 85.0)
ORBIT_DISTANCE = (1.2, 12.0)
"""Orbit distance in bounding-sphere radii (inside 1.0 the camera would be in the mesh)."""
LIVE_ELEVATION = (20.0, 30.0)
"""The live camera's elevation, degrees: 20 + 30 sin(azimuth), so the orbit also rocks up
and down (orbiting a torus about its own axis alone would show the same picture)."""
LIVE_BACKGROUND = (1.0, 1.0, 1.0)
"""White behind the live scene: blank paper for the presets whose ink follows darkness."""
LIVE_MATERIAL = (0.6, 0.6, 0.6)
"""The live scene's plain grey surface: its shading alone drives the post-process."""
MESH_PRESET_CACHE = 8


class SceneUnavailable(StylizeError):
    """The mesh or live feature is not installed (HTTP 503)."""


def mesh_modules():
    """(scene, render, settings, live) modules, or :class:`SceneUnavailable`."""
    try:
        from .. import live
        from ..mesh import scene, settings, shading
    except ImportError as exc:
        raise SceneUnavailable(f"meshes are not available in this installation ({exc})") from None
    return scene, shading, settings, live


@dataclass(frozen=True)
class MeshRequest:
    """One mesh frame: ``filters`` rendered side by side, each ``size[0] / len(filters)``
    wide, of the built-in ``mesh`` seen by ``camera`` (a CameraSpec)."""

    preset: Preset
    mesh: str
    camera: object
    filters: tuple[str, ...]
    size: tuple[int, int]
    shade: str
    uv_scale: float = 1.0


def _camera(value, scene_module):
    """``"front"``, ``"grazing"`` or ``[azimuth, elevation, distance]`` (degrees, radii)."""
    if isinstance(value, list) and len(value) == 3:
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            raise StylizeError("camera: expected [azimuth, elevation, distance] numbers")
        az, el, dist = (float(v) for v in value)
        el = min(max(el, ORBIT_ELEVATION[0]), ORBIT_ELEVATION[1])
        dist = min(max(dist, ORBIT_DISTANCE[0]), ORBIT_DISTANCE[1])
        return scene_module.parse_camera(f"{(az + 180.0) % 360.0 - 180.0:g},{el:g},{dist:g}",
                                         "camera")
    if isinstance(value, str):
        return scene_module.parse_camera(value, "camera")
    raise StylizeError('camera: expected "front", "grazing" or [azimuth, elevation, distance]')


def mesh_request(body: dict, max_pixels: int) -> MeshRequest:
    scene_module, render_module, _, _ = mesh_modules()
    from ..commands.mesh import MESH_FILTER_REACH
    from ..mesh.geometry import BUILTIN_SHAPES

    mesh = body.get("mesh", "sphere")
    if mesh not in BUILTIN_SHAPES:
        raise StylizeError(f"mesh: {json.dumps(mesh)[:40]} is not one of "
                           f"{', '.join(BUILTIN_SHAPES)}")
    filters = body.get("filters", ["analytic", "none"])
    if (not isinstance(filters, list) or not 1 <= len(filters) <= 3
            or len(set(filters)) != len(filters)
            or any(f not in render_module.MESH_FILTERS for f in filters)):
        raise StylizeError(f"filters: expected 1 to 3 of {', '.join(render_module.MESH_FILTERS)}")
    size = parse_size(body.get("size", [640, 360]))
    if size[0] * size[1] > max_pixels or size[0] < len(filters):
        raise StylizeError(f"size: {size[0]}x{size[1]} is out of this server's range")
    shade = body.get("shade", "lit")
    if shade not in render_module.SHADES:
        raise StylizeError(f"shade: {json.dumps(shade)[:40]} is not one of "
                           f"{', '.join(render_module.SHADES)}")
    data, name = preset_request_data(body.get("preset"), body.get("overrides"))
    # As `stylize mesh`: grazing footprints span many cells, evaluate as far as allowed,
    # unless the preset says otherwise.
    data = {**data, "filter_reach": data.get("filter_reach", MESH_FILTER_REACH)}
    preset = preset_from_dict(data, name=name)
    camera = _camera(body.get("camera", [30.0, 20.0, 2.8]), scene_module)
    uv_scale = body.get("uv_scale", 1.0)
    if isinstance(uv_scale, bool) or not isinstance(uv_scale, int | float) or not (
            0.01 <= uv_scale <= 1000):
        raise StylizeError("uv_scale: expected a number from 0.01 to 1000")
    return MeshRequest(preset, mesh, camera, tuple(filters), size, shade, float(uv_scale))


class SceneCache:
    """Loaded built-in scenes, kept because building one costs up to a second (the sphere);
    a request only moves its camera and light. Render thread only."""

    def __init__(self):
        self._scenes: dict[str, object] = {}
        self.meshes = None  # MeshRenderer, made on first use
        self._presets: dict[str, Preset] = {}

    def release(self) -> None:
        if self.meshes is not None:
            self.meshes.release()
            self.meshes = None
        self._scenes.clear()

    def scene(self, name: str, camera):
        """The MeshScene of built-in ``name`` seen from ``camera``, with the mesh pass's
        default light for that camera kind (as :func:`stylize.mesh.scene.load_scene`)."""
        scene_module, _, _, _ = mesh_modules()
        if name not in self._scenes:
            self._scenes[name] = scene_module.load_scene(name, "front")
        loaded = self._scenes[name]
        light = scene_module.DEFAULT_LIGHTS[camera.kind]
        pose, far = scene_module.camera_pose(camera, *loaded.mesh.bounds())
        pyscene = loaded.scene
        node = pyscene.main_camera_node
        pyscene.set_pose(node, pose)
        node.camera.znear, node.camera.zfar = far / 20000.0, far * 1.01  # as load_scene
        light_node = next(iter(pyscene.directional_light_nodes))
        pyscene.set_pose(light_node,
                         scene_module.light_pose(light, pose, scene_module.view_up(camera)))
        light_node.light.intensity = light.intensity
        return replace(loaded, camera=camera, light=light)

    def same_preset(self, preset: Preset) -> Preset:
        """One Preset object per distinct preset: the mesh renderer keys its mipmap bakes
        by the object, so an orbit with an unchanged preset reuses the bake."""
        key = json.dumps(preset.to_dict(), sort_keys=True)
        if key not in self._presets:
            if len(self._presets) >= MESH_PRESET_CACHE:
                # Bakes are 2048² textures: start a fresh mesh renderer rather than keep
                # one per preset ever edited.
                self._presets.clear()
                if self.meshes is not None:
                    self.meshes.release()
                    self.meshes = None
            self._presets[key] = preset
        return self._presets[key]

    def mesh_renderer(self, renderer):
        if self.meshes is None:
            _, render_module, _, _ = mesh_modules()
            self.meshes = render_module.MeshRenderer(renderer)
        return self.meshes


def mesh_job(worker, request: MeshRequest) -> Callable:
    def run(renderer) -> Rendered:
        from ..commands.mesh import BACKGROUND

        _, _, settings_module, _ = mesh_modules()
        cache: SceneCache = worker.resource("scenes", SceneCache)
        scene = cache.scene(request.mesh, request.camera)
        preset = cache.same_preset(request.preset)
        width, height = request.size
        panel = (width // len(request.filters), height)
        started = time.perf_counter()
        panels = []
        for filter_ in request.filters:
            settings = settings_module.resolve(preset, {"camera": str(request.camera),
                                                        "filter": filter_,
                                                        "uv_scale": request.uv_scale})
            result = cache.mesh_renderer(renderer).render(scene, preset, panel, filter=filter_,
                                                          shading=settings.shading)
            image = result.image(request.shade, background=BACKGROUND)
            if request.shade == "normals":  # world normals as 0.5 + 0.5 n, shown as data
                from ..images import srgb_decode

                image = srgb_decode(result.coverage[..., None] * (0.5 + 0.5 * image))
            panels.append(image)
        return Rendered(np.hstack(panels).astype(np.float32),
                        (time.perf_counter() - started) * 1000.0)

    return run


# -- live ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LiveRequest:
    preset: Preset
    mesh: str
    azimuth: float
    size: tuple[int, int]


def live_request(body: dict, max_pixels: int, default_preset: str) -> LiveRequest:
    mesh_modules()
    from ..mesh.geometry import BUILTIN_SHAPES

    mesh = body.get("mesh", "torus")
    if mesh not in BUILTIN_SHAPES:
        raise StylizeError(f"mesh: {json.dumps(mesh)[:40]} is not one of "
                           f"{', '.join(BUILTIN_SHAPES)}")
    azimuth = body.get("azimuth", 0.0)
    if isinstance(azimuth, bool) or not isinstance(azimuth, int | float) or not np.isfinite(
            azimuth):
        raise StylizeError("azimuth: expected a number of degrees")
    size = parse_size(body.get("size", [480, 360]))
    if size[0] * size[1] > max_pixels:
        raise StylizeError(f"size: {size[0]}x{size[1]} is over this server's limit")
    preset = resolve_preset(body.get("preset"), body.get("overrides"), default=default_preset)
    return LiveRequest(preset, mesh, float(azimuth), size)


def _material() -> Preset:
    """A spot noise with no spots: the mesh pass then shades a plain grey surface."""
    data = load_preset_data("hive")
    data.update(density=0.0, background=list(LIVE_MATERIAL), name="plain")
    return preset_from_dict(data)


class LiveFrames:
    """The GPU objects of the live tab: one post-processor (for the newest preset and size)
    and the texture the scene's frame is uploaded into. Render thread only."""

    def __init__(self):
        self.key = None
        self.post = None
        self.frame: moderngl.Texture | None = None
        self._gpu = None
        self.material = _material()

    def release(self) -> None:
        if self.post is not None:
            self.post.release()
            self.post = None
        if self._gpu is not None:
            self._gpu.release()
            self._gpu = None
        self.frame = None
        self.key = None

    def prepare(self, renderer, preset: Preset, size: tuple[int, int]):
        _, _, _, live = mesh_modules()
        key = (json.dumps(preset.to_dict(), sort_keys=True), size)
        if key != self.key:
            self.release()
            self.post = live.FramePostProcessor(renderer, preset, size)
            self._gpu = renderer.resources()
            self.frame = self._gpu.texture(size)
            self.key = key
        return self.post, self.frame


def live_job(worker, request: LiveRequest) -> Callable:
    def run(renderer) -> Rendered:
        scene_module, _, settings_module, _ = mesh_modules()
        scenes: SceneCache = worker.resource("scenes", SceneCache)
        frames: LiveFrames = worker.resource("live", LiveFrames)
        started = time.perf_counter()
        base, swing = LIVE_ELEVATION
        elevation = base + swing * np.sin(np.radians(request.azimuth))
        camera = scene_module.parse_camera(
            f"{(request.azimuth + 180.0) % 360.0 - 180.0:g},{elevation:g},2.8")
        scene = scenes.scene(request.mesh, camera)
        material = scenes.same_preset(frames.material)
        settings = settings_module.resolve(material, {"camera": str(camera)})
        # The caller's side of the framebuffer API: a frame drawn by another program (here
        # the mesh pass with a plain material), handed over as a colour texture.
        shaded = scenes.mesh_renderer(renderer).render(scene, material, request.size,
                                                       shading=settings.shading)
        colour = shaded.image("lit", background=LIVE_BACKGROUND)
        post, frame = frames.prepare(renderer, request.preset, request.size)
        rgba = np.dstack([colour, np.ones(colour.shape[:2], np.float32)])
        frame.write(np.ascontiguousarray(rgba, np.float32).tobytes())
        post.process(frame)
        width, height = request.size
        out = np.frombuffer(post.output_texture.read(), np.float32).reshape(height, width, -1)
        return Rendered(np.ascontiguousarray(out[..., :3]), (time.perf_counter() - started)
                        * 1000.0)

    return run
