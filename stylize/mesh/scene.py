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

import codecs
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.errors import FieldError, StylizeError
from .geometry import BUILTIN_SHAPES, MeshArrays, builtin, make_arrays

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl", ".off")
CAMERAS = ("front", "grazing")
YFOV = math.radians(40.0)
"""Vertical field of view of every camera; with the pose it fixes the view for an aspect."""
FRONT_DISTANCE = 2.8
"""Front and orbit distances are in bounding-sphere radii: 2.8 frames a sphere in a 40° fov."""
GRAZING_HEIGHT = 0.026
"""Grazing eye height above the surface, in lengths of the surface ahead: the far edge is
atan(0.026) = 1.5° below the horizon, so the last rows show the horizon's far field."""
GRAZING_PITCH = math.radians(10.0)
"""Downward tilt of the grazing camera: the horizon sits at 10°/20° = half-way up the top half."""


class MeshError(StylizeError):
    """A mesh file or built-in name that cannot be used; the message names it."""


def import_pyrender():
    """pyrender, imported with an EGL PyOpenGL platform (it never creates a context here)."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender

    return pyrender


@dataclass(frozen=True)
class CameraSpec:
    """``front``, ``grazing`` or an orbit ``AZ,EL,DIST`` (degrees, degrees, bounding radii)."""

    kind: str  # "front" | "grazing" | "orbit"
    azimuth: float = 0.0
    elevation: float = 0.0
    distance: float = FRONT_DISTANCE

    def __str__(self) -> str:
        if self.kind == "orbit":
            return f"{self.azimuth:g},{self.elevation:g},{self.distance:g}"
        return self.kind


def parse_camera(text: str, where: str = "camera") -> CameraSpec:
    text = str(text).strip().lower()
    if text in CAMERAS:
        return CameraSpec(text)
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise FieldError(where, f"expected front, grazing or AZ,EL,DIST (degrees, "
                           f"degrees, bounding radii), got {text!r}")
    azimuth, elevation, distance = values
    if not -90.0 < elevation < 90.0:
        raise FieldError(where, f"elevation {elevation:g} must be between -90 and 90")
    if not 1.05 <= distance <= 1000.0:
        raise FieldError(where, f"distance {distance:g} must be 1.05 to 1000 bounding "
                           f"radii (the eye must stay outside the mesh's bounding sphere)")
    return CameraSpec("orbit", azimuth, elevation, distance)


@dataclass(frozen=True)
class LightSpec:
    """A directional light: azimuth and elevation in degrees, relative to the camera.

    Azimuth 0 lights the scene from behind the camera, 90 from its right, 180 from straight
    ahead (a back light); elevation is above the camera's horizontal plane.
    """

    azimuth: float
    elevation: float
    intensity: float = 3.0


DEFAULT_LIGHTS = {
    "front": LightSpec(-35.0, 35.0),
    "orbit": LightSpec(-35.0, 35.0),
    # Ahead and low: the specular glint lies on the far plane, where filtering matters most;
    # dimmer, since the Fresnel term and 1/(4 cos θ_v) make grazing glints bright.
    "grazing": LightSpec(160.0, 20.0, 2.0),
}


def parse_light(text: str, where: str = "light") -> LightSpec:
    parts = str(text).split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise FieldError(where, f"expected AZ,EL or AZ,EL,INTENSITY, got {text!r}")
    if not -90.0 <= values[1] <= 90.0:
        raise FieldError(where, f"elevation {values[1]:g} must be between -90 and 90")
    if len(values) == 3 and not 0.0 <= values[2] <= 1000.0:
        raise FieldError(where, f"intensity {values[2]:g} must be 0 to 1000")
    return LightSpec(*values)


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """world_from_camera for a camera at ``eye`` looking at ``target`` (OpenGL: -z forward)."""
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, true_up, -forward, eye
    return pose


def view_up(spec: CameraSpec) -> np.ndarray:
    """The world direction that is image-up for a camera (+z along the grazed face, else +y)."""
    return np.array([0.0, 0.0, 1.0]) if spec.kind == "grazing" else np.array([0.0, 1.0, 0.0])


def camera_pose(spec: CameraSpec, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, float]:
    """(world_from_camera, distance to the far side of the bounds) for the bounds [lo, hi].

    Depends on the mesh bounds only, never on the image size; with the fixed vertical field
    of view and the image's aspect ratio this fixes every pixel's ray, so renders at two sizes
    of the same aspect line up pixel for pixel.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
    if spec.kind == "grazing":
        # Along the front (+z) face from its bottom edge toward its top edge: on the built-in
        # plane, the paper's grazing view of a surface running to its horizon. Image-up is +z
        # (the surface normal), so the horizon is horizontal.
        length = max(float(hi[1] - lo[1]), 1e-6)
        eye = np.array([centre[0], lo[1] + 0.02 * length, hi[2] + GRAZING_HEIGHT * length])
        ahead = np.array([0.0, math.cos(GRAZING_PITCH), -math.sin(GRAZING_PITCH)])
        pose = _look_at(eye, eye + ahead, view_up(spec))
        return pose, float(np.linalg.norm(hi - eye)) + radius
    if spec.kind == "front":
        azimuth, elevation, distance = 0.0, 0.0, FRONT_DISTANCE
    else:
        azimuth, elevation, distance = spec.azimuth, spec.elevation, spec.distance
    az, el = math.radians(azimuth), math.radians(elevation)
    direction = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    eye = centre + distance * radius * direction
    pose = _look_at(eye, centre, view_up(spec))
    return pose, (distance + 1.0) * radius


