"""The layering rules of docs/ARCHITECTURE.md, checked on the source tree.

- Only the renderer (``renderer.py``, ``resources.py``) and the context module (``gl.py``)
  create GPU objects; every other module asks the renderer.
- The plain description and the core import no GPU, mesh-loading or server code.
- The HTTP adapter does not import the CLI's, and neither holds defaults of its own.
- Each adapter words a field error its own way from the same structured error.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from stylize.commands._common import cli_message
from stylize.errors import FieldError, OverrideError

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "stylize"
GPU_FACTORIES = re.compile(
    r"\bctx\.(texture|depth_texture|framebuffer|renderbuffer|depth_renderbuffer|program|"
    r"buffer|vertex_array|sampler|query|scope)\(")
GPU_OWNERS = {"renderer.py", "resources.py", "gl.py"}


def _sources(folder: Path):
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def test_only_the_renderer_creates_gpu_objects():
    offenders = [f"{p.relative_to(ROOT)}:{n}"
                 for p in _sources(PACKAGE) if p.name not in GPU_OWNERS or p.parent != PACKAGE
                 for n, line in enumerate(p.read_text("utf-8").splitlines(), start=1)
                 if GPU_FACTORIES.search(line)]
    assert offenders == []


@pytest.mark.parametrize("module", [
    "stylize.model", "stylize.presets", "stylize.kernel_pack", "stylize.gaussmath",
    "stylize.control_maps", "stylize.mesh.settings", "stylize.photo.style",
    "stylize.core.texture", "stylize.core.mesh", "stylize.core.photo",
])
def test_plain_modules_import_no_gpu_or_server_code(module):
    # A fresh interpreter: this one has loaded everything already.
    code = (f"import sys, {module}; "
            "print(sorted(m for m in ('moderngl', 'pyrender', 'trimesh', 'starlette') "
            "if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout.strip()
    assert loaded == "[]"


def test_the_server_does_not_import_the_command_line():
    # (``stylize serve`` is a command that starts the server: that way round is fine.)
    for path in _sources(PACKAGE / "server"):
        text = path.read_text("utf-8")
        assert not re.search(r"from \.\.commands\b|stylize\.commands\b", text), path


def test_adapters_define_no_defaults():
    # A module-level DEFAULT_* constant in an adapter is a rule that belongs to the core.
    pattern = re.compile(r"^(DEFAULT_\w+|\w+_DEFAULTS?)\s*=", re.M)
    for folder in ("commands", "server"):
        for path in _sources(PACKAGE / folder):
            assert not pattern.search(path.read_text("utf-8")), path


def test_each_adapter_words_the_same_error():
    requested = FieldError("uv_scale", "expected a number", "request")
    from_preset = FieldError("mesh.uv_scale", "expected a number")
    conflict = FieldError("spp", "cannot be combined with {other} mipmap", "request",
                          other="filter")
    override = OverrideError("kernel.9.angle", "kernel.9 is not an index of the list")
    assert cli_message(requested) == "--uv-scale: expected a number"
    assert cli_message(from_preset) == str(from_preset) == "mesh.uv_scale: expected a number"
    assert cli_message(conflict) == "--spp: cannot be combined with --filter mipmap"
    assert str(conflict) == "spp: cannot be combined with filter mipmap"
    assert cli_message(override).startswith("--set kernel.9.angle: ")
