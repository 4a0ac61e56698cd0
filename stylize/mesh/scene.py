"""Scenes for the mesh pass, described with pyrender's classes; no GL context is ever made here.

Why pyrender only describes, and ModernGL draws (pyrender could have drawn too):

* the spot-noise shading is GLSL compiled by :class:`stylize.engine.renderer.Renderer`; pyrender's
  own shaders can only be replaced through its private program cache, and they gamma-correct
  (1/2.2) and clamp, so none of its modes would give linear values to measure;
* ``pyrender.OffscreenRenderer`` makes its own EGL context current, which would fight the
  one-context rule of the tests (``tests/conftest.py``) and of :class:`Renderer`;
* its textures are trilinear without anisotropy (``pyrender/texture.py``), so the
  ``mipmap`` mode's 16× anisotropic filtering cannot be had from it anyway.

So trimesh loads (glTF/GLB, OBJ, PLY), ``pyrender.Mesh.from_trimesh`` and
:func:`pyrender_scene` turn files into primitives and node poses, the camera is a
``pyrender.PerspectiveCamera`` node and the light a ``pyrender.DirectionalLight`` node, and
:func:`mesh_arrays` reads world-space triangles back out of the scene for ModernGL to draw.
pyrender imports PyOpenGL, which picks its platform at import time: ``PYOPENGL_PLATFORM=egl``
is set first (unless the user set one), since Mesa removed OSMesa and there is no display.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import (
    DEFAULT_LIGHTS,
    YFOV,
    CameraSpec,
    LightSpec,
    camera_pose,
    light_pose,
    parse_camera,
    view_up,
)
from .errors import MeshError
from .geometry import BUILTIN_SHAPES, MeshArrays, make_arrays
from .gltf import NO_MATERIAL, is_gltf
from .loading import import_pyrender, load_trimesh_scene, loader_reason
from .settings import SHADING_RANGES


@dataclass(frozen=True)
class SceneLight:
    """One light in world space, in pyrender's units, as ``shaders/mesh.frag`` takes it.

    ``directional``: ``vector`` is the unit direction toward the light and ``color`` the rgb
    irradiance at normal incidence (colour × intensity, lux). ``point`` and ``spot``:
    ``vector`` is the light's position and ``color`` its rgb intensity (candela), divided by
    the squared distance; a spot shines along ``axis`` with pyrender's cone falloff
    clamp(cos θ · scale + offset, 0, 1)², where scale = 1 / (cos inner - cos outer) and
    offset = -cos outer · scale. ``range`` (0: none) fades the light to zero there with glTF's
    window (pyrender itself ignores it).
    """

    kind: str  # "directional" | "point" | "spot"
    vector: np.ndarray
    color: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    cone: tuple[float, float] = (0.0, 1.0)
    range: float = 0.0


def scene_lights(scene) -> list[SceneLight]:
    """Every light node of a pyrender scene, in world space (a light shines along its
    node's local -z, as in pyrender and glTF)."""
    lights = []
    kinds = (("directional", scene.directional_light_nodes), ("point", scene.point_light_nodes),
             ("spot", scene.spot_light_nodes))
    for kind, nodes in kinds:
        for node in sorted(nodes, key=lambda n: str(n.name)):
            pose = scene.get_pose(node)
            light = node.light
            color = np.asarray(light.color[:3], float) * float(light.intensity)
            axis = -pose[:3, 2] / np.linalg.norm(pose[:3, 2])
            range_ = float(getattr(light, "range", None) or 0.0)
            if kind == "directional":
                lights.append(SceneLight(kind, -axis, color))
                continue
            cone = (0.0, 1.0)
            if kind == "spot":
                scale = 1.0 / max(0.001, math.cos(light.innerConeAngle)
                                  - math.cos(light.outerConeAngle))
                cone = (scale, -math.cos(light.outerConeAngle) * scale)
            lights.append(SceneLight(kind, pose[:3, 3].astype(float), color, axis, cone,
                                     range_))
    return lights


@dataclass
class MeshDraw:
    """One draw of the mesh pass: model-space triangles placed by ``pose`` (world_from_model),
    with their own preset (None: the render's) and material factors."""

    mesh: MeshArrays
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    preset: object = None  # Preset | None
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)  # baseColorFactor rgb
    roughness: float | None = None  # Beckmann α; None: the render's Shading
    metallic: float = 0.0  # glTF's metallicFactor
    base_color_texture: np.ndarray | None = None  # (H, W, 4) uint8 sRGB, tints the albedo
    double_sided: bool = True  # False: back faces are culled (glTF's doubleSided false)
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)  # emissiveFactor, linear rgb
    emissive_texture: np.ndarray | None = None  # (H, W, 4) uint8 sRGB, times the factor
    occlusion_texture: np.ndarray | None = None  # (H, W, 4) uint8, R: ambient occlusion
    normal_texture: np.ndarray | None = None  # (H, W, 4) uint8, tangent-space normals


