"""The mesh shading pass: a :class:`MeshScene` and a preset in, linear float32 images out.

Four ways to get the noise onto the surface (``filter``):

* ``analytic``: the spot noise evaluated per fragment with the footprint Σ_P = σ² J Jᵀ, J the
  exact Jacobian from the camera's rays (paper Eqs. 5-6; ``lib/footprint.glsl``), and, past
  the paper, the slope variance the footprint hides added to the specular roughness
  (``slope_variance``; LEAN mapping's idea);
* ``none``: one point sample per pixel (Pavie et al. 2016, the paper's baseline);
* ``mipmap``: what a user would otherwise do: bake albedo and a tangent-space normal map once at
  2048² (analytically filtered at the bake's own texel size), then let the hardware filter them
  (mip chain, trilinear, 16× anisotropic). pyrender's own material path would sample the same
  two textures with trilinear filtering only and through its gamma-and-clamp shader, so the
  textures are sampled here, in the same shader and BRDF as the other modes: the comparison
  then measures filtering and nothing else;
* ``spp=N``: the reference: N passes with the projection jittered by sub-pixel offsets drawn
  from the Gaussian pixel filter (σ = 0.5 pixel), each point-sampling the noise, averaged.
  As N grows this converges to the image the analytic filter approximates in closed form.

A composite texture (a preset with a ``composite`` section) is evaluated per pixel as
``shaders/composite.frag`` evaluates it on a flat texture (``MESH_COMPOSITE``): ``analytic``
gives the joint filter at the pixel's footprint (``hierarchy="layers"``: the paper's per-layer
filter), ``none`` and the reference point-sample the whole composite, ``mipmap`` shades its
bake. A composite with a spot-noise preset layer is shaded from its bake whatever the filter
(a second noise per pixel would need a second set of the engine's uniforms), and its reference
point-samples the mask alone.

GPU objects are made by a :class:`MeshRenderer`, which borrows a :class:`stylize.Renderer`
(its program cache, :meth:`~stylize.Renderer.bind_noise` and a set of GPU resources of its
own) and releases what it made. The plain settings (filters, shades, :class:`Shading`) live in
:mod:`.settings`, which imports no GPU code.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable

import moderngl
import numpy as np

from ..base.errors import StylizeError
from ..engine.model import Preset
from ..engine.noise_defines import noise_defines
from ..engine.renderer import TILE, Renderer
from ..engine.resources import set_uniforms
from .draw_values import DrawValues, composite_needs_bake, is_composite
from .geometry import MeshArrays
from .plane_slopes import STATIONARY_SLOPE_WINDOW, excess_scale, plane_slope_variance_unit
from .results import MeshResult, PassAccumulator, pixel_filter_offsets
from .scene import MeshScene
from .settings import (
    ANISOTROPY,
    BAKE_SIZE,
    MAPPINGS,
    MAX_LIGHTS,
    MESH_FILTERS,
    Shading,
)

_TARGETS = ("lit", "albedo", "normal", "surface", "slope_covariance")


class MeshRenderer(DrawValues):
    """Draws :class:`MeshScene`s with a borrowed :class:`Renderer`; releases what it makes.

    Use as a context manager (or call :meth:`release`) on the renderer's thread. Geometry
    buffers and mipmap bakes are cached for the renderer's lifetime, so ``compare`` renders
    every mode from one upload and one bake.
    """

    def __init__(self, renderer: Renderer, bake_size: int = BAKE_SIZE,
                 bake_budget: int | None = None):
        self.renderer = renderer
        self.bake_size = bake_size
        self.bake_budget = bake_budget
        """Bytes of bakes kept (None: every bake, as one command needs). Each new uv window
        or preset is a new bake, so a long-lived caller (the server) bounds them: the least
        recently used are released beyond the budget, the newest is always kept."""
        self._gpu = renderer.resources()
        self._geometry: dict[int, tuple[MeshArrays, moderngl.Buffer, moderngl.Buffer]] = {}
        self._vaos: dict[tuple[int, int], moderngl.VertexArray] = {}
        self._bakes: OrderedDict[tuple, tuple[Preset, moderngl.Texture, moderngl.Texture]] = (
            OrderedDict())
        self.bake_evictions = 0
        self._textures: dict[int, tuple[np.ndarray, moderngl.Texture]] = {}
        self._plane_slopes: OrderedDict[str, np.ndarray] = OrderedDict()
        self._far_limits: OrderedDict[tuple[str, float], tuple[float, float]] = OrderedDict()
        self._exemplars: dict[str, tuple[moderngl.Texture, moderngl.Texture]] = {}

    def __enter__(self) -> MeshRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Release the geometry, vertex arrays and bakes; idempotent."""
        self._gpu.release()
        self._textures.clear()
        self._exemplars.clear()
        self._vaos.clear()
        self._geometry.clear()
        self._bakes.clear()

    def release_bakes(self) -> None:
        """Release the mipmap bakes (each a pair of ``bake_size``² half-float textures with
        their mip chains), keeping the geometry."""
        for _, albedo, normal in self._bakes.values():
            self._gpu.release_object(albedo)
            self._gpu.release_object(normal)
        self._bakes.clear()

    @property
    def bake_bytes(self) -> int:
        """Bytes the kept bakes hold: two RGBA half-float textures each, with mip chains."""
        return len(self._bakes) * self.bytes_per_bake

    @property
    def bake_count(self) -> int:
        return len(self._bakes)

    @property
    def bytes_per_bake(self) -> int:
        return 2 * (self.bake_size * self.bake_size * 4 * 2) * 4 // 3

    def forget_mesh(self, mesh: MeshArrays) -> None:
        """Release the buffers and vertex arrays made for ``mesh`` (a caller that drops a
        scene, so that a reloaded one does not pile up beside it)."""
        entry = self._geometry.pop(id(mesh), None)
        if entry is None:
            return
        for vao_key in [k for k in self._vaos if k[1] == id(mesh)]:
            self._gpu.release_object(self._vaos.pop(vao_key))
        for buffer in entry[1:]:
            self._gpu.release_object(buffer)

    def material_texture(self, image: np.ndarray) -> moderngl.Texture:
        """A mesh's own (H, W, 4) uint8 texture, made once per array: mipmapped, trilinear,
        anisotropic, repeating (as glTF's default sampler)."""
        key = id(image)
        if key not in self._textures:
            height, width = image.shape[:2]
            texture = self._gpu.texture((width, height), 4, image, dtype="f1")
            texture.build_mipmaps()
            texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            texture.anisotropy = min(ANISOTROPY, self.renderer.max_anisotropy)
            # The array stays referenced so its id cannot be reused by another one.
            self._textures[key] = (image, texture)
        return self._textures[key][1]

    def plane_slopes(self, preset: Preset) -> np.ndarray:
        """(N, 2) noise-space slopes of the preset point-sampled over the plane
        (:data:`~stylize.mesh.plane_slopes.STATIONARY_SLOPE_WINDOW`): the far field's limit,
        measured once per preset (one small render, ~50 ms on llvmpipe) and kept for the 32
        presets used last."""
        return self._plane_slopes_by_key(preset.canonical_json(), preset)

    def _plane_slopes_by_key(self, key: str, preset: Preset) -> np.ndarray:
        if key not in self._plane_slopes:
            side, spacing = STATIONARY_SLOPE_WINDOW
            # Noise space p = uv f; the window starts off the cell corners.
            start = 0.5 * spacing / preset.frequency
            end = start + side * spacing / preset.frequency
            texture = self.renderer.render_texture(preset, (side, side), (start, start, end, end),
                                                   filter="none")
            slopes = np.stack([texture.dhdu, texture.dhdv], axis=-1).reshape(-1, 2)
            self._plane_slopes[key] = (slopes / preset.frequency).astype(np.float64)
            while len(self._plane_slopes) > 32:
                self._plane_slopes.popitem(last=False)
        self._plane_slopes.move_to_end(key)
        return self._plane_slopes[key]

    def far_limits(self, preset: Preset, base: float) -> tuple[float, float]:
        """(the plane's slope variance per unit intensity, the excess scale) for the base
        roughness ``base`` in noise units (:func:`~stylize.mesh.plane_slopes.excess_scale`), kept
        for the 64 (preset, base) pairs used last: ~30 ms of numpy each."""
        key = (preset.canonical_json(), float(base))
        if key not in self._far_limits:
            slopes = self._plane_slopes_by_key(key[0], preset)
            self._far_limits[key] = (plane_slope_variance_unit(preset, slopes),
                                     excess_scale(preset, slopes, base))
            while len(self._far_limits) > 64:
                self._far_limits.popitem(last=False)
        self._far_limits.move_to_end(key)
        return self._far_limits[key]

    def forget_texture(self, image: np.ndarray) -> None:
        entry = self._textures.pop(id(image), None)
        if entry is not None:
            self._gpu.release_object(entry[1])

    def _trim_bakes(self) -> None:
        if self.bake_budget is None:
            return
        while len(self._bakes) > 1 and self.bake_bytes > self.bake_budget:
            _, (_, albedo, normal) = self._bakes.popitem(last=False)
            self._gpu.release_object(albedo)
            self._gpu.release_object(normal)
            self.bake_evictions += 1

    # -- resources ------------------------------------------------------------------------
    def _program(self, mode: str, shading: Shading, hierarchy: str | None = None
                 ) -> moderngl.Program:
        """The mesh program; ``hierarchy`` (``joint`` or ``layers``) compiles a composite's
        per-pixel evaluation in (point sampled, as the noise is, outside ``analytic``)."""
        defines = noise_defines("analytic" if mode == "analytic" else "none")
        moments = mode == "analytic" and shading.slope_variance
        defines["LCSN_MOMENTS"] = int(moments)
        defines["LCSN_SPOT_PAIRS"] = int(moments and shading.slope_pairs)
        # One Gaussian lobe needs no fourth moments (5 to 7 % of the slope-variance time).
        defines["LCSN_LOBE_SHARE"] = int(moments and shading.slope_lobe == "two-part")
        defines["MESH_BAKED"] = int(mode == "mipmap")
        defines["MESH_MAX_LIGHTS"] = MAX_LIGHTS
        defines["MESH_MAPPING"] = MAPPINGS.index(shading.mapping)
        if hierarchy is not None and mode != "mipmap":
            defines["MESH_COMPOSITE"] = 1
            defines["COMPOSITE_JOINT"] = int(mode == "analytic" and hierarchy == "joint")
        return self.renderer.program("mesh.vert", "mesh.frag", defines)

    def exemplar_textures(self, name: str) -> tuple[moderngl.Texture, moderngl.Texture]:
        """A bundled exemplar's Gaussianized image and inverse tables on the GPU
        (``composite_render.upload_exemplar``), made once per renderer."""
        if name not in self._exemplars:
            from ..engine import byexample
            from ..engine.composite_render import upload_exemplar

            self._exemplars[name] = upload_exemplar(self._gpu, byexample.bundled_tables(name))
        return self._exemplars[name]

    def _vao(self, program: moderngl.Program, mesh: MeshArrays) -> moderngl.VertexArray:
        key = id(mesh)
        if key not in self._geometry:
            vbo = self._gpu.buffer(mesh.interleaved())
            ibo = self._gpu.buffer(np.ascontiguousarray(mesh.indices, np.uint32))
            # Keep `mesh` referenced so its id cannot be reused by another array set.
            self._geometry[key] = (mesh, vbo, ibo)
        _, vbo, ibo = self._geometry[key]
        vao_key = (id(program), key)
        if vao_key not in self._vaos:
            self._vaos[vao_key] = self._gpu.vertex_array(
                program, [(vbo, "3f 3f 4f 2f", "in_position", "in_normal", "in_tangent",
                           "in_uv")], index_buffer=ibo, index_element_size=4)
        return self._vaos[vao_key]

    def bake(self, preset: Preset, window: tuple[float, float, float, float], bump: float
             ) -> tuple[moderngl.Texture, moderngl.Texture]:
        """Albedo and tangent-space normal textures of the noise over the uv ``window``.

        Rendered by :meth:`Renderer.render_texture` with the analytic filter at the bake's
        own texel size (a bake a user would make), stored as linear half floats (no 8-bit
        quantisation: the best case for mipmapping), with a full mip chain, trilinear
        minification and 16× anisotropic filtering, clamped at the edges.
        """
        key = (id(preset), window, bump, self.bake_size)
        if key not in self._bakes:
            size = (self.bake_size, self.bake_size)
            if is_composite(preset):
                from ..engine.composite_render import render_composite

                flat = render_composite(self.renderer, preset, size, window)
            else:
                flat = self.renderer.render_texture(preset, size=size, uv=window)
            normals = flat.normals(bump)
            textures = []
            for rgb in (flat.albedo, normals):
                rgba = np.dstack([rgb, np.ones(rgb.shape[:2], np.float32)]).astype(np.float16)
                texture = self._gpu.texture(size, 4, rgba, dtype="f2", clamp=True)
                texture.build_mipmaps()
                texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
                texture.anisotropy = min(ANISOTROPY, self.renderer.max_anisotropy)
                textures.append(texture)
            # The preset stays referenced so its id cannot be reused by another one.
            self._bakes[key] = (preset, *textures)
            self._trim_bakes()
        self._bakes.move_to_end(key)
        _, albedo, normal = self._bakes[key]
        return albedo, normal

    # -- drawing --------------------------------------------------------------------------
    def render(
        self,
        scene: MeshScene,
        preset: Preset,
        size: tuple[int, int],
        filter: str = "analytic",
        spp: int | None = None,
        shading: Shading | None = None,
        progress: Callable[[int, int], None] | None = None,
        offsets: np.ndarray | None = None,
        pixel_offset: tuple[float, float] | None = None,
        hierarchy: str = "joint",
    ) -> MeshResult:
        """Render ``scene`` at ``size`` = (W, H); ``spp`` renders the reference instead.

        ``filter`` is ignored by the reference (it point-samples by definition). ``offsets``
        ((N, 2) pixels) renders the reference with those sub-pixel samples instead of
        :func:`pixel_filter_offsets` (``compare`` renders one sample set in two halves).
        ``pixel_offset`` (pixels, GL's +y up) moves the one sample of a filtered render off
        the pixel centre, the footprint with it (to sample where another renderer does).
        ``hierarchy`` is how ``analytic`` filters a composite (``composite_render``'s):
        ``joint`` (the default) or ``layers``, the paper's.
        """
        shading = shading or Shading(bump=preset.bump)
        shading.validate()
        if filter not in MESH_FILTERS:
            raise StylizeError(f"filter: {filter!r} is not one of {', '.join(MESH_FILTERS)}")
        from ..engine.composite_render import HIERARCHIES

        if hierarchy not in HIERARCHIES:
            raise StylizeError(f"hierarchy: {hierarchy!r} is not one of "
                               f"{', '.join(HIERARCHIES)}")
        mode = "reference" if spp is not None or offsets is not None else filter
        if mode in ("analytic", "none") and composite_needs_bake(preset):
            # A spot-noise preset layer is another noise, with its own kernel and engine
            # uniforms, which this pass does not evaluate per pixel: the composite is baked by
            # its own joint filter and mip-mapped (its reference point-samples the mask).
            mode = "mipmap"
        if offsets is None:
            offsets = (pixel_filter_offsets(spp) if spp is not None
                       else np.array([pixel_offset or (0.0, 0.0)], float))
        if shading.mapping != "uv" and (mode == "mipmap" or any(
                is_composite(preset if draw.preset is None else draw.preset)
                for draw in scene.mesh_draws())):
            raise StylizeError(f"mapping {shading.mapping}: the mipmap bake and composite "
                               f"textures are laid by the UVs (use mapping uv, or filter "
                               f"analytic or none with a noise preset)")
        start = time.perf_counter()
        # Composites drawn per pixel (a draw's own preset may be one) compile the layers in.
        per_pixel = any(is_composite(p) and not composite_needs_bake(p) for p in
                        [preset if draw.preset is None else draw.preset
                         for draw in scene.mesh_draws()])
        program = self._program(mode, shading, hierarchy if per_pixel else None)
        unit = shading.mapping_unit or scene.bounding_radius()
        draws = [(self._vao(program, draw.mesh),
                  self.draw_values(draw, preset, mode, shading, unit))
                 for draw in scene.mesh_draws()]
        self._bind(program, scene, size, shading)
        if len(draws) == 1:
            self.bind_draw(program, draws[0][1])
        width, height = size
        clip_from_world, _ = scene.view(size)
        sums = PassAccumulator(width, height)
        tiles = [(x, y) for y in range(0, height, TILE) for x in range(0, width, TILE)]
        total = len(tiles) * len(offsets)
        # A renderer shared with an event loop (the server's) waits for each tile with
        # Python's GIL released (stylize.server.rendering).
        wait = getattr(self.renderer, "wait_for_gpu", None)
        with self.renderer.resources() as scope, self.renderer.depth_test():
            fbo = scope.framebuffer([scope.texture(size) for _ in _TARGETS],
                                    scope.depth_renderbuffer(size))
            fbo.use()
            fbo.viewport = (0, 0, width, height)
            for index, (ox, oy) in enumerate(offsets):
                # Shift NDC by (2 ox / W, 2 oy / H): x_clip += (2 ox / W) w_clip.
                jitter = np.eye(4)
                jitter[0, 3], jitter[1, 3] = 2.0 * ox / width, 2.0 * oy / height
                set_uniforms(program, {"u_clip_from_world": jitter @ clip_from_world})
                fbo.scissor = None
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                for done, (x, y) in enumerate(tiles, start=1):
                    # Scissored tiles bound one draw's duration (GPU watchdogs); the
                    # derivatives, hence every value, are those of one full-frame draw.
                    fbo.scissor = (x, y, min(TILE, width - x), min(TILE, height - y))
                    for (vao, values), draw in zip(draws, scene.mesh_draws(), strict=True):
                        if len(draws) > 1:
                            self.bind_draw(program, values)
                        self.renderer.cull_back_faces(not draw.double_sided)
                        vao.render(moderngl.TRIANGLES)
                    self.renderer.cull_back_faces(False)
                    if wait is not None:
                        wait()
                    if progress:
                        progress(index * len(tiles) + done, total)
                sums.add([_read(fbo, i, size) for i in range(len(_TARGETS))])
            fbo.scissor = None
            self.renderer.check_error("mesh render")
        return sums.result(mode, len(offsets), time.perf_counter() - start)

    def _bind(self, program, scene: MeshScene, size, shading: Shading) -> None:
        """The uniforms every draw of a render shares: the view, the lights, the material."""
        _, eye = scene.view(size)
        forward, step_x, step_y = scene.rays(size)
        lights = scene.lights()
        if len(lights) > MAX_LIGHTS:
            raise StylizeError(f"the scene has {len(lights)} lights; the mesh pass shades "
                               f"with {MAX_LIGHTS} at most")
        position = np.zeros((MAX_LIGHTS, 4))
        color = np.zeros((MAX_LIGHTS, 3))
        axis = np.zeros((MAX_LIGHTS, 3))
        cone = np.zeros((MAX_LIGHTS, 3))
        for i, light in enumerate(lights):
            position[i] = (*light.vector, 0.0 if light.kind == "directional" else 1.0)
            color[i], axis[i] = light.color, light.axis
            cone[i] = (*light.cone, light.range)
        ambient = scene.ambient if scene.ambient is not None else (shading.ambient,) * 3
        set_uniforms(program, {
            "u_forward": tuple(forward),
            "u_ray_step_x": tuple(step_x),
            "u_ray_step_y": tuple(step_y),
            "u_orthographic": int(scene.orthographic(size)),
            "u_uv_scale": shading.uv_scale,
            "u_triplanar_sharpness": shading.triplanar_sharpness,
            "u_eye": tuple(eye),
            "u_light_count": len(lights),
            "u_light_position": position.astype(np.float32).tobytes(),
            "u_light_color": color.astype(np.float32).tobytes(),
            "u_light_axis": axis.astype(np.float32).tobytes(),
            "u_light_cone": cone.astype(np.float32).tobytes(),
            "u_ambient": tuple(float(a) for a in ambient),
            "u_specular": shading.specular,
            "u_slope_variance": int(shading.slope_variance),
            "u_two_part_lobe": int(shading.slope_lobe == "two-part"),
        })

def _read(fbo: moderngl.Framebuffer, attachment: int, size) -> np.ndarray:
    """(H, W, 4) float32 of one colour attachment, row 0 at the top of the image (GL's row 0
    is the bottom, gl_FragCoord.y = 0.5, so the rows are flipped)."""
    width, height = size
    data = fbo.read(components=4, attachment=attachment, dtype="f4")
    return np.frombuffer(data, np.float32).reshape(height, width, 4)[::-1]


__all__ = ["MeshRenderer", "MeshResult", "pixel_filter_offsets"]
