"""A drop-in for ``pyrender.OffscreenRenderer``: a pyrender scene in, ``(color, depth)`` out,
shaded with filtered spot noise by the mesh pass::

    from stylize.mesh import SpotNoiseRenderer

    with SpotNoiseRenderer(640, 480) as r:
        color, depth = r.render(scene, preset="hive", presets={"floor": "weave"})

The pyrender scene is only read (plain Python objects): mesh nodes and their poses, each
primitive's positions, normals, ``texcoord_0`` and indices (instanced ``poses`` too), its
material's ``baseColorFactor`` and ``baseColorTexture`` (which tint the noise albedo; the
texture at the mesh's own uv), ``roughnessFactor`` (Beckmann α = roughness², pyrender's
``alpha_roughness``) and ``metallicFactor``, the main camera (perspective or orthographic), the
directional, point and spot lights, ``ambient_light`` and ``bg_color``.
Everything is drawn by :class:`~stylize.mesh.shading.MeshRenderer` on the context of a
:class:`stylize.Renderer`; pyrender never makes one (see :mod:`stylize.mesh.scene` for why).

What the arrays mean, as pyrender's: ``color`` is (H, W, 3) uint8, (H, W, 4) with
``RenderFlags.RGBA`` (alpha: coverage over the background's alpha); ``depth`` is (H, W)
float32, the eye-space distance along the viewing axis, 0 where nothing is drawn. The colour is
sRGB-encoded (pyrender applies a 1/2.2 power instead) and the background is ``bg_color`` as
given, composited in linear light at silhouettes.
"""

from __future__ import annotations

import numpy as np

from ..errors import StylizeError
from ..images import srgb_decode, srgb_encode
from ..model import Preset
from ..renderer import Renderer
from .geometry import MeshArrays, make_arrays
from .scene import MeshDraw, MeshError, MeshScene, import_pyrender
from .settings import BAKE_SIZE, MESH_FILTERS, SHADES, SHADING_RANGES, Shading
from .shading import MeshRenderer

PYRENDER_DEPTH_SAMPLE = (0.125, -0.375)
"""Where in its pixel pyrender's depth (and so its coverage) is sampled, in pixels right and
down of the centre, as measured on Mesa llvmpipe: ``OffscreenRenderer`` draws into a 4×
multisampled framebuffer and the blit that resolves it keeps one depth sample, not the centre.
Its colour averages the four samples; ``render(pixel_offset=PYRENDER_DEPTH_SAMPLE)`` gives the
same coverage and depth as pyrender's, pixel for pixel."""

# pyrender.constants.RenderFlags values, so that reading flags needs no pyrender import.
_DEPTH_ONLY = 1
_RGBA = 2048
_FLAT = 4096


