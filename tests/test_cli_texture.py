"""`stylize texture` / `presets` / `info` / `doctor`: the engine's CLI contract (README)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize.cli.command_line import main
from stylize.engine.presets import bundled_preset_names
from stylize.io.images import read_image

FIG6 = {"hive", "fiber", "sparkles"}


def stylize(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run the CLI in a child process: rendering there keeps this process's GL context alone."""
    result = subprocess.run([sys.executable, "-m", "stylize", *args], capture_output=True,
                            text=True, timeout=120)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def test_bundled_presets_include_fig6_and_five_more():
    names = set(bundled_preset_names())
    assert FIG6 <= names
    assert len(names - FIG6) >= 5


def test_exr_has_the_contract_channels_and_info_round_trips(tmp_path):
    out = tmp_path / "a.exr"
    stylize("texture", "hive", "-o", str(out), "--size", "40x24", "--uv", "0.2,0.1,0.6,0.5",
            "--set", "kernel.0.angle=0.3", "--seed", "5")
    spec = oiio.ImageInput.open(str(out)).spec()
    # EXR keeps channels sorted by name inside the file (OpenEXR's rule), so compare as a set.
    assert sorted(spec.channelnames) == sorted(["R", "G", "B", "height", "dhdu", "dhdv"])
    assert spec.format == oiio.FLOAT
    assert (spec.width, spec.height) == (40, 24)
    info = stylize("info", str(out))
    params = json.loads(info.stdout)  # stdout is only the JSON
    assert params["seed"] == 5 and params["kernel"][0]["angle"] == 0.3
    assert params["uv"] == [0.2, 0.1, 0.6, 0.5] and params["size"] == [40, 24]
    preset_file = tmp_path / "p.json"
    preset_file.write_text(info.stdout)
    again = tmp_path / "b.exr"
    stylize("texture", str(preset_file), "-o", str(again))
    assert np.array_equal(read_image(out).pixels, read_image(again).pixels)


def test_png_is_srgb_albedo_and_deterministic(tmp_path):
    a, b, exr = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "a.exr"
    for path in (a, b, exr):
        stylize("texture", "fiber", "-o", str(path), "--size", "32", "--quiet")
    assert a.read_bytes() == b.read_bytes()
    # The PNG holds the sRGB-encoded albedo of the EXR's linear R, G, B (8-bit rounding:
    # half a step, 0.5/255, in encoded values; read_image decodes it back).
    linear = read_image(exr).pixels[..., :3]
    decoded = read_image(a).pixels
    from stylize.io.images import srgb_encode

    assert np.abs(srgb_encode(decoded) - srgb_encode(linear)).max() <= 0.5 / 255 + 1e-6


def test_normal_map_and_16_bit(tmp_path):
    out, normal = tmp_path / "a.png", tmp_path / "n.exr"
    stylize("texture", "hive", "-o", str(out), "--size", "24", "--bits", "16",
            "--normal", str(normal))
    spec = oiio.ImageInput.open(str(out)).spec()
    assert spec.format == oiio.UINT16
    n = read_image(normal).pixels
    assert np.allclose(np.linalg.norm(n, axis=2), 1.0, atol=1e-5)
    assert np.all(n[..., 2] > 0)


def test_presets_lists_every_bundled_name():
    result = stylize("presets")
    for name in bundled_preset_names():
        assert name in result.stdout


@pytest.mark.parametrize(("args", "message"), [
    (["texture", "no-such-preset", "-o", "{tmp}/x.png"], "unknown preset"),
    (["texture", "{tmp}/bad.json", "-o", "{tmp}/x.png"], "malformed JSON"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--set", "density=1.5"], "density"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--set", "kernel.0.scale=[0,1]"],
     "kernel.0.scale.0"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--set", "impulses_per_cell=0"],
     "impulses_per_cell"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--set", "kernel.5.angle=1"], "kernel.5"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--size", "0"], "size"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--size", "12xq"], "size"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--size", "9000x9000"], "out of range"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--size", "8192x8193"], "out of range"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--uv", "0,0,0,1"], "uv"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--uv", "0,0,1"], "uv"),
    (["texture", "hive", "-o", "{tmp}/missing/x.png"], "does not exist"),
    (["texture", "hive", "-o", "{tmp}/x.bmpx"], "unsupported output format"),
    (["texture", "hive", "-o", "{tmp}/x.png", "--seed", "-1"], "seed"),
    (["info", "{tmp}/none.png"], "no such file"),
])
def test_bad_input_exits_2_with_one_line_and_no_output(tmp_path, capsys, args, message):
    (tmp_path / "bad.json").write_text('{"frequency": 3,, }')
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    with pytest.raises(SystemExit) as exit_info:
        sys.exit(main(args))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.bmpx").exists()
    assert not any(p.name.startswith(".x.") for p in tmp_path.iterdir())


def test_unwritable_output_folder(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        import os

        if os.access(folder, os.W_OK):
            pytest.skip("running as a user that can write anywhere (root)")
        assert main(["texture", "hive", "-o", str(folder / "x.png")]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        folder.chmod(0o700)


def test_write_failure_leaves_no_file(tmp_path, monkeypatch):
    # Simulate a full disk during the write: the temporary file is removed, OUT never appears.
    from stylize.io import images

    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(images.os, "replace", failing_replace)
    with pytest.raises(images.ImageError, match="No space left"):
        images.write_image(tmp_path / "x.png", np.zeros((4, 4, 3), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_doctor_names_the_renderer():
    result = stylize("doctor")
    assert "GL renderer" in result.stdout and "llvmpipe" in result.stdout.lower() or \
        "GL renderer" in result.stdout


def test_python_api_example_from_the_readme():
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    start = readme.index("```python\n", readme.index("## Python API")) + len("```python\n")
    code = readme[start : readme.index("```", start)]
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr


def test_gallery_renders_every_texture_preset_and_a_sheet(tmp_path):
    from stylize.cli.commands.gallery import texture_presets

    stylize("gallery", str(tmp_path), "--size", "32", "--no-photos")
    names = texture_presets()
    assert FIG6 <= set(names)
    for name in names:
        image = read_image(tmp_path / f"{name}.png").pixels
        assert image.shape == (32, 32, 3)
        assert image.std() > 0.005, name  # a pattern, not a flat colour
    sheet = read_image(tmp_path / "gallery.png").pixels
    assert sheet.shape[1] == 4 * 32


def test_gallery_names_a_missing_sample_photo(tmp_path):
    result = stylize("gallery", str(tmp_path), "--size", "16", "--photo", "nope.jpg",
                     check=False)
    assert result.returncode == 2 and "bundled: " in result.stderr