@dataclass
class MeshScene:
    """A pyrender scene (mesh nodes, a camera node, light nodes) and the triangles read
    from it.

    ``stylize mesh`` keeps every node merged in world space in ``mesh`` and one directional
    light described by ``light``; :class:`stylize.mesh.offscreen.SpotNoiseRenderer` gives one
    :class:`MeshDraw` per node and primitive in ``draws`` instead, and the scene's ambient
    light in ``ambient``.
    """

    scene: object  # pyrender.Scene
    mesh: MeshArrays | None
    name: str
    camera: CameraSpec | None = None
    light: LightSpec | None = None
    draws: list[MeshDraw] | None = None
    ambient: tuple[float, float, float] | None = None  # rgb; None: the Shading's grey

    def mesh_draws(self) -> list[MeshDraw]:
        return self.draws if self.draws is not None else [MeshDraw(self.mesh)]

    def bounding_radius(self) -> float:
        """The radius of a sphere around every draw: each draw's own sphere (its model box's
        half-diagonal, times its pose's mean scale, about the box centre placed by the pose)
        and their union about the middle of their centres. With one draw it is the mesh's
        bounding radius wherever the pose puts and turns it (the camera's unit length for
        an identity pose; the triplanar and object mappings' default unit)."""
        centres, radii = [], []
        for draw in self.mesh_draws():
            lo, hi = (np.asarray(b, np.float64) for b in draw.mesh.bounds())
            pose = np.asarray(draw.pose, np.float64)
            scale = abs(np.linalg.det(pose[:3, :3])) ** (1.0 / 3.0)
            centres.append(pose[:3, :3] @ (0.5 * (lo + hi)) + pose[:3, 3])
            radii.append(0.5 * float(np.linalg.norm(hi - lo)) * scale)
        centres = np.array(centres)
        middle = 0.5 * (centres.min(0) + centres.max(0))
        reach = np.linalg.norm(centres - middle, axis=1) + np.array(radii)
        return max(float(reach.max()), 1e-6)

    def orthographic(self, size: tuple[int, int]) -> bool:
        """Whether the camera's rays are parallel (a projection with no perspective row)."""
        node = self.scene.main_camera_node
        return bool(node.camera.get_projection_matrix(*size)[3, 3] == 1.0)

    def view(self, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(clip_from_world 4×4, eye position) for an image of ``size`` = (W, H)."""
        node = self.scene.main_camera_node
        world_from_camera = self.scene.get_pose(node)
        clip_from_camera = node.camera.get_projection_matrix(*size)
        return clip_from_camera @ np.linalg.inv(world_from_camera), world_from_camera[:3, 3]

    def rays(self, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward, step_x, step_y): the unit viewing axis and the world image-plane steps of
        one pixel along +x and +y (GL's, upward) at unit distance along it (an orthographic
        camera: in world units, its rays being parallel)."""
        node = self.scene.main_camera_node
        world_from_camera = self.scene.get_pose(node)
        projection = node.camera.get_projection_matrix(*size)
        width, height = size
        right, up, back = (world_from_camera[:3, i] / np.linalg.norm(world_from_camera[:3, i])
                           for i in range(3))
        # NDC spans 2 over the image; at unit depth (perspective) or anywhere (orthographic)
        # x = ndc_x / P[0, 0], y = ndc_y / P[1, 1].
        return (-back, right * (2.0 / (width * projection[0, 0])),
                up * (2.0 / (height * projection[1, 1])))

    def lights(self) -> list[SceneLight]:
        return scene_lights(self.scene)

    def light_direction(self) -> tuple[np.ndarray, np.ndarray]:
        """(unit direction toward the first directional light, irradiance rgb at normal
        incidence)."""
        light = next(light for light in self.lights() if light.kind == "directional")
        return light.vector, light.color


def mesh_arrays(scene) -> MeshArrays:
    """World-space triangles of every visible triangle primitive of a pyrender scene.

    Node poses are applied to positions (and their inverse transpose to normals). UVs come from
    ``texcoord_0``; if any primitive lacks them, the whole mesh falls back to box-projected
    UVs (:func:`stylize.mesh.geometry.box_projection`), so one parameterisation covers it.
    """
    pyrender = import_pyrender()
    positions, normals, uvs, faces = [], [], [], []
    offset = 0
    for node in scene.mesh_nodes:
        if not node.mesh.is_visible:
            continue
        pose = scene.get_pose(node)
        normal_matrix = np.linalg.inv(pose[:3, :3]).T
        for primitive in node.mesh.primitives:
            if primitive.mode != pyrender.constants.GLTF.TRIANGLES:
                continue
            p = np.asarray(primitive.positions, np.float64)
            idx = (np.arange(len(p)).reshape(-1, 3) if primitive.indices is None
                   else np.asarray(primitive.indices, np.int64).reshape(-1, 3))
            if len(p) == 0 or len(idx) == 0:
                continue
            # Before any arithmetic: NaN and inf make NumPy warn on stderr.
            if not (np.all(np.isfinite(p)) and np.all(np.isfinite(pose))):
                raise MeshError("the mesh has vertices that are not finite numbers")
            n = primitive.normals
            if n is not None and not np.all(np.isfinite(n)):
                raise MeshError("the mesh has normals that are not finite numbers")
            if primitive.texcoord_0 is not None and not np.all(
                    np.isfinite(primitive.texcoord_0)):
                raise MeshError("the mesh has texture coordinates that are not finite numbers")
            positions.append(p @ pose[:3, :3].T + pose[:3, 3])
            normals.append(None if n is None else np.asarray(n, np.float64) @ normal_matrix.T)
            uvs.append(None if primitive.texcoord_0 is None
                       else np.asarray(primitive.texcoord_0, np.float64)[:, :2])
            faces.append(idx + offset)
            offset += len(p)
    if not faces:
        raise MeshError("the mesh has no triangles")
    all_positions = np.concatenate(positions)
    if any(n is None for n in normals):
        all_normals = None
    else:
        all_normals = np.concatenate(normals)
    all_uvs = None if any(u is None for u in uvs) else np.concatenate(uvs)
    return make_arrays(all_positions, all_normals, all_uvs, np.concatenate(faces))


def primitive_arrays(primitive) -> MeshArrays | None:
    """Model-space arrays of one pyrender primitive (tangents; box-projected UVs when it has
    none), or None when it has no triangles."""
    positions = np.asarray(primitive.positions, np.float64)
    faces = (np.arange(len(positions)).reshape(-1, 3) if primitive.indices is None
             else np.asarray(primitive.indices, np.int64).reshape(-1, 3))
    if len(positions) == 0 or len(faces) == 0:
        return None
    if not np.all(np.isfinite(positions)):
        raise MeshError("a mesh has vertices that are not finite numbers")
    uvs = (None if primitive.texcoord_0 is None
           else np.asarray(primitive.texcoord_0, np.float64)[:, :2])
    return make_arrays(positions, primitive.normals, uvs, faces)


def texture_rows(texture) -> np.ndarray | None:
    """(H, W, 4) uint8 of a pyrender Texture as stored (sRGB for colours, linear for data such
    as normals and occlusion; grey, grey-alpha, RGB or RGBA; uint8 or floats in [0, 1]),
    flipped as pyrender uploads it (the image's top row at v = 1); None without a texture."""
    source = getattr(texture, "source", None)
    if source is None:
        return None
    pixels = np.asarray(source)
    if pixels.dtype != np.uint8:
        pixels = np.round(np.clip(pixels.astype(np.float64), 0.0, 1.0) * 255.0)
    pixels = pixels.astype(np.uint8)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    rgb = np.repeat(pixels[..., :1], 3, axis=2) if pixels.shape[2] < 3 else pixels[..., :3]
    alpha = np.full(pixels.shape[:2] + (1,), 255, np.uint8)
    return np.ascontiguousarray(np.concatenate([rgb, alpha], axis=2)[::-1])


def _instances(primitive) -> list:
    """A pyrender primitive's instance poses (model from instance), one identity if none."""
    return list(primitive.poses) if primitive.poses is not None else [np.eye(4)]


def pyrender_scene(loaded, bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=None):
    """``pyrender.Scene.from_trimesh_scene``, which also keeps the name of a primitive's
    material when it is :data:`NO_MATERIAL` (pyrender's conversion drops
    material names), so that :func:`material_draws` knows the file gave none."""
    pyrender = import_pyrender()
    scene = pyrender.Scene(bg_color=bg_color, ambient_light=ambient_light)
    meshes = {}
    for name, geometry in loaded.geometry.items():
        mesh = pyrender.Mesh.from_trimesh(geometry)
        if getattr(getattr(geometry.visual, "material", None), "name", None) == NO_MATERIAL:
            for primitive in mesh.primitives:
                primitive.material.name = NO_MATERIAL
        meshes[name] = mesh
    for node in loaded.graph.nodes_geometry:
        pose, name = loaded.graph[node]
        scene.add(meshes[name], pose=pose)
    return scene


def material_draws(scene, presets: dict | None = None, *, cull: bool = True,
                   arrays=primitive_arrays, image=texture_rows) -> list[MeshDraw]:
    """One :class:`MeshDraw` per visible mesh node, triangle primitive and instance of a
    pyrender scene, in node-name order, with the primitive's glTF material.

    ``presets`` maps nodes or node names to presets (None: the render's). The material's
    ``baseColorFactor`` and ``baseColorTexture`` tint the albedo, ``roughnessFactor`` gives
    Beckmann α = roughness² (pyrender's ``alpha_roughness``), ``metallicFactor`` passes through,
    ``emissiveFactor`` times ``emissiveTexture`` is emitted light, ``occlusionTexture``'s
    red channel scales the ambient light (glTF: occlusion is of indirect light only) and
    ``normalTexture`` turns the tangent frame that the noise's bump perturbs.
    ``cull``: back faces of single-sided materials are culled, as pyrender does (its default
    material is single-sided); otherwise everything is drawn two-sided. ``arrays`` and
    ``image`` read a primitive and a texture (a caller may cache them).
    """
    pyrender = import_pyrender()
    triangles = pyrender.constants.GLTF.TRIANGLES
    presets = presets or {}
    draws = []
    for node in sorted(scene.mesh_nodes, key=lambda n: str(n.name)):
        if not node.mesh.is_visible:
            continue
        preset = presets.get(node, presets.get(node.name))
        node_pose = np.asarray(scene.get_pose(node), np.float64)
        if not np.all(np.isfinite(node_pose)):
            raise MeshError(f"mesh node {node.name!r}: its pose is not finite numbers")
        for primitive in node.mesh.primitives:
            if primitive.mode != triangles:
                continue
            mesh = arrays(primitive)
            if mesh is None:
                continue
            material = primitive.material
            if getattr(material, "name", None) == NO_MATERIAL:
                # The file gave no material: the preset is the whole material.
                draws.extend(MeshDraw(mesh, node_pose @ np.asarray(instance, float), preset,
                                      double_sided=not cull)
                             for instance in _instances(primitive))
                continue
            factor = getattr(material, "baseColorFactor", None)
            tint = (1.0, 1.0, 1.0) if factor is None else tuple(
                float(c) for c in np.asarray(factor, float)[:3])
            rough = getattr(material, "roughnessFactor", None)
            # pyrender's GGX α is roughness², clamped below as its shader does (0.04).
            roughness = None if rough is None else float(
                np.clip(max(float(rough), 0.04) ** 2, *SHADING_RANGES["roughness"]))
            metallic = float(np.clip(getattr(material, "metallicFactor", 0.0) or 0.0,
                                     0.0, 1.0))
            rows = image(getattr(material, "baseColorTexture", None))
            double_sided = not cull or bool(getattr(material, "doubleSided", False))
            glow = getattr(material, "emissiveFactor", None)
            emissive = (0.0, 0.0, 0.0) if glow is None else tuple(
                float(c) for c in np.clip(np.asarray(glow, float)[:3], 0.0, None))
            # glTF's emissiveFactor defaults to black: a texture without it emits nothing.
            emissive_rows = image(getattr(material, "emissiveTexture", None))
            occlusion_rows = image(getattr(material, "occlusionTexture", None))
            normal_rows = image(getattr(material, "normalTexture", None))
            for instance in _instances(primitive):
                draws.append(MeshDraw(
                    mesh, node_pose @ np.asarray(instance, float), preset, tint=tint,
                    roughness=roughness, metallic=metallic, base_color_texture=rows,
                    double_sided=double_sided, emissive=emissive,
                    emissive_texture=emissive_rows, occlusion_texture=occlusion_rows,
                    normal_texture=normal_rows))
    return draws


def load_scene(
    spec: str,
    camera: CameraSpec | str = "front",
    light: LightSpec | None = None,
) -> MeshScene:
    """Load a mesh file or built-in (``plane``, ``sphere``, ``torus``, ``cube``) into a
    pyrender scene with a camera and a light; :class:`MeshError` if it cannot be used."""
    pyrender = import_pyrender()
    if isinstance(camera, str):
        camera = parse_camera(camera)
    light = light or DEFAULT_LIGHTS[camera.kind]
    loaded = load_trimesh_scene(spec)
    try:
        scene = pyrender_scene(loaded)
    except Exception as exc:
        raise MeshError(f"{spec}: cannot use the mesh ({loader_reason(exc)})") from None
    try:
        arrays = mesh_arrays(scene)
    except MeshError as exc:
        raise MeshError(f"{spec}: {exc}") from None
    lo, hi = arrays.bounds()
    if not np.all(hi - lo >= 0) or float(np.max(hi - lo)) <= 0.0:
        raise MeshError(f"{spec}: the mesh has no extent")
    pose, far = camera_pose(camera, lo, hi)
    # Depth range: far side of the bounds, and a near plane 1/20000 of it (24-bit depth keeps
    # ~1e-3 relative precision at the far end, far below a pixel on any surface).
    scene.add(pyrender.PerspectiveCamera(yfov=YFOV, znear=far / 20000.0, zfar=far * 1.01),
              pose=pose, name="camera")
    scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=light.intensity),
              pose=light_pose(light, pose, view_up(camera)), name="light")
    name = spec if spec in BUILTIN_SHAPES else Path(spec).name
    # A glTF file's primitives are drawn one by one with their materials (colours, base colour
    # textures, roughness, metallic) and their own UVs, two-sided as every mesh here; one
    # without a material is shaded by the preset alone. Other formats carry no such material,
    # and their merged mesh is drawn as one.
    draws = material_draws(scene, cull=False) if is_gltf(spec) else None
    return MeshScene(scene=scene, mesh=arrays, name=name, camera=camera, light=light,
                     draws=draws)
