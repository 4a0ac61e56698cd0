"""HTTP and WebSocket tests of ``stylize serve``: every route, every error path, limits,
latest-wins previews, concurrency, and the server staying up after bad requests.

The servers run for real (uvicorn on a free 127.0.0.1 port, in a thread) and share one render
worker (one GL context). The photo route is tested with a stand-in stylizer that renders the
preset's texture at the photo's size, so the upload plumbing is checked whether or not the
photo feature is installed; the real one is checked when it is.
"""

from __future__ import annotations

import asyncio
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
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from stylize.base.errors import GLUnavailableError
from stylize.engine.model import preset_from_dict
from stylize.engine.presets import bundled_preset_names, load_preset, load_preset_data
from stylize.io.images import read_image, read_params, srgb_encode, write_image
from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app
from stylize.server.imaging import decode_upload
from stylize.server.stream import unpack_frame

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


def wait_until(predicate, timeout: float = 10.0) -> None:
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


# -- photo route (stand-in stylizer) ------------------------------------------------------
@pytest.mark.parametrize("suffix", [".png", ".jpg", ".tif", ".exr", ".webp"])
def test_stylize_returns_a_png_of_the_inputs_size(fclient, renderer, tmp_path, suffix):
    pixels = photo(37, 23)
    path = tmp_path / f"in{suffix}"
    write_image(path, (pixels / 255.0) ** 2.2, bits=16 if suffix == ".tif" else 8)
    r = stylize(fclient, path.read_bytes(), {"preset": "hive"}, filename=path.name)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"
    out = decode_png(r.content)
    assert out.shape == (23, 37, 3)
    # The stand-in is texture x mean(photo): compare with the same computed here.
    rgb = read_image(path).rgb()
    texture = renderer.render_texture(load_preset("hive"), size=(37, 23)).albedo
    expected = expected_srgb8(texture * rgb.mean(axis=2, keepdims=True))
    assert np.abs(out.astype(np.int32) - expected).max() <= ONE_CODE


def test_stylize_overrides_params_and_exr(fclient, tmp_path):
    image = png_bytes(photo(30, 20))
    base = decode_png(stylize(fclient, image, {"preset": "hive"}).content)
    sparse = stylize(fclient, image, {"preset": "hive", "density": 0.0, "background": [0, 0, 0]})
    assert sparse.status_code == 200
    assert decode_png(sparse.content).max() == 0, "no spots and a black background: black"
    assert base.max() > 0
    path = tmp_path / "out.png"
    path.write_bytes(sparse.content)
    assert read_params(path)["density"] == 0.0
    exr = stylize(fclient, image, {"preset": "hive"}, format="exr")
    assert exr.status_code == 200 and exr.headers["content-type"] == "image/x-exr"
    (tmp_path / "out.exr").write_bytes(exr.content)
    assert read_image(tmp_path / "out.exr").size == (30, 20)
    no_params = stylize(fclient, image)
    assert no_params.status_code == 200


