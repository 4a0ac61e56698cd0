"""Faults at the command line's edges: every refusal is exit status 2 and one line on stderr
(``stylize: error: ...``), an input is never replaced unless ``--overwrite`` allows it and
it has been read, and no hidden temporary file outlives a run, a signal included.

Refusals that come before any rendering run in this process through ``stylize.cli.command_line``;
whatever needs its own process (a GL context, a pipe, /dev/full, a signal, the exact text on
stderr with NumPy's warnings) runs ``python -m stylize``.
"""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize.base.errors import ImageError
from stylize.cli.command_line import BROKEN_PIPE_STATUS, main
from stylize.io.images import read_image, write_image

FAST = ["--preset", "stipple", "--set", "frequency=60"]  # a photo preset cheap to render
HUGE_INT = "9" * 5000  # past Python's 4300-digit int/str conversion limit
DEEP = "[" * 100_000 + "]" * 100_000


# -- helpers ---------------------------------------------------------------------------------
def refused(capsys, *args, expect: str = "") -> str:
    """Run the CLI in this process; assert exit 2 and one ``stylize: error:`` line on stderr
    (containing ``expect``); return that line."""
    try:
        status = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own refusals
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    return one_error_line(err, expect)


def one_error_line(err: str, expect: str = "") -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("stylize: error: "), err[-2000:]
    assert expect in lines[0], lines[0]
    return lines[0]


