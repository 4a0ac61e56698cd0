"""A window onto the live demo's scene, stylized every frame: a moderngl-window program that
hands its frames to :class:`stylize.live.FramePostProcessor`.

    .venv/bin/python samples/live_window.py                     # a window: needs a display
    .venv/bin/python samples/live_window.py --window headless --frames 4 --save out/window

Drag with the mouse to orbit the camera, scroll to move it nearer or farther. Keys: Right
or P the next photo preset, Left the one before; M, U, S what the strokes follow (the motion
vectors, the surfaces' uv, the screen); Esc quits. The preset, the strokes, the frame rate and
the frame's size are drawn in the top-left corner.

The scene (its meshes, shaders and the textures it draws into) is samples/live_demo.py's
``Scene``: another program's, which stylize only reads. What stylize adds is three lines:
a :class:`~stylize.engine.renderer.Renderer` on the window's context, a
``FramePostProcessor`` per preset and frame size, and its ``process`` call each frame. Then
this program shows the result in the window with its frame-rate label on top.

``--window headless`` (moderngl-window's offscreen window, on EGL) runs without a display;
``--frames N`` quits after N frames and ``--save DIR`` writes each frame shown as PNG.
``--keys right,u`` presses keys by script, one before each frame after the first.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from pathlib import Path

import cv2
import moderngl
import moderngl_window as mglw
import numpy as np
from live_demo import DISTANCE, FAR, NEAR, STROKES, Scene, orbit, stylize_frame

from stylize.engine import gl
from stylize.engine.presets import load_preset, photo_preset_names
from stylize.engine.renderer import Renderer
from stylize.io.images import srgb_decode, write_image
from stylize.live.postprocess import FramePostProcessor

# The stylized frame to the window: row 0 of the frame is its top and the window's is its
# bottom, the frame is linear and the window's 8-bit framebuffer shows values as they are
# (sRGB), and the label's text goes on top over a darkened backing so it reads on any frame.
SHOW_VERTEX = """
#version 430
void main()
{
    vec2 corner = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
    gl_Position = vec4(corner, 0.0, 1.0);
}
"""
SHOW_FRAGMENT = """
#version 430
uniform sampler2D t_frame;  // linear RGB, row 0 the top of the picture
uniform sampler2D t_label;  // text coverage 0..1, row 0 its top
uniform ivec2 u_label_at;   // the label's top-left corner, pixels from the window's top-left
out vec4 out_color;
vec3 srgb_from_linear(vec3 c)
{
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
void main()
{
    ivec2 size = textureSize(t_frame, 0);
    ivec2 from_top = ivec2(gl_FragCoord.x, size.y - 1 - int(gl_FragCoord.y));
    vec3 color = srgb_from_linear(clamp(texelFetch(t_frame, from_top, 0).rgb, 0.0, 1.0));
    ivec2 in_label = from_top - u_label_at;
    if (all(greaterThanEqual(in_label, ivec2(0)))
        && all(lessThan(in_label, textureSize(t_label, 0)))) {
        color = mix(0.3 * color, vec3(1.0), texelFetch(t_label, in_label, 0).r);
    }
    out_color = vec4(color, 1.0);
}
"""
ORBIT_PER_PIXEL = 0.008  # radians of yaw or pitch per pixel dragged
PITCH_LIMITS = (math.radians(2), math.radians(80))  # above the floor, short of overhead
DISTANCE_LIMITS = (2.5, 15.0)  # inside the far plane (FAR = 20) with the scene's radius
LABEL_EVERY_S = 0.5  # the label's frame rate is redrawn this often, so it can be read
RATE_OVER_S = 3.0  # the frame rate shown counts the frames of the last 3 s
STROKE_KEYS = {"m": "motion", "u": "uv", "s": "screen"}


def label_pixels(text: str) -> np.ndarray:
    """(H, W) uint8 coverage of ``text`` in white on black, row 0 its top, with a margin."""
    font, scale, thickness = cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1
    (width, height), baseline = cv2.getTextSize(text, font, scale, thickness)
    pixels = np.zeros((height + baseline + 8, width + 12), np.uint8)
    cv2.putText(pixels, text, (6, height + 4), font, scale, 255, thickness, cv2.LINE_AA)
    return pixels


class LiveWindow(mglw.WindowConfig):
    gl_version = (4, 3)
    title = "stylize live"
    window_size = (640, 400)
    aspect_ratio = None  # any size the window is given
    resizable = True
    vsync = False
    log_level = logging.WARNING

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--preset", default="hatching", choices=photo_preset_names(),
                            help="photo preset to start with (default hatching)")
        parser.add_argument("--strokes", choices=STROKES, default="motion",
                            help="what the strokes follow (default motion)")
        parser.add_argument("--frames", type=int, default=None,
                            help="quit after N frames (default: when the window is closed; "
                                 "4 with --window headless)")
        parser.add_argument("--save", metavar="DIR", help="write each frame shown as PNG here")
        parser.add_argument("--keys", default="",
                            help="keys pressed by script, comma-separated, one before each "
                                 "frame after the first: right, left, p, m, u, s")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.ctx.gc_mode = "context_gc"  # dropped GL objects are released here, in on_render
        args = self.argv
        self.frames = args.frames if args.frames is not None else (
            4 if self.wnd.name == "headless" else 0)
        self.save = Path(args.save) if args.save else None
        self.script = [k.strip().lower() for k in args.keys.split(",") if k.strip()]
        self.presets = photo_preset_names()
        self.preset, self.strokes = args.preset, args.strokes
        self.yaw, self.pitch, self.distance = 0.0, math.radians(23), DISTANCE
        self.renderer = Renderer(ctx=self.ctx)
        self.show = self.ctx.program(vertex_shader=SHOW_VERTEX, fragment_shader=SHOW_FRAGMENT)
        self.show["t_frame"].value = 0
        self.show["t_label"].value = 1
        self.show_vao = self.ctx.vertex_array(self.show, [])
        self.scene = self.post = self.display = self.display_fbo = self.label = None
        self.label_shows, self.label_time = None, -math.inf
        self.count, self.rate, self.stamps = 0, None, []
        keys = self.wnd.keys
        self.key_names = {keys.RIGHT: "right", keys.P: "right", keys.LEFT: "left",
                          keys.M: "m", keys.U: "u", keys.S: "s"}
        self._frame_objects(self.wnd.buffer_size)

    # -- what stylize needs: a post-processor for this preset and frame size ----------------
    def _frame_objects(self, size: tuple[int, int]) -> None:
        """The scene's and the stylized frame's textures at ``size``, and the post-processor."""
        self._release_frame_objects()
        self.scene = Scene(self.ctx, size)
        self.display = self.ctx.texture(size, 4, dtype="f4")
        self.display_fbo = self.ctx.framebuffer(color_attachments=[self.display])
        self._post_processor()

    def _post_processor(self) -> None:
        if self.post is not None:
            self.post.release()
        self.post = FramePostProcessor(self.renderer, load_preset(self.preset),
                                       self.scene.size, depth_range=(NEAR, FAR))

    def _release_frame_objects(self) -> None:
        for obj in (self.post, self.scene, self.display_fbo, self.display):
            if obj is not None:
                obj.release()
        self.post = None

    # -- input ---------------------------------------------------------------------------------
    def act(self, name: str) -> None:
        """Do what key ``name`` (:data:`key_names`' values) stands for."""
        if name in ("right", "left"):
            step = 1 if name == "right" else -1
            index = self.presets.index(self.preset) if self.preset in self.presets else 0
            self.preset = self.presets[(index + step) % len(self.presets)]
            self._post_processor()
        elif name in STROKE_KEYS:
            self.strokes = STROKE_KEYS[name]
            self.post.restart_motion()  # the strokes start afresh on the screen grid
        else:
            raise SystemExit(f"live_window.py: --keys: unknown key {name!r}")
        print(f"preset {self.preset}, strokes {self.strokes}", flush=True)

    def on_key_event(self, key, action, modifiers) -> None:
        if action == self.wnd.keys.ACTION_PRESS and key in self.key_names:
            self.act(self.key_names[key])

    def on_mouse_drag_event(self, x: int, y: int, dx: int, dy: int) -> None:
        self.yaw += dx * ORBIT_PER_PIXEL
        self.pitch = float(np.clip(self.pitch + dy * ORBIT_PER_PIXEL, *PITCH_LIMITS))

    def on_mouse_scroll_event(self, x_offset: float, y_offset: float) -> None:
        self.distance = float(np.clip(self.distance * 0.9**y_offset, *DISTANCE_LIMITS))

    def on_resize(self, width: int, height: int) -> None:
        self._frame_objects(self.wnd.buffer_size)

    # -- each frame ------------------------------------------------------------------------------
    def on_render(self, time: float, frame_time: float) -> None:
        if 0 < self.count <= len(self.script):
            self.act(self.script[self.count - 1])
        self.scene.render(time, orbit(self.yaw, self.pitch, self.distance))
        stylize_frame(self.post, self.scene, self.strokes, self.display_fbo)
        # Frames per second over the last few seconds, or over the last frame if it was
        # longer than that.
        recent = [t for t in self.stamps if t > time - RATE_OVER_S] or self.stamps[-1:]
        self.stamps = recent + [time]
        if len(self.stamps) > 1:
            self.rate = (len(self.stamps) - 1) / (self.stamps[-1] - self.stamps[0])
        self._show(time)
        if self.save is not None:
            self._save()
        rate = "-" if self.rate is None else f"{self.rate:.2f}"
        print(f"frame {self.count:3d}: {rate} frames/s  {self.preset} {self.strokes}",
              flush=True)
        self.count += 1
        gl.collect(self.ctx)  # what Python dropped, released on this, the owning, thread
        if self.frames and self.count >= self.frames:
            self.wnd.close()

    def _show(self, time: float) -> None:
        width, height = self.scene.size
        shown = (self.preset, self.strokes, width, height)
        if shown != self.label_shows or time - self.label_time >= LABEL_EVERY_S:
            rate = "-" if self.rate is None else f"{self.rate:.1f}"
            pixels = label_pixels(f"{self.preset}  strokes: {self.strokes}  {rate} fps  "
                                  f"{width}x{height}")
            if self.label is not None:
                self.label.release()
            self.label = self.ctx.texture(pixels.shape[::-1], 1, pixels.tobytes())
            self.label_shows, self.label_time = shown, time
        self.wnd.use()
        self.ctx.enable_only(moderngl.NOTHING)
        self.display.use(0)
        self.label.use(1)
        self.show["u_label_at"].value = (8, 8)
        self.show_vao.render(moderngl.TRIANGLES, vertices=3)

    def _save(self) -> None:
        """The frame as the window shows it, to a PNG (linear floats for write_image)."""
        width, height = self.wnd.fbo.size
        shown = np.frombuffer(self.wnd.fbo.read(components=3), np.uint8)
        shown = shown.reshape(height, width, 3)[::-1] / 255.0
        self.save.mkdir(parents=True, exist_ok=True)
        write_image(self.save / f"window_{self.count:03d}.png", srgb_decode(shown))

    def on_close(self) -> None:
        self._release_frame_objects()
        for obj in (self.label, self.show_vao, self.show, self.renderer):
            if obj is not None:
                obj.release()
        self.label = None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    probe = argparse.ArgumentParser(add_help=False)
    probe.add_argument("--window")
    window = probe.parse_known_args(argv)[0].window
    if window == "headless":
        if "--backend" not in argv:
            argv += ["--backend", "egl"]  # offscreen needs no display server
    elif not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("live_window.py: no display to open a window on (DISPLAY is not set); "
              "add --window headless to render offscreen", file=sys.stderr)
        return 2
    mglw.run_window_config(LiveWindow, args=argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
