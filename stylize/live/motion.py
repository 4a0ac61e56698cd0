"""Strokes that follow the frame's motion vectors (the live path's temporal coherence): two
phase-shifted layers of coordinates carried along the motion on the GPU and renewed when they
have stretched, as :mod:`stylize.video.coherent` does for videos, with the disocclusion tests
that keep each pixel on its own surface.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..engine.resources import set_uniforms
from ..video.coherent import FADE_FRAMES, RENEW_STRETCH
from ..video.noise import STEP_LIMIT

RENEW_SHARE = 0.1
"""Share of the frame stretched beyond :data:`RENEW_STRETCH` that renews the layer shown: the
video path's 90th percentile (``live_renew.frag``)."""
RENEW_SAMPLES = (32, 32)
"""Pixels along x and y of the grid on which the stretch is counted, in one fragment: 1024
samples put the share within ±0.01 (one standard deviation at 0.1) at any frame size."""
GENERATION_STEP = (1237.0, 2113.0)
"""Noise-space step (cells) between layer generations (0 to 15): independent cells and
even-thinning ranks (not multiples of the 64-cell rank tile), and p stays under 2¹⁵ cells."""
DISOCCLUSION_DEPTH = 0.05
"""Relative change of distance beyond which the surface a motion vector points to in the
frame before is taken for another one (a disocclusion, ``live_advect.frag``): a point of the
sample scene moves by at most 2 % of its distance a frame (0.14 units at 6.5), the back of
its torus lies 12 % behind the front."""
DISOCCLUSION_MOTION = (0.5, 0.25)
"""Change of motion vector, pixels, x + y |m|, within which a texel of the frame before is
taken for the same surface as a pixel at the same distance (``live_advect.frag``): a point of
the sample scene turning by 0.1 rad a frame changes its motion vector by about 0.1 |m|; the
torus's spin moves its lowest point by about 8 pixels a frame (480 x 320) against the floor it
touches."""
DISOCCLUSION_SEARCH = 6
"""Rings of texels around the four around a motion vector's target searched, nearest first,
for the pixel's surface when none of the four shows it (``live_advect.frag``), a window of up
to 14 x 14 texels: the sample scene's floor comes out from behind its objects by 2 to 8
pixels a frame at 480 x 320, and a strip that wide is continued from the floor beside it. A
pixel farther from its surface starts from the screen grid."""
UV_STEP_CELLS = 64.0
"""Longest Jacobian column taken from a surface's uv, noise cells per pixel: 64 cells in a
pixel filter to the noise's mean already (the far field), so a longer difference can only
straddle a jump of the map, and the screen grid's step stands in for it."""
SHORTEST_FADE = 4
"""Fewest frames of a fade (live_renew.frag): a renewal fades in over half the life of the
layer it replaces, rounded, from this up to :data:`~stylize.video.coherent.FADE_FRAMES` (the
video path's 8) frames. Over 4 frames the layer fading in gains at most 0.37 of its weight
in a frame (the smoothstep's steepest slope, 1.5, over 4 frames), over 8 at most 0.19."""
UV_STATE = ((0.0, -1.0, 0.0, 0.0), (0.0, float(FADE_FRAMES), 0.0, 0.0))
"""The renewal state that the surface's uv is drawn with: layer 0 alone, generation 0."""




