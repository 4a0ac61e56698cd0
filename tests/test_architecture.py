"""The layering rules of docs/ARCHITECTURE.md, checked on the source tree.

- Only the renderer (``renderer.py``, ``resources.py``) and the context module (``gl.py``)
  create GPU objects; every other module asks the renderer.
- The plain description and the core import no GPU, mesh-loading or server code.
- The HTTP adapter does not import the CLI's, and neither holds defaults of its own.
- Each adapter words a field error its own way from the same structured error.
- Every command imports only what it needs: building the parser loads no numpy, OpenCV,
  OpenImageIO, moderngl or tqdm, and ``photo`` and ``texture`` load no mesh, benchmark or
  server code.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from stylize.base.errors import FieldError, OverrideError, cli_message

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
                 for p in _sources(PACKAGE)
                 if p.name not in GPU_OWNERS or p.parent != PACKAGE / "engine"
                 for n, line in enumerate(p.read_text("utf-8").splitlines(), start=1)
                 if GPU_FACTORIES.search(line)]
    assert offenders == []


@pytest.mark.parametrize("module", [
    "stylize.engine.model", "stylize.engine.presets", "stylize.engine.kernel_pack",
    "stylize.engine.gaussmath", "stylize.mesh",
    "stylize.engine.control_maps", "stylize.mesh.settings", "stylize.photo.style",
    "stylize.texture.jobs", "stylize.mesh.jobs", "stylize.photo.jobs",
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
        assert not re.search(r"from \.\.cli\b|stylize\.cli\b", text), path


def test_adapters_define_no_defaults():
    # A module-level DEFAULT_* constant in an adapter is a rule that belongs to the core.
    pattern = re.compile(r"^(DEFAULT_\w+|\w+_DEFAULTS?)\s*=", re.M)
    for folder in ("cli/commands", "server"):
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


# -- what each command loads ----------------------------------------------------------------
HEAVY = ("numpy", "cv2", "OpenImageIO", "moderngl", "tqdm")
"""What building the parser (every command does) and printing help must not load."""
NOT_FOR_PICTURES = ("pyrender", "trimesh", "starlette", "uvicorn", "stylize.server",
                    "stylize.mesh", "stylize.benchmark")
"""What rendering a photo or a texture must not load (prefixes of module names)."""


def _modules_after(statement: str) -> tuple[object, set[str]]:
    """Run ``statement`` in a fresh interpreter, its stdout discarded, and return the exit
    status (``status``, as the statement or a SystemExit sets it; else 0) and every module
    then loaded."""
    code = textwrap.dedent(f"""
        import contextlib, io, json, sys
        from stylize.cli.command_line import build_parser, main
        status = 0
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                {statement}
            except SystemExit as exc:
                status = exc.code
        print(json.dumps({{"status": status, "modules": sorted(sys.modules)}}))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    return report["status"], set(report["modules"])


def _among(modules: set[str], names) -> list[str]:
    """The ``names`` of which ``modules`` holds the module or one of its submodules."""
    return sorted({name for name in names for m in modules
                   if m == name or m.startswith(name + ".")})


@pytest.mark.parametrize("statement", [
    "build_parser()", "status = main(['--help'])", "status = main(['photo', '--help'])",
])
def test_building_the_parser_loads_no_heavy_module(statement):
    status, modules = _modules_after(statement)
    assert status == 0
    assert _among(modules, HEAVY) == []


def test_the_photo_help_quotes_the_core_defaults(capsys):
    # The help writes them out so as not to load the core (see stylize/cli/commands/photo.py).
    from stylize.cli.command_line import main
    from stylize.photo.jobs import DEFAULT_PHOTO_PRESET, FIG7_MAPPING

    with pytest.raises(SystemExit):
        main(["photo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default {DEFAULT_PHOTO_PRESET}; see `stylize presets`)" in text
    assert f"(default {FIG7_MAPPING}, the paper's Fig. 7)" in text


@pytest.mark.parametrize("command", ["photo", "texture"])
def test_rendering_a_picture_loads_no_mesh_benchmark_or_server_code(command, tmp_path):
    import numpy as np

    from stylize.io.images import write_image

    out = tmp_path / "out.png"
    if command == "photo":
        ramp = np.linspace(0.1, 0.9, 16, dtype=np.float32)
        photo = tmp_path / "in.png"
        write_image(photo, np.dstack([ramp[None, :].repeat(16, 0), ramp[:, None].repeat(16, 1),
                                      np.full((16, 16), 0.5, np.float32)]))
        argv = ["photo", str(photo), "--preset", "stipple"]
    else:
        argv = ["texture", "hive"]
    argv += ["--size", "16", "-o", str(out), "--quiet"]
    status, modules = _modules_after(f"status = main({argv!r})")
    assert status == 0
    assert out.is_file()
    assert _among(modules, NOT_FOR_PICTURES) == []
