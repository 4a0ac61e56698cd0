"""A glTF file's own camera and lights through the server: the upload route checks and keeps
the file, the Mesh view renders through its camera, and bad uploads get one clear error. The
files and the reference renders are tests/test_gltf_scene.py's."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from .test_gltf_scene import SIZE, equivalent_scene, files, iou, spot  # noqa: F401  (fixtures)

# -- the server ---------------------------------------------------------------------------
UPLOAD_LIMIT = 400_000


@pytest.fixture(scope="module")
def served():
    """A real server (uvicorn on a free port, its own render worker) with a small upload
    limit, as tests/test_server.py runs them."""
    from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app

    config = ServerConfig(max_upload_bytes=UPLOAD_LIMIT, photo=None)
    with RenderWorker() as worker, BackgroundServer(create_app(config, worker=worker)) as s:
        yield s


def upload(server, data: bytes, filename: str = "scene.glb"):
    import httpx

    return httpx.post(server.url + "api/mesh", timeout=60,
                      files={"mesh": (filename, data, "model/gltf-binary")})


def mesh_frame(server, **message) -> tuple[dict, np.ndarray] | dict:
    """One mesh frame from the stream (header, RGB pixels), or the error message."""
    import cv2
    from websockets.sync.client import connect

    from stylize.server.stream import unpack_frame

    with connect(server.url.replace("http://", "ws://") + "ws") as ws:
        ws.send(json.dumps({"type": "mesh", "id": 1, "preset": "hive", "filters": ["none"],
                            "size": list(SIZE), **message}))
        reply = ws.recv(timeout=60)
    if isinstance(reply, str):
        return json.loads(reply)
    header, jpeg = unpack_frame(reply)
    return header, cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]


def test_upload_route_checks_keeps_and_describes_the_file(served, files):  # noqa: F811
    import hashlib

    import httpx

    data = files["scene"].read_bytes()
    first = upload(served, data)
    assert first.status_code == 200, first.text
    summary = first.json()
    assert summary["mesh"] == "upload:" + hashlib.sha256(data).hexdigest()[:32]
    # An icosphere of 4 subdivisions: 20 · 4⁴ triangles.
    assert summary | {"mesh": None} == {"mesh": None, "name": "scene.glb", "bytes": len(data),
                                        "triangles": 5120, "camera": "perspective",
                                        "lights": ["point"]}
    again = upload(served, data, "renamed.glb")
    assert again.json()["mesh"] == summary["mesh"]  # kept by content, not by name
    uploads = httpx.get(served.url + "healthz").json()["caches"]["uploads"]
    assert uploads["entries"] == 1 and uploads["hits"] >= 1


def test_an_uploaded_file_renders_through_its_camera(served, files, spot):  # noqa: F811
    name = upload(served, files["scene"].read_bytes()).json()["mesh"]
    header, pixels = mesh_frame(served, mesh=name, camera="file", shade="normals")
    assert header["camera"] == "file" and header["mesh"] == name
    _, depth = spot.render(equivalent_scene())
    # World normals stored as 0.5 + 0.5 n: some channel of a unit n is at least
    # 0.5 + 0.5/√3 ≈ 0.79 where the sphere is, the background is black; JPEG only blurs the
    # one-pixel rim, which the threshold halfway splits as coverage does.
    seen = pixels.max(axis=2) > 100
    assert iou(seen, depth > 0) >= 0.95
    header, orbit = mesh_frame(served, mesh=name, camera=[0, 0, 2.8], shade="normals")
    assert header["camera"] == "0,0,2.8"
    # The orbit is 2.8 bounding radii (the box's half diagonal, √3) from the centre with the
    # mesh pass's 40° field of view: the sphere is a disc of radius tan(asin(1/d)) / tan 20°
    # half-heights; the one-pixel rim, split halfway, moves the area by under 0.01.
    distance = 2.8 * math.sqrt(3.0)
    radius = SIZE[1] / 2 * math.tan(math.asin(1 / distance)) / math.tan(math.radians(20.0))
    disc = math.pi * radius ** 2 / (SIZE[0] * SIZE[1])
    assert abs((orbit.max(axis=2) > 100).mean() - disc) < 0.015


@pytest.mark.parametrize("data, status, words", [
    (b"solid cube\nendsolid cube\n", 400, "cube.stl: not a GLB file"),
    (b"glTF\x02\x00\x00\x00\x10\x00\x00\x00abcd", 400, "cube.stl: not a GLB file (shorter"),
    (b"\0" * (UPLOAD_LIMIT + 1), 413, "over this server's limit"),
])
def test_bad_uploads_are_refused_with_one_clear_error(served, data, status, words):
    reply = upload(served, data, "cube.stl")
    assert reply.status_code == status
    assert words in reply.json()["error"]


def test_a_cut_glb_is_refused_and_the_stream_names_missing_uploads(served, files):  # noqa: F811
    reply = upload(served, files["scene"].read_bytes()[:-40])
    assert reply.status_code == 400 and "scene.glb: the GLB header says" in reply.json()["error"]
    gone = mesh_frame(served, mesh="upload:" + "0" * 32)
    assert gone["type"] == "error" and "upload the file again" in gone["error"]
    builtin = mesh_frame(served, mesh="sphere", camera="file")
    assert builtin["type"] == "error" and "needs an uploaded glTF mesh" in builtin["error"]
    bare = upload(served, files["bare"].read_bytes(), "bare.glb").json()
    assert bare["camera"] is None
    no_camera = mesh_frame(served, mesh=bare["mesh"], camera="file")
    assert "bare.glb has no camera" in no_camera["error"]
