"""The one object that owns GPU resources: contexts, programs, textures, framebuffers.

Scene and parameter descriptions (:mod:`stylize.engine.model`,
:mod:`stylize.engine.control_maps`) are plain Python; a :class:`Renderer` turns them into
pixels and releases everything it made, explicitly or as a context manager::

    with Renderer() as renderer:
        result = renderer.render_texture(load_preset("hive"), size=(256, 256))
        result.albedo  # (256, 256, 3) float32, linear
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import moderngl
import numpy as np

from ..base.errors import StylizeError
from . import gl
from .control_maps import ControlMaps, control_transform
from .glsl import ShaderSource, load_shader
from .kernel_pack import KernelPack, pack_kernel
from .model import MAX_GAUSSIANS, Preset
from .noise_defines import noise_defines
from .resources import GpuResources, set_uniforms
from .texture_result import TextureResult
from .thinning import rank_tile, tile_offset

TILE = 1024
"""Tile side in pixels: bounds one draw call's duration (GPU watchdogs) and reports progress."""
THINNING_BINDING = 0
"""Uniform-block binding point of the even-thinning rank tile (``LcsnThinningRanks``); no
other block is bound anywhere."""


class ShaderCompileError(StylizeError):
    """A GLSL program failed to compile or link; the log names the file and line."""


def bind_view(program: moderngl.Program, preset: Preset, size: tuple[int, int],
              uv: tuple[float, float, float, float]) -> None:
    """The pixel-to-noise mapping of ``texture.frag`` (and of every full-image draw that
    shares its layout): pixel (c, r) at uv = origin + (c+½, r+½) · per-pixel step, p = f uv.
    """
    u0, v0, u1, v1 = uv
    width, height = size
    set_uniforms(program, {
        "u_uv_origin": (u0, v0),
        "u_uv_per_pixel": ((u1 - u0) / width, (v1 - v0) / height),
        "u_frequency": preset.frequency,
    })


def _padded(rows: np.ndarray, width: int) -> bytes:
    out = np.zeros((MAX_GAUSSIANS, width), dtype=np.float32)
    out[: rows.shape[0]] = rows.reshape(rows.shape[0], -1)
    return out.tobytes()


def _read_tile(fbo: moderngl.Framebuffer, attachment: int, w: int, h: int) -> np.ndarray:
    # A function, so the read-back bytes are freed as soon as the caller has copied them.
    data = fbo.read(viewport=(0, 0, w, h), components=4, attachment=attachment, dtype="f4")
    return np.frombuffer(data, np.float32).reshape(h, w, 4)


