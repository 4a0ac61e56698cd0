"""The Mesh and Live tabs' work on the render thread: built-in meshes orbited, shaded with
the spot noise (:mod:`stylize.mesh`), and a moving scene post-processed through the
framebuffer API (:class:`stylize.live.FramePostProcessor`). The requests themselves are the
core's :class:`~stylize.core.mesh.MeshViewJob` and :class:`~stylize.core.mesh.LiveViewJob`.

Only the built-in meshes are offered: the server never parses a mesh file from a request.
Every function here that touches GL runs on the render thread, inside a job; GPU objects kept
between requests (the mesh renderer, one frame post-processor) are worker resources, released
before the worker's renderer.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import replace

import moderngl
import numpy as np

from ..core.mesh import (
    LIVE_BACKGROUND,
    LiveViewJob,
    MeshViewJob,
    live_material,
    shaded_image,
)
from ..errors import StylizeError
from ..model import Preset
from .jobs import Rendered

MESH_PRESET_CACHE = 8
"""Distinct presets whose mipmap bakes are kept (each bake is two 2048² textures)."""


class SceneUnavailable(StylizeError):
    """The mesh or live feature is not installed (HTTP 503)."""


def mesh_modules():
    """(scene, shading, settings, live) modules, or :class:`SceneUnavailable`."""
    try:  # pyrender and trimesh are an optional extra: the server runs without them
        from .. import live
        from ..mesh import scene, settings, shading
    except ImportError as exc:
        raise SceneUnavailable(f"meshes are not available in this installation ({exc})") from None
    return scene, shading, settings, live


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
                # Bakes are 2048² textures: start afresh rather than keep one per preset
                # ever edited.
                self._presets.clear()
                if self.meshes is not None:
                    self.meshes.release_bakes()
            self._presets[key] = preset
        return self._presets[key]

    def mesh_renderer(self, renderer):
        if self.meshes is None:
            _, shading, _, _ = mesh_modules()
            self.meshes = shading.MeshRenderer(renderer)
        return self.meshes


def mesh_job(worker, job: MeshViewJob) -> Callable:
    def run(renderer) -> Rendered:
        cache: SceneCache = worker.resource("scenes", SceneCache)
        scene = cache.scene(job.mesh, job.camera)
        preset = cache.same_preset(job.preset)
        width, height = job.size
        panel = (width // len(job.filters), height)
        started = time.perf_counter()
        panels = []
        for filter_ in job.filters:
            result = cache.mesh_renderer(renderer).render(
                scene, preset, panel, filter=filter_,
                shading=job.panel_settings(filter_).shading)
            panels.append(shaded_image(result, job.shade, coverage_weighted=True))
        return Rendered(np.hstack(panels).astype(np.float32),
                        (time.perf_counter() - started) * 1000.0)

    return run


class LiveFrames:
    """The GPU objects of the Live tab: one post-processor (for the newest preset and size)
    and the texture the scene's frame is uploaded into. Render thread only."""

    def __init__(self):
        self.key = None
        self.post = None
        self.frame: moderngl.Texture | None = None
        self._gpu = None
        self.material = live_material()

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


def live_job(worker, job: LiveViewJob) -> Callable:
    def run(renderer) -> Rendered:
        _, _, settings_module, _ = mesh_modules()
        scenes: SceneCache = worker.resource("scenes", SceneCache)
        frames: LiveFrames = worker.resource("live", LiveFrames)
        started = time.perf_counter()
        camera = job.camera()
        scene = scenes.scene(job.mesh, camera)
        material = scenes.same_preset(frames.material)
        settings = settings_module.resolve(material, {"camera": str(camera)})
        # The caller's side of the framebuffer API: a frame drawn by another program (here
        # the mesh pass with a plain material), handed over as a colour texture.
        shaded = scenes.mesh_renderer(renderer).render(scene, material, job.size,
                                                       shading=settings.shading)
        colour = shaded.image("lit", background=LIVE_BACKGROUND)
        post, frame = frames.prepare(renderer, job.preset, job.size)
        rgba = np.dstack([colour, np.ones(colour.shape[:2], np.float32)])
        frame.write(np.ascontiguousarray(rgba, np.float32).tobytes())
        post.process(frame)
        width, height = job.size
        out = np.frombuffer(post.output_texture.read(), np.float32).reshape(height, width, -1)
        return Rendered(np.ascontiguousarray(out[..., :3]), (time.perf_counter() - started)
                        * 1000.0)

    return run
