"""The live framebuffer API (stylize.live.FramePostProcessor) in the session's context, which
plays the caller's: same compositing as photographs, frames without leaks or GL errors, the
caller's state kept, and control maps computed on the GPU that do what they say."""

from __future__ import annotations

import gc
import subprocess
import sys
from pathlib import Path

import moderngl
import numpy as np
import pytest

from stylize.base.errors import StylizeError
from stylize.engine.glsl import load_shader
from stylize.engine.presets import load_preset
from stylize.io.images import read_image
from stylize.live.postprocess import FramePostProcessor
from stylize.photo import stylize_photo

from .test_photo import (
    MEAN_DIRECTION_TOLERANCE_DEG,
    ink_per_band,
    lightness_ramp,
    line_preset,
    mean_orientation,
    orientation_error,
)


def upload(ctx, rgb: np.ndarray) -> moderngl.Texture:
    height, width = rgb.shape[:2]
    return ctx.texture((width, height), 3, np.ascontiguousarray(rgb, np.float32).tobytes(),
                       dtype="f4")


def read(texture: moderngl.Texture) -> np.ndarray:
    width, height = texture.size
    return np.frombuffer(texture.read(), np.float32).reshape(height, width, -1)[..., :3].copy()


def test_live_frames_composite_exactly_as_photos(renderer, gl_context):
    # With maps that both paths compute alike (a flat colour: no structure, every source
    # "none" but the colour, no random tints), the GPU frame and stylize_photo run the same
    # noise with the same uniforms and the same compositing arithmetic, over two layers,
    # "over" then "multiply", with impasto: they may differ only by float32 rounding and the
    # GPU's exp/pow (a few ulps; measured 2e-7). Tolerance 1e-5. Live frames drive the layers
    # with the frame's own tone, so the photo is stylized with tone "none" (no calibration).
    width, height = 96, 64
    photo = np.empty((height, width, 3), np.float32)
    photo[:] = (0.6, 0.3, 0.1)
    preset = load_preset("painterly", [
        "photo.rotation=\"none\"", "photo.scale=\"none\"", "photo.randomness=\"none\"",
        "photo.color_variation=0", "photo.tint_variation=0", "photo.impasto=0.05",
        "photo.layers.0.density=\"none\"", "photo.layers.0.composite=\"multiply\"",
        "photo.tone=\"none\"",
    ])
    cpu = stylize_photo(renderer, photo, preset)
    frame = upload(gl_context, photo)
    try:
        with FramePostProcessor(renderer, preset, (width, height)) as post:
            post.process(frame)
            gpu = read(post.output_texture)
    finally:
        frame.release()
    assert cpu.std() > 0.01  # strokes are there to compare
    np.testing.assert_allclose(gpu, cpu, atol=1e-5)


def _scene_textures(ctx, width, height):
    rng = np.random.default_rng(5)
    color = upload(ctx, rng.uniform(0.0, 1.0, (height, width, 3)))
    normals = np.dstack([rng.uniform(-1, 1, (height, width, 2)), np.ones((height, width))])
    normal = upload(ctx, normals / np.linalg.norm(normals, axis=2, keepdims=True))
    depth = ctx.depth_texture((width, height),
                              rng.uniform(0.2, 0.9, (height, width)).astype("f4").tobytes())
    return color, normal, depth


GL_KINDS = (moderngl.Texture, moderngl.Framebuffer, moderngl.Renderbuffer, moderngl.Sampler,
            moderngl.Scope, moderngl.Buffer, moderngl.VertexArray)


def _is_live_gl_object(o) -> bool:
    try:
        return isinstance(o, GL_KINDS) and type(getattr(o, "mglo", None)).__name__ != (
            "InvalidObject")
    except ReferenceError:  # a weakref.proxy whose object is gone (other libraries make them)
        return False


def live_gl_objects() -> int:
    """moderngl objects alive and not released, in the whole process."""
    return sum(1 for o in gc.get_objects() if _is_live_gl_object(o))


@pytest.fixture
def creations(gl_context, monkeypatch):
    """Counts every GL object made through the context from now on."""
    counts = {"made": 0}
    for name in ("texture", "depth_texture", "framebuffer", "renderbuffer", "sampler",
                 "scope", "buffer", "vertex_array", "program"):
        original = getattr(gl_context, name)

        def counted(*args, _original=original, **kwargs):
            counts["made"] += 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(gl_context, name, counted)
    return counts


