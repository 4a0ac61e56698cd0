"""Live framebuffer post-processing: a moving trimesh scene, stylized frame after frame.

The ``Scene`` class plays "another ModernGL program": it owns its shaders, its meshes (made
with trimesh) and its framebuffer of colour, view-space normals, motion vectors, surface uv
and depth textures. Each frame it draws the scene, then hands those textures to a
:class:`stylize.live.FramePostProcessor`, which draws the stylized frame into the program's
display framebuffer on the GPU (no pixels go through the CPU), and the frame time is printed.

    .venv/bin/python samples/live_demo.py --preset hatching --frames 20 --save out/live

The program knows its own transforms, so its motion vectors are exact: its vertex shader
projects every vertex with this frame's and the last frame's matrices (camera and object),
and the fragment shader writes the difference, the previous position minus the current one
in pixels, as engines do for temporal anti-aliasing. ``--strokes`` picks what the strokes
follow: ``motion`` (those motion vectors: the strokes are carried along with the scene),
``uv`` (each surface's own coordinates: the strokes are drawn on it) or ``screen`` (the
strokes fixed to the screen, the scene sliding under them, for comparison).

With ``--save DIR`` a few frames are read back (outside the timed part) and written as PNG,
with the unstylized frame beside them.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import moderngl
import numpy as np
import trimesh

from stylize.engine import gl
from stylize.engine.model import parse_size
from stylize.engine.presets import load_preset
from stylize.engine.renderer import Renderer
from stylize.io.images import write_image
from stylize.live.postprocess import FramePostProcessor

NEAR, FAR = 0.5, 20.0
FOV_Y = math.radians(45)
DISTANCE = 6.5
STROKES = ("motion", "uv", "screen")
UV_UNIT = 2.0 * DISTANCE * math.tan(FOV_Y / 2)
"""World length of one unit of the surfaces' uv: the frame's height at the orbit's distance,
so that the preset's ``frequency`` (cells per unit of uv) gives strokes of about the size
they have on the screen."""
SKY_UV = 64.0
"""uv offset of the sky, which has no surface: screen-fixed coordinates far from any
surface's (the largest is the floor's, 12 / UV_UNIT)."""
SKY = (0.8, 0.84, 0.9)

# The program's own shaders: Lambert shading plus a rim of sky light, linear colour out.
SCENE_VERTEX = """
#version 430
uniform mat4 u_clip_from_world;
uniform mat4 u_view_from_world;
uniform mat4 u_world_from_model;
uniform mat4 u_previous_clip_from_world;   // the last frame's, for the motion vectors
uniform mat4 u_previous_world_from_model;
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
out vec3 v_world_normal;
out vec3 v_view_normal;
out vec4 v_previous_clip;
out vec2 v_uv;
void main()
{
    vec4 world = u_world_from_model * vec4(in_position, 1.0);
    v_world_normal = mat3(u_world_from_model) * in_normal;
    v_view_normal = mat3(u_view_from_world) * v_world_normal;
    v_previous_clip = u_previous_clip_from_world * u_previous_world_from_model
                      * vec4(in_position, 1.0);
    v_uv = in_uv;
    gl_Position = u_clip_from_world * world;
}
"""
SCENE_FRAGMENT = """
#version 430
uniform vec3 u_albedo;
uniform vec3 u_light;       // unit direction toward the light, world space
uniform vec2 u_frame_size;  // W, H, pixels
in vec3 v_world_normal;
in vec3 v_view_normal;
in vec4 v_previous_clip;
in vec2 v_uv;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_motion;  // xy: motion vector, pixels; z: last frame's depth
layout(location = 3) out vec2 out_uv;
void main()
{
    vec3 n = normalize(v_world_normal);
    float sun = max(dot(n, u_light), 0.0);
    float sky = 0.5 + 0.5 * n.y;
    out_color = vec4(u_albedo * (0.85 * sun + 0.15 * sky), 1.0);
    out_normal = vec4(normalize(v_view_normal), 1.0);
    // The same point one frame earlier, in window coordinates (pixels, depth 0..1): the
    // perspective divide per fragment, as the rasterizer does for gl_FragCoord.
    vec3 previous = v_previous_clip.xyz / v_previous_clip.w * 0.5 + 0.5;
    out_motion = vec4(previous.xy * u_frame_size - gl_FragCoord.xy, previous.z, 0.0);
    out_uv = v_uv;
}
"""
# The sky: drawn first, over the whole frame, behind everything.
SKY_VERTEX = """
#version 430
void main()
{
    vec2 corner = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
    gl_Position = vec4(corner, 0.0, 1.0);
}
"""
SKY_FRAGMENT = """
#version 430
uniform vec3 u_sky;
uniform vec2 u_frame_size;
uniform float u_sky_uv;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_motion;
layout(location = 3) out vec2 out_uv;
void main()
{
    out_color = vec4(u_sky, 1.0);
    out_normal = vec4(0.0, 0.0, 1.0, 1.0);  // faces the viewer: no slant to follow
    out_motion = vec4(0.0, 0.0, 1.0, 0.0);  // plain, and at the far plane
    out_uv = gl_FragCoord.xy / u_frame_size.y + u_sky_uv;
}
"""


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """clip_from_view, with y flipped so that row 0 of the framebuffer is the top of the
    picture (the convention stylize reads frames in: ``rows_down=True``)."""
    f = 1.0 / math.tan(fov_y / 2)
    return np.array([
        [f / aspect, 0, 0, 0],
        [0, -f, 0, 0],
        [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
        [0, 0, -1, 0],
    ])


def orbit(yaw: float, pitch: float, distance: float) -> np.ndarray:
    """view_from_world of a camera circling the origin: turned by ``yaw`` about the vertical,
    looking down by ``pitch``, ``distance`` away."""
    rotate = trimesh.transformations.rotation_matrix
    return (trimesh.transformations.translation_matrix((0.0, 0.0, -distance))
            @ rotate(pitch, (1, 0, 0)) @ rotate(-yaw, (0, 1, 0)))


def _matrix(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()  # GL is column-major


def box_uv(corners: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(3, 2) uv of one triangle's corners (model space): the coordinates across the axis its
    normal is closest to, in UV_UNIT. Each face lies in one chart, so its uv is undistorted up
    to the chart's slant; charts meet at seams, as in any atlas."""
    axis = int(np.argmax(np.abs(normal)))
    across = [k for k in range(3) if k != axis]
    return corners[:, across] / UV_UNIT


