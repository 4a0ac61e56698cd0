"""Live frames whose strokes stick to what moves: a textured quad drawn by a small program of
the test's own (as an engine would), with its exact motion vectors from the same pass, through
stylize.live.FramePostProcessor; the renewal of the advected layers on stretch, decided on the
GPU; and a static backdrop beside a moving disc, with a depth buffer, whose strokes stay put."""

from __future__ import annotations

import math

import moderngl
import numpy as np
import pytest

from stylize.engine.control_maps import FLAG_ROTATION
from stylize.io.images import read_image
from stylize.live.motion import SHORTEST_FADE
from stylize.live.postprocess import FramePostProcessor
from stylize.video.coherent import FADE_FRAMES, RENEW_STRETCH
from stylize.video.synthetic import warping_error

from .test_video import ROOT

SIZE = (128, 96)
QUAD = (64, 48)
START = (16.0, 20.0)
VELOCITY = (3.0, 1.0)
"""Whole pixels a frame: the quad's texture is then sampled at the same points in every frame,
and the warping error's bilinear resampling of the frame before is exact, so E measures the
strokes alone (stylize.video.synthetic.MOTIONS)."""
BACKGROUND = (0.7, 0.7, 0.7)

QUAD_VERTEX = """
#version 430
uniform vec2 u_frame_size;
uniform vec2 u_origin;      // the quad's lower corner this frame, pixels
uniform vec2 u_quad_size;   // pixels
in vec2 in_corner;          // 0..1
out vec2 v_uv;
void main()
{
    v_uv = in_corner;
    gl_Position = vec4((u_origin + in_corner * u_quad_size) / u_frame_size * 2.0 - 1.0, 0.0, 1.0);
}
"""
QUAD_FRAGMENT = """
#version 430
uniform sampler2D t_picture;
uniform vec2 u_velocity;    // pixels a frame
in vec2 v_uv;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_motion;
void main()
{
    out_color = vec4(texture(t_picture, v_uv).rgb, 1.0);
    out_motion = vec4(-u_velocity, 0.0, 0.0);  // previous position minus current
}
"""


class QuadProgram:
    """The caller's side: a quad textured with ``picture`` (or flat grey) moving at
    ``velocity``, drawn into colour and motion-vector textures (RGBA32F, RG32F)."""

    def __init__(self, ctx: moderngl.Context, picture: np.ndarray | None):
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=QUAD_VERTEX, fragment_shader=QUAD_FRAGMENT)
        corners = np.array([0, 0, 1, 0, 0, 1, 1, 1], np.float32)
        self.vbo = ctx.buffer(corners.tobytes())
        self.vao = ctx.vertex_array(self.program, [(self.vbo, "2f", "in_corner")])
        if picture is None:
            picture = np.full((4, 4, 3), 0.35, np.float32)
        height, width = picture.shape[:2]
        self.picture = ctx.texture((width, height), 3, np.ascontiguousarray(
            picture, np.float32).tobytes(), dtype="f4")
        self.color = ctx.texture(SIZE, 4, dtype="f4")
        self.motion = ctx.texture(SIZE, 2, dtype="f4")
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.motion])
        self.color_fbo = ctx.framebuffer(color_attachments=[self.color])
        self.motion_fbo = ctx.framebuffer(color_attachments=[self.motion])

    def draw(self, t: int, velocity=VELOCITY) -> None:
        # A clear fills every attachment alike: colour and motion are cleared one by one.
        self.color_fbo.clear(*BACKGROUND, 1.0)
        self.motion_fbo.clear(0.0, 0.0, 0.0, 0.0)
        self.fbo.use()
        self.picture.use(0)
        origin = (START[0] + t * velocity[0], START[1] + t * velocity[1])
        for name, value in (("u_frame_size", tuple(map(float, SIZE))), ("u_origin", origin),
                            ("u_quad_size", tuple(map(float, QUAD))), ("t_picture", 0),
                            ("u_velocity", tuple(map(float, velocity)))):
            self.program[name].value = value
        self.vao.render(moderngl.TRIANGLE_STRIP)

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.program, self.picture, self.fbo, self.color_fbo,
                    self.motion_fbo, self.color, self.motion):
            obj.release()


