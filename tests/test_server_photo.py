"""The photo routes of ``stylize serve``: uploads, parameters and their errors, the upload
limits checked before decoding, with the stand-in stylizer of tests/test_server.py (so the
plumbing is checked whether or not the photo feature is installed), and the real stylization
when it is."""

from __future__ import annotations

import json

import cv2
import httpx
import numpy as np
import pytest

from stylize.engine.presets import load_preset
from stylize.io.images import read_image, read_params, write_image
from stylize.server import BackgroundServer, ServerConfig, create_app
from stylize.server.imaging import decode_upload

from .test_server import (  # noqa: F401  (fixtures)
    BYTE_LIMIT,
    ONE_CODE,
    assert_json_error,
    client,
    decode_png,
    expected_srgb8,
    fake,
    fclient,
    photo,
    photo_available,
    png_bytes,
    server,
    stylize,
    truncated_png,
    worker,
)


# -- photo route (stand-in stylizer) ------------------------------------------------------
@pytest.mark.parametrize("suffix", [".png", ".jpg", ".tif", ".exr", ".webp"])
def test_stylize_returns_a_png_of_the_inputs_size(fclient, renderer, tmp_path, suffix):  # noqa: F811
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


def test_stylize_overrides_params_and_exr(fclient, tmp_path):  # noqa: F811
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


@pytest.mark.slow
def test_stylize_bad_requests(fclient, tmp_path):  # noqa: F811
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


def test_upload_limits_are_413_before_decoding(fclient, fake):  # noqa: F811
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


def test_photo_route_without_the_feature_is_503(worker):  # noqa: F811
    with BackgroundServer(create_app(ServerConfig(photo=None), worker=worker, warm=False)) as s:
        r = httpx.post(s.url + "api/stylize", files={"image": ("a.png", png_bytes(photo(4, 4)))})
        assert_json_error(r, 503, "photo")
        assert httpx.get(s.url + "healthz").json()["features"]["photo"] is False


@pytest.mark.slow
@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_real_photo_stylization(client):  # noqa: F811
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


@pytest.mark.slow
@pytest.mark.skipif(not photo_available(), reason="stylize.photo.stylize_photo not installed")
def test_control_image_and_mapping(client):  # noqa: F811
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


def test_photo_route_missing_feature_or_real(client):  # noqa: F811
    r = stylize(client, png_bytes(photo(24, 16)))
    if photo_available():
        assert r.status_code == 200 and decode_png(r.content).shape == (16, 24, 3)
    else:
        assert_json_error(r, 503, "photo")
