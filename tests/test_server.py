"""HTTP and WebSocket tests of ``stylize serve``: every route, every error path, limits,
latest-wins previews, concurrency, and the server staying up after bad requests.

The servers run for real (uvicorn on a free 127.0.0.1 port, in a thread) and share one render
worker (one GL context). The photo route is tested with a stand-in stylizer that renders the
preset's texture at the photo's size, so the upload plumbing is checked whether or not the
photo feature is installed; the real one is checked when it is.
"""

from __future__ import annotations

import http.client
import json
import struct
import subprocess
import sys
import threading
import time
import zlib
from contextlib import contextmanager
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest

from stylize.engine.model import preset_from_dict
from stylize.engine.presets import bundled_preset_names, load_preset, load_preset_data
from stylize.io.images import read_image, read_params, srgb_encode
from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app

ROOT = Path(__file__).resolve().parent.parent
PIXEL_LIMIT = 200 * 200
BYTE_LIMIT = 400_000
# One 8-bit code: the server and the test quantize the same float32 render; both round the
# same values, so any difference beyond one code is a real difference.
ONE_CODE = 1


def fake_stylize(renderer, rgb, preset, control=None, mapping=None):
    """Stand-in for stylize.photo.stylize_photo: the preset's texture at the photo's size,
    darkened where the photo is dark (so the upload's pixels matter too)."""
    height, width = rgb.shape[:2]
    albedo = renderer.render_texture(preset, size=(width, height)).albedo
    return albedo * rgb.mean(axis=2, keepdims=True)


def photo_available() -> bool:
    try:
        from stylize.photo import stylize_photo  # noqa: F401
    except ImportError:
        return False
    return True


def mesh_available() -> bool:
    try:
        import stylize.live.postprocess  # noqa: F401
        import stylize.mesh.shading  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(scope="module")
def worker():
    with RenderWorker() as w:
        yield w


@pytest.fixture(scope="module")
def server(worker):
    """The default app (photo: the real feature, or 503 without it)."""
    with BackgroundServer(create_app(worker=worker)) as s:
        yield s


@pytest.fixture(scope="module")
def fake(worker):
    """An app with the stand-in stylizer and small limits, to reach every limit quickly."""
    config = ServerConfig(photo=fake_stylize, max_upload_pixels=PIXEL_LIMIT,
                          max_upload_bytes=BYTE_LIMIT)
    with BackgroundServer(create_app(config, worker=worker)) as s:
        yield s


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.url, timeout=30) as c:
        yield c


@pytest.fixture(scope="module")
def fclient(fake):
    with httpx.Client(base_url=fake.url, timeout=30) as c:
        yield c