def flows_and_masks(frames: int, velocity=VELOCITY):
    """The clip's exact backward flow (stylize.video.synthetic's convention: where each pixel
    was in the frame before, minus where it is) and the pixels seen in both frames: the quad
    inside both quads, the background outside both."""
    width, height = SIZE
    xs, ys = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)

    def inside(t):
        x0, y0 = START[0] + t * velocity[0], START[1] + t * velocity[1]
        return (xs > x0) & (xs < x0 + QUAD[0]) & (ys > y0) & (ys < y0 + QUAD[1])

    flows, masks = [np.zeros((height, width, 2), np.float32)], [np.zeros((height, width), bool)]
    for t in range(1, frames):
        now, before = inside(t), inside(t - 1)
        flow = np.zeros((height, width, 2), np.float32)
        flow[now] = (-velocity[0], -velocity[1])
        shifted = np.zeros_like(before)
        dx, dy = int(velocity[0]), int(velocity[1])
        shifted[dy:, dx:] = before[: height - dy, : width - dx]
        flows.append(flow)
        masks.append((now & shifted) | (~now & ~before))
    return flows, masks


def read_all(texture: moderngl.Texture) -> np.ndarray:
    width, height = texture.size
    return np.frombuffer(texture.read(), np.float32).reshape(height, width, -1).copy()


def read(texture: moderngl.Texture) -> np.ndarray:
    return read_all(texture)[..., :3]


def run(renderer, preset, frames: int, picture, follow: bool, velocity=VELOCITY,
        states: list | None = None) -> list[np.ndarray]:
    """The stylized frames of the quad program, with its motion vectors when ``follow``;
    ``states`` collects the renewal state after each frame (read back for the test only)."""
    quad = QuadProgram(renderer.ctx, picture)
    out = []
    try:
        with FramePostProcessor(renderer, preset, SIZE) as post:
            for t in range(frames):
                quad.draw(t, velocity)
                post.process(quad.color, motion_texture=quad.motion if follow else None)
                out.append(read(post.output_texture))
                if states is not None:
                    states.append(np.frombuffer(post._states[post._advected % 2].read(),
                                                np.float32).copy())
    finally:
        quad.release()
    return out


@pytest.fixture(scope="module")
def preset():
    from stylize.engine.presets import parse_assignment
    from stylize.photo.jobs import photo_preset

    return photo_preset("stipple", [parse_assignment("frequency=40")])


@pytest.fixture(scope="module")
def picture():
    return read_image(ROOT / "samples" / "photos" / "astronaut.png").rgb()[::4, ::4]


def test_strokes_move_with_a_textured_quad(renderer, preset, picture):
    """With the quad's motion vectors the strokes move with it: the warping error is at most
    0.35x that of the screen-fixed strokes (the README's goal for live frames), which slide
    over the moving picture."""
    frames = 6
    flows, masks = flows_and_masks(frames)
    moving = warping_error(run(renderer, preset, frames, picture, True), flows, masks)
    fixed = warping_error(run(renderer, preset, frames, picture, False), flows, masks)
    assert moving <= 0.35 * fixed, (moving, fixed)


def test_without_motion_vectors_strokes_stay_on_the_screen(renderer, preset):
    """A flat grey quad moving: screen-fixed strokes stay where they are, so inside the quad
    in both frames, away from its edges (the control maps' blur reaches a few control
    texels), consecutive frames agree to rounding; with motion vectors the same pixels change
    (the strokes moved by 3 pixels, about a stroke's radius at 40 cells a frame height)."""
    frames = 3
    fixed = run(renderer, preset, frames, None, False)
    moving = run(renderer, preset, frames, None, True)
    width, height = SIZE
    margin = 12
    x0, y0 = int(START[0] + VELOCITY[0] * (frames - 1)) + margin, int(START[1]) + margin
    x1, y1 = int(START[0]) + QUAD[0] - margin, int(START[1] + VELOCITY[1]) + QUAD[1] - margin
    assert x1 - x0 > 16 and y1 - y0 > 8

    def change(out, t):
        return np.abs(out[t] - out[t - 1])[y0:y1, x0:x1]

    for t in range(1, frames):
        assert change(fixed, t).max() <= 1e-5
        assert change(moving, t).mean() >= 0.02, change(moving, t).mean()


