"""A drop-in for ``pyrender.OffscreenRenderer``: a pyrender scene in, ``(color, depth)`` out,
shaded with filtered spot noise by the mesh pass::

    from stylize.mesh import SpotNoiseRenderer

    with SpotNoiseRenderer(640, 480) as r:
        color, depth = r.render(scene, preset="hive", presets={"floor": "weave"})

The pyrender scene is only read (plain Python objects): mesh nodes and their poses, each
primitive's positions, normals, ``texcoord_0`` and indices (instanced ``poses`` too), its
material's ``baseColorFactor`` and ``baseColorTexture`` (which tint the noise albedo; the
texture at the mesh's own uv), ``roughnessFactor`` (Beckmann α = roughness², pyrender's
``alpha_roughness``), ``metallicFactor``, ``emissiveFactor`` with ``emissiveTexture``,
``occlusionTexture`` (of the ambient light) and ``normalTexture``, the main camera
(perspective or orthographic), the directional, point and spot lights, ``ambient_light`` and
``bg_color``.
Everything is drawn by :class:`~stylize.mesh.shading.MeshRenderer` on the context of a
:class:`stylize.Renderer`; pyrender never makes one (see :mod:`stylize.mesh.scene` for why).

What the arrays mean, as pyrender's: ``color`` is (H, W, 3) uint8, (H, W, 4) with
``RenderFlags.RGBA`` (alpha: coverage over the background's alpha), float32 linear light with
:data:`LINEAR_FLOAT`; ``depth`` is (H, W) float32, the eye-space distance along the viewing
axis, 0 where nothing is drawn. The colour is sRGB-encoded (pyrender applies a 1/2.2 power
instead) and the background is ``bg_color`` as given, composited in linear light at
silhouettes. As pyrender does, back faces of single-sided materials (glTF's ``doubleSided``
false, pyrender's default) are culled unless ``RenderFlags.SKIP_CULL_FACES`` is given.
"""

from __future__ import annotations

import numpy as np

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..engine.renderer import Renderer
from ..io.images import srgb_decode, srgb_encode
from .geometry import MeshArrays
from .scene import (
    MeshDraw,
    MeshScene,
    material_draws,
    primitive_arrays,
    texture_rows,
)
from .settings import BAKE_SIZE, MAPPINGS, MESH_FILTERS, SHADES, SHADING_RANGES, Shading
from .shading import MeshRenderer

PYRENDER_DEPTH_SAMPLE = (0.125, -0.375)
"""Where in its pixel pyrender's depth (and so its coverage) is sampled, in pixels right and
down of the centre, as measured on Mesa llvmpipe: ``OffscreenRenderer`` draws into a 4×
multisampled framebuffer and the blit that resolves it keeps one depth sample, not the centre.
Its colour averages the four samples; ``render(pixel_offset=PYRENDER_DEPTH_SAMPLE)`` gives the
same coverage and depth as pyrender's, pixel for pixel."""

# pyrender.constants.RenderFlags values, so that reading flags needs no pyrender import.
_DEPTH_ONLY = 1
_SKIP_CULL_FACES = 1024
_RGBA = 2048
_FLAT = 4096

LINEAR_FLOAT = 1 << 20
"""A flag of stylize's own, above every ``pyrender.RenderFlags`` bit: ``color`` comes back as
float32 linear light (the shading before the sRGB encoding and the 8-bit rounding; with
``RGBA``, alpha as a float too), for compositing or for writing EXR."""