def stylize(*args, stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stylize", *map(str, args)], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, timeout=120)


def picture(path: Path, width: int = 24, height: int = 16, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    write_image(path, rng.random((height, width, 3)).astype(np.float32))
    return path


def snapshot(*paths: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in paths}


def assert_unchanged(before: dict[Path, bytes]) -> None:
    for path, data in before.items():
        assert path.read_bytes() == data, f"{path} changed"


def hidden(folder: Path) -> list[str]:
    """Hidden files (the temporaries of atomic writes) anywhere under ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def with_description(path: Path, text: str) -> Path:
    """A small PNG whose ImageDescription is ``text`` as given (not JSON-encoded by us)."""
    spec = oiio.ImageSpec(4, 4, 3, oiio.UINT8)
    spec.attribute("ImageDescription", text)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.zeros((4, 4, 3), np.uint8))
    out.close()
    return path


def preset_text(**changes) -> str:
    from stylize.engine.presets import bundled_preset_data

    data = bundled_preset_data("hive")
    data.update(changes)
    return json.dumps(data)


# -- 1. no output replaces an input ----------------------------------------------------------
@pytest.mark.parametrize("spelling", ["same", "dot", "symlink", "hardlink"])
def test_photo_output_that_is_its_input_is_refused(tmp_path, capsys, monkeypatch, spelling):
    monkeypatch.chdir(tmp_path)
    source = picture(tmp_path / "x.png")
    output = {"same": "x.png", "dot": "./x.png", "symlink": "link.png",
              "hardlink": "hard.png"}[spelling]
    if spelling == "symlink":
        os.symlink("x.png", "link.png")
    if spelling == "hardlink":
        os.link("x.png", "hard.png")
    before = snapshot(source)
    line = refused(capsys, "photo", "x.png", "-o", output, *FAST,
                   expect="would overwrite the input")
    assert "--overwrite" in line
    assert_unchanged(before)
    assert hidden(tmp_path) == []


@pytest.mark.slow
def test_photo_overwrite_replaces_a_single_input_once_read(tmp_path):
    source = picture(tmp_path / "x.png")
    before = source.read_bytes()
    done = stylize("photo", source, "-o", source, *FAST, "--overwrite", "--quiet")
    assert done.returncode == 0, done.stderr
    assert source.read_bytes() != before
    assert read_image(source).size == (24, 16)
    assert hidden(tmp_path) == []


def test_batch_into_its_own_folder_is_refused(tmp_path, capsys):
    folder = tmp_path / "d"
    folder.mkdir()
    before = snapshot(picture(folder / "a.png"), picture(folder / "b.png", seed=1))
    refused(capsys, "photo", folder, "-o", folder, *FAST, expect="pass --overwrite")
    assert_unchanged(before)
    assert sorted(p.name for p in folder.iterdir()) == ["a.png", "b.png"]


def test_batch_never_replaces_an_input_still_to_be_read(tmp_path, capsys):
    # a.jpg comes first and its PNG result would be a.png, read only afterwards.
    folder = tmp_path / "d"
    folder.mkdir()
    before = snapshot(picture(folder / "a.jpg"), picture(folder / "a.png", seed=1))
    line = refused(capsys, "photo", folder, "-o", folder, "--format", "png", "--overwrite",
                   *FAST, expect="before it is read")
    assert "a.png" in line
    assert_unchanged(before)


def test_texture_writing_one_file_twice_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for extra in ([], ["--overwrite"]):
        refused(capsys, "texture", "hive", "-o", "a.png", "--normal", "./a.png", *extra,
                expect="-o and --normal both write one file")
    assert list(tmp_path.iterdir()) == []


def test_photo_output_that_is_its_control_image_is_refused(tmp_path, capsys):
    source = picture(tmp_path / "in.png")
    control = picture(tmp_path / "control.png", seed=2)
    before = snapshot(source, control)
    refused(capsys, "photo", source, "-o", control, "--control", control, *FAST,
            expect="the --control image")
    assert_unchanged(before)


@pytest.mark.parametrize(("name", "args", "expect"), [
    ("preset.png", ["texture", "{preset}", "-o", "{preset}"],  # a JSON preset, oddly named
     "-o would overwrite the preset file"),
    ("look.png", ["mesh", "sphere", "--preset", "{preset}", "-o", "{preset}"],
     "-o would overwrite the --preset file"),
    ("fig.json", ["compare", "plane", "--preset", "{preset}", "-o", "{tmp}/fig.png"],
     "the metrics file (OUT's name, .json) would overwrite the --preset file"),
    ("scene.json", ["bench", "--quick", "--kernels", "none", "--scenes", "{preset}",
                    "--json", "{preset}"], "--json would overwrite a --scenes preset"),
])
def test_an_output_that_is_the_preset_file_is_refused(tmp_path, capsys, name, args, expect):
    preset = tmp_path / name
    preset.write_text(preset_text())
    before = snapshot(preset)
    refused(capsys, *[a.format(preset=preset, tmp=tmp_path) for a in args], expect=expect)
    assert_unchanged(before)
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_evaluate_into_its_photo_folder_is_refused(tmp_path, capsys):
    # a-sheet.png is a photograph, and also the name of a.png's contact sheet.
    folder = tmp_path / "photos"
    folder.mkdir()
    before = snapshot(picture(folder / "a.png"), picture(folder / "a-sheet.png", seed=1))
    refused(capsys, "evaluate", "photos", folder, "-o", folder, "--preset", "stipple",
            expect="a photograph of DIR")
    assert_unchanged(before)


def test_same_file_rules():
    from stylize.base.errors import StylizeError
    from stylize.io.files import FileUse, check_file_uses

    here = Path(__file__)
    read = [FileUse(here, "the input", 1)]
    check_file_uses(read, [FileUse(here, "-o", 1)], overwrite=True)  # read, then written
    with pytest.raises(StylizeError, match="before it is read"):
        check_file_uses(read, [FileUse(here, "-o", 0)], overwrite=True)
    with pytest.raises(StylizeError, match="--overwrite"):
        check_file_uses(read, [FileUse(here.parent / ".." / here.parent.name / here.name,
                                       "-o", 1)])
    check_file_uses(read, [FileUse(here.with_suffix(".other"), "-o")])


# -- 2. limits: one line, exit 2 -------------------------------------------------------------
@pytest.mark.parametrize(("value", "expect"), [
    (HUGE_INT, "longer than 4300 digits"),
    ("1" + "0" * 400, "out of range"),  # an int past float's range
    ("[" * 100_000, "nested deeper than"),
    ("[" * 65 + "]" * 65, "nested deeper than"),
])
def test_set_values_past_the_limits(tmp_path, capsys, value, expect):
    refused(capsys, "texture", "hive", "-o", tmp_path / "x.png", "--set",
            f"frequency={value}", expect=expect)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("content", "expect"), [
    (f'{{"frequency": {HUGE_INT}}}'.encode(), "longer than 4300 digits"),
    (DEEP.encode(), "nested deeper than"),
    (b'{"name": "caf\xe9"}', "not UTF-8 text"),  # Latin-1
])
def test_preset_files_past_the_limits(tmp_path, capsys, content, expect):
    preset = tmp_path / "p.json"
    preset.write_bytes(content)
    line = refused(capsys, "texture", preset, "-o", tmp_path / "x.png", expect=expect)
    assert "p.json" in line
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(("text", "expect"), [
    (f'{{"frequency": {HUGE_INT}}}', "longer than 4300 digits"),
    (DEEP, "nested deeper than"),
])
def test_info_on_stored_metadata_past_the_limits(tmp_path, capsys, text, expect):
    image = with_description(tmp_path / "odd.png", text)
    line = refused(capsys, "info", image, expect=expect)
    assert "odd.png" in line


def test_batch_output_folder_under_a_file(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    sources = [picture(tmp_path / "a.png"), picture(tmp_path / "b.png", seed=1)]
    before = snapshot(*sources)
    refused(capsys, "photo", *sources, "-o", tmp_path / "file" / "sub", *FAST,
            expect="cannot make the folder")
    assert_unchanged(before)


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_stdout_on_a_full_disk(tmp_path):
    image = with_description(tmp_path / "a.png", preset_text())
    for args in (["info", image], ["presets"], ["--version"]):
        with open("/dev/full", "w") as full:
            done = stylize(*args, stdout=full)
        assert done.returncode == 2, done.stderr
        one_error_line(done.stderr, "standard output: cannot write (No space left")


@pytest.mark.slow
@pytest.mark.parametrize("args", [["presets"], ["presets", "--json"], ["info", "{image}"]])
def test_stdout_to_a_closed_pipe_is_quiet(tmp_path, args):
    image = with_description(tmp_path / "a.png", preset_text())
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before anything is written: EPIPE at once
    try:
        done = subprocess.run(
            [sys.executable, "-m", "stylize", *[a.replace("{image}", str(image)) for a in args]],
            stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert done.returncode == BROKEN_PIPE_STATUS == 141
    assert done.stderr == ""


GARBAGE_MESHES = {
    "random.obj": bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8)),
    "binary.off": bytes(range(256)) * 8,
    "random.stl": bytes(np.random.default_rng(1).integers(0, 256, 999, dtype=np.uint8)),
    "text.obj": b"this is not a mesh\n",
    "nan.obj": b"v 0 0 0\nv nan 1 0\nv 1 0 0\nf 1 2 3\n",
    "inf.obj": b"v 0 0 0\nv inf 1 0\nv 1 0 0\nf 1 2 3\n",
    "nan-normal.obj": b"v 0 0 0\nv 0 1 0\nv 1 0 0\nvn nan 0 1\nvn 0 0 1\nvn 0 0 1\n"
                      b"f 1//1 2//2 3//3\n",
}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "expect"), [
    ("random.obj", "not a mesh file"), ("binary.off", "not a mesh file"),
    ("random.stl", "not a mesh file"), ("text.obj", "no triangles"),
    ("nan.obj", "not finite"), ("inf.obj", "not finite"), ("nan-normal.obj", "not finite"),
])
def test_bad_mesh_files_are_one_line_without_warnings(tmp_path, capsys, name, expect):
    mesh = tmp_path / name
    mesh.write_bytes(GARBAGE_MESHES[name])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a NumPy RuntimeWarning fails the run
        line = refused(capsys, "mesh", mesh, "-o", tmp_path / "m.png", expect=expect)
    assert name in line and "charset_normalizer" not in line
    assert not (tmp_path / "m.png").exists()


@pytest.mark.slow
def test_nan_vertices_print_one_line_and_no_warning(tmp_path):
    mesh = tmp_path / "nan.obj"
    mesh.write_bytes(GARBAGE_MESHES["nan.obj"])
    done = stylize("mesh", mesh, "-o", tmp_path / "m.png")
    assert done.returncode == 2
    one_error_line(done.stderr, "nan.obj: the mesh has vertices that are not finite")


def test_a_missing_optional_module_is_not_called_a_bad_file(tmp_path, monkeypatch):
    import trimesh

    from stylize.mesh.errors import MeshError
    from stylize.mesh.scene import load_scene

    def needs_module(*args, **kwargs):
        raise ImportError("No module named 'fancy_codec'", name="fancy_codec")

    monkeypatch.setattr(trimesh, "load", needs_module)
    mesh = tmp_path / "ok.obj"
    mesh.write_bytes(b"v 0 0 0\nv 0 1 0\nv 1 0 0\nf 1 2 3\n")
    with pytest.raises(MeshError, match="needs the Python module 'fancy_codec', which is "
                                        "not installed"):
        load_scene(str(mesh))


# -- 4. truncated and damaged images ---------------------------------------------------------
def damaged(tmp_path: Path, ext: str, how: str) -> Path:
    whole = picture(tmp_path / f"whole{ext}", 64, 64)
    data = whole.read_bytes()
    path = tmp_path / f"{how}{ext}"
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    else:  # a byte of the compressed data flipped: the PNG checksum fails
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:])
    return path


@pytest.mark.parametrize(("ext", "how"), [(".jpg", "truncated"), (".png", "truncated"),
                                          (".png", "corrupt")])
def test_reading_a_damaged_image_names_it(tmp_path, ext, how):
    path = damaged(tmp_path, ext, how)
    with pytest.raises(ImageError, match=f"{path.name}: cannot decode, the file is "
                                         f"truncated or damaged"):
        read_image(path)
    read_image(tmp_path / f"whole{ext}")  # the whole file reads


@pytest.mark.slow
@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_photo_refuses_a_truncated_input_and_control_image(tmp_path, ext):
    path = damaged(tmp_path, ext, "truncated")
    good = picture(tmp_path / "good.png")
    for args in ([path, "-o", tmp_path / "out.png"],
                 [good, "-o", tmp_path / "out.png", "--control", path]):
        done = stylize("photo", *args, *FAST)
        assert done.returncode == 2
        one_error_line(done.stderr, f"{path.name}: cannot decode, the file is truncated")
        assert not (tmp_path / "out.png").exists()
    assert hidden(tmp_path) == []


# -- 9. signals during a write ---------------------------------------------------------------
# The child holds its write open until told: the os.replace that would rename the finished
# temporary into place as out.png announces itself on stdout and waits, so the signal
# arrives with the temporary on disk, every time. Other renames (a tone curve written to its
# cache) go through.
HELD_WRITE = textwrap.dedent("""
    import os, sys, time
    replace = os.replace
    def held_replace(src, dst):
        if os.path.basename(dst) != "out.png":
            return replace(src, dst)
        print("writing", src, flush=True)
        time.sleep(60)
    os.replace = held_replace
    from stylize.cli.command_line import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_during_a_write_leaves_no_temporary(tmp_path, signum):
    child = subprocess.Popen(
        [sys.executable, "-c", HELD_WRITE, "texture", "hive", "--size", "64", "-o",
         str(tmp_path / "out.png"), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline()  # blocks until the temporary is written
        assert line.startswith("writing "), child.communicate()[1]
        temporary = Path(line.split(" ", 1)[1].strip())
        assert temporary.exists() and temporary.name.startswith(".out.")
        child.send_signal(signum)
        _, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 128 + signum, err
    assert err.strip().splitlines()[-1].startswith("stylize: ")
    assert not temporary.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_sigterm_during_a_large_render_leaves_no_temporary(tmp_path):
    # The real thing, unpatched: SIGTERM once the output's temporary file exists.
    child = subprocess.Popen(
        [sys.executable, "-m", "stylize", "texture", "hive", "--size", "2048", "-o",
         str(tmp_path / "out.png"), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not hidden(tmp_path) and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        if child.poll() is not None:
            pytest.skip("the render finished before its temporary file was seen")
        child.send_signal(signal.SIGTERM)
        _, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode in (128 + signal.SIGTERM, 0), err
    assert hidden(tmp_path) == []
    if child.returncode:
        assert not (tmp_path / "out.png").exists()


def test_a_binary_stl_header_need_not_be_text(tmp_path):
    # One triangle after an 80-byte header of bytes that are not UTF-8: a real binary STL.
    mesh = tmp_path / "one.stl"
    mesh.write_bytes(b"\xff" * 80 + struct.pack("<I", 1)
                     + struct.pack("<12f", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0) + b"\0\0")
    from stylize.mesh.scene import load_scene

    assert load_scene(str(mesh)).mesh.indices.size == 3