def test_a_still_scene_gives_still_frames(renderer, preset, picture):
    """Motion vectors of a still scene (all zero) over 60 frames, more than two seconds: the
    layers never stretch, so never renew, and every frame is the one before to within 2/255
    (the README's bound for still frames, sRGB-encoded)."""
    from stylize.io.images import srgb_encode

    states = []
    out = run(renderer, preset, 60, picture, True, velocity=(0.0, 0.0), states=states)
    worst = max(float(np.abs(srgb_encode(b) - srgb_encode(a)).max())
                for a, b in zip(out, out[1:], strict=False))
    assert worst <= 2.0 / 255.0, worst
    assert all(state[1] == -1.0 for state in states)


ZOOM = 1.03
"""Zoom per frame of the stretching test: the map shrinks by 1.03 a frame, so it passes the
renewal stretch, 1.5x, after log 1.5 / log 1.03 = 13.7 frames."""


def zoom_states(renderer, preset, picture, zoom: float, frames: int) -> list[np.ndarray]:
    """The renewal state after each of ``frames`` frames whose motion vectors zoom about the
    frame's centre by ``zoom`` a frame (its two texels, eight floats)."""
    width, height = SIZE
    centre = np.array([width / 2.0, height / 2.0])
    xs, ys = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    pixels = np.stack([xs, ys], axis=2)
    motion = ((pixels - centre) / zoom + centre - pixels).astype(np.float32)
    ctx = renderer.ctx
    texture = ctx.texture(SIZE, 2, np.ascontiguousarray(motion).tobytes(), dtype="f4")
    color = ctx.texture(SIZE, 4, np.ascontiguousarray(np.dstack([
        picture[:height, :width], np.ones((height, width))]), np.float32).tobytes(), dtype="f4")
    states = []
    try:
        with FramePostProcessor(renderer, preset, SIZE) as post:
            for _ in range(frames):
                post.process(color, motion_texture=texture)
                states.append(np.frombuffer(post._states[post._advected % 2].read(),
                                            np.float32).copy())
    finally:
        texture.release()
        color.release()
    return states


def fade_length(life: int) -> int:
    """live_renew.frag's fade: half the life of the layer replaced, rounded, within
    SHORTEST_FADE..FADE_FRAMES frames."""
    return min(max(math.floor(0.5 * life + 0.5), SHORTEST_FADE), FADE_FRAMES)


def test_a_zoom_renews_the_layer_it_stretched(renderer, preset, picture):
    """Motion vectors of a zoom about the frame's centre: the layer shown is renewed on the
    first frame after its stretch passes log 1.5 over more than a tenth of the frame (it is
    uniform here, so over all of it at once), fades in over FADE_FRAMES frames (half the 15
    frames the layer lived, rounded), then takes over."""
    states = zoom_states(renderer, preset, picture, ZOOM, 30)
    first = next(t for t, state in enumerate(states) if state[1] == 0.0)
    # Frame t carries the map t times (frame 0 lays it); its stretch is read at frame t + 1.
    expected = math.floor(RENEW_STRETCH / math.log(ZOOM)) + 2
    assert abs(first - expected) <= 1, (first, expected)
    assert fade_length(first) == FADE_FRAMES
    assert states[first][5] == FADE_FRAMES
    for step in range(FADE_FRAMES):
        assert states[first + step][1] == step
        assert states[first + step][0] == 0.0
    after = states[first + FADE_FRAMES]
    # Layer 1 shown alone, one generation on from layer 0's (a new noise offset).
    assert after[0] == 1.0 and after[1] == -1.0 and after[3] == after[2] + 1.0


FAST_ZOOM = 1.1
"""A zoom that stretches a layer past 1.5x within log 1.5 / log 1.1 = 4.3 frames."""


