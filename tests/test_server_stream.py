"""``stylize serve`` under load and over its WebSocket: concurrent requests each get their own
result, latest-wins previews, and the live stream (frames of the requested size, errors that
keep the socket, cancelled requests). Same servers and render worker as tests/test_server.py."""

from __future__ import annotations

import asyncio
import json

import cv2
import httpx
import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from stylize.base.errors import GLUnavailableError
from stylize.engine.presets import load_preset
from stylize.io.images import read_params, srgb_encode
from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app
from stylize.server.imaging import decode_upload
from stylize.server.stream import unpack_frame

from .test_server import (  # noqa: F401  (fixtures)
    ONE_CODE,
    PIXEL_LIMIT,
    assert_json_error,
    blocked,
    channel_std,
    decode_png,
    expected_srgb8,
    fake,
    mesh_available,
    photo,
    png_bytes,
    server,
    wait_until,
    worker,
)


# -- many clients --------------------------------------------------------------------------
def test_concurrent_requests_each_get_their_own_result(fake, renderer):  # noqa: F811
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


def test_previews_are_latest_wins_per_client(fake, worker, tmp_path):  # noqa: F811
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


def test_worker_survives_failing_jobs_and_clears_gl_errors(worker):  # noqa: F811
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
def ws_url(server) -> str:  # noqa: F811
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


def test_stream_sends_frames_of_the_requested_size(server):  # noqa: F811
    with connect(ws_url(server), origin=server.url.rstrip("/")) as ws:
        ws.send(texture_message(1, uv=[0, 0, 2, 1.5], filter="none", view="lit"))
        header, image = next_frame(ws)
        assert header["id"] == 1 and (header["width"], header["height"]) == (64, 48)
        assert header["filter"] == "none" and header["view"] == "lit"
        assert header["uv"] == [0, 0, 2, 1.5] and header["render_ms"] > 0
        assert image.shape == (48, 64, 3) and channel_std(image) > 5
        ws.send(json.dumps({"type": "ping", "id": 7}))
        assert json.loads(ws.recv(timeout=60)) == {"type": "pong", "id": 7}


def test_stream_reports_bad_messages_and_keeps_going(server):  # noqa: F811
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
            reply = json.loads(ws.recv(timeout=60))
            assert reply["type"] == "error" and reply["error"], text
        ws.send(b"\x00binary")
        assert json.loads(ws.recv(timeout=60))["type"] == "error"
        ws.send(texture_message(6))
        assert next_frame(ws)[0]["id"] == 6


def test_stream_is_latest_wins(server, worker):  # noqa: F811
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


def test_two_streams_each_get_their_own_frames(server):  # noqa: F811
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
def test_stream_mesh_frames_show_the_filter_modes_side_by_side(server):  # noqa: F811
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
        assert header["mapping"] == "uv"
        ws.send(json.dumps({"type": "mesh", "id": 3, "mesh": "cube", "mapping": "triplanar",
                            "filters": ["analytic"], "size": [64, 48]}))
        header, image = next_frame(ws)
        assert header["mapping"] == "triplanar" and channel_std(image) > 5
        for bad, words in (({"mesh": "/etc/passwd"}, "mesh"), ({"filters": ["blur"]}, "filters"),
                           ({"camera": "above"}, "camera"), ({"shade": "x"}, "shade"),
                           ({"mapping": "spherical"}, "mapping"),
                           ({"mapping": "object", "filters": ["mipmap"]}, "mipmap panel")):
            ws.send(json.dumps({"type": "mesh", "id": 3, "size": [32, 32], **bad}))
            reply = json.loads(ws.recv(timeout=60))
            assert reply["type"] == "error" and words in reply["error"], reply


@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_stream_live_frames_move_and_are_post_processed(server):  # noqa: F811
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


def test_stream_without_meshes_says_so(worker):  # noqa: F811
    config = ServerConfig(meshes=False)
    with BackgroundServer(create_app(config, worker=worker, warm=False)) as s, \
            connect(ws_url(s)) as ws:
        ws.send(json.dumps({"type": "mesh", "id": 1}))
        assert "disabled" in json.loads(ws.recv(timeout=60))["error"]
        assert httpx.get(s.url + "healthz").json()["features"]["mesh"] is False


def test_stream_refuses_cross_site_pages(server):  # noqa: F811
    with pytest.raises(InvalidStatus), connect(ws_url(server), origin="http://evil.example"):
        pass
