"""The camera and lights of a glTF 2.0 file (``.glb`` or ``.gltf``), which trimesh does not
read: a small, strict reader of the file's JSON. The mapping of what it finds onto the
pyrender classes the mesh pass takes (:class:`~stylize.mesh.scene.MeshScene`,
:class:`~stylize.mesh.offscreen.SpotNoiseRenderer`) is :mod:`stylize.mesh.file_view`.

What is read (glTF 2.0 specification, sections "GLB File Format Specification", "Nodes and
Hierarchy", "Cameras"; the ``KHR_lights_punctual`` extension):

* the GLB container: a 12-byte header (magic ``glTF``, version 2, total length), then chunks
  of (length, type, data), the first of type ``JSON``, an optional ``BIN`` after it, each
  length a multiple of 4 (a file that skips the padding is read, with a warning);
* the node hierarchy of the file's scene (``scene``, else the first of ``scenes``, else every
  root node): each node's local transform is its column-major ``matrix`` or T · R · S from
  ``translation``, ``rotation`` (a unit quaternion x, y, z, w) and ``scale``; its world
  transform is its parent's times its own;
* ``cameras``: perspective (``yfov`` radians, optional ``aspectRatio``, ``znear``, optional
  ``zfar``: none means an infinite far plane) and orthographic (``xmag``, ``ymag``: half the
  view's width and height, ``znear``, ``zfar``); a camera looks along its node's local -z with
  +y up, as pyrender's;
* ``KHR_lights_punctual`` lights on nodes: directional, point and spot, ``color`` (linear
  rgb), ``intensity``, ``range``, and a spot's ``innerConeAngle`` and ``outerConeAngle``
  (radians); a light shines along its node's local -z.

Units are the extension's and pyrender's alike, so intensities pass through unchanged: point
and spot lights in candela (lm/sr, divided by the squared distance), directional lights in
lux (lm/m²) at normal incidence. The scale in a camera's or light's world transform is
dropped (the specification says it has no effect on either): the rotation is the nearest
one (polar decomposition).

Nothing here imports trimesh, pyrender or moderngl.
"""

from __future__ import annotations

import json
import math
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import numpy as np

from .errors import MeshError
from .settings import MAX_LIGHTS

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
LIGHT_KINDS = ("directional", "point", "spot")
DEFAULT_OUTER_CONE = math.pi / 4.0
"""The extension's default outer cone angle of a spot (and pyrender's)."""
NO_MATERIAL = "stylize: no material"
"""Name of the neutral material :func:`with_placeholder_materials` gives a glTF file's
primitives that have none; :func:`~stylize.mesh.scene.material_draws` shades those with the
preset alone."""


@dataclass(frozen=True)
class GltfCamera:
    """The first camera node of the file's scene: ``pose`` is world_from_camera (rigid)."""

    kind: str  # "perspective" | "orthographic"
    pose: np.ndarray
    znear: float
    zfar: float | None  # None: infinite (perspective only)
    yfov: float = 0.0  # radians, perspective
    aspect_ratio: float | None = None  # width / height, perspective; None: the viewport's
    xmag: float = 0.0  # orthographic half-width, world units
    ymag: float = 0.0  # orthographic half-height
    name: str = ""


@dataclass(frozen=True)
class GltfLight:
    """One punctual light of the file's scene: ``pose`` is world_from_light (rigid)."""

    kind: str  # "directional" | "point" | "spot"
    pose: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0  # candela (point, spot) or lux (directional)
    range: float | None = None  # None: infinite
    inner_cone: float = 0.0  # radians
    outer_cone: float = DEFAULT_OUTER_CONE
    name: str = ""


@dataclass(frozen=True)
class GltfView:
    """What a glTF file says about how to see its scene: its first camera (None when it has
    none) and every light of its scene (empty when it has none)."""

    camera: GltfCamera | None = None
    lights: list[GltfLight] = field(default_factory=list)


# -- the container ------------------------------------------------------------------------
def gltf_json(data: bytes, name: str) -> dict:
    """The JSON of a GLB (by its magic) or of a ``.gltf`` text; :class:`MeshError` names the
    first thing wrong."""
    if data[:4] == GLB_MAGIC:
        return _parse(_glb_json(data, name), name)
    if data.lstrip()[:1] != b"{":
        raise MeshError(f"{name}: not a glTF file (neither the GLB magic 'glTF' nor JSON)")
    return _parse(data, name)