class MotionFollower:
    """The part of :class:`~stylize.live.postprocess.FramePostProcessor` that carries the
    strokes along motion vectors (``live_renew.frag``, ``live_advect.frag``). A base class of
    it, apart for its length: it uses the processor's resource set (``_gpu``), framebuffers
    (``_fbo``, ``_framebuffer``, ``_draw``), renderer, sampler, shape cues and options."""

    def restart_motion(self) -> None:
        """Lay the strokes on the screen grid afresh at the next frame with motion vectors
        (a cut, a camera jump, another scene: motion vectors that do not join two frames)."""
        self._following = False

    def _motion_objects(self) -> None:
        """The coordinate maps and renewal states of motion vectors, and the fixed state of
        the surface's uv, made on first use."""
        if self._coords is None:
            gpu = self._gpu
            self._coords = [gpu.texture(self.size, 4, filter=moderngl.LINEAR, clamp=True)
                            for _ in range(2)]
            self._states = [gpu.texture((2, 1), 4, filter=moderngl.NEAREST)
                            for _ in range(2)]
            self._uv_state = gpu.texture((2, 1), 4, np.float32(UV_STATE),
                                         filter=moderngl.NEAREST)
            self._surfaces = [gpu.texture(self.size, 4, filter=moderngl.NEAREST, clamp=True)
                               for _ in range(2)]
            self._fbo.update({id(t): self._framebuffer(t) for t in self._states})
            self._advect_fbos = [self._framebuffer(c, d)
                                 for c, d in zip(self._coords, self._surfaces, strict=True)]
            self._advect_program = self.renderer.program("fullscreen.vert", "live_advect.frag")
            # The control maps at the frame's resolution, for moving strokes (_fine_controls).
            self._fine = [gpu.texture(self.size, 4, filter=moderngl.NEAREST, clamp=True)
                          for _ in range(2)]
            self._fbo.update({id(t): self._framebuffer(t) for t in self._fine})
            self._upsample = self.renderer.program("fullscreen.vert", "live_upsample.frag")
            self._renew_program = self.renderer.program("fullscreen.vert", "live_renew.frag")

    def _advect(self, motion: moderngl.Texture, depth: moderngl.Texture | None):
        """Renew (live_renew.frag) and carry (live_advect.frag) the two layers' coordinates
        along ``motion``, reading each pixel's own surface only where ``depth`` tells them
        apart (silhouettes, disocclusions: continued from the surface beside); returns
        what ``_lay`` needs: (coordinates, state, screen-grid fallback). Nothing is read
        back: the renewal is decided on the GPU."""
        self._motion_objects()
        start = int(not self._following)
        check_depth = int(depth is not None and self._had_depth and not start)
        t = self._advected
        previous, coords = self._coords[t % 2], self._coords[(t + 1) % 2]
        old_state, state = self._states[t % 2], self._states[(t + 1) % 2]
        width, height = self.size
        old_state.use(0)
        previous.use(1)
        set_uniforms(self._renew_program, {
            "t_state": 0, "t_coords": 1, "u_frame_size": (float(width), float(height)),
            "u_samples": RENEW_SAMPLES, "u_screen_step": 1.0 / height,
            "u_step_limit": STEP_LIMIT / height, "u_renew_stretch": RENEW_STRETCH,
            "u_renew_share": RENEW_SHARE,
            "u_fade_frames": (float(SHORTEST_FADE), float(FADE_FRAMES)),
            "u_start": start,
        })
        self._draw(self._renew_program, self._fbo[id(state)])
        previous.use(0)
        motion.use(1)
        state.use(2)
        if depth is not None:
            depth.use(3)
            self._sampler.use(3)
        else:
            self._shape[1].use(3)  # unused, but a sampler needs a texture of its type
        self._surfaces[t % 2].use(4)
        set_uniforms(self._advect_program, {
            "t_previous": 0, "t_motion": 1, "t_state": 2, "t_depth": 3,
            "t_previous_surface": 4, "u_start": start, "u_has_depth": int(depth is not None),
            "u_check_depth": check_depth, "u_depth_range": self._options["u_depth_range"],
            "u_depth_tolerance": DISOCCLUSION_DEPTH, "u_motion_tolerance": DISOCCLUSION_MOTION,
            "u_search": DISOCCLUSION_SEARCH,
            "u_step_limit": STEP_LIMIT / height,
            "u_frame_size": (float(width), float(height)),
        })
        self._draw(self._advect_program, self._advect_fbos[(t + 1) % 2])
        if depth is not None:
            self._sampler.clear(3)
        self._had_depth = depth is not None
        self._advected += 1
        return coords, state, True