def light_pose(light: LightSpec, world_from_camera: np.ndarray, up: np.ndarray) -> np.ndarray:
    """world_from_light for a pyrender DirectionalLight (it shines along its local -z).

    The light's azimuth turns about the view's up direction ``up`` from the camera's back
    (toward the viewer) and its elevation rises from the plane normal to ``up``, so a tilted
    camera does not tilt the light.
    """
    az, el = math.radians(light.azimuth), math.radians(light.elevation)
    right = world_from_camera[:3, 0]
    back = np.cross(right, up)
    toward = (math.cos(el) * (math.sin(az) * right + math.cos(az) * back) + math.sin(el) * up)
    other = np.array([1.0, 0.0, 0.0]) if abs(toward[1]) > 0.99 else np.array([0.0, 1.0, 0.0])
    return _look_at(np.zeros(3), -toward, other)


NO_MATERIAL = "stylize: no material"
"""Name of the neutral material :func:`stylize.mesh.gltf.with_placeholder_materials` gives a
glTF file's primitives that have none; :func:`material_draws` shades those with the preset
alone."""

MAX_LIGHTS = 16
"""Lights one draw shades with (``MESH_MAX_LIGHTS`` of ``shaders/mesh.frag``, defined from
this): pyrender's own limit is 4 of each kind, 12 in all, and it drops the rest."""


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


