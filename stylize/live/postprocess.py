"""Live framebuffer post-processing (paper Fig. 10e): stylize another program's frames on the GPU.

The caller owns a ModernGL context and renders its frame into a colour texture (optionally a
depth texture and a normal texture). A :class:`FramePostProcessor` made on that context
(``Renderer(ctx=their_ctx)``) draws the stylized frame into the caller's framebuffer, frame
after frame, with no round trip to the CPU::

    renderer = Renderer(ctx=ctx)
    post = FramePostProcessor(renderer, load_preset("hatching"), (640, 480))
    while running:
        draw_scene(scene_fbo)                        # the caller's own rendering
        post.process(color, depth_texture=depth, target_framebuffer=ctx.screen)
    post.release()

Per frame, at a reduced *control* resolution: the frame's structure tensor, colour and
lightness (``live_analysis.frag``), Gaussian blurs of the tensor and of the shape cues
(``live_blur.frag``), then per layer of the preset the control maps (``live_controls.frag``,
the GPU counterpart of :func:`stylize.photo.maps.layer_controls`) and the filtered noise
laid on the canvas (``live_post.frag``, compositing as :mod:`stylize.photo.compose`). Every texture
and framebuffer is made once, in the constructor (those that motion vectors and uv need on
their first use), and released by :meth:`release`.

Tone is calibrated as for photographs (the layers are driven through the preset's measured
tone response, :mod:`stylize.photo.tone`; the curve is measured once, when the processor is
made), but there is no ink fill and no line layer. Other differences from photographs:
luminance drives density, image structure or (where the surface
is seen at a slant) screen-space normals drive rotation, depth drives scale when a depth
texture is given (near = large strokes); the orientation is smoothed by a plain Gaussian (no
edge-aware smoothing, no fill of flat areas), ``levels`` and ``sharpen`` are not applied,
``residual`` density reads ``detail`` and ``saliency`` is not available. Impulses are fixed
to the screen, so strokes stay in place while the scene moves under them, unless ``process``
gets motion vectors (``motion_texture``: the strokes' coordinates are carried along them on
the GPU, in two phase-shifted layers, Neyret 2003; the one shown is renewed when it has
stretched, as in :mod:`stylize.video.coherent`, so a still or rigidly moving scene keeps its
strokes and gives still frames; with a depth texture, each pixel reads the frame before only
where it shows the same surface, by distance and motion vector, and continues that surface's
map where it was hidden) or the
surface's own parameterization (``uv_texture``: the strokes are drawn in the surface's uv,
exactly coherent). Both keep the analytic filter right: the footprint comes from the
coordinates' Jacobian (``LCSN_ADVECTED`` in ``live_post.frag``); and both read the control
maps resampled bilinearly to the frame's resolution (``live_upsample.frag``), one texel fetch
per lookup.
"""

from __future__ import annotations

import moderngl

from ..base.errors import StylizeError
from ..base.limits import MAX_SIDE
from ..engine.control_maps import (
    FLAG_COLOR,
    FLAG_DENSITY,
    FLAG_JITTER,
    FLAG_RANDOMNESS,
    FLAG_ROTATION,
    FLAG_SCALE,
)
from ..engine.model import Preset
from ..engine.noise_defines import noise_defines
from ..engine.renderer import Renderer
from ..engine.resources import set_uniforms
from ..photo.style import photo_style
from ..video.noise import STEP_LIMIT
from .layers import (
    COLOR_CODES,
    DENSITY_CODES,
    DETAIL_REFERENCE,
    RANDOMNESS_CODES,
    ROTATION_CODES,
    SCALE_CODES,
    SCALE_FROM_DEPTH,
    LiveLayer,
    drive_table,
    live_layer,
)
from .motion import GENERATION_STEP, UV_STEP_CELLS, MotionFollower