def test_a_fast_zoom_fades_over_half_the_layers_life(renderer, preset, picture):
    """Where the motion stretches a layer within fewer frames than the longest fade, each
    fade lasts half the life of the layer it replaces (counted from its own renewal), and no
    fewer than SHORTEST_FADE frames: every fade is a fade of SHORTEST_FADE frames here, shorter
    than the video path's FADE_FRAMES, and each renewed layer is shown alone before the next
    renewal."""
    states = zoom_states(renderer, preset, picture, FAST_ZOOM, 24)
    renewals = [t for t, state in enumerate(states) if state[1] == 0.0]
    assert len(renewals) >= 3, renewals
    lives = np.diff([0, *renewals])
    for t, life in zip(renewals, lives, strict=True):
        assert states[t][5] == fade_length(int(life)) == SHORTEST_FADE < FADE_FRAMES
        assert [states[t + k][1] for k in range(SHORTEST_FADE)] == list(range(SHORTEST_FADE))
        assert states[t + SHORTEST_FADE][1] == -1.0
        assert life > SHORTEST_FADE


def bilinear_at_pixels(coarse: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The texture unit's bilinear filter (clamped at the edges) of ``coarse`` (rows, columns,
    channels) at the centres of a grid of ``size`` = (W, H) pixels covering the same frame."""
    rows, columns = coarse.shape[:2]

    def taps(count, extent):
        c = (np.arange(count) + 0.5) / count * extent - 0.5
        low = np.floor(c)
        return (np.clip(low, 0, extent - 1).astype(int),
                np.clip(low + 1, 0, extent - 1).astype(int), (c - low)[:, None])

    x0, x1, fx = taps(size[0], columns)
    y0, y1, fy = taps(size[1], rows)
    along_x = coarse[:, x0] * (1 - fx) + coarse[:, x1] * fx
    return along_x[y0] * (1 - fy[:, :, None]) + along_x[y1] * fy[:, :, None]


@pytest.mark.parametrize("name", ["stipple", "hatching"])
def test_moving_strokes_read_the_control_maps_resampled_to_the_frame(renderer, picture, name):
    """The control maps that moving strokes read, one texel a pixel: the bilinear interpolant
    of the control maps at the pixel centres, to the texture unit's weight precision (at least
    8 fractional bits: each axis's weight off by 2⁻⁸ moves the value by 2⁻⁸ of the largest
    difference between neighbouring texels along it, plus float32 rounding), and the rotation
    (hatching's, an angle) the nearest control texel exactly."""
    from stylize.engine.presets import parse_assignment
    from stylize.photo.jobs import photo_preset

    preset = photo_preset(name, [parse_assignment("frequency=40")])
    quad = QuadProgram(renderer.ctx, picture)
    try:
        with FramePostProcessor(renderer, preset, SIZE) as post:
            quad.draw(0, (0.0, 0.0))
            post.process(quad.color, motion_texture=quad.motion)
            width, height = post.control_size
            coarse = np.frombuffer(post._params.read(), np.float32).reshape(height, width, 4)
            fine = read_all(post._fine[0])
            rotation = bool(post._layers[-1].flags & FLAG_ROTATION)
    finally:
        quad.release()
    assert fine.shape == (SIZE[1], SIZE[0], 4)
    expected = bilinear_at_pixels(coarse, SIZE)
    step = max(float(np.abs(np.diff(coarse, axis=axis)).max()) for axis in (0, 1))
    filtered = slice(1, 4) if rotation else slice(0, 4)
    rounding = 1e-6 * float(np.abs(coarse).max())
    assert np.abs(fine[..., filtered] - expected[..., filtered]).max() <= (
        2 * step / 256 + rounding)
    assert rotation == (name == "hatching")
    if rotation:
        xs = np.minimum((np.arange(SIZE[0]) + 0.5) * width // SIZE[0], width - 1).astype(int)
        ys = np.minimum((np.arange(SIZE[1]) + 0.5) * height // SIZE[1], height - 1).astype(int)
        assert np.array_equal(fine[..., 0], coarse[ys][:, xs, 0])


DISC_SIZE = (64, 48)
DISC_CENTRE = (22.0, 24.0)
DISC_RADIUS = 11.0
DISC_VELOCITY = (2.5, 0.5)
"""Pixels a frame, fractional, so that the disc's edge crosses texels part-way and bilinear
lookups of the frame before straddle it."""
BACKDROP_DEPTH = 0.8
"""Linear depth of the static backdrop; the disc is nearer, or as near where it stands on it."""
DISC_BAND = 3.0
"""Backdrop pixels within this many pixels of the disc's edge are checked."""
COORDS_TOLERANCE = 1e-3
"""Pixels. The maps are affine (the backdrop's the screen grid, the disc's the grid moved by
its motion), and bilinear lookups and linear continuation reproduce an affine map exactly up to
float32 rounding: coordinates up to 1.4 frame heights carry 2⁻²³ · 1.4 · 48 = 8e-6 pixels of
error each frame, under 1e-4 over the frames here. Mixing in the other surface's coordinates
moves them by a fraction of the disc's motion since the strokes were laid, 2.5 pixels a frame."""


def disc_coords(renderer, preset, frames: int, disc_depth: float):
    """A static backdrop with a disc moving across it at DISC_VELOCITY, drawn with its exact
    motion vectors and a linear depth buffer: per frame after the first, the layer shown's
    coordinates (pixels, read back for the test), the disc's mask and the renewal state."""
    width, height = DISC_SIZE
    xs, ys = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    ctx = renderer.ctx
    color = ctx.texture(DISC_SIZE, 4, dtype="f4")
    motion = ctx.texture(DISC_SIZE, 2, dtype="f4")
    depth = ctx.depth_texture(DISC_SIZE)
    out = []
    try:
        with FramePostProcessor(renderer, preset, DISC_SIZE) as post:
            for t in range(frames):
                cx = DISC_CENTRE[0] + t * DISC_VELOCITY[0]
                cy = DISC_CENTRE[1] + t * DISC_VELOCITY[1]
                disc = np.hypot(xs - cx, ys - cy) < DISC_RADIUS
                rgba = np.where(disc[..., None], (0.35, 0.35, 0.35, 1.0), (0.7, 0.7, 0.7, 1.0))
                color.write(rgba.astype(np.float32).tobytes())
                vectors = np.where(disc[..., None], (-DISC_VELOCITY[0], -DISC_VELOCITY[1]),
                                   (0.0, 0.0))
                motion.write(vectors.astype(np.float32).tobytes())
                depth.write(np.where(disc, disc_depth, BACKDROP_DEPTH).astype(np.float32)
                            .tobytes())
                post.process(color, depth_texture=depth, motion_texture=motion)
                state = np.frombuffer(post._states[post._advected % 2].read(), np.float32)
                coords = read_all(post._coords[post._advected % 2])
                layer = int(state[0] > 0.5)
                if t > 0:
                    out.append((t, coords[..., 2 * layer:2 * layer + 2] * height,
                                np.hypot(xs - cx, ys - cy), state.copy()))
    finally:
        for texture in (color, motion, depth):
            texture.release()
    return out, xs, ys


@pytest.mark.parametrize("disc_depth", [0.3, BACKDROP_DEPTH],
                         ids=["in-front", "touching"])
def test_a_static_backdrop_beside_a_moving_disc_keeps_its_strokes(renderer, preset,
                                                                   disc_depth):
    """A disc moving over a static backdrop (a still camera): the backdrop's strokes stay
    where they are, on the screen grid, within DISC_BAND pixels of the disc's edge too (both
    where the disc uncovers it and where it is about to cover it), and the disc's strokes move
    with it, its coordinates the grid moved by its motion, up to its edge. A lookup of the
    frame before that mixes in the other surface's coordinates (the disc's into the backdrop
    next to it, or the backdrop's into the disc's rim) stretches the strokes there into
    streaks along the motion. "touching": the disc at the backdrop's distance, as an object
    standing on the floor, where only the motion vectors tell the surfaces apart."""
    frames, xs, ys = disc_coords(renderer, preset, 8, disc_depth)
    for t, coords, radius, state in frames:
        assert state[0] == 0.0 and state[1] == -1.0, state  # no renewal: the maps are affine
        band = (radius >= DISC_RADIUS) & (radius <= DISC_RADIUS + DISC_BAND)
        disc = radius < DISC_RADIUS
        backdrop = np.hypot(coords[..., 0] - xs, coords[..., 1] - ys)
        moved = np.hypot(coords[..., 0] - (xs - t * DISC_VELOCITY[0]),
                         coords[..., 1] - (ys - t * DISC_VELOCITY[1]))
        assert backdrop[band].max() <= COORDS_TOLERANCE, (t, backdrop[band].max())
        assert moved[disc].max() <= COORDS_TOLERANCE, (t, moved[disc].max())