def test_stylize_bad_requests(fclient, tmp_path):
    good = png_bytes(photo(20, 20))
    cases = [
        (fclient.post("/api/stylize", data={"params": "{}"}), 400, "multipart"),
        (fclient.post("/api/stylize", files={"other": ("a.png", good)}), 400, "image"),
        (fclient.post("/api/stylize", json={"image": "x"}), 400, "multipart"),
        (stylize(fclient, b""), 400, "empty"),
        (stylize(fclient, b"GIF89a not really"), 400, "not an image"),
        (stylize(fclient, b"hello, I am text", filename="x.png"), 400, "not an image"),
        (stylize(fclient, good[: len(good) // 2]), 400, "photo.png"),
        (stylize(fclient, good, "{bad json"), 400, "params"),
        (stylize(fclient, good, "[1]"), 400, "params"),
        (stylize(fclient, good, {"preset": "nope"}), 404, "unknown preset"),
        (stylize(fclient, good, {"preset": "/etc/passwd"}), 404, "unknown preset"),
        (stylize(fclient, good, {"preset": "hive", "density": "lots"}), 400, "density"),
        (stylize(fclient, good, {"preset": "hive", "colour": 1}), 400, "unknown key"),
        (stylize(fclient, good, {"preset": "hive"}, format="gif"), 400, "format"),
    ]
    for response, status, words in cases:
        message = assert_json_error(response, status, words)
        assert str(tmp_path) not in message and "/tmp/" not in message, message


def test_upload_limits_are_413_before_decoding(fclient, fake):
    over_pixels = png_bytes(photo(201, 200))
    assert_json_error(stylize(fclient, over_pixels), 413, "pixels")
    # The header claims 1000 x 1000 and there are no pixels: only a header check gives 413.
    assert_json_error(stylize(fclient, truncated_png(1000, 1000), filename="big.png"),
                      413, "1000x1000")
    # Within the limit, the same truncated file is decoded, and fails as truncated.
    assert_json_error(stylize(fclient, truncated_png(100, 100), filename="cut.png"), 400,
                      "cut.png")
    big = b"\x89PNG\r\n\x1a\n" + bytes(BYTE_LIMIT + 10)
    assert_json_error(stylize(fclient, big), 413, "bytes")

    def chunks():  # no Content-Length: the limit applies while streaming
        boundary = b"--b\r\nContent-Disposition: form-data; name=\"image\"; filename=\"a.png\""
        yield boundary + b"\r\nContent-Type: image/png\r\n\r\n"
        for _ in range(BYTE_LIMIT // 65536 + 2):
            yield bytes(65536)
        yield b"\r\n--b--\r\n"

    r = httpx.post(fake.url + "api/stylize", content=chunks(),
                   headers={"content-type": "multipart/form-data; boundary=b"}, timeout=30)
    assert_json_error(r, 413, "limit")
    assert fclient.get("/healthz").status_code == 200


def test_decode_upload_reads_srgb_values():
    pixels = photo(9, 7)
    rgb = decode_upload(png_bytes(pixels), "p.png", max_pixels=100)
    assert rgb.shape == (7, 9, 3) and rgb.dtype == np.float32
    # 8-bit sRGB decoded to linear: re-encoding gives the same codes back within rounding.
    assert np.abs(expected_srgb8(rgb) - pixels).max() <= ONE_CODE


def test_photo_route_without_the_feature_is_503(worker):
    with BackgroundServer(create_app(ServerConfig(photo=None), worker=worker, warm=False)) as s:
        r = httpx.post(s.url + "api/stylize", files={"image": ("a.png", png_bytes(photo(4, 4)))})
        assert_json_error(r, 503, "photo")
        assert httpx.get(s.url + "healthz").json()["features"]["photo"] is False


@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_real_photo_stylization(client):
    presets = [row["name"] for row in client.get("/api/presets").json() if row["kind"] == "photo"]
    assert presets, "the photo feature ships photo presets"
    sample = client.get(client.get("/api/samples").json()[0]["url"]).content
    picture = cv2.imdecode(np.frombuffer(sample, np.uint8), 1)[..., ::-1]
    picture = cv2.resize(picture, (160, round(160 * picture.shape[0] / picture.shape[1])),
                         interpolation=cv2.INTER_AREA)  # small: the test checks plumbing
    original = decode_png(png_bytes(picture))
    r = stylize(client, png_bytes(picture), {"preset": presets[0]}, filename="sample.png")
    assert r.status_code == 200, r.text
    out = decode_png(r.content)
    assert out.shape == original.shape
    assert out.std() > 5 and np.abs(out.astype(int) - original).mean() > 2


@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_control_image_and_mapping(client):
    image = png_bytes(np.full((40, 60, 3), 128, np.uint8))
    ramp = np.tile(np.linspace(0, 255, 60).astype(np.uint8)[None, :, None], (40, 1, 3))
    control = ("ramp.png", png_bytes(ramp))

    def post(mapping, with_control=True):
        files = {"image": ("grey.png", image), **({"control": control} if with_control else {})}
        params = json.dumps({"preset": "stipple", "mapping": mapping})
        return client.post("/api/stylize", files=files, data={"params": params})

    plain = decode_png(stylize(client, image, {"preset": "stipple"}).content).astype(float)
    mapped = post("density=G")
    assert mapped.status_code == 200, mapped.text
    ink = 255.0 - decode_png(mapped.content).astype(float).mean(axis=(0, 2))
    # Density from the ramp's G: no ink at the left edge, the most at the right; the plain
    # grey photo has the same ink everywhere. Tolerance: a fifth of the ink range.
    assert ink[-15:].mean() > ink[:15].mean() + 0.2 * max(1.0, ink.max())
    assert np.abs(plain - decode_png(mapped.content)).mean() > 1
    assert post({"density": "G"}).status_code == 200
    assert_json_error(post("density=G", with_control=False), 400, "control image")
    assert_json_error(post("colour=Q"), 400, "mapping")
    assert_json_error(post(["density"]), 400, "mapping")


def test_photo_route_missing_feature_or_real(client):
    r = stylize(client, png_bytes(photo(24, 16)))
    if photo_available():
        assert r.status_code == 200 and decode_png(r.content).shape == (16, 24, 3)
    else:
        assert_json_error(r, 503, "photo")


# -- guard ---------------------------------------------------------------------------------
def test_foreign_hosts_and_origins_are_refused(client, server):
    assert_json_error(client.get("/healthz", headers={"host": "evil.example"}), 400, "host")
    r = client.post("/api/texture", json={"size": [8, 8]},
                    headers={"origin": "http://evil.example"})
    assert_json_error(r, 403, "evil.example")
    same = server.url.rstrip("/")
    assert client.post("/api/texture", json={"size": [8, 8]},
                       headers={"origin": same}).status_code == 200


# -- many clients --------------------------------------------------------------------------
def test_concurrent_requests_each_get_their_own_result(fake, renderer):
    jobs = [(40, 30, 0.3), (24, 50, 0.7), (33, 33, 1.0), (50, 20, 0.5)]

    async def main():
        async with httpx.AsyncClient(base_url=fake.url, timeout=60) as c:
            requests = []
            for index, (w, h, density) in enumerate(jobs):
                params = json.dumps({"preset": "hive", "density": density})
                files = {"image": ("p.png", png_bytes(photo(w, h, seed=index)))}
                requests.append(c.post("/api/stylize", files=files, data={"params": params}))
                if index == 1:  # a bad upload in the middle of good ones
                    requests.append(c.post("/api/stylize", files={"image": ("x.png", b"junk")}))
                    requests.append(c.post("/api/texture", json={"preset": "hive",
                                                                  "size": [16, 16]}))
            return await asyncio.gather(*requests)

    responses = asyncio.run(main())
    bad, texture = responses[2], responses[3]
    assert_json_error(bad, 400, "not an image")
    assert texture.status_code == 200
    good = [r for i, r in enumerate(responses) if i not in (2, 3)]
    for (w, h, density), response, seed in zip(jobs, good, range(len(jobs)), strict=True):
        assert response.status_code == 200, response.text
        rgb = decode_upload(png_bytes(photo(w, h, seed=seed)), "p.png", PIXEL_LIMIT)
        tex = renderer.render_texture(load_preset("hive", [f"density={density}"]), size=(w, h))
        expected = expected_srgb8(tex.albedo * rgb.mean(axis=2, keepdims=True))
        assert np.abs(decode_png(response.content).astype(np.int32) - expected).max() <= ONE_CODE


def test_previews_are_latest_wins_per_client(fake, worker, tmp_path):
    image = png_bytes(photo(20, 20))

    async def main():
        async with httpx.AsyncClient(base_url=fake.url, timeout=60) as c:
            def preview(client_id, density):
                return asyncio.create_task(c.post(
                    "/api/stylize", files={"image": ("p.png", image)},
                    data={"params": json.dumps({"preset": "hive", "density": density})},
                    headers={"X-Stylize-Preview": client_id}))

            with blocked(worker):
                tasks = []
                for client_id, density in (("tab-a", 0.1), ("tab-a", 0.2), ("tab-b", 0.3),
                                           ("tab-a", 0.4)):
                    before = worker.jobs_submitted
                    tasks.append(preview(client_id, density))
                    while worker.jobs_submitted == before:  # queued in this order
                        await asyncio.sleep(0.005)
            return await asyncio.gather(*tasks)

    first, second, other, last = asyncio.run(main())
    assert_json_error(first, 409, "superseded")
    assert_json_error(second, 409, "superseded")
    for response, density in ((other, 0.3), (last, 0.4)):
        assert response.status_code == 200, "the newest preview of each tab is rendered"
        path = tmp_path / f"{density}.png"
        path.write_bytes(response.content)
        assert read_params(path)["density"] == density


def test_worker_survives_failing_jobs_and_clears_gl_errors(worker):
    def fails(renderer):
        raise ValueError("boom")

    def leaves_gl_error(renderer):
        renderer.ctx.texture((0, 0), 9)  # invalid: moderngl raises, GL may keep an error

    with pytest.raises(ValueError, match="boom"):
        worker.submit(fails).result(10)
    with pytest.raises(Exception):  # noqa: B017 - whatever moderngl raises
        worker.submit(leaves_gl_error).result(10)
    errors = [worker.submit(lambda r: r.ctx.error).result(10) for _ in range(2)]
    assert errors == ["GL_NO_ERROR"] * 2
    # Several renders in a row (each makes and frees a framebuffer) leave no error either.
    preset = load_preset("hive")
    for _ in range(3):
        worker.submit(lambda r: r.render_texture(preset, size=(8, 8))).result(10)


def test_no_gl_is_503_and_health_says_why(tmp_path):
    def no_gl():
        raise GLUnavailableError("no EGL here (test)")

    with (RenderWorker(renderer_factory=no_gl) as broken,
          BackgroundServer(create_app(worker=broken)) as s):
        health = httpx.get(s.url + "healthz").json()
        assert health["status"] == "degraded" and "no EGL" in health["gl_error"]
        r = httpx.post(s.url + "api/texture", json={"size": [8, 8]})
        assert_json_error(r, 503, "no EGL")


# -- the live stream -------------------------------------------------------------------------
def ws_url(server) -> str:
    return server.url.replace("http://", "ws://") + "ws"


def texture_message(request_id: int, **extra) -> str:
    return json.dumps({"type": "texture", "id": request_id, "preset": "hive", "size": [64, 48],
                       **extra})


def next_frame(ws) -> tuple[dict, np.ndarray]:
    message = ws.recv(timeout=30)
    assert isinstance(message, bytes), message
    header, jpeg = unpack_frame(message)
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    return header, image


def test_stream_sends_frames_of_the_requested_size(server):
    with connect(ws_url(server), origin=server.url.rstrip("/")) as ws:
        ws.send(texture_message(1, uv=[0, 0, 2, 1.5], filter="none", view="lit"))
        header, image = next_frame(ws)
        assert header["id"] == 1 and (header["width"], header["height"]) == (64, 48)
        assert header["filter"] == "none" and header["view"] == "lit"
        assert header["uv"] == [0, 0, 2, 1.5] and header["render_ms"] > 0
        assert image.shape == (48, 64, 3) and channel_std(image) > 5
        ws.send(json.dumps({"type": "ping", "id": 7}))
        assert json.loads(ws.recv(timeout=10)) == {"type": "pong", "id": 7}


def test_stream_reports_bad_messages_and_keeps_going(server):
    with connect(ws_url(server)) as ws:
        bad = [
            "not json",
            json.dumps([1]),
            json.dumps({"type": "fly"}),
            texture_message(2, size=[5000, 5000]),
            texture_message(3, preset="/etc/passwd"),
            texture_message(4, overrides={"jitter": -1}),
            texture_message(5, quality="best"),
        ]
        for text in bad:
            ws.send(text)
            reply = json.loads(ws.recv(timeout=10))
            assert reply["type"] == "error" and reply["error"], text
        ws.send(b"\x00binary")
        assert json.loads(ws.recv(timeout=10))["type"] == "error"
        ws.send(texture_message(6))
        assert next_frame(ws)[0]["id"] == 6


def test_stream_is_latest_wins(server, worker):
    with connect(ws_url(server)) as ws:
        with blocked(worker):
            before = worker.jobs_submitted
            for request_id in range(1, 6):
                ws.send(texture_message(request_id))
            wait_until(lambda: worker.jobs_submitted >= before + 5)
        # Frames leave in render order, so any of 1-4 rendered would have arrived first.
        assert next_frame(ws)[0]["id"] == 5
        ws.send(texture_message(6))
        assert next_frame(ws)[0]["id"] == 6


def test_two_streams_each_get_their_own_frames(server):
    with connect(ws_url(server)) as a, connect(ws_url(server)) as b:
        a.send(texture_message(1, overrides={"density": 0.0}))
        b.send(texture_message(1, size=[32, 32]))
        header_a, image_a = next_frame(a)
        header_b, image_b = next_frame(b)
        assert image_a.shape == (48, 64, 3) and image_b.shape == (32, 32, 3)
        # JPEG of one flat colour is flat to within a code.
        assert channel_std(image_a) < 1, "density 0: only the background, one flat colour"
        assert channel_std(image_b) > 5


@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_stream_mesh_frames_show_the_filter_modes_side_by_side(server):
    from stylize.mesh.jobs import BACKGROUND

    with connect(ws_url(server)) as ws:
        ws.send(json.dumps({"type": "mesh", "id": 1, "mesh": "sphere", "preset": "hive",
                            "camera": "front", "filters": ["analytic", "none"],
                            "size": [192, 96]}))
        header, image = next_frame(ws)
        assert header["kind"] == "mesh" and header["filters"] == ["analytic", "none"]
        assert image.shape == (96, 192, 3)
        analytic, point = image[:, :96].astype(float), image[:, 96:].astype(float)
        corner = np.round(srgb_encode(np.array(BACKGROUND)) * 255)
        assert np.abs(analytic[0, 0] - corner[::-1]).max() <= 2, "background around the mesh"
        assert channel_std(analytic) > 5 and channel_std(point) > 5
        # The same surface in both panels: filtering changes the pixels, not their mean
        # (measured 1%; 5% leaves room for JPEG).
        assert analytic.mean() == pytest.approx(point.mean(), rel=0.05)
        ws.send(json.dumps({"type": "mesh", "id": 2, "mesh": "plane", "camera": [10, 40, 3],
                            "filters": ["analytic"], "size": [64, 48]}))
        header, image = next_frame(ws)
        assert header["camera"] == "10,40,3" and image.shape == (48, 64, 3)
        for bad, words in (({"mesh": "/etc/passwd"}, "mesh"), ({"filters": ["blur"]}, "filters"),
                           ({"camera": "above"}, "camera"), ({"shade": "x"}, "shade")):
            ws.send(json.dumps({"type": "mesh", "id": 3, "size": [32, 32], **bad}))
            reply = json.loads(ws.recv(timeout=10))
            assert reply["type"] == "error" and words in reply["error"], reply


@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_stream_live_frames_move_and_are_post_processed(server):
    with connect(ws_url(server)) as ws:
        frames = []
        for request_id, azimuth in ((1, 0.0), (2, 90.0)):
            ws.send(json.dumps({"type": "live", "id": request_id, "mesh": "torus",
                                "preset": "stipple", "azimuth": azimuth, "size": [96, 72]}))
            header, image = next_frame(ws)
            assert header["kind"] == "live" and header["preset"] == "stipple"
            frames.append(image.astype(float))
        for image in frames:
            # Stippling: white paper and black dots where the shading is dark.
            assert image.mean() > 150 and image.min() < 60
        assert np.abs(frames[0] - frames[1]).mean() > 2, "the scene turned between frames"


def test_stream_without_meshes_says_so(worker):
    config = ServerConfig(meshes=False)
    with BackgroundServer(create_app(config, worker=worker, warm=False)) as s, \
            connect(ws_url(s)) as ws:
        ws.send(json.dumps({"type": "mesh", "id": 1}))
        assert "disabled" in json.loads(ws.recv(timeout=10))["error"]
        assert httpx.get(s.url + "healthz").json()["features"]["mesh"] is False


def test_stream_refuses_cross_site_pages(server):
    with pytest.raises(InvalidStatus), connect(ws_url(server), origin="http://evil.example"):
        pass


# -- the command ------------------------------------------------------------------------------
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