def _glb_json(data: bytes, name: str) -> bytes:
    return _glb_chunks(data, name)[0]


def _glb_chunks(data: bytes, name: str) -> tuple[bytes, bytes | None]:
    """(the JSON chunk, the BIN chunk or None) of a GLB, its lengths checked."""
    if len(data) < 20:
        raise MeshError(f"{name}: not a GLB file (shorter than its 12-byte header and a chunk)")
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise MeshError(f"{name}: GLB version {version} is not supported (only glTF 2.0)")
    if length != len(data):
        raise MeshError(f"{name}: the GLB header says {length} bytes, the file has "
                        f"{len(data)} (truncated or padded)")
    offset, chunks, unpadded = 12, [], []
    while offset < length:
        if length - offset < 8:
            raise MeshError(f"{name}: a GLB chunk header is cut short at byte {offset}")
        size, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + size > length:
            raise MeshError(f"{name}: the GLB chunk at byte {offset} has a bad length {size} "
                            f"(it runs past the file's end)")
        if size % 4:
            unpadded.append(offset)
        chunks.append((kind, data[offset + 8 : offset + 8 + size]))
        offset += 8 + size
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise MeshError(f"{name}: the first GLB chunk is not the JSON chunk")
    if len(chunks) > 1 and chunks[1][0] != CHUNK_BIN:
        raise MeshError(f"{name}: the second GLB chunk is not the BIN chunk")
    if unpadded and name not in _WARNED:
        # The specification asks for 4-byte padding, and some writers skip it; trimesh and
        # pyrender read such files as they are, and so does this reader, saying so once.
        _WARNED.add(name)
        print(f"stylize: {name}: warning: the GLB chunk at byte {unpadded[0]} is not padded "
              f"to a multiple of 4 bytes (read as it is)", file=sys.stderr)
    # The JSON chunk is padded with spaces to 4 bytes (the specification's rule).
    return chunks[0][1], chunks[1][1] if len(chunks) > 1 else None


_WARNED: set[str] = set()
"""Files the unpadded-chunk warning was given for (the file is read more than once)."""


def pack_glb(document: dict, binary: bytes | None) -> bytes:
    """A GLB container of a JSON document and a BIN chunk (padded as the format says: the
    JSON with spaces, the binary with zeros, to 4 bytes)."""
    text = json.dumps(document).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), CHUNK_JSON) + text
    if binary is not None:
        binary += b"\0" * (-len(binary) % 4)
        body += struct.pack("<II", len(binary), CHUNK_BIN) + binary
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(body)) + body


