"""The noise of one video frame at advected coordinates, on the GPU.

``texture.frag`` compiled with ``LCSN_ADVECTED`` reads each pixel's noise-space position from a
coordinate texture (uv units, p = f uv) instead of the fixed grid of a photo, takes the pixel
footprint from that map's Jacobian (paper Eq. 5, Σ_P = σ² J Jᵀ with σ = ½ pixel, J from
differences between neighbouring pixels), so the analytic filter stays right on zooming and
stretching motion, reads the screen-space control maps through the map's local inverse, and
writes the analytic local mean beside the noise (the blend of layers needs it).

:class:`AdvectedNoisePass` keeps its textures and framebuffer between frames: a clip of one
size makes them once, and each frame only writes new pixels into them.

Example:

>>> from stylize import load_preset
>>> from stylize.video.coherent import screen_coords
>>> from stylize.video.noise import AdvectedNoisePass
>>> hive, noise_pass = load_preset("hive"), AdvectedNoisePass(renderer, (16, 8))
>>> noise = noise_pass.render(hive, screen_coords((16, 8)))  # coordinates not moved yet
>>> flat = renderer.render_texture(hive, size=(16, 8), uv=(0, 0, 2, 1))  # the same window
>>> float(abs(noise.height - flat.height).max()), noise.mean_albedo.shape
(0.0, (8, 16, 3))
>>> noise_pass.release()
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from ..engine.control_maps import ControlMaps
from ..engine.model import Preset
from ..engine.noise_defines import noise_defines
from ..engine.renderer import TILE, Renderer

COORDS_UNIT = 2
"""Texture unit of the coordinate map; bind_noise takes units 0 and 1 for the control maps."""
STEP_LIMIT = 4.0
"""Longest Jacobian column read from a map, in screen-grid steps: four times the screen grid,
far beyond the 1.5x at which stylize.video.coherent renews a layer; a longer difference
straddles a jump of the map and is replaced by the screen grid's step."""


@dataclass
class AdvectedNoise:
    """One layer's noise over a frame; float32 arrays, row 0 first."""

    albedo: np.ndarray  # (H, W, 3) linear RGB, background included
    height: np.ndarray  # (H, W)
    dhdu: np.ndarray  # (H, W), per unit of u
    dhdv: np.ndarray  # (H, W)
    mean_albedo: np.ndarray  # (H, W, 3): the analytic local mean (docs/MATH.md, far field)
    mean_height: np.ndarray  # (H, W)


class AdvectedNoisePass:
    """Renders a preset's filtered noise at per-pixel coordinates for frames of ``size``
    (W, H); the GPU objects live in a resource set of ``renderer`` until :meth:`release`."""

    def __init__(self, renderer: Renderer, size: tuple[int, int]):
        self.renderer = renderer
        self.size = (int(size[0]), int(size[1]))
        self._resources = renderer.resources()
        width, height = self.size
        self._coords = self._resources.texture(self.size, 2, dtype="f4",
                                               filter=moderngl.NEAREST)
        self._tile = (min(TILE, width), min(TILE, height))
        self._fbo = self._resources.framebuffer(
            [self._resources.texture(self._tile) for _ in range(3)])
        self._maps: dict[tuple, tuple[moderngl.Texture, moderngl.Texture]] = {}

    def release(self) -> None:
        self._resources.release()

    def _control_textures(self, controls: ControlMaps):
        """The two packed control textures, reused while the maps keep their size; they
        filter linearly and clamp at the edges, as the advected lookups expect."""
        params, color = controls.packed()
        key = params.shape[:2]
        if key not in self._maps:
            self._maps[key] = tuple(
                self._resources.texture((key[1], key[0]), 4, dtype="f4", filter=moderngl.LINEAR,
                                        clamp=True)
                for _ in range(2))
        textures = self._maps[key]
        for texture, array in zip(textures, (params, color), strict=True):
            texture.write(np.ascontiguousarray(array, dtype=np.float32).tobytes())
        return textures

    def render(self, preset: Preset, coords: np.ndarray, controls: ControlMaps | None = None,
               filter: str = "analytic", variation: tuple[float, float] = (0.0, 0.0)
               ) -> AdvectedNoise:
        """The noise of ``preset`` at ``coords`` ((H, W, 2) uv per pixel); ``controls`` cover
        the screen (the output window) as for a photo. ``variation``: (brightness, tint)
        standard deviations of the natural log of each spot's random colour factor, drawn
        per impulse (a photo layer's ``color_variation`` and ``tint_variation``)."""
        width, height = self.size
        if coords.shape != (height, width, 2):
            raise ValueError(f"coords: expected shape {(height, width, 2)}, got {coords.shape}")
        present = controls is not None and bool(controls.present())
        defines = dict(noise_defines(filter, controls=present), LCSN_ADVECTED=1)
        program = self.renderer.program("fullscreen.vert", "texture.frag", defines)
        vao = self.renderer.fullscreen(program)
        self._coords.write(np.ascontiguousarray(coords, dtype=np.float32).tobytes())
        # bind_noise sets every uniform; the control maps go into textures kept here rather
        # than into a draw scope, so its own flags and window size are then set for them.
        self.renderer.bind_noise(program, preset, None)
        if present:
            controls.validate()
            for unit, texture in enumerate(self._control_textures(controls)):
                texture.use(unit)
            scale_max = preset.scale * 2.0**preset.scale_randomness * controls.max_scale()
            program["u_control_flags"].value = controls.flags()
            if "u_scale_max" in program:
                program["u_scale_max"].value = scale_max
        self._coords.use(COORDS_UNIT)
        for name, value in (("t_coords", COORDS_UNIT), ("u_view_size", (width, height)),
                            ("u_frequency", preset.frequency), ("u_screen_step", 1.0 / height),
                            ("u_step_limit", STEP_LIMIT / height),
                            ("u_spot_variation", tuple(float(v) for v in variation))):
            if name in program:
                program[name].value = value
        out = [np.empty((height, width, 4), dtype=np.float32) for _ in range(3)]
        self._fbo.use()
        for y in range(0, height, TILE):
            for x in range(0, width, TILE):
                w, h = min(TILE, width - x), min(TILE, height - y)
                self._fbo.viewport = (0, 0, w, h)
                program["u_tile_origin"].value = (x, y)
                vao.render(moderngl.TRIANGLES, vertices=3)
                for attachment, array in enumerate(out):
                    data = self._fbo.read(viewport=(0, 0, w, h), components=4,
                                          attachment=attachment, dtype="f4")
                    array[y : y + h, x : x + w] = np.frombuffer(data, np.float32).reshape(h, w, 4)
        self.renderer.unbind()
        self.renderer.check_error("advected noise")
        main, slopes, mean = out
        return AdvectedNoise(
            albedo=np.ascontiguousarray(main[..., :3]), height=np.ascontiguousarray(main[..., 3]),
            dhdu=np.ascontiguousarray(slopes[..., 0]), dhdv=np.ascontiguousarray(slopes[..., 1]),
            mean_albedo=np.ascontiguousarray(mean[..., :3]),
            mean_height=np.ascontiguousarray(mean[..., 3]))