def test_many_frames_without_leaks_or_gl_errors(renderer, gl_context, creations):
    # Every GL object is made in the constructor: frames after the first make none, leave
    # no GL error and nothing queued for collection (ctx.objects), the number of live GL
    # objects stays the same, and the same frame gives the same pixels every time.
    width, height = 64, 48
    color, normal, depth = _scene_textures(gl_context, width, height)
    target_texture = gl_context.texture((width, height), 4, dtype="f4")
    target = gl_context.framebuffer(color_attachments=[target_texture])
    post = FramePostProcessor(renderer, load_preset("hatching"), (width, height),
                              depth_range=(0.5, 20.0))
    try:
        post.process(color, depth_texture=depth, normal_texture=normal,
                     target_framebuffer=target)
        first = read(target_texture)
        made, alive, queued = creations["made"], live_gl_objects(), len(gl_context.objects)
        for _ in range(4):
            post.process(color, depth_texture=depth, normal_texture=normal,
                         target_framebuffer=target)
            assert gl_context.error == "GL_NO_ERROR"
        assert creations["made"] == made
        assert live_gl_objects() == alive
        assert len(gl_context.objects) == queued
        np.testing.assert_array_equal(read(target_texture), first)
        assert first.std() > 0.05
    finally:
        post.release()
        renderer.unbind()  # the caller's framebuffer is bound: never release a bound one
        target.release()
        target_texture.release()
        for texture in (color, normal, depth):
            texture.release()


def test_release_frees_what_the_processor_made(renderer):
    renderer.program("fullscreen.vert", "live_analysis.frag")  # programs belong to the renderer
    alive = live_gl_objects()
    post = FramePostProcessor(renderer, load_preset("stipple"), (32, 24))
    assert live_gl_objects() > alive
    post.release()
    post.release()  # twice is harmless
    assert live_gl_objects() == alive
    with pytest.raises(StylizeError, match="released"):
        post.process(None)


def test_caller_state_is_kept(renderer, gl_context):
    # The caller's framebuffer has a depth buffer cleared to 0 (everything in front) and the
    # depth test on: the stylized frame must land anyway (the processor draws with its own
    # state), and afterwards the caller's depth test is on again (a draw at depth 0.5 is
    # rejected), its framebuffer is bound and its texture settings are untouched.
    width, height = 48, 32
    color, _, _ = _scene_textures(gl_context, width, height)
    color.filter = (moderngl.NEAREST, moderngl.NEAREST)
    target_texture = gl_context.texture((width, height), 4, dtype="f4")
    target_depth = gl_context.depth_renderbuffer((width, height))
    target = gl_context.framebuffer(color_attachments=[target_texture],
                                    depth_attachment=target_depth)
    vertex = load_shader("fullscreen.vert").text
    fragment = "#version 430\nout vec4 c;\nvoid main() { c = vec4(1.0, 0.0, 1.0, 1.0); }\n"
    magenta = gl_context.program(vertex_shader=vertex, fragment_shader=fragment)
    magenta_vao = gl_context.vertex_array(magenta, [])
    post = FramePostProcessor(renderer, load_preset("stipple"), (width, height))
    try:
        target.use()
        target.clear(0.0, 0.0, 0.0, 0.0, depth=0.0)
        gl_context.enable_only(moderngl.DEPTH_TEST)
        post.process(color, target_framebuffer=target)
        stylized = read(target_texture)
        assert stylized.mean() > 0.2  # paper and dots, not the black clear colour
        magenta_vao.render(moderngl.TRIANGLES, vertices=3)  # into the bound framebuffer
        np.testing.assert_array_equal(read(target_texture), stylized)  # depth test: rejected
        gl_context.disable(moderngl.DEPTH_TEST)
        magenta_vao.render(moderngl.TRIANGLES, vertices=3)
        assert np.allclose(read(target_texture), (1.0, 0.0, 1.0))  # it was still bound
        assert color.filter == (moderngl.NEAREST, moderngl.NEAREST)
        assert target.viewport == (0, 0, width, height)
    finally:
        gl_context.enable_only(moderngl.NOTHING)
        post.release()
        magenta_vao.release()
        magenta.release()
        renderer.unbind()
        for obj in (target, target_texture, target_depth):
            obj.release()
        color.release()


