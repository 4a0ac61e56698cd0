"""The shader loader: includes, cycles, defines, #line, and compile errors that name files;
and a pure library function against numpy."""

import math

import pytest

from stylize.engine.glsl import ShaderSourceError, load_shader, shader_root, translate_log
from stylize.engine.renderer import ShaderCompileError


class FakeRoot:
    """A Traversable-like tree from a dict of path -> text."""

    def __init__(self, files, prefix=""):
        self.files, self.prefix = files, prefix

    def __truediv__(self, part):
        return FakeRoot(self.files, f"{self.prefix}{part}" if not self.prefix
                        else f"{self.prefix}/{part}")

    def is_file(self):
        return self.prefix in self.files

    def read_text(self, encoding="utf-8"):
        return self.files[self.prefix]


def test_includes_resolve_once_with_line_markers():
    root = FakeRoot({
        "main.frag": '#version 430\n#include "lib/a.glsl"\n#include "lib/b.glsl"\nvoid main(){}\n',
        "lib/a.glsl": 'float a_one() { return 1.0; }\n',
        "lib/b.glsl": '#include "lib/a.glsl"\nfloat b_two() { return 2.0 * a_one(); }\n',
    })
    source = load_shader("main.frag", {"FOO": 3, "BAR": True}, root=root)
    text = source.text
    assert text.splitlines()[0] == "#version 430"
    assert text.splitlines()[1:3] == ["#define FOO 3", "#define BAR 1"]
    assert text.count("float a_one()") == 1
    assert source.files == ["main.frag", "lib/a.glsl", "lib/b.glsl"]
    assert "#line 1 1" in text and "#line 1 2" in text
    # After an include, the including file's numbering resumes on the next line.
    assert "#line 3 0" in text


def test_an_include_may_carry_a_trailing_comment():
    root = FakeRoot({
        "main.frag": '#version 430\n#include "lib/a.glsl"  // a_one\nvoid main(){}\n',
        "lib/a.glsl": 'float a_one() { return 1.0; }\n',
    })
    source = load_shader("main.frag", {}, root=root)
    assert source.files == ["main.frag", "lib/a.glsl"] and "#include" not in source.text


def test_include_cycle_is_reported_with_its_chain():
    root = FakeRoot({
        "main.frag": '#version 430\n#include "lib/a.glsl"\n',
        "lib/a.glsl": '#include "lib/b.glsl"\n',
        "lib/b.glsl": '#include "lib/a.glsl"\n',
    })
    with pytest.raises(ShaderSourceError, match="main.frag -> lib/a.glsl -> lib/b.glsl -> lib/a"):
        load_shader("main.frag", root=root)


def test_missing_file_and_escape_are_errors():
    root = FakeRoot({"main.frag": '#version 430\n#include "lib/none.glsl"\n'})
    with pytest.raises(ShaderSourceError, match="not found"):
        load_shader("main.frag", root=root)
    with pytest.raises(ShaderSourceError, match="inside the shader root"):
        load_shader("../etc/passwd", root=root)


def test_logs_name_files_for_mesa_and_nvidia():
    files = ["texture.frag", "lib/lcsn.glsl"]
    assert translate_log("1:42(7): error: bad", files) == "lib/lcsn.glsl:42:7: error: bad"
    assert translate_log("0(12) : error C1008", files) == "texture.frag:12 : error C1008"


def test_compile_error_names_the_library_file_and_line(renderer, tmp_path, monkeypatch):
    broken = {
        "fullscreen.vert": (shader_root() / "fullscreen.vert").read_text("utf-8"),
        "bad.frag": '#version 430\n#include "lib/oops.glsl"\nout vec4 c;\nvoid main(){ c = '
                    'vec4(oops_value()); }\n',
        "lib/oops.glsl": "float oops_value()\n{\n    return undefined_name;\n}\n",
    }
    monkeypatch.setattr("stylize.engine.glsl.shader_root", lambda: FakeRoot(broken))
    with pytest.raises(ShaderCompileError, match=r"lib/oops\.glsl:3"):
        renderer.program("fullscreen.vert", "bad.frag")


def test_shaders_ship_with_the_package():
    root = shader_root()
    for name in ("fullscreen.vert", "texture.frag", "lib/lcsn.glsl", "lib/hash.glsl",
                 "lib/gauss.glsl"):
        node = root
        for part in name.split("/"):
            node = node / part
        assert node.is_file(), name


def fragment_output(renderer, monkeypatch, library: str, main: str, uniforms: dict,
                    size: tuple[int, int]):
    """(H, W, 4) float32 that a test fragment shader writes over a W×H float32 framebuffer:
    ``main`` (the shader's text) includes ``lib/<library>`` from the shipped sources."""
    import moderngl
    import numpy as np

    files = {
        "fullscreen.vert": (shader_root() / "fullscreen.vert").read_text("utf-8"),
        f"lib/{library}": (shader_root() / "lib" / library).read_text("utf-8"),
        # A name per library: the renderer keeps programs by their files' names.
        f"test_{library}.frag": main,
    }
    monkeypatch.setattr("stylize.engine.glsl.shader_root", lambda: FakeRoot(files))
    program = renderer.program("fullscreen.vert", f"test_{library}.frag")
    for name, data in uniforms.items():
        program[name].write(data)
    ctx = renderer.ctx
    target = ctx.texture(size, 4, dtype="f4")
    fbo = ctx.framebuffer([target])
    fbo.use()
    ctx.viewport = (0, 0, *size)
    renderer.fullscreen(program).render(moderngl.TRIANGLES, vertices=3)
    out = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32)
    renderer.unbind()
    fbo.release()
    target.release()
    return out.reshape(size[1], size[0], 4)