class SpotNoiseRenderer:
    """pyrender's ``OffscreenRenderer(viewport_width, viewport_height)``, drawing with the
    spot-noise mesh pass. ``renderer`` borrows a :class:`stylize.Renderer` (and its context)
    instead of making one. Use from one thread; :meth:`delete` (or ``with``) releases it.

    Example:

    >>> from stylize.mesh import SpotNoiseRenderer
    >>> from stylize.mesh.scene import load_scene
    >>> scene = load_scene("sphere").scene  # a pyrender.Scene: a sphere, a camera, a light
    >>> with SpotNoiseRenderer(16, 16, renderer=renderer) as spot:
    ...     color, depth = spot.render(scene, preset="hive")
    >>> color.shape, color.dtype, float(depth[0, 0]), bool(depth[8, 8] > 0)  # sky, sphere
    ((16, 16, 3), dtype('uint8'), 0.0, True)
    """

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
               flags: int | None = None, pixel_offset: tuple[float, float] = (0.0, 0.0),
               mapping: str = "uv"):
        """``(color, depth)`` of the pyrender ``scene``, or ``depth`` alone with
        ``RenderFlags.DEPTH_ONLY``; ``RenderFlags.FLAT`` shows the unlit albedo.

        ``flags`` also takes ``RGBA``, ``SKIP_CULL_FACES`` and :data:`LINEAR_FLOAT`.
        ``preset`` (a bundled name, a preset dict or a :class:`Preset`) shades every mesh node
        that ``presets`` does not name; ``presets`` maps node names (or nodes) to presets.
        ``filter`` is the mesh pass's (analytic, none, mipmap), ``shade`` lit, albedo or
        normals (world normals as 0.5 + 0.5 n), ``uv_scale`` multiplies every UV.
        ``mapping`` lays the noise by the UVs (``uv``) or by projections of each node's
        object space (``triplanar``, ``object``; noise coordinates per bounding-sphere radius
        of the scene's meshes, times ``uv_scale``).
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
                               draws=self._draws(scene, overrides,
                                                 cull=not flags & _SKIP_CULL_FACES),
                               ambient=tuple(np.asarray(scene.ambient_light, float)[:3]))
        low, high = SHADING_RANGES["uv_scale"]
        if not low <= float(uv_scale) <= high:
            raise StylizeError(f"uv_scale: {uv_scale:g} is out of range ({low:g} to {high:g})")
        if mapping not in MAPPINGS:
            raise StylizeError(f"mapping: {mapping!r} is not one of {', '.join(MAPPINGS)}")
        shading = Shading(bump=default.bump, uv_scale=float(uv_scale), mapping=mapping)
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
        return self._color(result, scene.bg_color, shade, flags & _RGBA, (height, width),
                           linear=bool(flags & LINEAR_FLOAT)), depth

    def _color(self, result, bg_color, shade: str, rgba: bool, shape, *, linear: bool = False
               ) -> np.ndarray:
        background = np.asarray(bg_color, float)
        background = np.concatenate([background, np.ones(4)])[:4]
        coverage = (np.zeros(shape, np.float32) if result is None
                    else result.coverage)[..., None]
        alpha = coverage + (1.0 - coverage) * background[3]
        if shade == "normals":
            # Normals are data: 0.5 + 0.5 n stored as it is, over the background as given.
            normal = 0.0 if result is None else 0.5 + 0.5 * result.normal
            rgb = normal * coverage + background[:3] * (1.0 - coverage)
        else:
            # bg_color is a display value (pyrender clears with it as it is): composite in
            # linear light, then encode, so the background comes back as given.
            behind = srgb_decode(np.clip(background[:3], 0.0, 1.0).astype(np.float32))
            rgb = (np.broadcast_to(behind, (*shape, 3)) if result is None
                   else result.image(shade, background=behind))
            if not linear:
                rgb = srgb_encode(rgb)
        if linear:
            # The shading as computed: not clipped, not rounded.
            return np.dstack([rgb, alpha] if rgba else [rgb]).astype(np.float32)
        channels = [np.clip(rgb, 0.0, 1.0)] + ([alpha] if rgba else [])
        return np.round(np.dstack(channels) * 255.0).astype(np.uint8)

    def _preset(self, source) -> Preset:
        """One Preset object per source (the mipmap bakes are kept by preset object)."""
        if isinstance(source, Preset):
            return source
        import json

        from .jobs import mesh_preset

        key = json.dumps(source, sort_keys=True) if isinstance(source, dict) else source
        if key not in self._presets:
            self._presets[key] = mesh_preset(source)
        return self._presets[key]

    def _draws(self, scene, overrides: dict, cull: bool = True) -> list[MeshDraw]:
        return material_draws(scene, overrides, cull=cull, arrays=self._primitive_arrays,
                              image=self._texture_rows)

    def _texture_rows(self, texture) -> np.ndarray | None:
        """:func:`~stylize.mesh.scene.texture_rows` of a pyrender Texture, made once per
        texture source."""
        source = getattr(texture, "source", None)
        if source is None:
            return None
        cached = self._images.get(id(texture))
        if cached is not None and cached[1] is source:
            return cached[2]
        image = texture_rows(texture)
        if cached is not None:
            self._meshes.forget_texture(cached[2])
        self._images[id(texture)] = (texture, source, image)
        return image

    def _primitive_arrays(self, primitive) -> MeshArrays | None:
        """:func:`primitive_arrays`, made once per primitive and its arrays."""
        source = (primitive.positions, primitive.normals, primitive.texcoord_0,
                  primitive.indices)
        cached = self._arrays.get(id(primitive))
        if cached is not None and all(a is b for a, b in zip(cached[1], source, strict=True)):
            return cached[2]
        arrays = primitive_arrays(primitive)
        if cached is not None:
            self._meshes.forget_mesh(cached[2])
        self._arrays[id(primitive)] = (primitive, source, arrays)
        return arrays


__all__ = ["LINEAR_FLOAT", "PYRENDER_DEPTH_SAMPLE", "SpotNoiseRenderer"]
