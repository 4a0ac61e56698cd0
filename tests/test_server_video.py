"""The Video tab's routes against a real server: upload (checked with PyAV, kept by digest),
previews of frames stylized both ways, render jobs with progress, cancellation and the MP4
download, and every bound (bytes, frame size, frame count, not a video, the job limit).

Clips are made here with PyAV: a few frames of 96x64 of a picture panning right, so
``--flow auto`` and ``--flow none`` differ measurably. The preset is the cheap one of
tests/test_video.py (stipple at frequency 60).
"""

from __future__ import annotations

import asyncio
import threading
import time
from fractions import Fraction
from pathlib import Path

import httpx
import numpy as np
import pytest

from stylize.io.images import srgb_encode
from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app

av = pytest.importorskip("av")
pytest.importorskip("stylize.photo")

SIZE = (96, 64)
FRAMES = 6
RATE = 12
FRAME_LIMIT = 12
BYTE_LIMIT = 600_000
PRESET = {"preset": "stipple", "overrides": {"frequency": 60}}


def pan_frames(count: int = FRAMES, size: tuple[int, int] = SIZE, step: int = 3
               ) -> list[np.ndarray]:
    """Linear RGB frames of a smooth pattern moving ``step`` pixels right per frame."""
    width, height = size
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    frames = []
    for i in range(count):
        u = x - step * i
        frames.append(np.dstack([0.5 + 0.4 * np.sin(u / 5.0), 0.5 + 0.4 * np.cos(y / 7.0),
                                 0.5 + 0.3 * np.sin((u + y) / 9.0)]).astype(np.float32))
    return frames


