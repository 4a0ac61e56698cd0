"""Live framebuffer post-processing: a moving trimesh scene, stylized frame after frame.

The ``Scene`` class plays "another ModernGL program": it owns its shaders, its meshes (made
with trimesh) and its framebuffer of colour, view-space normals and depth textures. Each
frame it draws the scene, then hands those textures to a
:class:`stylize.live.FramePostProcessor`, which draws the stylized frame into the program's
display framebuffer on the GPU (no pixels go through the CPU), and the frame time is printed.

    .venv/bin/python samples/live_demo.py --preset hatching --frames 20 --save out/live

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

from stylize import gl
from stylize.images import write_image
from stylize.live import FramePostProcessor
from stylize.model import parse_size
from stylize.presets import load_preset
from stylize.renderer import Renderer

NEAR, FAR = 0.5, 20.0

# The program's own shaders: Lambert shading plus a rim of sky light, linear colour out.
SCENE_VERTEX = """
#version 430
uniform mat4 u_clip_from_world;
uniform mat4 u_view_from_world;
uniform mat4 u_world_from_model;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_world_normal;
out vec3 v_view_normal;
void main()
{
    vec4 world = u_world_from_model * vec4(in_position, 1.0);
    v_world_normal = mat3(u_world_from_model) * in_normal;
    v_view_normal = mat3(u_view_from_world) * v_world_normal;
    gl_Position = u_clip_from_world * world;
}
"""
SCENE_FRAGMENT = """
#version 430
uniform vec3 u_albedo;
uniform vec3 u_light;  // unit direction toward the light, world space
in vec3 v_world_normal;
in vec3 v_view_normal;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_normal;
void main()
{
    vec3 n = normalize(v_world_normal);
    float sun = max(dot(n, u_light), 0.0);
    float sky = 0.5 + 0.5 * n.y;
    out_color = vec4(u_albedo * (0.85 * sun + 0.15 * sky), 1.0);
    out_normal = vec4(normalize(v_view_normal), 1.0);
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


class Scene:
    """A torus, a sphere and a box turning on a floor, drawn into colour, normal and depth
    textures."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        self.ctx = ctx
        self.size = size
        self.program = ctx.program(vertex_shader=SCENE_VERTEX, fragment_shader=SCENE_FRAGMENT)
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
            # Unshared vertices per face: flat normals for the box, smooth enough elsewhere.
            vertices = np.hstack([mesh.vertices, mesh.vertex_normals]).astype(np.float32)
            vbo = ctx.buffer(vertices.tobytes())
            ibo = ctx.buffer(np.asarray(mesh.faces, dtype=np.int32).tobytes())
            self.buffers += [vbo, ibo]
            self.vaos.append(ctx.vertex_array(self.program, [(vbo, "3f 3f", "in_position",
                                                              "in_normal")], ibo))
        self.color = ctx.texture(size, 4, dtype="f4")
        self.normal = ctx.texture(size, 4, dtype="f4")
        self.depth = ctx.depth_texture(size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.normal],
                                   depth_attachment=self.depth)

    def render(self, t: float) -> None:
        width, height = self.size
        view = orbit(0.3 * t, math.radians(23), 6.5)
        clip = perspective(math.radians(45), width / height, NEAR, FAR) @ view
        self.program["u_clip_from_world"].write(_matrix(clip))
        self.program["u_view_from_world"].write(_matrix(view))
        light = np.array([0.5, 0.9, 0.3])
        self.program["u_light"].value = tuple(light / np.linalg.norm(light))
        placements = [
            trimesh.transformations.rotation_matrix(t, (1, 0.3, 0)) @
            trimesh.transformations.translation_matrix((0, 0, 0)),
            trimesh.transformations.translation_matrix((2.2, 0.6 * abs(math.sin(2 * t)) - 0.3,
                                                        -0.5)),
            trimesh.transformations.translation_matrix((-2.2, -0.4, 0.4)) @
            trimesh.transformations.rotation_matrix(0.7 * t, (0, 1, 0)),
            np.eye(4),
        ]
        self.fbo.use()
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.fbo.clear(0.8, 0.84, 0.9, 1.0, depth=1.0)
        for vao, (_, albedo), world in zip(self.vaos, self.objects, placements, strict=True):
            self.program["u_world_from_model"].write(_matrix(world))
            self.program["u_albedo"].value = albedo
            vao.render()

    def release(self) -> None:
        for obj in (*self.vaos, *self.buffers, self.fbo, self.color, self.normal, self.depth,
                    self.program):
            obj.release()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="hatching", help="photo preset (default hatching)")
    parser.add_argument("--size", default="480x320", help="frame WxH (default 480x320)")
    parser.add_argument("--frames", type=int, default=20, help="frames to draw (default 20)")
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
            post.process(scene.color, depth_texture=scene.depth, normal_texture=scene.normal,
                         target_framebuffer=display_fbo)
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
