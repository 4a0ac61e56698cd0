"""Mesh files as viewers take them: a GLB whose chunks skip the 4-byte padding is read (with a
warning) and renders as the padded file does, and a file without a camera is seen from above at
three-quarters by default, so a model lying flat is not seen edge-on.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
import trimesh

from stylize import load_preset
from stylize.mesh.camera import YFOV, parse_camera
from stylize.mesh.errors import MeshError
from stylize.mesh.gltf import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, pack_glb, read_gltf
from stylize.mesh.jobs import mesh_job
from stylize.mesh.scene import load_scene
from stylize.mesh.shading import MeshRenderer

from .helpers import unpack_glb

SIZE = (64, 48)


@pytest.fixture(scope="module")
def meshes(renderer):
    with MeshRenderer(renderer, bake_size=64) as mesh_renderer:
        yield mesh_renderer


def unpadded_glb(document: dict, binary: bytes) -> bytes:
    """A GLB whose JSON and BIN chunks both end 2 bytes past a multiple of 4 (the BIN chunk
    grows by two unused bytes, which its buffer's byteLength counts: valid glTF otherwise)."""
    binary = binary + b"\x01\x02"
    document = {**document, "buffers": [{**document["buffers"][0], "byteLength": len(binary)}]}
    text = json.dumps(document).encode("utf-8")
    text += b" " * ((2 - len(text)) % 4)
    body = (struct.pack("<II", len(text), CHUNK_JSON) + text
            + struct.pack("<II", len(binary), CHUNK_BIN) + binary)
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(body)) + body


@pytest.fixture(scope="module")
def glb_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("glb")
    sphere = trimesh.creation.uv_sphere(count=(12, 16))
    sphere.visual = trimesh.visual.TextureVisuals(uv=sphere.vertices[:, :2] * 0.5 + 0.5)
    document, binary = unpack_glb(sphere.export(file_type="glb"))
    padded, unpadded = folder / "padded.glb", folder / "unpadded.glb"
    padded.write_bytes(pack_glb(document, binary))
    unpadded.write_bytes(unpadded_glb(document, binary))
    return padded, unpadded


def test_an_unpadded_glb_is_read_with_a_warning_and_renders_as_the_padded_one(
        glb_files, meshes, capsys):
    padded, unpadded = glb_files
    data = unpadded.read_bytes()
    assert len(data) % 4 == 0 and struct.unpack_from("<I", data, 12)[0] % 4 == 2
    preset = load_preset("hive")
    images = []
    for path in (padded, unpadded):
        scene = load_scene(str(path), "30,20,3")
        result = meshes.render(scene, preset, SIZE, filter="none")
        images.append(result.image("albedo"))
    warning = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warning == [f"stylize: {unpadded}: warning: the GLB chunk at byte 12 is not padded "
                       f"to a multiple of 4 bytes (read as it is)"]
    # The same triangles, UVs and view: the same pixels, bit for bit.
    assert images[0].std() > 0.0 and np.array_equal(images[0], images[1])


def test_a_truncated_glb_is_still_refused_with_its_one_line(glb_files):
    data = glb_files[1].read_bytes()[:-6]
    data = data[:8] + struct.pack("<I", len(data)) + data[12:]  # the header agrees: the BIN
    with pytest.raises(MeshError) as caught:                    # chunk runs past the end
        read_gltf(data, "cut.glb")
    message = str(caught.value)
    assert message.startswith("cut.glb: the GLB chunk at byte ") and "bad length" in message
    assert "runs past the file's end" in message and "\n" not in message


def projected_area(points: np.ndarray, clip_from_world: np.ndarray) -> float:
    """Area, in pixels, of the convex polygon (corners in order) the camera makes of
    ``points`` (N, 3): the shoelace formula on their pixel positions."""
    clip = np.c_[points, np.ones(len(points))] @ clip_from_world.T
    pixels = (clip[:, :2] / clip[:, 3:] * 0.5 + 0.5) * np.array(SIZE)
    x, y = pixels[:, 0], pixels[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_a_plate_lying_flat_is_seen_from_above_by_default(tmp_path, meshes):
    corners = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]])
    path = tmp_path / "plate.obj"
    trimesh.Trimesh(corners, [[0, 2, 1], [0, 3, 2]], process=False).export(path)
    preset = load_preset("hive")
    job = mesh_job(str(path), preset)
    assert job.settings.camera == parse_camera("40,30,3")
    # A built-in's default is still the front view (the plane's lines up with `texture`).
    assert mesh_job("plane", preset).settings.camera == parse_camera("front")
    scene = load_scene(str(path), job.settings.camera)
    covered = meshes.render(scene, preset, SIZE, filter="none").coverage > 0.5
    expected = projected_area(corners, scene.view(SIZE)[0])
    # Seen from 30° above, the 2×2 plate covers about 4 sin 30° / (aspect (2 · 3√2 tan 20°)²)
    # of the frame (orthographic estimate, ~16%); the exact perspective area is `expected`.
    rough = 4.0 * math.sin(math.radians(30)) / (
        SIZE[0] / SIZE[1] * (2 * 3 * math.sqrt(2) * math.tan(YFOV / 2)) ** 2)
    assert 0.7 * rough < expected / (SIZE[0] * SIZE[1]) < 1.3 * rough
    # Pixel centres inside the polygon: off by at most the pixels its edges cross, about its
    # perimeter (4 edges, at most ~50 pixels each here) times 1/2.
    assert abs(covered.sum() - expected) <= 0.1 * expected
    # The front view sees it edge-on: at most a row of pixels.
    front = load_scene(str(path), "front")
    assert (meshes.render(front, preset, SIZE, filter="none").coverage > 0.5).mean() < 0.03