def make_clip(path: Path, frames: list[np.ndarray], rate: int = RATE,
              codec: str = "mpeg4") -> Path:
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=Fraction(rate))
        stream.width, stream.height = frames[0].shape[1], frames[0].shape[0]
        stream.pix_fmt = "yuv420p"
        stream.bit_rate = 2_000_000
        for frame in frames:
            encoded = np.round(srgb_encode(frame) * 255).astype(np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(encoded, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


QUEUE_LIMIT = 100_000
"""Queued pixels: a whole render of the clip (6 x 96 x 64 = 36,864) fits, twice over."""


@pytest.fixture(scope="module")
def worker():
    with RenderWorker(max_queued_pixels=QUEUE_LIMIT) as w:
        yield w


@pytest.fixture(scope="module")
def server(worker):
    config = ServerConfig(max_video_frames=FRAME_LIMIT, max_upload_bytes=BYTE_LIMIT,
                          max_video_frame_pixels=160 * 120, max_video_jobs=1)
    with BackgroundServer(create_app(config, worker=worker, warm=False)) as s:
        yield s


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.url, timeout=60) as c:
        yield c


@pytest.fixture(scope="module")
def clip_file(tmp_path_factory) -> Path:
    return make_clip(tmp_path_factory.mktemp("clips") / "pan.mp4", pan_frames())


@pytest.fixture(scope="module")
def uploaded(client, clip_file) -> dict:
    response = client.post("/api/video", files={"video": ("pan.mp4", clip_file.read_bytes())})
    assert response.status_code == 200, response.text
    return response.json()


def error_of(response: httpx.Response, status: int, *words: str) -> str:
    assert response.status_code == status, (response.status_code, response.text)
    message = response.json()["error"]
    for word in words:
        assert word.lower() in message.lower(), message
    return message


def decode_png(data: bytes) -> np.ndarray:
    import cv2

    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return image[..., ::-1].astype(np.float64)


def wait_job(client, job: str, states=("done", "failed", "cancelled"), timeout=120) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        state = client.get(f"/api/video/jobs/{job}").json()
        if state["state"] in states:
            return state
        assert time.monotonic() < deadline, state
        time.sleep(0.1)


# -- upload ----------------------------------------------------------------------------------
def test_health_offers_video_with_its_limits(client):
    health = client.get("/healthz").json()
    assert health["features"]["video"] is True
    assert health["limits"]["max_video_frames"] == FRAME_LIMIT
    assert "videos" in health["caches"] and "video_results" in health["caches"]


def test_upload_reports_what_the_clip_holds_and_keeps_it_by_digest(client, clip_file,
                                                                   uploaded):
    import hashlib

    data = clip_file.read_bytes()
    assert uploaded["video"] == hashlib.sha256(data).hexdigest()
    assert (uploaded["width"], uploaded["height"]) == SIZE
    assert uploaded["frames"] == FRAMES and uploaded["fps"] == RATE
    assert uploaded["duration"] == pytest.approx(FRAMES / RATE, abs=1e-3)
    hits = client.get("/healthz").json()["caches"]["videos"]["hits"]
    again = client.post("/api/video", files={"video": ("other-name.mp4", data)})
    assert again.json()["video"] == uploaded["video"]
    # The second upload of the same bytes is the cached clip, not a second check.
    assert client.get("/healthz").json()["caches"]["videos"]["hits"] == hits + 1


def test_webm_clips_are_read_too(client, tmp_path):
    path = make_clip(tmp_path / "pan.webm", pan_frames(4), codec="libvpx-vp9")
    response = client.post("/api/video", files={"video": ("pan.webm", path.read_bytes())})
    assert response.status_code == 200, response.text
    # Matroska declares no frame count: the server counts the decoded frames.
    assert response.json()["frames"] == 4


def test_bad_uploads_are_clear_4xx(client, clip_file, tmp_path):
    data = clip_file.read_bytes()
    post = lambda name, body: client.post("/api/video", files={"video": (name, body)})  # noqa: E731
    error_of(post("notes.mp4", b"hello, not a video" * 20), 400, "notes.mp4",
             "not a video this server reads")
    kept = client.get("/healthz").json()["caches"]["videos"]["entries"]
    import cv2

    png = cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))[1].tobytes()
    error_of(post("picture.mp4", png), 400, "picture.mp4")
    error_of(post("empty.mp4", b""), 400, "empty")
    # Cut in the middle: the container's index is gone or frames are missing.
    error_of(post("cut.mp4", data[: len(data) // 2]), 400, "cut.mp4")
    # Over the limits: bytes (before anything is read), frames, frame size.
    error_of(post("big.mp4", b"\0" * (BYTE_LIMIT + 1)), 413, "limit")
    long = make_clip(tmp_path / "long.mp4", pan_frames(FRAME_LIMIT + 3))
    error_of(post("long.mp4", long.read_bytes()), 413, "long.mp4", f"{FRAME_LIMIT} frames")
    wide = make_clip(tmp_path / "wide.mp4", pan_frames(2, (192, 128)))
    error_of(post("wide.mp4", wide.read_bytes()), 413, "192x128")
    error_of(client.post("/api/video", data={"video": "text"}), 400, "file field 'video'")
    # None of them was kept, and nothing of them is left in the server's folder.
    assert client.get("/healthz").json()["caches"]["videos"]["entries"] == kept


# -- preview ---------------------------------------------------------------------------------
def test_preview_shows_frames_with_and_without_coherence(client, uploaded):
    response = client.post("/api/video/preview",
                           json={"video": uploaded["video"], **PRESET, "frames": 3,
                                 "size": 64})
    assert response.status_code == 200, response.text
    width, height = map(int, response.headers["X-Frame-Size"].split("x"))
    # Long side 64 at the clip's 3:2 aspect is 64x42.7: rounded to 43, then made even.
    assert (width, height) == (64, 42)
    assert response.headers["X-Rows"] == "source,auto,none"
    assert response.headers["X-Frames"] == "3"
    grid = decode_png(response.content)
    assert grid.shape[:2] == (3 * height, 3 * width)
    cell = lambda row, col: grid[row * height:(row + 1) * height,  # noqa: E731
                                 col * width:(col + 1) * width]
    # Stylized rows are not the source, and are not flat.
    for row in (1, 2):
        assert np.abs(cell(row, 0) - cell(0, 0)).mean() > 5
        assert cell(row, 0).std() > 10
    # The first frame is the same look both ways (the advected coordinates start as the
    # screen grid); by the last, the coherent strokes have moved with the pan and the
    # screen-fixed ones have not, so the two differ.
    first = np.abs(cell(1, 0) - cell(2, 0)).mean()
    last = np.abs(cell(1, 2) - cell(2, 2)).mean()
    assert last > first + 2, (first, last)


def test_preview_errors(client, uploaded):
    post = lambda body: client.post("/api/video/preview", json=body)  # noqa: E731
    error_of(post({"video": "f" * 64, **PRESET}), 404, "upload the file again")
    error_of(post({**PRESET}), 400, "video")
    error_of(post({"video": uploaded["video"], "frames": 99}), 400, "frames")
    error_of(post({"video": uploaded["video"], "size": 5000}), 400, "size")
    error_of(post({"video": uploaded["video"], "preset": "no-such-preset"}), 404, "unknown preset")


# -- render jobs -----------------------------------------------------------------------------
def test_render_reports_progress_and_downloads_an_mp4(client, uploaded, worker, tmp_path,
                                                      monkeypatch):
    from stylize.video.io import read_video_params

    # Each frame's render waits for the test to let it through, so every count of finished
    # frames is observable however fast the machine renders a 96x64 frame.
    gate = threading.Semaphore(0)
    run = worker.run

    async def gated_run(*args, **kwargs):
        await asyncio.to_thread(gate.acquire)
        return await run(*args, **kwargs)

    monkeypatch.setattr(worker, "run", gated_run)
    response = client.post("/api/video/render", json={"video": uploaded["video"], **PRESET})
    assert response.status_code == 202, response.text
    job = response.json()
    assert job["state"] in ("queued", "running") and job["total"] == FRAMES
    seen = []
    deadline = time.monotonic() + 120
    while True:
        state = client.get(f"/api/video/jobs/{job['job']}").json()
        if not seen or state["done"] != seen[-1]:
            seen.append(state["done"])
            gate.release()
        if state["state"] not in ("queued", "running"):
            break
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert state["state"] == "done", state
    assert seen == list(range(FRAMES + 1)), "progress was reported after every frame"
    result = client.get(state["result"])
    assert result.status_code == 200
    assert result.headers["content-type"] == "video/mp4"
    assert "pan-stipple.mp4" in result.headers["content-disposition"]
    path = tmp_path / "out.mp4"
    path.write_bytes(result.content)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        assert (stream.codec_context.width, stream.codec_context.height) == SIZE
        assert stream.average_rate == RATE
    assert len(frames) == FRAMES
    assert np.ptp(frames[0]) > 100  # stipple's dark dots on light paper
    params = read_video_params(path)
    assert params["frequency"] == 60 and params["photo"]["source"]["video"]["flow"] == "auto"


def test_cancel_stops_a_render_between_frames(client, uploaded, worker):
    from .test_server import blocked

    with blocked(worker):  # the first frame waits behind the block, so cancel comes first
        job = client.post("/api/video/render",
                          json={"video": uploaded["video"], **PRESET}).json()
        # Only one render at a time here: the next one is refused with a wait to retry.
        refused = client.post("/api/video/render", json={"video": uploaded["video"], **PRESET})
        error_of(refused, 503, "busy")
        assert int(refused.headers["Retry-After"]) >= 1
        cancelled = client.post(f"/api/video/jobs/{job['job']}/cancel").json()
    assert cancelled["state"] == "cancelled" and cancelled["done"] < FRAMES
    state = client.get(f"/api/video/jobs/{job['job']}").json()
    assert state["state"] == "cancelled"
    error_of(client.get(f"/api/video/jobs/{job['job']}/result.mp4"), 400, "cancelled")
    error_of(client.get("/api/video/jobs/nosuchjob"), 404)
    # A new render is accepted once the cancelled one has stopped.
    again = client.post("/api/video/render", json={"video": uploaded["video"], **PRESET,
                                                   "frames": 2, "size": 48})
    assert again.status_code == 202, again.text
    done = wait_job(client, again.json()["job"])
    assert done["state"] == "done" and done["total"] == 2 and done["width"] == 48


def test_render_requests_are_checked(client, uploaded):
    post = lambda body: client.post("/api/video/render", json=body)  # noqa: E731
    error_of(post({"video": uploaded["video"], "flow": "sideways"}), 400, "flow")
    error_of(post({"video": uploaded["video"], "frames": 0}), 400, "frames")
    error_of(post({"video": uploaded["video"], "start": -1}), 400, "start")
    error_of(post({"video": "nope"}), 404)


def test_queued_pixels_bound_previews_and_renders(client, uploaded, worker):
    # Other work in flight leaves less room than the clip's frames need: 503 with a wait.
    with worker.reserve(QUEUE_LIMIT - 20_000):
        render = client.post("/api/video/render", json={"video": uploaded["video"], **PRESET})
        error_of(render, 503, "busy")
        assert int(render.headers["Retry-After"]) >= 1
        preview = client.post("/api/video/preview", json={"video": uploaded["video"], **PRESET,
                                                          "frames": 4, "size": 96})
        error_of(preview, 503, "busy")
    assert worker.stats()["reserved_pixels"] == 0


def test_a_render_nobody_watches_is_cancelled(client, server, uploaded, worker, monkeypatch):
    from stylize.server import video

    from .test_server import blocked

    videos = server.app.state.server.video
    with blocked(worker):
        job = client.post("/api/video/render", json={"video": uploaded["video"], **PRESET})
        assert job.status_code == 202, job.text
        monkeypatch.setattr(video, "ABANDONED_S", 0.2)
        time.sleep(0.3)  # nobody asks meanwhile
    render = videos.jobs[job.json()["job"]]
    deadline = time.monotonic() + 30
    while render.active:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert render.state == "cancelled" and "abandoned" in render.error
    # It stopped after the frame that was in flight, not at the end of the clip.
    assert render.done <= 1