class FramePostProcessor(MotionFollower):
    """Stylizes frames of ``size`` = (W, H) with ``preset`` in the renderer's context.

    Args:
        renderer: a :class:`~stylize.engine.renderer.Renderer`, typically ``Renderer(ctx=theirs)``.
        preset: a photo preset (its ``"photo"`` section, as for photographs).
        size: frame (W, H) in pixels; ``frequency`` is grid cells per frame height.
        control_scale: control maps' resolution relative to the frame (0.5: half).
        srgb_input: the colour texture holds sRGB-encoded values (else linear).
        srgb_output: write sRGB-encoded values (for an 8-bit framebuffer shown as it is).
        rows_down: row 0 of the frame is the top of the picture (this project's convention,
            a ``Framebuffer.read`` needs no flip); False for a GL window, where it is the
            bottom. Decides which way normals point on screen and where impasto light is.
        depth_range: the camera's (near, far) to linearize a perspective depth buffer; None
            reads the depth texture as linear 0..1.
        normals_encoded: the normal texture stores 0.5 + 0.5 n (8-bit) instead of n.

    Example:

    >>> import numpy as np
    >>> from stylize import load_preset
    >>> from stylize.live import FramePostProcessor
    >>> frame = np.linspace(0, 1, 16 * 16 * 3, dtype=np.float32)  # a frame, linear RGB
    >>> with renderer.resources() as theirs, \\
    ...         FramePostProcessor(renderer, load_preset("stipple"), (16, 16)) as post:
    ...     drawn = post.process(theirs.texture((16, 16), 3, frame))  # a moderngl Framebuffer
    ...     print(drawn.size, len(drawn.read(components=3, dtype="f4")) // 4)  # W, H; floats
    (16, 16) 768
    """

    def __init__(
        self,
        renderer: Renderer,
        preset: Preset,
        size: tuple[int, int],
        *,
        control_scale: float = 0.5,
        srgb_input: bool = False,
        srgb_output: bool = False,
        rows_down: bool = True,
        depth_range: tuple[float, float] | None = None,
        normals_encoded: bool = False,
    ):
        width, height = (int(v) for v in size)
        if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
            raise StylizeError(f"frame size {width}x{height} is out of range "
                               f"(each side 1 to {MAX_SIDE})")
        if not 0.05 <= control_scale <= 1.0:
            raise StylizeError(f"control_scale: {control_scale:g} is out of range (0.05 to 1)")
        if depth_range is not None and not 0 < depth_range[0] < depth_range[1]:
            raise StylizeError(f"depth_range: expected 0 < near < far, got {depth_range}")
        self.renderer = renderer
        self.size = (width, height)
        self.style = photo_style(preset)
        self._layers = [
            live_layer(style, noise, "photo" if index == 0 else f"photo.layers.{index - 1}")
            for index, (style, noise) in enumerate(zip(self.style.layers, self.style.noise,
                                                       strict=True))
        ]
        self._options = {
            "u_srgb_input": int(srgb_input), "u_normal_encoded": int(normals_encoded),
            "u_rows_down": 1.0 if rows_down else -1.0,
            "u_depth_range": tuple(depth_range) if depth_range else (0.0, 0.0),
        }
        self._srgb_output = int(srgb_output)
        self._drive = drive_table(renderer, self.style, height)
        self.control_size = (max(1, round(width * control_scale)),
                             max(1, round(height * control_scale)))
        self._control_scale = control_scale
        self._advected = 0
        self._following = False
        self._had_depth = False
        self._coords: list[moderngl.Texture] | None = None
        self._gpu = renderer.resources()
        try:
            self._build()
        except BaseException:
            self.release()
            raise

    # -- GPU objects, all made here -------------------------------------------------------
    def _texture(self, size, filter_=moderngl.NEAREST) -> moderngl.Texture:
        return self._gpu.texture(size, filter=filter_, clamp=True)

    def _framebuffer(self, *textures) -> moderngl.Framebuffer:
        return self._gpu.framebuffer(textures)

    def _build(self) -> None:
        renderer = self.renderer
        control = self.control_size
        self._tensor = [self._texture(control) for _ in range(2)]
        self._color = self._texture(control)
        self._shape = [self._texture(control) for _ in range(2)]
        self._base = [self._texture(control, moderngl.LINEAR) for _ in range(2)]
        # Linear filtering serves only their resampling for moving strokes (_fine_controls);
        # the screen-fixed noise reads them with texelFetch, which ignores the filter.
        self._params = self._texture(control, moderngl.LINEAR)
        self._spot = self._texture(control, moderngl.LINEAR)
        self._canvas = [self._texture(self.size) for _ in range(2)]
        self._analysis_fbo = self._framebuffer(self._tensor[0], self._color, self._shape[0])
        self._fbo = {id(t): self._framebuffer(t)
                     for t in (*self._tensor, *self._shape, *self._base, *self._canvas)}
        self._controls_fbo = self._framebuffer(self._params, self._spot)
        # Samplers for the caller's textures: bilinear, clamped, no depth comparison, so
        # their own texture parameters are never changed.
        self._sampler = self._gpu.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR),
                                          repeat_x=False, repeat_y=False, compare_func="")
        # Turns the caller's depth test, blending and culling off for our passes and back on
        # after every frame.
        self._scope = self._gpu.state_scope(framebuffer=self._analysis_fbo,
                                            enable_only=moderngl.NOTHING)
        self._analysis = renderer.program("fullscreen.vert", "live_analysis.frag")
        self._blur = renderer.program("fullscreen.vert", "live_blur.frag")
        self._controls = renderer.program("fullscreen.vert", "live_controls.frag")
        self._post = {
            layer.noise.filter or "analytic": renderer.program(
                "fullscreen.vert", "live_post.frag",
                noise_defines(layer.noise.filter or "analytic"))
            for layer in self._layers
        }

    # -- lifetime -------------------------------------------------------------------------
    def __enter__(self) -> FramePostProcessor:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Free every texture, framebuffer and sampler this processor made (programs belong
        to the renderer)."""
        self._gpu.release()

    @property
    def output_texture(self) -> moderngl.Texture:
        """Where the frame is drawn when ``process`` gets no target framebuffer (linear, or
        sRGB-encoded with ``srgb_output``)."""
        return self._canvas[(len(self._layers) - 1) % 2]

    # -- per frame ------------------------------------------------------------------------
    def _draw(self, program, fbo: moderngl.Framebuffer, viewport=None) -> None:
        fbo.use()
        kept = fbo.viewport
        fbo.viewport = viewport or (0, 0, *fbo.size)
        self.renderer.fullscreen(program).render(moderngl.TRIANGLES, vertices=3)
        fbo.viewport = kept  # the caller's framebuffer keeps its own viewport

    def _blur_pair(self, source, scratch, target, sigma: float) -> None:
        """Separable Gaussian of ``source`` into ``target`` through ``scratch``."""
        for direction, src, dst in (((1.0, 0.0), source, scratch), ((0.0, 1.0), scratch, target)):
            src.use(0)
            set_uniforms(self._blur, {"t_source": 0, "u_direction": direction, "u_sigma": sigma})
            self._draw(self._blur, self._fbo[id(dst)])

    def process(
        self,
        color_texture: moderngl.Texture,
        depth_texture: moderngl.Texture | None = None,
        normal_texture: moderngl.Texture | None = None,
        target_framebuffer: moderngl.Framebuffer | None = None,
        motion_texture: moderngl.Texture | None = None,
        uv_texture: moderngl.Texture | None = None,
    ) -> moderngl.Framebuffer:
        """Stylize one frame; draws into ``target_framebuffer`` (its viewport (0, 0, W, H)),
        or into :attr:`output_texture` when None. Returns the framebuffer drawn into.

        ``motion_texture``: screen-space motion vectors (RG, float, the frame's size), the
        previous frame's position minus the current one in pixels, in the frame texture's
        own pixel axes, as engines make for temporal anti-aliasing: the strokes move with
        the scene. ``uv_texture``: the surface's parameterization per pixel (RG, float;
        ``frequency`` is then cells per unit of it): the strokes are drawn on the surfaces.
        At most one of them; without either, the strokes are fixed to the screen. The first
        frame with motion vectors, after one without them or after :meth:`restart_motion`,
        lays the strokes on the screen grid afresh.

        Leaves the caller's enable flags and framebuffer binding as they were; texture units
        0 to 5 hold this processor's textures afterwards.
        """
        if self._gpu.released:
            raise StylizeError("this FramePostProcessor was released")
        if tuple(color_texture.size) != self.size:
            raise StylizeError(f"colour texture is {color_texture.size[0]}x"
                               f"{color_texture.size[1]}, the processor was made for "
                               f"{self.size[0]}x{self.size[1]}")
        if motion_texture is not None and uv_texture is not None:
            raise StylizeError("give motion_texture or uv_texture, not both")
        for name, texture in (("motion", motion_texture), ("uv", uv_texture)):
            if texture is not None and tuple(texture.size) != self.size:
                raise StylizeError(f"{name} texture is {texture.size[0]}x{texture.size[1]}, "
                                   f"the processor was made for {self.size[0]}x{self.size[1]}")
        style = self.style
        bound = self.renderer.bound_framebuffer
        with self._scope:
            coords = None
            if motion_texture is not None:
                coords = self._advect(motion_texture, depth_texture)
            elif uv_texture is not None:
                self._motion_objects()
                coords = (uv_texture, self._uv_state, False)
            self._following = motion_texture is not None
            self._analyse(color_texture, depth_texture, normal_texture)
            smoothing = max(1.0, (style.structure_sigma + 0.25 * style.structure_smoothing)
                            * self._control_scale)
            self._blur_pair(self._tensor[0], self._tensor[1], self._tensor[0], smoothing)
            if normal_texture is not None or depth_texture is not None:
                self._blur_pair(self._shape[0], self._shape[1], self._shape[0], smoothing)
            base_sigma = style.base_blur * self.control_size[1] / self._layers[0].noise.frequency
            if style.base_photo > 0 and base_sigma > 0.3:
                self._blur_pair(self._color, self._base[1], self._base[0], base_sigma)
                base = self._base[0]
            else:
                base = self._color
            drawn = None
            for index, layer in enumerate(self._layers):
                self._layer_controls(layer, index, depth_texture is not None,
                                     coords is not None)
                last = index == len(self._layers) - 1
                if last and target_framebuffer is not None:
                    target, viewport = target_framebuffer, (0, 0, *self.size)
                else:
                    target, viewport = self._fbo[id(self._canvas[index % 2])], None
                self._lay(layer, index, base, target, viewport, last, coords)
                drawn = target
        if bound is not None:
            bound.use()  # the scope restores the enable flags, not the binding
        self.renderer.check_error("FramePostProcessor.process")
        return drawn

    def _analyse(self, color, depth, normal) -> None:
        units = [(0, color)]
        if normal is not None:
            units.append((1, normal))
        if depth is not None:
            units.append((2, depth))
        for unit, texture in units:
            texture.use(unit)
            self._sampler.use(unit)
        set_uniforms(self._analysis, {
            "t_frame": 0, "t_normal": 1, "t_depth": 2, **self._options,
            "u_has_normal": int(normal is not None), "u_has_depth": int(depth is not None),
            "u_control_size": tuple(float(v) for v in self.control_size),
        })
        if normal is None or depth is None:
            # Unused samplers still need a texture of a matching type bound: our own.
            for unit, missing in ((1, normal), (2, depth)):
                if missing is None:
                    self._shape[1].use(unit)
        self._draw(self._analysis, self._analysis_fbo)
        for unit, _ in units:
            self._sampler.clear(unit)

    def _layer_controls(self, layer: LiveLayer, index: int, has_depth: bool,
                        advected: bool = False) -> None:
        style = layer.style
        scale_source = SCALE_CODES[style.scale]
        if scale_source and has_depth:
            scale_source = SCALE_FROM_DEPTH
        self._tensor[0].use(0)
        self._color.use(1)
        self._shape[0].use(2)
        set_uniforms(self._controls, {
            "t_tensor": 0, "t_color": 1, "t_shape": 2,
            "u_rotation_source": ROTATION_CODES[style.rotation], "u_scale_source": scale_source,
            "u_density_source": DENSITY_CODES[style.density],
            "u_randomness_source": RANDOMNESS_CODES[style.randomness],
            "u_color_source": COLOR_CODES[style.color], "u_scale_range": style.scale_range,
            "u_density_gamma": style.density_gamma, "u_density_range": style.density_range,
            "u_randomness_range": style.randomness_range, "u_saturation": style.saturation,
            # Advected strokes draw their random colour per impulse (lcsn_impulse_tint), so
            # that it moves with them; the map then holds the frame's colours alone.
            "u_color_variation": 0.0 if advected else style.color_variation,
            "u_tint_variation": 0.0 if advected else style.tint_variation,
            "u_detail_reference": DETAIL_REFERENCE, "u_jitter": layer.noise.jitter,
            "u_seed": (layer.noise.seed + index) & 0xFFFFFFFF,
            "u_calibrated": int(self._drive is not None),
        })
        if self._drive is not None:
            self._controls["u_drive"].write(self._drive.tobytes())
        self._draw(self._controls, self._controls_fbo)

    def _fine_controls(self, layer: LiveLayer) -> None:
        """The layer's control maps resampled bilinearly to the frame's resolution
        (live_upsample.frag), for moving strokes to read with their nearest texel: an impulse
        reads the bilinear interpolant at the pixel centre nearest to it, so its density and
        colour change by the interpolant's step over one pixel as it moves, not by a control
        texel's jump, and one texel fetch per lookup replaces the four of a bilinear one (on
        llvmpipe those four made most of the advected noise's extra cost). Only the maps the
        layer reads are resampled."""
        size = tuple(float(v) for v in self.size)
        maps = ((self._params, FLAG_ROTATION | FLAG_SCALE | FLAG_DENSITY | FLAG_RANDOMNESS,
                 int((layer.flags & FLAG_ROTATION) != 0)),
                (self._spot, FLAG_COLOR | FLAG_JITTER, 0))
        for (source, flags, angle), target in zip(maps, self._fine, strict=True):
            if layer.flags & flags:
                source.use(0)
                set_uniforms(self._upsample, {"t_source": 0, "u_target_size": size,
                                              "u_angle": angle})
                self._draw(self._upsample, self._fbo[id(target)])

    def _lay(self, layer: LiveLayer, index: int, base, target, viewport, last: bool,
             coords=None) -> None:
        filter_ = layer.noise.filter or "analytic"
        program = self._post[filter_]
        if coords is not None:
            program = self.renderer.program("fullscreen.vert", "live_post.frag",
                                            dict(noise_defines(filter_), LCSN_ADVECTED=1))
        width, height = self.size
        f = layer.noise.frequency
        # Control uv = p / (f W/H, f): the control maps cover the frame exactly.
        self.renderer.bind_noise(program, layer.noise, control_from_noise=(
            height / (f * width), 1.0 / f, 0.0, 0.0), pack=layer.pack)
        # bind_noise bound neutral maps (no controls given): these come from the GPU instead.
        program["u_control_flags"].value = layer.flags
        program["u_scale_max"].value = layer.scale_max
        if coords is not None:
            # Moving strokes read the maps resampled to the frame, nearest texel (the lookup
            # lcsn_control_filtered makes is then one fetch); fixed ones the maps themselves.
            self._fine_controls(layer)
            self._fine[0].use(0)
            self._fine[1].use(1)
        else:
            self._params.use(0)
            self._spot.use(1)
        self._canvas[(index - 1) % 2].use(2)
        base.use(3)
        style = self.style
        set_uniforms(program, {
            "t_canvas": 2, "t_base": 3, "u_frame_size": (float(width), float(height)),
            "u_frequency": f, "u_first_layer": int(index == 0), "u_paper": style.paper,
            "u_base_photo": style.base_photo, "u_opacity": layer.style.opacity,
            "u_impasto": layer.style.impasto,
            "u_multiply": int(layer.style.composite == "multiply"),
            "u_rows_down": self._options["u_rows_down"],
            "u_srgb_output": self._srgb_output if last else 0,
        })
        if coords is not None:
            texture, state, screen = coords
            texture.use(4)
            state.use(5)
            set_uniforms(program, {
                "t_coords": 4, "t_state": 5,
                "u_generation_step": GENERATION_STEP, "u_screen_step": 1.0 / height,
                # The surface's uv has no screen grid to stretch against: a difference is
                # taken as it is (the smaller side's, at a silhouette) up to UV_STEP_CELLS,
                # beyond which only a jump (a border pixel at a silhouette) can take it.
                "u_step_limit": STEP_LIMIT / height if screen else UV_STEP_CELLS / f,
                "u_spot_variation": ((layer.style.color_variation, layer.style.tint_variation)
                                     if layer.style.color == "photo" else (0.0, 0.0)),
            })
        self._draw(program, target, viewport)
