"""A glTF file's own camera and lights (:mod:`stylize.mesh.gltf` reads them) as pyrender
objects: the cameras and lights themselves, :class:`FileView`, which puts them into (or takes
them out of) a scene, and :func:`gltf_scene`, a file's whole pyrender scene with them.

pyrender is imported when one of its objects is asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .camera import light_pose, view_up
from .errors import MeshError
from .gltf import GltfCamera, GltfLight, GltfView, read_gltf
from .loading import import_pyrender, load_trimesh_scene, loader_reason
from .scene import pyrender_scene


def pyrender_camera(camera: GltfCamera, keep_aspect: bool = True):
    """The pyrender camera of a glTF camera. ``keep_aspect=False`` drops a perspective
    camera's ``aspectRatio``: the vertical field of view is kept and the image's own aspect
    gives the horizontal one (the viewport's, which glTF prescribes when it has none)."""
    pyrender = import_pyrender()
    if camera.kind == "orthographic":
        return pyrender.OrthographicCamera(xmag=camera.xmag, ymag=camera.ymag,
                                           znear=camera.znear, zfar=camera.zfar,
                                           name=camera.name or None)
    return pyrender.PerspectiveCamera(yfov=camera.yfov, znear=camera.znear, zfar=camera.zfar,
                                      aspectRatio=camera.aspect_ratio if keep_aspect else None,
                                      name=camera.name or None)


def pyrender_light(light: GltfLight):
    """The pyrender light of a glTF light: the same units, so the values pass as they are."""
    pyrender = import_pyrender()
    color = np.asarray(light.color, float)
    if light.kind == "directional":
        return pyrender.DirectionalLight(color=color, intensity=light.intensity,
                                         name=light.name or None)
    if light.kind == "point":
        return pyrender.PointLight(color=color, intensity=light.intensity, range=light.range,
                                   name=light.name or None)
    return pyrender.SpotLight(color=color, intensity=light.intensity, range=light.range,
                              innerConeAngle=light.inner_cone, outerConeAngle=light.outer_cone,
                              name=light.name or None)


FILE_CAMERA = "file camera"
"""Name of the node that holds the file's camera in a scene it is added to."""
FILE_LIGHT = "file light"
"""Prefix of the names of the nodes that hold the file's lights."""


class FileView:
    """Switches the pyrender scene of a :func:`~stylize.mesh.scene.load_scene` scene between
    its own camera and light and the file's (:meth:`use`). The file's nodes are added once
    (named :data:`FILE_CAMERA`, ``FILE_LIGHT i``); the scene's own camera node stays in the
    scene and its own light nodes are kept here while the file's lights are on."""

    def __init__(self, mesh_scene, view: GltfView, keep_aspect: bool = False):
        self.mesh_scene = mesh_scene
        self.view = view
        scene = mesh_scene.scene
        self._own_camera = scene.main_camera_node
        self._own_lights = list(scene.light_nodes)
        self._file_camera = None
        if view.camera is not None:
            self._file_camera = scene.add(pyrender_camera(view.camera, keep_aspect),
                                          pose=view.camera.pose, name=FILE_CAMERA)
            scene.main_camera_node = self._own_camera
        self._file_lights = [pyrender_light(light) for light in view.lights]
        self._file_light_nodes: list = []

    def use(self, camera: bool, lights: bool, light=None) -> tuple[bool, bool]:
        """See through the file's camera (``camera``, when it has one) and light with its
        lights (``lights``, when it has some); returns which of the two are the file's.

        Without the file's lights the scene's own directional light (``light``, a
        :class:`~stylize.mesh.camera.LightSpec`; default the scene's) is placed relative to
        the camera in use, as ``load_scene`` places it relative to its own.
        """
        scene = self.mesh_scene.scene
        camera = camera and self._file_camera is not None
        lights = lights and bool(self._file_lights)
        scene.main_camera_node = self._file_camera if camera else self._own_camera
        light = light or self.mesh_scene.light
        if not lights and light is not None:
            # The file's camera has image-up +y in its own frame: the light's elevation
            # rises from the plane normal to the camera's up.
            up = (scene.get_pose(self._file_camera)[:3, 1] if camera
                  else view_up(self.mesh_scene.camera))
            pose = light_pose(light, scene.get_pose(scene.main_camera_node), up)
            for node in self._own_lights:
                if node.light is not None and node.name == "light":
                    node.matrix = pose
                    node.light.intensity = light.intensity
        on, off = ((self._file_light_nodes, self._own_lights) if lights
                   else (self._own_lights, self._file_light_nodes))
        for node in off:
            if node in scene.light_nodes:
                scene.remove_node(node)
        if lights and not self._file_light_nodes:
            for i, (light, data) in enumerate(zip(self._file_lights, self.view.lights,
                                                  strict=True)):
                self._file_light_nodes.append(scene.add(light, pose=data.pose,
                                                        name=f"{FILE_LIGHT} {i}"))
        for node in on:
            if node not in scene.light_nodes:
                scene.add_node(node)
        return camera, lights


def gltf_scene(path: str | Path, ambient=(0.1, 0.1, 0.1), bg_color=(0.0, 0.0, 0.0, 0.0)):
    """A pyrender scene of a glTF file with its meshes, its first camera and its lights, for
    :class:`~stylize.mesh.offscreen.SpotNoiseRenderer` (``ambient_light`` and ``bg_color``
    are not glTF's: given here). :class:`MeshError` when the file has no camera."""
    spec = str(path)
    view = read_gltf(path)
    if view.camera is None:
        raise MeshError(f"{spec}: the file has no camera (add one, or render it "
                        f"with `stylize mesh`, which frames it)")
    loaded = load_trimesh_scene(spec)
    try:
        scene = pyrender_scene(loaded, bg_color=bg_color,
                               ambient_light=np.asarray(ambient, float))
    except Exception as exc:
        raise MeshError(f"{spec}: cannot use the mesh ({loader_reason(exc)})") from None
    scene.add(pyrender_camera(view.camera), pose=view.camera.pose, name=FILE_CAMERA)
    for i, light in enumerate(view.lights):
        scene.add(pyrender_light(light), pose=light.pose, name=f"{FILE_LIGHT} {i}")
    return scene


__all__ = ["FILE_CAMERA", "FILE_LIGHT", "FileView", "gltf_scene", "pyrender_camera",
           "pyrender_light"]
