"""GpuResources: every object a set makes is released with it, framebuffers are never left
bound after release, and a released set or renderer refuses to make more."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from stylize.base.errors import StylizeError
from stylize.engine.presets import load_preset
from stylize.engine.renderer import Renderer, noise_defines
from stylize.engine.resources import set_uniforms


def _released(obj) -> bool:
    return type(obj.mglo).__name__ == "InvalidObject"


def test_a_scope_releases_what_it_made_and_leaves_a_valid_binding(renderer):
    with renderer.resources() as scope:
        texture = scope.texture((8, 4), 4, np.zeros((4, 8, 4), np.float32),
                                filter=moderngl.NEAREST, clamp=True)
        fbo = scope.framebuffer([texture], scope.depth_renderbuffer((8, 4)))
        fbo.use()
        assert texture.filter == (moderngl.NEAREST, moderngl.NEAREST)
        assert not texture.repeat_x and not texture.repeat_y
    assert _released(texture) and _released(fbo)
    assert scope.released
    # The released framebuffer was bound: the set bound the renderer's own first, so making
    # the next framebuffer raises no GL error (the autouse fixture checks).
    with renderer.resources() as again:
        again.framebuffer([again.texture((2, 2))]).use()
    with pytest.raises(RuntimeError, match="released"):
        scope.texture((1, 1))


def test_release_object_frees_one_and_keeps_the_rest(renderer):
    with renderer.resources() as gpu:
        kept, dropped = gpu.texture((2, 2)), gpu.texture((2, 2))
        gpu.release_object(dropped)
        assert _released(dropped) and not _released(kept)
    assert _released(kept)


def test_a_renderer_releases_sets_still_alive_with_it(gl_context, renderer):
    own = Renderer(ctx=gl_context)
    left_open = own.resources().texture((2, 2))
    own.render_texture(load_preset("hive"), size=(4, 4))  # binds and releases framebuffers
    own.release()
    assert _released(left_open)
    with pytest.raises(StylizeError, match="released"):
        own.resources()
    # The borrowed context is left with a valid binding: the next render raises no GL error.
    renderer.render_texture(load_preset("hive"), size=(4, 4))


def test_a_borrowing_renderer_gives_the_callers_binding_back(gl_context, renderer):
    with renderer.resources() as theirs:
        fbo = theirs.framebuffer([theirs.texture((2, 2))])
        fbo.use()
        borrower = Renderer(ctx=gl_context)
        borrower.render_texture(load_preset("hive"), size=(4, 4))
        fbo.use()  # as a caller does before drawing its own frame
        borrower.release()
        assert gl_context.fbo is fbo


def test_set_uniforms_transposes_matrices_and_skips_dropped_uniforms(renderer):
    mesh = renderer.program("mesh.vert", "mesh.frag",
                            {**noise_defines("none"), "LCSN_MOMENTS": 0, "MESH_BAKED": 0})
    matrix = np.arange(16, dtype=np.float64).reshape(4, 4)
    set_uniforms(mesh, {"u_clip_from_world": matrix, "u_not_there": 1.0})
    stored = np.frombuffer(mesh["u_clip_from_world"].read(), np.float32).reshape(4, 4)
    np.testing.assert_array_equal(stored, matrix.T)  # column-major, as GLSL stores it
    texture = renderer.program("fullscreen.vert", "texture.frag", noise_defines())
    set_uniforms(texture, {"u_frequency": 3.0, "u_not_there": 1.0})
    assert texture["u_frequency"].value == 3.0