class Renderer:
    """Owns a GL context (its own EGL one, on EGL device number ``device`` when given, or
    ``ctx`` borrowed from the caller), every program, and through
    :class:`~stylize.engine.resources.GpuResources` every texture, framebuffer, buffer and vertex
    array made on it. Use from the thread that made it.

    Passes that keep GPU objects between draws (meshes, live frames, the benchmark, the
    server's caches) ask :meth:`resources` for a set of their own and never call the
    context's factories themselves.

    Example:

    >>> from stylize import Renderer, load_preset
    >>> with Renderer(ctx=renderer.ctx) as borrowing:  # Renderer(): a context of its own
    ...     result = borrowing.render_texture(load_preset("hive"), size=(16, 8))
    >>> result.albedo.shape, result.height.shape, result.albedo.dtype
    ((8, 16, 3), (8, 16), dtype('float32'))
    """

    def __init__(self, ctx: moderngl.Context | None = None, device: int | None = None):
        self._owns_context = ctx is None
        self.ctx = ctx if ctx is not None else gl.create_context(device)
        self._programs: dict[tuple, moderngl.Program] = {}
        self._released = False
        self._sets: list[GpuResources] = []
        self._own = self.resources()
        self._vaos: dict[int, moderngl.VertexArray] = {}
        self._neutral: tuple[moderngl.Texture, moderngl.Texture] | None = None
        self._thinning_ranks: moderngl.Buffer | None = None
        self._idle = self._own.framebuffer([self._own.renderbuffer((1, 1))])

    # -- lifetime -------------------------------------------------------------------------
    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Free every GPU object this renderer made, then its context if it owns one."""
        if self._released:
            return
        self._released = True
        bound = self.ctx.fbo
        theirs = bound is not None and not any(s.made(bound) for s in self._sets)
        for resources in reversed([s for s in self._sets if s is not self._own]):
            resources.release()
        self._own.release()
        for program in self._programs.values():
            program.release()
        self._vaos.clear()
        self._programs.clear()
        if self._owns_context:
            gl.collect(self.ctx)
            self.ctx.release()
        else:
            # A borrowed context stays in use: leave it bound to the caller's framebuffer, or
            # to framebuffer 0 (always a valid name) when the bound one was ours.
            (bound if theirs else self.ctx.detect_framebuffer(0)).use()

    @property
    def info(self) -> dict[str, str]:
        return gl.context_info(self.ctx)

    # -- GPU objects ----------------------------------------------------------------------
    def resources(self) -> GpuResources:
        """A new, empty set of GPU objects on this context: keep it for objects that live
        between draws, or use it as a context manager for a draw's temporary ones."""
        if self._released:
            raise StylizeError("this Renderer was released")
        resources = GpuResources(self)
        self._sets.append(resources)
        return resources

    def _forget(self, resources: GpuResources) -> None:
        if resources in self._sets:
            self._sets.remove(resources)

    def unbind(self) -> None:
        """Bind a 1x1 framebuffer of the renderer's own.

        A standalone context has no default framebuffer, and moderngl re-binds the last bound
        one when it creates the next: if that one was deleted, GL reports INVALID_OPERATION.
        Every release of a framebuffer binds this one first, so the binding stays valid.
        """
        self._idle.use()

    @property
    def bound_framebuffer(self) -> moderngl.Framebuffer | None:
        """The framebuffer bound now, as moderngl records it (None before any binding)."""
        return self.ctx.fbo

    @contextmanager
    def depth_test(self):
        """Depth testing on inside the ``with`` block, off again after it."""
        self.ctx.enable(moderngl.DEPTH_TEST)
        try:
            yield
        finally:
            self.ctx.disable(moderngl.DEPTH_TEST)

    def cull_back_faces(self, cull: bool) -> None:
        """Back faces (clockwise in window space, GL's default front being counter-clockwise)
        culled or drawn from now on; off is the context's default, which every pass but a
        single-sided material's expects."""
        if cull:
            self.ctx.enable(moderngl.CULL_FACE)
        else:
            self.ctx.disable(moderngl.CULL_FACE)

    def timer_query(self) -> moderngl.Query:
        """A GL_TIME_ELAPSED query. moderngl 5.13's queries have no ``release``: each lives
        until the context goes, so make one per timer, not per draw."""
        return self.ctx.query(time=True)

    def finish(self) -> None:
        """Wait until the GPU has done everything submitted so far."""
        self.ctx.finish()

    @property
    def max_anisotropy(self) -> float:
        return float(self.ctx.max_anisotropy)

    # -- programs -------------------------------------------------------------------------
    def program(self, vertex: str, fragment: str, defines: dict | None = None):
        """A cached program from two entry points in ``shaders/`` with ``defines``."""
        key = (vertex, fragment, tuple(sorted((defines or {}).items())))
        if key not in self._programs:
            vs = load_shader(vertex, defines)
            fs = load_shader(fragment, defines)
            self._programs[key] = self._build(vs, fs)
        return self._programs[key]

    def _build(self, vs: ShaderSource, fs: ShaderSource) -> moderngl.Program:
        try:
            return self.ctx.program(vertex_shader=vs.text, fragment_shader=fs.text)
        except moderngl.Error as exc:
            message = str(exc)
            source = fs if "fragment" in message.lower() else vs
            raise ShaderCompileError(source.translate_log(message)) from None

    def fullscreen(self, program: moderngl.Program) -> moderngl.VertexArray:
        """The attribute-less vertex array that draws ``program`` over the whole viewport
        (``fullscreen.vert``: one triangle, three vertices)."""
        key = id(program)
        if key not in self._vaos:
            self._vaos[key] = self._own.vertex_array(program)
        return self._vaos[key]

    def check_error(self, where: str) -> None:
        error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error after {where}: {error}")

    # -- noise uniforms -------------------------------------------------------------------
    def bind_noise(
        self,
        program: moderngl.Program,
        preset: Preset,
        controls: ControlMaps | None = None,
        control_from_noise: tuple[float, float, float, float] = (1.0, 1.0, 0.0, 0.0),
        pack: KernelPack | None = None,
        texture_units: tuple[int, int] = (0, 1),
        scope: GpuResources | None = None,
    ) -> None:
        """Set every ``lcsn.glsl`` uniform of ``program`` and bind the control textures.

        The textures of ``controls`` are made in ``scope`` (the caller's draw scope, which
        releases them after drawing); without control maps, neutral 1x1 maps are bound.
        The rank tile of even thinning is a uniform block, bound whatever the preset's
        ``thinning`` (an active block must have a buffer), and takes no texture unit.
        """
        pack = pack or pack_kernel(preset)
        scale_max = preset.scale * 2.0**preset.scale_randomness
        flags = 0
        if controls is not None and controls.present():
            if scope is None:
                raise ValueError("bind_noise: control maps need a scope for their textures")
            controls.validate()
            flags = controls.flags()
            scale_max *= controls.max_scale()
            params, color = controls.packed()
            height, width = params.shape[:2]
            textures = tuple(scope.texture((width, height), 4, array, filter=moderngl.NEAREST)
                             for array in (params, color))
        else:
            textures = self._neutral_textures()
        values = {
            "u_gaussian_count": pack.count,
            "u_impulses_per_cell": preset.impulses_per_cell,
            "u_seed_base": pack.seed_base,
            "u_density": preset.density,
            "u_jitter": preset.jitter,
            "u_weight_range": preset.weights,
            "u_rotation": preset.rotation,
            "u_rotation_mirror": int(preset.rotation_mode == "mirror"),
            "u_rotation_randomness": preset.rotation_randomness,
            "u_thinning_even": int(preset.thinning == "even"),
            "u_thinning_offset": tile_offset(pack.seed_base),
            "u_scale": preset.scale,
            "u_scale_randomness": preset.scale_randomness,
            "u_background": preset.background,
            "u_kernel_reach": pack.kernel_reach,
            "u_scale_max": scale_max,
            "u_footprint_limit": pack.footprint_limit,
            "u_kernel_variance": pack.kernel_variance,
            "u_mean_height_unit": pack.mean_height_unit,
            "u_mean_albedo_unit": tuple(pack.mean_albedo_unit),
            "u_mean_weight": pack.mean_weight,
            "u_scale_square_factor": pack.scale_square_factor,
            "u_control_flags": flags,
            "u_control_from_noise": control_from_noise,
            "t_control_params": texture_units[0],
            "t_control_color": texture_units[1],
        }
        values.update({
            "u_gauss_mean_amp": _padded(pack.mean_amp, 4),
            "u_gauss_cov": _padded(pack.cov, 4),
            "u_gauss_inv": _padded(pack.inv, 4),
            "u_gauss_color": _padded(pack.color, 4),
            "u_pavie_inverse": _padded(pack.pavie_inverse, 9),
        })
        set_uniforms(program, values)
        for unit, texture in zip(texture_units, textures, strict=True):
            texture.use(unit)
        if "LcsnThinningRanks" in program:
            program["LcsnThinningRanks"].binding = THINNING_BINDING
            self._thinning_rank_buffer().bind_to_uniform_block(THINNING_BINDING)

    def _thinning_rank_buffer(self) -> moderngl.Buffer:
        """The ranks as little-endian uint16, two per uint of the block (8 KiB, under the
        16 KiB every GL guarantees for a uniform block)."""
        if self._thinning_ranks is None:
            self._thinning_ranks = self._own.buffer(rank_tile().astype("<u2"))
        return self._thinning_ranks

    def _neutral_textures(self) -> tuple[moderngl.Texture, moderngl.Texture]:
        if self._neutral is None:
            params, color = ControlMaps().packed()
            self._neutral = tuple(self._own.texture((1, 1), 4, array, filter=moderngl.NEAREST)
                                  for array in (params, color))
        return self._neutral

    # -- flat textures --------------------------------------------------------------------
    def render_texture(
        self,
        preset: Preset,
        size: tuple[int, int] = (1024, 1024),
        uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
        filter: str = "analytic",
        controls: ControlMaps | None = None,
        parameterization: str = "covariance",
        culling: bool = True,
        count: bool = False,
        progress: Callable[[int, int], None] | None = None,
        slopes: bool = True,
    ) -> TextureResult:
        """Render the noise over the uv window ``uv = (U0, V0, U1, V1)`` at ``size = (W, H)``.

        Pixel (c, r) is centred at u = U0 + (c+½)(U1-U0)/W, v = V0 + (r+½)(V1-V0)/H. Control
        maps, if any, cover the same window (row 0 at V0). ``slopes=False`` leaves dhdu and dhdv
        zero and skips their arithmetic.

        Holds the whole image (56 bytes a pixel at its peak); :meth:`render_texture_bands`
        gives the same pixels a band of rows at a time.
        """
        bands = self.render_texture_bands(
            preset, size, uv, filter=filter, controls=controls,
            parameterization=parameterization, culling=culling, count=count,
            progress=progress, slopes=slopes, band_rows=size[1])
        ((_, result),) = bands
        return result

    def render_texture_bands(
        self,
        preset: Preset,
        size: tuple[int, int],
        uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
        *,
        band_rows: int,
        filter: str = "analytic",
        controls: ControlMaps | None = None,
        parameterization: str = "covariance",
        culling: bool = True,
        count: bool = False,
        progress: Callable[[int, int], None] | None = None,
        slopes: bool = True,
    ) -> Iterator[tuple[int, TextureResult]]:
        """The render of :meth:`render_texture`, ``band_rows`` rows at a time, top to bottom:
        yields ``(y, band)`` with ``band`` the rows y to y + band_rows (fewer in the last).

        Each pixel's value depends on its position alone, not on the band or tile it was
        drawn in, so the bands stacked equal :meth:`render_texture` bit for bit, and only
        one band is held at a time. The noise uniforms are bound once: draw nothing else on
        this renderer until the iteration ends (or ``close()`` it to stop early).
        """
        width, height = size
        if band_rows < 1:
            raise ValueError(f"band_rows must be at least 1, not {band_rows}")
        program = self.program(
            "fullscreen.vert", "texture.frag",
            noise_defines(filter, parameterization, culling, count, slopes,
                          controls=controls is not None and bool(controls.present())),
        )
        vao = self.fullscreen(program)
        bands = range(0, height, band_rows)
        total = sum(len(range(0, min(band_rows, height - y0), TILE)) for y0 in bands) * len(
            range(0, width, TILE))
        tile_w, tile_h = min(TILE, width), min(TILE, band_rows, height)
        done = 0
        with self.resources() as scope:
            self.bind_noise(program, preset, controls, control_transform(uv, preset.frequency),
                            scope=scope)
            bind_view(program, preset, size, uv)
            fbo = scope.framebuffer([scope.texture((tile_w, tile_h)) for _ in range(2)])
            for y0 in bands:
                rows = min(band_rows, height - y0)
                out0 = np.empty((rows, width, 4), dtype=np.float32)
                out1 = np.empty((rows, width, 4), dtype=np.float32)
                fbo.use()
                for y in range(0, rows, TILE):
                    for x in range(0, width, TILE):
                        w, h = min(TILE, width - x), min(TILE, rows - y)
                        fbo.viewport = (0, 0, w, h)
                        program["u_tile_origin"].value = (x, y0 + y)
                        vao.render(moderngl.TRIANGLES, vertices=3)
                        out0[y : y + h, x : x + w] = _read_tile(fbo, 0, w, h)
                        out1[y : y + h, x : x + w] = _read_tile(fbo, 1, w, h)
                        done += 1
                        if progress:
                            progress(done, total)
                self.check_error("render_texture")
                band = TextureResult(
                    albedo=np.ascontiguousarray(out0[..., :3]),
                    height=np.ascontiguousarray(out0[..., 3]),
                    dhdu=np.ascontiguousarray(out1[..., 0]),
                    dhdv=np.ascontiguousarray(out1[..., 1]),
                    evaluated=np.ascontiguousarray(out1[..., 2]) if count else None,
                )
                del out0, out1  # while the caller has the band, only its copies are held
                yield y0, band
                del band

    def render_texture_reference(
        self,
        preset: Preset,
        size: tuple[int, int],
        uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
        factor: int = 8,
        margin: int = 3,
    ) -> TextureResult:
        """The brute-force counterpart of the analytic filter: the window rendered
        ``factor``x larger (plus ``margin`` pixels each side) with point sampling, then
        filtered by a Gaussian of σ = ½ pixel (4 large pixels at 8x) centred on each pixel.

        Exact only where the large render is itself well sampled; the tests choose such
        windows. Costs ``factor``² point-sampled renders' worth of pixels.
        """
        from .reference import supersampled

        large, filtered = supersampled(
            lambda large_size, wide: self.render_texture(preset, size=large_size, uv=wide,
                                                         filter="none"),
            size, uv, factor, margin)
        return TextureResult(albedo=filtered(large.albedo), height=filtered(large.height),
                             dhdu=filtered(large.dhdu), dhdv=filtered(large.dhdv))