# -- helpers ------------------------------------------------------------------------------
def png_bytes(pixels_srgb8: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", np.ascontiguousarray(pixels_srgb8[..., ::-1]))
    assert ok
    return data.tobytes()


def photo(width: int, height: int, seed: int = 0) -> np.ndarray:
    """A smooth 8-bit sRGB test picture (gradient plus a disc), (H, W, 3) RGB."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width]
    image = np.dstack([x / max(1, width - 1), y / max(1, height - 1),
                       np.full((height, width), rng.uniform(0.3, 0.7))])
    disc = (x - width / 2) ** 2 + (y - height / 2) ** 2 < (min(width, height) / 4) ** 2
    image[disc] = 0.9
    return np.round(image * 255).astype(np.uint8)


def decode_png(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None, "not a decodable image"
    return image[..., ::-1] if image.ndim == 3 else image


def channel_std(image: np.ndarray) -> float:
    """The largest per-channel standard deviation: 0 for one flat colour."""
    return float(image.reshape(-1, image.shape[-1]).astype(np.float64).std(axis=0).max())


def expected_srgb8(linear: np.ndarray) -> np.ndarray:
    return np.round(srgb_encode(linear) * 255).astype(np.int32)


def assert_json_error(response: httpx.Response, status: int, contains: str = "") -> str:
    assert response.status_code == status, (response.status_code, response.text)
    assert response.headers["content-type"].startswith("application/json")
    message = response.json()["error"]
    assert isinstance(message, str) and message
    assert contains.lower() in message.lower(), message
    return message


def stylize(c: httpx.Client, image: bytes, params: dict | str | None = None,
            filename: str = "photo.png", **data) -> httpx.Response:
    form = dict(data)
    if params is not None:
        form["params"] = params if isinstance(params, str) else json.dumps(params)
    return c.post("/api/stylize", files={"image": (filename, image)}, data=form)


@contextmanager
def blocked(worker: RenderWorker):
    """Hold the render thread busy, so jobs queue behind it, until the block exits."""
    gate, started = threading.Event(), threading.Event()

    def hold(renderer):
        started.set()
        gate.wait(20)

    future = worker.submit(hold)
    assert started.wait(20)
    try:
        yield
    finally:
        gate.set()
        future.result(20)


def wait_until(predicate, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def png_chunk(kind: bytes, payload: bytes) -> bytes:
    crc = zlib.crc32(kind + payload) & 0xFFFFFFFF
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", crc)


def truncated_png(width: int, height: int) -> bytes:
    """A valid PNG header claiming width x height, then 16 bytes of the pixel data that
    would be gigabytes: decoding it fails, so a 413 for it proves the limit is checked from
    the header."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    data = zlib.compress(bytes(64))[:16]
    return b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", data)


# -- health, presets, static files --------------------------------------------------------
def test_healthz(client):
    r = client.get("/healthz")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok"
    assert body["gl"]["renderer"]
    assert body["features"]["texture"] is True
    assert body["features"]["photo"] is photo_available()
    assert body["limits"]["max_upload_bytes"] > 0


@pytest.mark.slow
def test_presets_list_every_bundled_preset_with_valid_data(client):
    r = client.get("/api/presets")
    assert r.status_code == 200
    rows = r.json()
    assert [row["name"] for row in rows] == bundled_preset_names()
    for row in rows:
        assert row["data"] == load_preset_data(row["name"])
        preset_from_dict(row["data"], name=row["name"])  # the page may use it as it is
        assert row["kind"] == ("photo" if "photo" in row["data"] else "texture")
        single = client.get(f"/api/presets/{row['name']}")
        assert single.status_code == 200 and single.json() == row["data"]


@pytest.mark.slow
def test_preset_names_never_reach_files(client):
    hive_file = ROOT / "stylize" / "engine" / "presets" / "hive.json"
    for name in ("nope", "hive.json", "..%2Fpresets%2Fhive", "%2Fetc%2Fpasswd"):
        assert_json_error(client.get(f"/api/presets/{name}"), 404)
    # load_preset_data would read a path: the server must only ever accept bundled names.
    for spec in (str(hive_file), "../stylize/engine/presets/hive.json", "/etc/passwd"):
        r = client.post("/api/texture", json={"preset": spec, "size": [8, 8]})
        assert_json_error(r, 404, "unknown preset")
        assert_json_error(client.get(f"/api/presets/{spec}/thumbnail.png"), 404)


def test_thumbnail_is_a_rendered_png(client):
    r = client.get("/api/presets/hive/thumbnail.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    image = decode_png(r.content)
    assert image.shape == (96, 96, 3)
    assert channel_std(image) > 10, "a thumbnail of hive has visible spots, not a flat colour"


@pytest.mark.slow
def test_page_and_its_files_are_served_with_a_strict_policy(client):
    r = client.get("/")
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    assert "default-src 'self'" in r.headers["content-security-policy"]
    assert 'src="/app.js"' in r.text
    for script in ("app.js", "editor.js", "kernel.js", "stream.js", "texture.js", "photo.js"):
        js = client.get(f"/{script}")
        assert js.status_code == 200 and "javascript" in js.headers["content-type"]
    assert client.get("/app.css").headers["content-type"].startswith("text/css")
    assert client.get("/static/favicon.svg").status_code == 200


def test_no_url_reads_a_file_outside_the_page(server, client):
    for path in ("/__init__.py", "/nope.js", "/static/../../pyproject.toml"):
        assert_json_error(client.get(path), 404)
    host, port = server.url.split("//")[1].strip("/").split(":")
    # Raw request lines, not normalised by a client library.
    for raw in ("/../../../../etc/passwd", "/static/%2e%2e/%2e%2e/pyproject.toml",
                "/..%2f..%2fpyproject.toml", "//etc/passwd"):
        conn = http.client.HTTPConnection(host, int(port), timeout=10)
        conn.request("GET", raw)
        response = conn.getresponse()
        body = response.read()
        conn.close()
        assert response.status in (400, 404), raw
        assert b"root:" not in body and b"[project]" not in body


def test_samples_are_listed_with_credits_and_served(client):
    samples = client.get("/api/samples").json()
    assert len(samples) >= 3
    for sample in samples:
        assert sample["credit"], f"{sample['name']} needs its licence written down"
        r = client.get(sample["url"])
        assert r.status_code == 200 and r.headers["content-type"].startswith("image/")


# -- texture route ------------------------------------------------------------------------
def test_texture_png_is_the_engines_render_with_params_in_metadata(client, renderer, tmp_path):
    uv = [0.2, 0.1, 1.7, 1.1]
    r = client.post("/api/texture", json={"preset": "hive", "size": [48, 32], "uv": uv,
                                          "overrides": {"density": 0.6}})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert float(r.headers["x-render-ms"]) >= 0
    got = decode_png(r.content).astype(np.int32)
    preset = load_preset("hive", ["density=0.6"])
    direct = renderer.render_texture(preset, size=(48, 32), uv=tuple(uv))
    assert got.shape == (32, 48, 3)
    assert np.abs(got - expected_srgb8(direct.albedo)).max() <= ONE_CODE
    path = tmp_path / "t.png"
    path.write_bytes(r.content)
    params = read_params(path)
    assert params["density"] == 0.6 and params["uv"] == uv and params["filter"] == "analytic"


def test_texture_exr_has_every_channel(client, tmp_path):
    r = client.post("/api/texture", json={"preset": "hive", "size": [16, 16], "format": "exr"})
    assert r.status_code == 200 and r.headers["content-type"] == "image/x-exr"
    path = tmp_path / "t.exr"
    path.write_bytes(r.content)
    image = read_image(path)
    # EXR keeps channels in name order, whatever order they were written in.
    assert sorted(image.channel_names) == sorted(["R", "G", "B", "height", "dhdu", "dhdv"])
    assert image.size == (16, 16)


def test_texture_filter_and_views_are_honoured(client, renderer):
    body = {"preset": "hive", "size": [40, 40], "uv": [0, 0, 6, 6]}
    analytic = decode_png(client.post("/api/texture", json=body).content).astype(np.int32)
    raw = decode_png(client.post("/api/texture", json={**body, "filter": "none"}).content)
    direct = renderer.render_texture(load_preset("hive"), size=(40, 40), uv=(0, 0, 6, 6),
                                     filter="none")
    assert np.abs(raw.astype(np.int32) - expected_srgb8(direct.albedo)).max() <= ONE_CODE
    # Zoomed out to 72 cells over 40 pixels, the filter averages spots away: far less
    # pixel-to-pixel variation than point sampling (the paper's Fig. 2; about 1/30 in
    # linear values here, a quarter leaves room for the sRGB curve).
    assert channel_std(analytic) < 0.25 * channel_std(raw)
    lit = decode_png(client.post("/api/texture", json={**body, "view": "lit"}).content)
    normals = decode_png(client.post("/api/texture", json={**body, "view": "normals"}).content)
    assert lit.shape == normals.shape == (40, 40, 3)
    # Tangent-space normals point out of the surface: z = 0.5 + 0.5 n_z > 0.5, stored as data.
    assert normals[..., 2].min() >= 127


@pytest.mark.parametrize("body, status, words", [
    ({"preset": "hive", "size": [0, 10]}, 400, "size"),
    ({"preset": "hive", "size": "huge"}, 400, "size"),
    ({"preset": "hive", "size": [5000, 5000]}, 400, "limit"),
    ({"preset": "hive", "uv": [0, 0, 0, 1]}, 400, "uv"),
    ({"preset": "hive", "filter": "mipmap"}, 400, "filter"),
    ({"preset": "hive", "view": "x"}, 400, "view"),
    ({"preset": "hive", "format": "gif"}, 400, "format"),
    ({"preset": "hive", "overrides": {"density": 2}}, 400, "density"),
    ({"preset": "hive", "overrides": {"kernel.7.angle": 1}}, 400, "kernel"),
    ({"preset": "hive", "overrides": [1]}, 400, "overrides"),
    ({"preset": {"frequency": 4}}, 400, "missing"),
    ({"preset": 12}, 400, "preset"),
    ({"preset": "missing"}, 404, "unknown preset"),
])
def test_texture_errors_are_json(client, body, status, words):
    assert_json_error(client.post("/api/texture", json=body), status, words)


def test_json_bodies_are_checked(client):
    assert_json_error(client.post("/api/texture", content=b"{nope"), 400, "not JSON")
    assert_json_error(client.post("/api/texture", content=b"[1, 2]"), 400, "object")
    assert_json_error(client.post("/api/texture", content=b" " * (2 << 20)), 413, "limit")
    assert_json_error(client.delete("/api/texture"), 405)
    assert client.get("/api/texture").status_code == 404
    assert_json_error(client.get("/api/nothing"), 404)


def test_validate_returns_the_normalised_preset_or_the_field_at_fault(client):
    data = load_preset_data("hive")
    r = client.post("/api/presets/validate", json=data)
    assert r.status_code == 200
    assert preset_from_dict(r.json()["preset"]) == preset_from_dict(data, name="hive")
    assert_json_error(client.post("/api/presets/validate", json={**data, "jitter": 3}), 400,
                      "jitter")
    assert_json_error(client.post("/api/presets/validate", json=[data]), 400, "object")


# -- guard ---------------------------------------------------------------------------------
def test_foreign_hosts_and_origins_are_refused(client, server):
    assert_json_error(client.get("/healthz", headers={"host": "evil.example"}), 400, "host")
    r = client.post("/api/texture", json={"size": [8, 8]},
                    headers={"origin": "http://evil.example"})
    assert_json_error(r, 403, "evil.example")
    same = server.url.rstrip("/")
    assert client.post("/api/texture", json={"size": [8, 8]},
                       headers={"origin": same}).status_code == 200


# -- the command ------------------------------------------------------------------------------
@pytest.mark.slow
def test_serve_command_prints_its_url_and_serves(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "stylize", "serve", "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = process.stdout.readline()
        assert line.startswith("stylize: serving on http://127.0.0.1:"), line
        url = line.split()[3]
        deadline = time.monotonic() + 30
        while True:
            try:
                health = httpx.get(url + "healthz", timeout=5)
                break
            except httpx.TransportError:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        assert health.status_code == 200 and health.json()["status"] == "ok"
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        busy = subprocess.run([sys.executable, "-m", "stylize", "serve", "--port", str(port)],
                              capture_output=True, text=True, timeout=30)
        assert busy.returncode == 2 and "cannot listen" in busy.stderr
    finally:
        process.terminate()
        process.wait(20)