def test_gauss_major_axis_matches_numpy_eigh(renderer, monkeypatch):
    """lib/gauss.glsl's gauss_major_axis on a float32 framebuffer against numpy's float64
    eigendecomposition, for random, diagonal (both orders), strongly anisotropic and isotropic
    matrices: eigenvalues within 1e-5 of the larger, the axis parallel (|cos| > 1 - 1e-5)
    wherever the eigenvalues differ, and a unit vector always."""
    import numpy as np

    rng = np.random.default_rng(8)
    cases = [np.array([[a, b], [b, c]]) for a, b, c in
             [(2.0, 0.0, 1.0), (1.0, 0.0, 2.0), (1e-4, 0.0, 3.0), (3.0, 1e-6, 3.0),
              (1.0, 0.0, 1.0), (40.0, 6.3, 1.0)]]
    for _ in range(10):
        root = rng.normal(size=(2, 2))
        cases.append(root @ root.T)
    values = np.array([(m[0, 0], m[0, 1], m[1, 1], 0.0) for m in cases], np.float32)
    main = ('#version 430\n#include "lib/gauss.glsl"\nuniform vec4 u_m[16];\nout vec4 c;\n'
            "void main(){ c = gauss_major_axis(u_m[int(gl_FragCoord.x)].xyz); }\n")
    out = fragment_output(renderer, monkeypatch, "gauss.glsl", main,
                          {"u_m": values.tobytes()}, (len(cases), 1))[0]
    for m, (x, y, major, minor) in zip(cases, out, strict=True):
        eigenvalues, vectors = np.linalg.eigh(m)
        scale = eigenvalues[1]
        assert major == pytest.approx(eigenvalues[1], abs=1e-5 * scale)
        assert minor == pytest.approx(max(eigenvalues[0], 0.0), abs=1e-5 * scale)
        assert math.hypot(x, y) == pytest.approx(1.0, abs=1e-6)
        if eigenvalues[1] - eigenvalues[0] > 1e-3 * scale:
            assert abs(x * vectors[0, 1] + y * vectors[1, 1]) > 1 - 1e-5


def test_tangent_frame_mapped_matches_float64_gram_schmidt(renderer, monkeypatch):
    """lib/tangent.glsl's tangent_frame_mapped on a float32 framebuffer against the same
    construction in float64: N' = normalize(m.x T + m.y B + m.z N), then T and B
    orthonormalised against it. Random frames (both handednesses) and normal-map normals,
    the flat normal (0, 0, 1) among them: within 1e-5, orthonormal to 1e-5, and the flat
    normal gives the frame back."""
    import numpy as np

    rng = np.random.default_rng(11)
    frames, normals = [], []
    for i in range(16):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        t, b, n = q[:, 0], q[:, 1] * (1 if i % 2 else -1), q[:, 2]
        m = np.array([0.0, 0.0, 1.0]) if i < 2 else rng.normal(size=3) * (0.6, 0.6, 0.0)
        m[2] = 1.0 if i < 2 else abs(rng.normal()) + 0.3
        frames.append((t, b, n))
        normals.append(m)
    packed = np.zeros((16, 4, 4), np.float32)
    for i, ((t, b, n), m) in enumerate(zip(frames, normals, strict=True)):
        packed[i, :, :3] = (t, b, n, m)
    main = ('#version 430\n#include "lib/tangent.glsl"\nuniform vec4 u_in[64];\n'
            "out vec4 c;\nvoid main(){ int i = int(gl_FragCoord.x); int row = "
            "int(gl_FragCoord.y);\n TangentFrame f = TangentFrame(u_in[4 * i].xyz, "
            "u_in[4 * i + 1].xyz, u_in[4 * i + 2].xyz);\n TangentFrame g = "
            "tangent_frame_mapped(f, u_in[4 * i + 3].xyz);\n c = vec4(row == 0 ? g.t : "
            "row == 1 ? g.b : g.n, 1.0); }\n")
    out = fragment_output(renderer, monkeypatch, "tangent.glsl", main,
                          {"u_in": packed.tobytes()}, (16, 3))
    for i, ((t, b, n), m) in enumerate(zip(frames, normals, strict=True)):
        n2 = m[0] * t + m[1] * b + m[2] * n
        n2 /= np.linalg.norm(n2)
        t2 = t - n2 * (n2 @ t)
        t2 /= np.linalg.norm(t2)
        b2 = b - n2 * (n2 @ b) - t2 * (t2 @ b)
        b2 /= np.linalg.norm(b2)
        got_t, got_b, got_n = (out[row, i, :3].astype(np.float64) for row in range(3))
        for got, want in ((got_t, t2), (got_b, b2), (got_n, n2)):
            assert np.abs(got - want).max() < 1e-5, i
        assert abs(got_t @ got_b) < 1e-5 and abs(got_t @ got_n) < 1e-5
        assert abs(got_b @ got_n) < 1e-5
        if i < 2:
            assert np.abs(got_n - n).max() < 1e-6 and np.abs(got_b - b).max() < 1e-6
