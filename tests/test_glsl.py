"""The shader loader: includes, cycles, defines, #line, and compile errors that name files."""

import pytest

from stylize.glsl import ShaderSourceError, load_shader, shader_root, translate_log
from stylize.renderer import ShaderCompileError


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
    monkeypatch.setattr("stylize.glsl.shader_root", lambda: FakeRoot(broken))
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