class SpotNoiseRenderer:
    """pyrender's ``OffscreenRenderer(viewport_width, viewport_height)``, drawing with the
    spot-noise mesh pass. ``renderer`` borrows a :class:`stylize.Renderer` (and its context)
    instead of making one. Use from one thread; :meth:`delete` (or ``with``) releases it."""

    def __init__(self, viewport_width: int, viewport_height: int, point_size: float = 1.0,
                 *, renderer: Renderer | None = None, bake_size: int = BAKE_SIZE):
        self.viewport_width = int(viewport_width)
        self.viewport_height = int(viewport_height)
        if self.viewport_width < 1 or self.viewport_height < 1:
            raise StylizeError(f"viewport {viewport_width}x{viewport_height}: both sides "
                               f"must be at least 1 pixel")
        self.point_size = point_size  # accepted for pyrender's signature; points are not drawn
        self._owns_renderer = renderer is None
        self._renderer = renderer if renderer is not None else Renderer()
        self._meshes = MeshRenderer(self._renderer, bake_size)
        # Per primitive: (primitive, its arrays as last read, model-space MeshArrays). The
        # primitive stays referenced so its id is not reused; a reassigned array rebuilds.
        self._arrays: dict[int, tuple[object, tuple, MeshArrays]] = {}
        self._presets: dict[object, Preset] = {}
        # Per pyrender Texture: (texture, its source as last read, (H, W, 4) uint8 rows).
        self._images: dict[int, tuple[object, object, np.ndarray]] = {}

    # -- lifetime ---------------------------------------------------------------------------
    def __enter__(self) -> SpotNoiseRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.delete()

    def delete(self) -> None:
        """Release every GPU object (and the context, unless it was borrowed); idempotent."""
        if self._meshes is None:
            return
        self._meshes.release()
        self._meshes = None
        self._arrays.clear()
        self._images.clear()
        if self._owns_renderer:
            self._renderer.release()

    # -- rendering --------------------------------------------------------------------------
    def render(self, scene, preset="hive", presets: dict | None = None,
               filter: str = "analytic", shade: str = "lit", uv_scale: float = 1.0,
               flags: int | None = None, pixel_offset: tuple[float, float] = (0.0, 0.0)):
        """``(color, depth)`` of the pyrender ``scene``, or ``depth`` alone with
        ``RenderFlags.DEPTH_ONLY``; ``RenderFlags.FLAT`` shows the unlit albedo.

        ``preset`` (a bundled name, a preset dict or a :class:`Preset`) shades every mesh node
        that ``presets`` does not name; ``presets`` maps node names (or nodes) to presets.
        ``filter`` is the mesh pass's (analytic, none, mipmap), ``shade`` lit, albedo or
        normals (world normals as 0.5 + 0.5 n), ``uv_scale`` multiplies every UV.
        ``pixel_offset`` moves every pixel's sample (and its footprint) that many pixels right
        and down of the pixel centre (see :data:`PYRENDER_DEPTH_SAMPLE`).
        """
        if self._meshes is None:
            raise StylizeError("this SpotNoiseRenderer was deleted")
        if filter not in MESH_FILTERS:
            raise StylizeError(f"filter: {filter!r} is not one of {', '.join(MESH_FILTERS)}")
        if shade not in SHADES:
            raise StylizeError(f"shade: {shade!r} is not one of {', '.join(SHADES)}")
        flags = int(flags or 0)
        if flags & _FLAT and shade == "lit":
            shade = "albedo"
        size = (self.viewport_width, self.viewport_height)
        if scene.main_camera_node is None:
            raise StylizeError("the scene has no camera (pyrender: add a camera node, or set "
                               "scene.main_camera_node)")
        default = self._preset(preset)
        overrides = {key: self._preset(value) for key, value in (presets or {}).items()}
        names = {node.name for node in scene.mesh_nodes}
        for key in overrides:
            if key not in names and key not in scene.mesh_nodes:
                raise StylizeError(f"presets: {key!r} is not the name of a mesh node of the "
                                   f"scene ({', '.join(sorted(map(str, names)))})")
        mesh_scene = MeshScene(scene=scene, mesh=None, name="pyrender scene",
                               draws=self._draws(scene, overrides),
                               ambient=tuple(np.asarray(scene.ambient_light, float)[:3]))
        low, high = SHADING_RANGES["uv_scale"]
        if not low <= float(uv_scale) <= high:
            raise StylizeError(f"uv_scale: {uv_scale:g} is out of range ({low:g} to {high:g})")
        shading = Shading(bump=default.bump, uv_scale=float(uv_scale))
        if not mesh_scene.draws:
            result = None
        else:
            dx, dy = (float(v) for v in pixel_offset)
            result = self._meshes.render(mesh_scene, default, size, filter=filter,
                                         shading=shading, pixel_offset=(dx, -dy))
        height, width = size[1], size[0]
        depth = (np.zeros((height, width), np.float32) if result is None
                 else np.where(result.coverage > 0, result.depth, 0.0).astype(np.float32))
        if flags & _DEPTH_ONLY:
            return depth
        return self._color(result, scene.bg_color, shade, flags & _RGBA, (height, width)), depth

    def _color(self, result, bg_color, shade: str, rgba: bool, shape) -> np.ndarray:
        background = np.asarray(bg_color, float)
        background = np.concatenate([background, np.ones(4)])[:4]
        coverage = (np.zeros(shape, np.float32) if result is None
                    else result.coverage)[..., None]
        if result is None:
            rgb = np.broadcast_to(background[:3], (*shape, 3))
        elif shade == "normals":
            # Normals are data: 0.5 + 0.5 n stored as it is, over the background as given.
            rgb = (0.5 + 0.5 * result.normal) * coverage + background[:3] * (1.0 - coverage)
        else:
            # bg_color is a display value (pyrender clears with it as it is): composite in
            # linear light, then encode, so the background comes back as given.
            behind = srgb_decode(np.clip(background[:3], 0.0, 1.0).astype(np.float32))
            rgb = srgb_encode(result.image(shade, background=behind))
        channels = [np.clip(rgb, 0.0, 1.0)]
        if rgba:
            channels.append(coverage + (1.0 - coverage) * background[3])
        return np.round(np.dstack(channels) * 255.0).astype(np.uint8)

    def _preset(self, source) -> Preset:
        """One Preset object per source (the mipmap bakes are kept by preset object)."""
        if isinstance(source, Preset):
            return source
        import json

        from ..core.mesh import mesh_preset

        key = json.dumps(source, sort_keys=True) if isinstance(source, dict) else source
        if key not in self._presets:
            self._presets[key] = mesh_preset(source)
        return self._presets[key]

    def _draws(self, scene, overrides: dict) -> list[MeshDraw]:
        pyrender = import_pyrender()
        triangles = pyrender.constants.GLTF.TRIANGLES
        draws = []
        for node in sorted(scene.mesh_nodes, key=lambda n: str(n.name)):
            if not node.mesh.is_visible:
                continue
            preset = overrides.get(node, overrides.get(node.name))
            node_pose = np.asarray(scene.get_pose(node), np.float64)
            if not np.all(np.isfinite(node_pose)):
                raise MeshError(f"mesh node {node.name!r}: its pose is not finite numbers")
            for primitive in node.mesh.primitives:
                if primitive.mode != triangles:
                    continue
                arrays = self._primitive_arrays(primitive)
                if arrays is None:
                    continue
                material = primitive.material
                factor = getattr(material, "baseColorFactor", None)
                tint = (1.0, 1.0, 1.0) if factor is None else tuple(
                    float(c) for c in np.asarray(factor, float)[:3])
                rough = getattr(material, "roughnessFactor", None)
                # pyrender's GGX α is roughness², clamped below as its shader does (0.04).
                roughness = None if rough is None else float(
                    np.clip(max(float(rough), 0.04) ** 2, *SHADING_RANGES["roughness"]))
                metallic = float(np.clip(getattr(material, "metallicFactor", 0.0) or 0.0,
                                         0.0, 1.0))
                image = self._base_color_image(getattr(material, "baseColorTexture", None))
                instances = primitive.poses if primitive.poses is not None else [np.eye(4)]
                for instance in instances:
                    draws.append(MeshDraw(arrays, node_pose @ np.asarray(instance, float),
                                          preset, tint, roughness, metallic, image))
        return draws

    def _base_color_image(self, texture) -> np.ndarray | None:
        """(H, W, 4) uint8 sRGB of a pyrender Texture (grey, grey-alpha, RGB or RGBA; uint8 or
        floats in [0, 1]), flipped as pyrender uploads it (the image's top row at v = 1);
        made once per texture source."""
        source = getattr(texture, "source", None)
        if source is None:
            return None
        cached = self._images.get(id(texture))
        if cached is not None and cached[1] is source:
            return cached[2]
        pixels = np.asarray(source)
        if pixels.dtype != np.uint8:
            pixels = np.round(np.clip(pixels.astype(np.float64), 0.0, 1.0) * 255.0)
        pixels = pixels.astype(np.uint8)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        channels = pixels.shape[2]
        rgb = np.repeat(pixels[..., :1], 3, axis=2) if channels < 3 else pixels[..., :3]
        alpha = np.full(pixels.shape[:2] + (1,), 255, np.uint8)
        image = np.ascontiguousarray(np.concatenate([rgb, alpha], axis=2)[::-1])
        if cached is not None:
            self._meshes.forget_texture(cached[2])
        self._images[id(texture)] = (texture, source, image)
        return image

    def _primitive_arrays(self, primitive) -> MeshArrays | None:
        """Model-space arrays (tangents, box-projected UVs when it has none) of a primitive,
        made once per primitive and its arrays."""
        source = (primitive.positions, primitive.normals, primitive.texcoord_0,
                  primitive.indices)
        cached = self._arrays.get(id(primitive))
        if cached is not None and all(a is b for a, b in zip(cached[1], source, strict=True)):
            return cached[2]
        positions = np.asarray(primitive.positions, np.float64)
        faces = (np.arange(len(positions)).reshape(-1, 3) if primitive.indices is None
                 else np.asarray(primitive.indices, np.int64).reshape(-1, 3))
        if len(positions) == 0 or len(faces) == 0:
            return None
        if not np.all(np.isfinite(positions)):
            raise MeshError("a mesh has vertices that are not finite numbers")
        uvs = (None if primitive.texcoord_0 is None
               else np.asarray(primitive.texcoord_0, np.float64)[:, :2])
        arrays = make_arrays(positions, primitive.normals, uvs, faces)
        if cached is not None:
            self._meshes.forget_mesh(cached[2])
        self._arrays[id(primitive)] = (primitive, source, arrays)
        return arrays


__all__ = ["PYRENDER_DEPTH_SAMPLE", "SpotNoiseRenderer"]