def test_live_density_follows_luminance(renderer, gl_context):
    # As for photos (test_photo.test_darker_regions_get_more_ink), from the GPU's own maps.
    ramp = lightness_ramp(256, 128)
    preset = load_preset("stipple")
    frame = upload(gl_context, ramp)
    try:
        with FramePostProcessor(renderer, preset, (256, 128)) as post:
            post.process(frame)
            ink = ink_per_band(read(post.output_texture), preset.extra["photo"]["paper"])
    finally:
        frame.release()
    assert np.all(np.diff(ink) < 0.0), ink.round(3)
    assert ink[0] - ink[-1] > 0.5


@pytest.mark.parametrize("normal_deg", [20.0, 110.0])
def test_strokes_run_across_screen_space_normals(renderer, gl_context, normal_deg):
    # A flat frame (no image structure) with the surface seen edge-on, its view-space normal
    # n = (cos a, sin a, 0): strokes run perpendicular to n on screen. With rows going down
    # (rows_down), view-space y points up the picture, so n lies at -a in frame axes and the
    # strokes at 90° - a. Tolerance as for photos' stripes.
    width = height = 128
    a = np.deg2rad(normal_deg)
    frame = upload(gl_context, np.full((height, width, 3), 0.5, np.float32))
    normals = np.zeros((height, width, 3), np.float32)
    normals[..., 0], normals[..., 1] = np.cos(a), np.sin(a)
    normal = upload(gl_context, normals)
    try:
        with FramePostProcessor(renderer, line_preset(), (width, height)) as post:
            post.process(frame, normal_texture=normal)
            out = read(post.output_texture)
    finally:
        frame.release()
        normal.release()
    got = mean_orientation(out, 16, pre_blur=1.5)
    error = orientation_error(got, np.pi / 2 - a)
    assert np.rad2deg(error) < MEAN_DIRECTION_TOLERANCE_DEG


def test_unavailable_sources_and_bad_frames_are_refused(renderer, gl_context):
    with pytest.raises(StylizeError, match=r"^photo\.density: 'saliency'"):
        FramePostProcessor(renderer, line_preset(density="saliency"), (16, 16))
    with pytest.raises(StylizeError, match="frame size"):
        FramePostProcessor(renderer, line_preset(), (0, 16))
    frame = upload(gl_context, np.zeros((8, 8, 3), np.float32))
    try:
        with FramePostProcessor(renderer, line_preset(), (16, 16)) as post:
            with pytest.raises(StylizeError, match="colour texture is 8x8"):
                post.process(frame)
    finally:
        frame.release()


def test_live_demo_runs_frames_and_prints_their_times(tmp_path):
    # The sample makes its own EGL context, so it runs in a subprocess. Two frames of the
    # moving scene: a time printed per frame, and the saved picture's stylized half is ink on
    # paper (light with dark strokes), unlike the rendered half.
    demo = Path(__file__).resolve().parent.parent / "samples" / "live_demo.py"
    result = subprocess.run([sys.executable, str(demo), "--preset", "stipple", "--frames", "2",
                             "--size", "96x64", "--save", str(tmp_path)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert sum(line.startswith("frame") and line.endswith("ms")
               for line in result.stdout.splitlines()) == 2
    saved = read_image(tmp_path / "live_stipple_000.png").rgb()
    scene, stylized = saved[:, :96], saved[:, 96:]
    assert np.percentile(stylized, 90) > 0.7 and np.percentile(stylized, 5) < 0.1
    assert np.abs(stylized - scene).mean() > 0.05


@pytest.mark.parametrize("name", ["stipple", "sketch", "pointillism"])
def test_live_frames_reproduce_the_tone_of_a_wedge(renderer, gl_context, name):
    # Live frames are driven through the same measured tone response as photographs: on a
    # step wedge and a ramp the blurred tone stays within the photos' bound (15 grey levels,
    # tests/test_photo_tone.py); uncalibrated, these presets are off by 12 to 29.
    from .test_photo_tone import TONE_BOUND, grey8, wedge_and_ramp

    photo = wedge_and_ramp()
    height, width = photo.shape[:2]
    frame = upload(gl_context, photo)
    try:
        errors = {}
        for tone in ("calibrated", "none"):
            preset = load_preset(name, [f'photo.tone="{tone}"'])
            with FramePostProcessor(renderer, preset, (width, height)) as post:
                post.process(frame)
                out = read(post.output_texture)
            errors[tone] = np.abs(grey8(out) - grey8(photo))[12:-12, 12:-12].mean()
    finally:
        frame.release()
    assert errors["calibrated"] <= TONE_BOUND
    assert errors["calibrated"] < errors["none"]