def with_placeholder_materials(data: bytes, name: str) -> bytes | None:
    """The glTF file (GLB or ``.gltf`` JSON) with every mesh primitive that has no material
    pointed at a neutral one named :data:`NO_MATERIAL`, or None when each has one.

    trimesh keeps a primitive's ``TEXCOORD_0`` only with a material: without one the UVs the
    file gives would be lost, and the noise box-projected instead.
    """
    glb = data[:4] == GLB_MAGIC
    if glb:
        text, binary = _glb_chunks(data, name)
        document = _parse(text, name)
    else:
        document, binary = gltf_json(data, name), None
    primitives = [primitive for mesh in document.get("meshes") or [] if isinstance(mesh, dict)
                  for primitive in mesh.get("primitives") or [] if isinstance(primitive, dict)]
    bare = [primitive for primitive in primitives if "material" not in primitive]
    if not bare:
        return None
    materials = document.setdefault("materials", [])
    if not isinstance(materials, list):
        raise MeshError(f"{name}: materials: not an array")
    for primitive in bare:
        primitive["material"] = len(materials)
    materials.append({"name": NO_MATERIAL, "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0}})
    return pack_glb(document, binary) if glb else json.dumps(document).encode("utf-8")


def _parse(text: bytes, name: str) -> dict:
    try:
        document = json.loads(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise MeshError(f"{name}: the glTF JSON is not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise MeshError(f"{name}: the glTF JSON does not parse ({exc.msg}, line {exc.lineno} "
                        f"column {exc.colno})") from None
    except RecursionError:
        raise MeshError(f"{name}: the glTF JSON is nested too deeply") from None
    if not isinstance(document, dict):
        raise MeshError(f"{name}: the glTF JSON is not an object")
    asset = document.get("asset")
    version = asset.get("version") if isinstance(asset, dict) else None
    if not isinstance(version, str) or not version.startswith("2."):
        raise MeshError(f"{name}: asset.version {json.dumps(version)[:20]} is not glTF 2.x")
    return document


# -- values -------------------------------------------------------------------------------
class _Reader:
    """Typed access to the document; every error names the JSON path."""

    def __init__(self, document: dict, name: str):
        self.document = document
        self.name = name

    def fail(self, where: str, what: str) -> NoReturn:
        raise MeshError(f"{self.name}: {where}: {what}")

    def array(self, value, where: str) -> list:
        if value is None:
            return []
        if not isinstance(value, list):
            self.fail(where, "expected an array")
        return value

    def obj(self, value, where: str) -> dict:
        if not isinstance(value, dict):
            self.fail(where, "expected an object")
        return value

    def number(self, value, where: str, default=None, low=-math.inf, high=math.inf,
               low_open=False) -> float:
        if value is None and default is not None:
            return default
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            self.fail(where, f"expected a number, got {json.dumps(value)[:30]}")
        if value < low or value > high or (low_open and value == low):
            bound = f"above {low:g}" if low_open else f"at least {low:g}"
            self.fail(where, f"{value:g} is out of range ({bound}"
                             f"{'' if high == math.inf else f', at most {high:g}'})")
        return float(value)

    def numbers(self, value, where: str, count: int, default) -> np.ndarray:
        if value is None and default is not None:
            return np.array(default, float)
        if not isinstance(value, list) or len(value) != count:
            self.fail(where, f"expected {count} numbers")
        return np.array([self.number(v, f"{where}[{i}]") for i, v in enumerate(value)], float)

    def index(self, value, where: str, items: list, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < len(items):
            self.fail(where, f"{json.dumps(value)[:20]} is not the index of one of the "
                             f"{len(items)} {what}")
        return value


def _local(reader: _Reader, node: dict, where: str) -> np.ndarray:
    """A node's local transform: its ``matrix``, else T · R · S."""
    if "matrix" in node:
        if any(key in node for key in ("translation", "rotation", "scale")):
            reader.fail(where, "has both a matrix and translation/rotation/scale")
        # glTF stores matrices column by column.
        return reader.numbers(node["matrix"], f"{where}.matrix", 16, None).reshape(4, 4).T
    t = reader.numbers(node.get("translation"), f"{where}.translation", 3, (0.0, 0.0, 0.0))
    q = reader.numbers(node.get("rotation"), f"{where}.rotation", 4, (0.0, 0.0, 0.0, 1.0))
    s = reader.numbers(node.get("scale"), f"{where}.scale", 3, (1.0, 1.0, 1.0))
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:  # the specification asks for unit quaternions
        reader.fail(f"{where}.rotation", f"is not a unit quaternion (length {norm:.4g})")
    x, y, z, w = q / norm
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    local = np.eye(4)
    local[:3, :3] = rotation * s[None, :]
    local[:3, 3] = t
    return local


def _rigid(reader: _Reader, world: np.ndarray, where: str) -> np.ndarray:
    """The pose without its scale: the rotation nearest to the upper 3×3 (polar
    decomposition, R = U Vᵀ of its SVD), the translation kept."""
    u, singular, vt = np.linalg.svd(world[:3, :3])
    if singular[-1] <= 1e-12 * max(singular[0], 1e-300) or np.linalg.det(world[:3, :3]) <= 0:
        reader.fail(where, "its world transform is singular or mirrored (a camera or light "
                           "needs a rotation)")
    pose = np.eye(4)
    pose[:3, :3] = u @ vt
    pose[:3, 3] = world[:3, 3]
    return pose


def _walk(reader: _Reader) -> list[tuple[int, np.ndarray]]:
    """(node index, world transform) of every node of the file's scene, depth first in the
    order the file lists them."""
    document = reader.document
    nodes = reader.array(document.get("nodes"), "nodes")
    parents: dict[int, int] = {}
    for i, node in enumerate(nodes):
        node = reader.obj(node, f"nodes[{i}]")
        for j, child in enumerate(reader.array(node.get("children"), f"nodes[{i}].children")):
            child = reader.index(child, f"nodes[{i}].children[{j}]", nodes, "nodes")
            if child in parents or child == i:
                reader.fail(f"nodes[{child}]", "has more than one parent (the nodes must form "
                                               "trees)")
            parents[child] = i
    scenes = reader.array(document.get("scenes"), "scenes")
    if "scene" in document:
        roots = reader.obj(scenes[reader.index(document["scene"], "scene", scenes, "scenes")],
                           "scenes[scene]").get("nodes")
        roots = reader.array(roots, "scenes[scene].nodes")
    elif scenes:
        roots = reader.array(reader.obj(scenes[0], "scenes[0]").get("nodes"), "scenes[0].nodes")
    else:
        roots = [i for i in range(len(nodes)) if i not in parents]
    order: list[tuple[int, np.ndarray]] = []
    seen: set[int] = set()
    stack = [(reader.index(r, "scene.nodes", nodes, "nodes"), np.eye(4)) for r in roots][::-1]
    while stack:
        index, parent = stack.pop()
        if index in seen:
            reader.fail(f"nodes[{index}]", "is reached twice (a cycle, or a root that is "
                                           "also a child)")
        seen.add(index)
        world = parent @ _local(reader, nodes[index], f"nodes[{index}]")
        order.append((index, world))
        children = nodes[index].get("children") or []
        stack.extend((child, world) for child in reversed(children))
    return order


def _camera(reader: _Reader, cameras: list, index: int, pose: np.ndarray, where: str
            ) -> GltfCamera:
    camera = reader.obj(cameras[index], f"cameras[{index}]")
    kind = camera.get("type")
    name = str(camera.get("name", ""))
    if kind == "perspective":
        p = reader.obj(camera.get("perspective"), f"cameras[{index}].perspective")
        at = f"cameras[{index}].perspective"
        yfov = reader.number(p.get("yfov"), f"{at}.yfov", low=0.0, high=math.pi, low_open=True)
        if yfov >= math.pi:
            reader.fail(f"{at}.yfov", "must be under π radians")
        znear = reader.number(p.get("znear"), f"{at}.znear", low=0.0, low_open=True)
        zfar = None if p.get("zfar") is None else reader.number(p["zfar"], f"{at}.zfar")
        if zfar is not None and zfar <= znear:
            reader.fail(f"{at}.zfar", f"{zfar:g} must be greater than znear {znear:g}")
        aspect = None if p.get("aspectRatio") is None else reader.number(
            p["aspectRatio"], f"{at}.aspectRatio", low=0.0, low_open=True)
        return GltfCamera("perspective", pose, znear, zfar, yfov=yfov, aspect_ratio=aspect,
                          name=name)
    if kind == "orthographic":
        o = reader.obj(camera.get("orthographic"), f"cameras[{index}].orthographic")
        at = f"cameras[{index}].orthographic"
        xmag = reader.number(o.get("xmag"), f"{at}.xmag")
        ymag = reader.number(o.get("ymag"), f"{at}.ymag")
        if xmag == 0.0 or ymag == 0.0:
            reader.fail(at, "xmag and ymag must not be zero")
        # pyrender needs a near plane in front of the eye; 0 (allowed by glTF) becomes tiny.
        znear = reader.number(o.get("znear"), f"{at}.znear", low=0.0)
        zfar = reader.number(o.get("zfar"), f"{at}.zfar")
        if zfar <= znear:
            reader.fail(f"{at}.zfar", f"{zfar:g} must be greater than znear {znear:g}")
        return GltfCamera("orthographic", pose, max(znear, 1e-6 * zfar), zfar,
                          xmag=abs(xmag), ymag=abs(ymag), name=name)
    reader.fail(f"cameras[{index}].type", f"{json.dumps(kind)[:30]} is not perspective or "
                                          f"orthographic (at {where})")


def _light(reader: _Reader, lights: list, index: int, pose: np.ndarray) -> GltfLight:
    at = f"extensions.KHR_lights_punctual.lights[{index}]"
    light = reader.obj(lights[index], at)
    kind = light.get("type")
    if kind not in LIGHT_KINDS:
        reader.fail(f"{at}.type", f"{json.dumps(kind)[:30]} is not one of "
                                  f"{', '.join(LIGHT_KINDS)}")
    color = reader.numbers(light.get("color"), f"{at}.color", 3, (1.0, 1.0, 1.0))
    if np.any(color < 0.0) or np.any(color > 1.0):
        reader.fail(f"{at}.color", "each component must be 0 to 1 (linear rgb)")
    intensity = reader.number(light.get("intensity"), f"{at}.intensity", 1.0, low=0.0)
    range_ = None
    if kind != "directional" and light.get("range") is not None:
        range_ = reader.number(light["range"], f"{at}.range", low=0.0, low_open=True)
    inner, outer = 0.0, DEFAULT_OUTER_CONE
    if kind == "spot":
        spot = reader.obj(light.get("spot", {}), f"{at}.spot")
        inner = reader.number(spot.get("innerConeAngle"), f"{at}.spot.innerConeAngle", 0.0,
                              low=0.0)
        outer = reader.number(spot.get("outerConeAngle"), f"{at}.spot.outerConeAngle",
                              DEFAULT_OUTER_CONE, low=0.0, high=math.pi / 2, low_open=True)
        if inner >= outer:
            reader.fail(f"{at}.spot", f"innerConeAngle {inner:g} must be less than "
                                      f"outerConeAngle {outer:g}")
    return GltfLight(kind, pose, tuple(float(c) for c in color), intensity, range_, inner,
                     outer, str(light.get("name", "")))


def read_gltf(source: bytes | str | Path, name: str | None = None) -> GltfView:
    """The first camera and the lights of a glTF file (a path, or its bytes with ``name``
    for messages); :class:`MeshError` with one line naming the problem otherwise."""
    if isinstance(source, bytes | bytearray):
        data, name = bytes(source), name or "the glTF file"
    else:
        path = Path(source)
        name = name or str(source)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise MeshError(f"{name}: cannot read it ({exc.strerror or exc})") from None
    reader = _Reader(gltf_json(data, name), name)
    document = reader.document
    cameras = reader.array(document.get("cameras"), "cameras")
    extensions = document.get("extensions") or {}
    punctual = reader.obj(extensions, "extensions").get("KHR_lights_punctual") or {}
    lights = reader.array(reader.obj(punctual, "extensions.KHR_lights_punctual").get("lights"),
                          "extensions.KHR_lights_punctual.lights")
    camera, found = None, []
    for index, world in _walk(reader):
        node = document["nodes"][index]
        where = f"nodes[{index}]"
        if "camera" in node and camera is None:
            which = reader.index(node["camera"], f"{where}.camera", cameras, "cameras")
            camera = _camera(reader, cameras, which, _rigid(reader, world, where), where)
        ext = reader.obj(node.get("extensions") or {}, f"{where}.extensions")
        if "KHR_lights_punctual" in ext:
            entry = reader.obj(ext["KHR_lights_punctual"],
                               f"{where}.extensions.KHR_lights_punctual")
            which = reader.index(entry.get("light"),
                                 f"{where}.extensions.KHR_lights_punctual.light", lights,
                                 "lights")
            found.append(_light(reader, lights, which, _rigid(reader, world, where)))
    if len(found) > MAX_LIGHTS:
        raise MeshError(f"{name}: the scene has {len(found)} lights; the mesh pass shades with "
                        f"at most {MAX_LIGHTS}")
    return GltfView(camera, found)


def is_gltf(spec: str) -> bool:
    """Whether a mesh argument names a glTF file (by its suffix)."""
    return Path(spec).suffix.lower() in (".glb", ".gltf")


__all__ = ["NO_MATERIAL", "GltfCamera", "GltfLight", "GltfView", "is_gltf", "pack_glb",
           "read_gltf", "with_placeholder_materials"]
