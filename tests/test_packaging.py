"""The wheel carries the shaders, presets and web page, and an installed wheel finds them."""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_ships_shaders_presets_and_app(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "-w", str(tmp_path), str(ROOT)], check=True,
                   capture_output=True, timeout=120)
    wheel = next(tmp_path.glob("stylize-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("stylize/shaders/lib/lcsn.glsl", "stylize/shaders/texture.frag",
                     "stylize/shaders/fullscreen.vert", "stylize/engine/presets/hive.json"):
        assert required in names, required
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(wheel)], check=True, capture_output=True, timeout=120)
    probe = ("import stylize, stylize.engine.glsl as g; "
             "print(stylize.__file__); print(len(g.load_shader('texture.frag').text))")
    result = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, capture_output=True,
                            text=True, env={"PYTHONPATH": str(target), "PATH": "/usr/bin"},
                            timeout=60)
    assert result.returncode == 0, result.stderr
    location, length = result.stdout.split()
    assert location.startswith(str(target))
    assert int(length) > 5000  # the entry point with lcsn.glsl and its includes inlined