def _reason(exc: Exception) -> str:
    """One line for a loader's exception; bare messages (a KeyError's 'y') get the type."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return text if " " in text else f"{type(exc).__name__}: {text}".rstrip(": ")


def _load_trimesh_scene(spec: str):
    """A trimesh.Scene for a built-in name or a mesh file; MeshError names the problem."""
    import trimesh

    if spec in BUILTIN_SHAPES:
        positions, normals, uvs, faces = builtin(spec)
        mesh = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                               visual=trimesh.visual.TextureVisuals(uv=uvs))
        return trimesh.Scene(mesh)
    path = Path(spec)
    if not path.exists():
        raise MeshError(f"{spec}: no such file, and not a built-in mesh "
                        f"({', '.join(BUILTIN_SHAPES)})")
    if not path.is_file():
        raise MeshError(f"{spec}: is not a file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{spec}: unsupported mesh format {path.suffix or '(none)'} "
                        f"(use {', '.join(MESH_SUFFIXES)})")
    if path.stat().st_size == 0:
        raise MeshError(f"{spec}: the file is empty")
    _check_text(path, spec)
    from .gltf import is_gltf, with_placeholder_materials  # gltf imports this module

    source, options = str(path), {}
    if is_gltf(spec):

        patched = with_placeholder_materials(path.read_bytes(), spec)
        if patched is not None:
            # A .gltf's buffers and images are found beside the file, as trimesh finds them.
            source = io.BytesIO(patched)
            options = {"file_type": path.suffix.lower()[1:],
                       "resolver": trimesh.resolvers.FilePathResolver(str(path))}
    try:
        loaded = trimesh.load(source, force="scene", process=False, **options)
    except ImportError as exc:  # an optional module of trimesh's, not a fault of the file
        raise MeshError(f"{spec}: reading it needs the Python module "
                        f"{exc.name or _reason(exc)!r}, which is not installed") from None
    except Exception as exc:  # trimesh raises anything from ValueError to struct.error
        raise MeshError(f"{spec}: cannot load the mesh ({_reason(exc)})") from None
    # Point clouds and line paths have nothing to shade (and pyrender rejects them here).
    others = [name for name, geometry in loaded.geometry.items()
              if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0]
    if len(others) == len(loaded.geometry):
        raise MeshError(f"{spec}: the mesh has no triangles (not a mesh file, or one of "
                        f"points or lines only)")
    for name in others:
        loaded.delete_geometry(name)
    # Checked before anything computes with them: NaN and inf make NumPy warn on stderr.
    if not all(np.all(np.isfinite(g.vertices)) for g in loaded.geometry.values()):
        raise MeshError(f"{spec}: the mesh has vertices that are not finite numbers")
    return loaded


_TEXT_SUFFIXES = (".obj", ".off", ".gltf")
"""Mesh formats that are text (STL is text too when it is not binary)."""


def _check_text(path: Path, spec: str) -> None:
    """Refuse a text mesh format that is not UTF-8 text: trimesh would guess the encoding
    with an optional module, whose absence would pass for a bad file, and a guess on
    bytes that are not text gives no mesh anyway."""
    suffix = path.suffix.lower()
    if suffix not in _TEXT_SUFFIXES and not (suffix == ".stl" and not _binary_stl(path)):
        return
    decoder = codecs.getincrementaldecoder("utf-8")()
    offset = 0
    with open(path, "rb") as file:
        while chunk := file.read(1 << 20):
            try:
                text = decoder.decode(chunk)
            except UnicodeDecodeError as exc:
                offset += exc.start
                break
            if "\0" in text:
                offset += text.index("\0")
                break
            offset += len(chunk)
        else:
            try:
                decoder.decode(b"", final=True)
                return
            except UnicodeDecodeError:
                pass
    raise MeshError(f"{spec}: not a mesh file ({suffix} is a text format, and this file is "
                    f"not UTF-8 text at byte {offset})")


def _binary_stl(path: Path) -> bool:
    """Whether the file has a binary STL's size: an 80-byte header, a triangle count, and
    50 bytes per triangle."""
    with open(path, "rb") as file:
        head = file.read(84)
    return len(head) == 84 and path.stat().st_size == 84 + 50 * int.from_bytes(head[80:],
                                                                               "little")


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
    from .settings import SHADING_RANGES  # settings imports this module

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
    loaded = _load_trimesh_scene(spec)
    try:
        scene = pyrender_scene(loaded)
    except Exception as exc:
        raise MeshError(f"{spec}: cannot use the mesh ({_reason(exc)})") from None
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
    from .gltf import is_gltf

    draws = material_draws(scene, cull=False) if is_gltf(spec) else None
    return MeshScene(scene=scene, mesh=arrays, name=name, camera=camera, light=light,
                     draws=draws)