def vertices(mesh: trimesh.Trimesh) -> np.ndarray:
    """Interleaved position, normal (the mesh's smooth vertex normals), uv of every
    triangle's corners, unshared: a corner's uv belongs to its face's chart."""
    corners = mesh.vertices[mesh.faces]
    normals = mesh.vertex_normals[mesh.faces]
    uvs = np.stack([box_uv(c, n) for c, n in zip(corners, mesh.face_normals, strict=True)])
    return np.concatenate([corners, normals, uvs], axis=2).reshape(-1, 8).astype(np.float32)


class Scene:
    """A torus, a sphere and a box turning on a floor, drawn into colour, normal, motion
    vector (RGBA32F: xy the motion, z the last frame's window depth), uv (RG32F) and depth
    textures."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        self.ctx = ctx
        self.size = size
        self.program = ctx.program(vertex_shader=SCENE_VERTEX, fragment_shader=SCENE_FRAGMENT)
        self.sky = ctx.program(vertex_shader=SKY_VERTEX, fragment_shader=SKY_FRAGMENT)
        self.sky_vao = ctx.vertex_array(self.sky, [])
        floor = trimesh.creation.box(extents=(12.0, 0.2, 12.0))
        floor.apply_translation((0.0, -1.1, 0.0))
        self.objects = [
            (trimesh.creation.torus(major_radius=1.0, minor_radius=0.38), (0.85, 0.25, 0.08)),
            (trimesh.creation.icosphere(subdivisions=4, radius=0.8), (0.2, 0.45, 0.85)),
            (trimesh.creation.box(extents=(1.2, 1.2, 1.2)), (0.9, 0.75, 0.3)),
            (floor, (0.75, 0.74, 0.7)),
        ]
        self.buffers = []
        self.vaos = []
        for mesh, _ in self.objects:
            vbo = ctx.buffer(vertices(mesh).tobytes())
            self.buffers.append(vbo)
            self.vaos.append(ctx.vertex_array(self.program, [(vbo, "3f 3f 2f", "in_position",
                                                              "in_normal", "in_uv")]))
        self.color = ctx.texture(size, 4, dtype="f4")
        self.normal = ctx.texture(size, 4, dtype="f4")
        self.motion = ctx.texture(size, 4, dtype="f4")
        self.uv = ctx.texture(size, 2, dtype="f4")
        self.depth = ctx.depth_texture(size)
        self.fbo = ctx.framebuffer(
            color_attachments=[self.color, self.normal, self.motion, self.uv],
            depth_attachment=self.depth)
        self._previous = None

    def pose(self, t: float, view: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """(view_from_world, clip_from_world, world_from_model of each object) at time t;
        the camera circles the scene unless ``view`` (a view_from_world) places it."""
        width, height = self.size
        if view is None:
            view = orbit(0.3 * t, math.radians(23), DISTANCE)
        clip = perspective(FOV_Y, width / height, NEAR, FAR) @ view
        placements = [
            trimesh.transformations.rotation_matrix(t, (1, 0.3, 0)),
            trimesh.transformations.translation_matrix((2.2, 0.6 * abs(math.sin(2 * t)) - 0.3,
                                                        -0.5)),
            trimesh.transformations.translation_matrix((-2.2, -0.4, 0.4)) @
            trimesh.transformations.rotation_matrix(0.7 * t, (0, 1, 0)),
            np.eye(4),
        ]
        return view, clip, placements

    def render(self, t: float, view: np.ndarray | None = None) -> None:
        """Draw the frame at time t (seen from ``view``, see :meth:`pose`); its motion vectors
        point to where each point was in the frame drawn before (none for the first frame, or
        after :meth:`cut`)."""
        view, clip, placements = self.pose(t, view)
        previous_clip, previous_placements = self._previous or (clip, placements)
        self._previous = (clip, placements)
        frame_size = tuple(float(v) for v in self.size)
        self.program["u_clip_from_world"].write(_matrix(clip))
        self.program["u_view_from_world"].write(_matrix(view))
        self.program["u_previous_clip_from_world"].write(_matrix(previous_clip))
        self.program["u_frame_size"].value = frame_size
        light = np.array([0.5, 0.9, 0.3])
        self.program["u_light"].value = tuple(light / np.linalg.norm(light))
        self.fbo.use()
        self.ctx.enable_only(moderngl.NOTHING)
        self.fbo.clear(depth=1.0)
        self.sky["u_sky"].value = SKY
        self.sky["u_frame_size"].value = frame_size
        self.sky["u_sky_uv"].value = SKY_UV
        self.sky_vao.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        for vao, (_, albedo), world, before in zip(self.vaos, self.objects, placements,
                                                      previous_placements, strict=True):
            self.program["u_world_from_model"].write(_matrix(world))
            self.program["u_previous_world_from_model"].write(_matrix(before))
            self.program["u_albedo"].value = albedo
            vao.render()

    def cut(self) -> None:
        """Forget the last frame: the next one has no motion."""
        self._previous = None

    def release(self) -> None:
        for obj in (*self.vaos, *self.buffers, self.sky_vao, self.fbo, self.color, self.normal,
                    self.motion, self.uv, self.depth, self.program, self.sky):
            obj.release()


def stylize_frame(post: FramePostProcessor, scene: Scene, strokes: str, target) -> None:
    """Hand the scene's textures to the post-processor; ``strokes`` picks what the strokes
    follow (:data:`STROKES`)."""
    post.process(scene.color, depth_texture=scene.depth, normal_texture=scene.normal,
                 target_framebuffer=target,
                 motion_texture=scene.motion if strokes == "motion" else None,
                 uv_texture=scene.uv if strokes == "uv" else None)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="hatching", help="photo preset (default hatching)")
    parser.add_argument("--size", default="480x320", help="frame WxH (default 480x320)")
    parser.add_argument("--frames", type=int, default=20, help="frames to draw (default 20)")
    parser.add_argument("--strokes", choices=STROKES, default="motion",
                        help="what the strokes follow: motion vectors (default), the "
                             "surfaces' uv, or the screen (fixed, for comparison)")
    parser.add_argument("--save", metavar="DIR", help="write some frames as PNG here")
    args = parser.parse_args(argv)
    size = parse_size(args.size, "--size")
    # A standalone context stands for the application's (a window's) context.
    ctx = gl.create_context()
    scene = Scene(ctx, size)
    display = ctx.texture(size, 4, dtype="f4")
    display_fbo = ctx.framebuffer(color_attachments=[display])
    renderer = Renderer(ctx=ctx)
    post = FramePostProcessor(renderer, load_preset(args.preset), size,
                              depth_range=(NEAR, FAR), rows_down=True)
    saved = []
    try:
        for frame in range(args.frames):
            start = time.perf_counter()
            scene.render(frame / 10.0)
            stylize_frame(post, scene, args.strokes, display_fbo)
            ctx.finish()  # wait for the GPU so the time printed is the frame's
            elapsed = time.perf_counter() - start
            print(f"frame {frame:3d}: {1000 * elapsed:7.1f} ms", flush=True)
            if args.save and frame % max(1, args.frames // 4) == 0:
                pixels = [np.frombuffer(t.read(), np.float32).reshape(size[1], size[0], 4)[..., :3]
                          for t in (scene.color, display)]
                saved.append((frame, np.hstack(pixels)))
        ctx.finish()
    finally:
        post.release()
        renderer.release()
        scene.release()
        display_fbo.release()
        display.release()
        gl.collect(ctx)
        ctx.release()
    if args.save:
        folder = Path(args.save)
        folder.mkdir(parents=True, exist_ok=True)
        for frame, pixels in saved:
            write_image(folder / f"live_{args.preset}_{frame:03d}.png", pixels)
        print(f"wrote {len(saved)} frames to {folder}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
