"""Fault injection against a real ``stylize serve`` process: every bad input is a 4xx (never a
5xx), the live socket answers after a bad message, caches stay within their budgets, the
queue refuses work beyond its bound (503 with ``Retry-After``) and cancels the jobs of
clients that went away, slow clients are dropped, Host is checked with ``--host 0.0.0.0``, and
Ctrl+C ends the process in seconds (the mesh bakes, the byte caches, Host and Ctrl+C in
tests/test_faults_server_process.py).

The server runs with small limits (flags), so each fault is reached quickly; the counts the
checks rely on (jobs started, cancelled, refused; cache bytes) come from ``/healthz``.
"""

from __future__ import annotations

import json
import select
import socket
import subprocess
import sys
import threading
import time
from contextlib import ExitStack, closing
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from websockets.sync.client import connect

from .test_server import (
    assert_json_error,
    mesh_available,
    photo,
    photo_available,
    png_bytes,
)

pytestmark = pytest.mark.slow

HEADER_TIMEOUT = 1.0
BODY_TIMEOUT = 1.5
MAX_CONNECTIONS = 40
QUEUED_MPX = 0.5
LIVE_CACHE_MB = 0.25
FLAGS = ["--max-upload-mpx", "0.4", "--max-queued-mpx", str(QUEUED_MPX),
         "--header-timeout", str(HEADER_TIMEOUT), "--body-timeout", str(BODY_TIMEOUT),
         "--max-connections", str(MAX_CONNECTIONS), "--live-cache-mb", str(LIVE_CACHE_MB)]
HUGE_INT = "7" * 5000  # past Python's 4300-digit limit on int(str)
DEEP = "[" * 100_000 + "]" * 100_000  # past the JSON parser's recursion limit


def fill(template: str, value: str) -> str:
    """``template`` with ``$`` replaced by ``value`` (JSON text built around a bad value)."""
    return template.replace("$", value)


class Served:
    """A ``stylize serve`` subprocess; its stderr goes to a file (a pipe nobody reads would
    fill and stall the server)."""

    def __init__(self, tmp: Path, *flags: str):
        self.log = tmp / "serve.log"
        self.process = subprocess.Popen(
            [sys.executable, "-m", "stylize", "serve", "--port", "0", *flags],
            stdout=subprocess.PIPE, stderr=self.log.open("w"), text=True)
        line = self.process.stdout.readline()
        assert line.startswith("stylize: serving on http://"), (line, self.log.read_text())
        self.url = line.split()[3]
        self.host, self.port = "127.0.0.1", int(self.url.rstrip("/").rsplit(":", 1)[1])
        self.client = httpx.Client(base_url=self.url, timeout=30)
        deadline = time.monotonic() + 60
        while True:  # up, and the warm-up renders done (they would count as jobs)
            try:
                jobs = self.health()["jobs"]
                if jobs["done"] >= jobs["submitted"]:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, self.log.read_text()
            time.sleep(0.05)

    def health(self) -> dict:
        return httpx.get(self.url + "healthz", timeout=5).json()

    def wait_for(self, predicate, timeout: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            health = self.health()
            if predicate(health):
                return health
            assert time.monotonic() < deadline, (health, self.log.read_text()[-2000:])
            time.sleep(0.05)

    def stop(self) -> None:
        self.client.close()
        if self.process.poll() is None:
            self.process.terminate()
            self.process.wait(20)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    server = Served(tmp_path_factory.mktemp("serve"), *FLAGS)
    yield server
    server.stop()
    log = server.log.read_text()
    assert "Traceback" not in log and "internal error" not in log, log[-3000:]


def assert_4xx(response: httpx.Response, what) -> None:
    assert 400 <= response.status_code < 500, (what, response.status_code, response.text)
    assert isinstance(response.json()["error"], str), what


def raw_connection(served: Served, timeout: float = 10.0) -> socket.socket:
    sock = socket.create_connection((served.host, served.port), timeout=timeout)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def read_until_closed(sock: socket.socket, timeout: float) -> bytes:
    """What the server sends until it closes the connection (fails after ``timeout``)."""
    sock.settimeout(timeout)
    received = b""
    while chunk := sock.recv(65536):
        received += chunk
    return received


def multipart(image: bytes, params: str | None = None) -> tuple[bytes, str]:
    boundary = "faultboundary"
    parts = [(f'--{boundary}\r\nContent-Disposition: form-data; name="image"; '
              f'filename="black.png"\r\nContent-Type: image/png\r\n\r\n').encode() + image]
    if params is not None:
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="params"\r\n\r\n'
                     f'{params}'.encode())
    body = b"\r\n".join(parts) + f"\r\n--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


# -- bad inputs: 4xx, never 5xx ----------------------------------------------------------------
@pytest.mark.parametrize("route", ["/api/presets/validate", "/api/texture"])
def test_huge_ints_and_deep_json_are_4xx(served, route):
    bodies = [
        fill('{"density": $}', HUGE_INT),
        fill('{"preset": "hive", "overrides": {"density": $}}', HUGE_INT),
        fill('{"preset": {"frequency": $}}', "1" + "0" * 400),  # int() takes it, float() not
        fill('{"preset": "hive", "uv": [0, 0, $, 1]}', "1" + "0" * 400),
        DEEP,
        fill('{"preset": $}', DEEP),
        fill('{"preset": "hive", "overrides": $}', '{"a": ' * 5000 + "1" + "}" * 5000),
    ]
    for body in bodies:
        response = served.client.post(route, content=body,
                                      headers={"content-type": "application/json"})
        assert_4xx(response, body[:60])
    good = (served.client.get("/api/presets/hive").json() if route.endswith("validate")
            else {"preset": "hive", "size": [16, 16]})
    assert served.client.post(route, json=good).status_code == 200


def test_photo_params_with_huge_ints_or_deep_json_are_4xx(served):
    image = png_bytes(photo(24, 16))
    for params in (fill('{"density": $}', HUGE_INT), DEEP, fill('{"preset": $}', DEEP)):
        response = served.client.post("/api/stylize", files={"image": ("a.png", image)},
                                      data={"params": params})
        assert_json_error(response, 400, "params")


def test_truncated_uploads_are_4xx(served):
    picture = photo(64, 48)
    for suffix in (".jpg", ".png"):
        ok, encoded = cv2.imencode(suffix, np.ascontiguousarray(picture[..., ::-1]))
        assert ok
        cut = encoded.tobytes()[: len(encoded) // 2]
        response = served.client.post("/api/stylize", files={"image": (f"cut{suffix}", cut)})
        message = assert_json_error(response, 400, f"cut{suffix}")
        assert "/tmp/" not in message


def test_the_socket_answers_after_bad_messages(served):
    ws_url = served.url.replace("http://", "ws://") + "ws"
    with connect(ws_url) as ws:
        bad = [
            fill('{"type": "ping", "id": $}', HUGE_INT),
            fill('{"type": "texture", "id": $, "size": [8, 8]}', HUGE_INT),
            fill('{"type": "texture", "id": 1, "size": [8, 8], "overrides": {"density": $}}',
                 HUGE_INT),
            DEEP[:60_000],  # under the message size limit, still far too deep
            fill('{"type": "ping", "id": $}', "[" * 50 + "]" * 50),
            '{"type": "ping", "id": {"an": "object"}}',
            '{"type": %s}' % ("[" * 40 + "]" * 40),
        ]
        for text in bad:
            ws.send(text)
            reply = json.loads(ws.recv(timeout=60))
            assert reply["type"] == "error" and reply["error"], text[:60]
            ws.send(json.dumps({"type": "ping", "id": 7}))
            assert json.loads(ws.recv(timeout=60)) == {"type": "pong", "id": 7}, text[:60]
        ws.send(json.dumps({"type": "texture", "id": 8, "preset": "hive", "size": [16, 16]}))
        assert isinstance(ws.recv(timeout=30), bytes)


# -- the queue: bounded, and abandoned work is cancelled ------------------------------------
@pytest.mark.skipif(not photo_available(), reason="the photo feature is not installed")
def test_the_queue_refuses_beyond_its_bound_and_cancels_abandoned_jobs(served):
    # A black 500 x 400 PNG is a few kB and 0.2 Mpx of work: two fit the bound, not three.
    black = png_bytes(np.zeros((400, 500, 3), np.uint8))
    body, content_type = multipart(black)
    request = (f"POST /api/stylize HTTP/1.1\r\nHost: {served.host}:{served.port}\r\n"
               f"Content-Type: {content_type}\r\nContent-Length: {len(body)}\r\n\r\n"
               ).encode() + body
    before = served.health()["jobs"]
    uploads = []
    for count in (1, 2):
        sock = raw_connection(served)
        sock.sendall(request)
        uploads.append(sock)
        served.wait_for(lambda h, n=count: h["jobs"]["reserved_pixels"] >= n * 200_000)
    served.wait_for(lambda h: h["jobs"]["running"] and h["jobs"]["waiting"] >= 1)
    refused = served.client.post("/api/stylize", files={"image": ("black.png", black)})
    assert_json_error(refused, 503, "busy")
    assert int(refused.headers["retry-after"]) >= 1
    texture = served.client.post("/api/texture", json={"preset": "hive", "size": [1024, 1024]})
    assert_json_error(texture, 503, "busy")

    for sock in uploads:  # the clients go away: their jobs must not keep the renderer busy
        sock.close()
    after = served.wait_for(lambda h: h["jobs"]["cancelled"] >= before["cancelled"] + 2
                            and not h["jobs"]["running"] and h["jobs"]["reserved_pixels"] == 0)
    jobs = after["jobs"]
    assert jobs["aborted"] >= before["aborted"] + 1, "the running photo stopped mid-way"
    # The first upload started; the second was dropped from the queue before it could.
    assert jobs["started"] == before["started"] + 1, (before, jobs)
    assert jobs["refused"] >= before["refused"] + 2


# -- slow clients, many clients --------------------------------------------------------------
def test_slow_clients_are_dropped_and_health_stays_fast(served):
    slow = []
    for _ in range(10):
        sock = raw_connection(served)
        sock.sendall(f"GET /healthz HTTP/1.1\r\nHost: {served.host}\r\nX-Slow: ".encode())
        slow.append(sock)
    dripping = raw_connection(served)
    dripping.sendall(b"GET /healthz HTTP/1.1\r\n")
    opened = time.monotonic()

    results: list[int] = []

    def texture(index: int) -> None:
        response = httpx.post(served.url + "api/texture", timeout=60,
                              json={"preset": "hive", "size": [128, 128],
                                    "overrides": {"seed": index}})
        results.append(response.status_code)

    threads = [threading.Thread(target=texture, args=(i,)) for i in range(16)]
    for thread in threads:
        thread.start()
    latencies = []
    while any(thread.is_alive() for thread in threads) or len(latencies) < 3:
        started = time.monotonic()
        assert served.client.get("/healthz").status_code == 200
        latencies.append(time.monotonic() - started)
        if time.monotonic() - opened < HEADER_TIMEOUT / 2:
            dripping.sendall(b"X")  # bytes now and then do not extend the deadline
        time.sleep(0.1)
    for thread in threads:
        thread.join()
    assert results == [200] * 16
    assert max(latencies) < 1.0, latencies

    for sock in [*slow, dripping]:
        with closing(sock):
            reply = read_until_closed(sock, HEADER_TIMEOUT + 5)
            assert reply == b"" or reply.startswith(b"HTTP/1.1 408"), reply[:80]
    assert time.monotonic() - opened < HEADER_TIMEOUT + 5


def closed_among(sockets: list[socket.socket], wanted: int, deadline: float) -> list:
    """The sockets the server has closed, once ``wanted`` of them are or at ``deadline``
    (a ``time.monotonic`` value): each wait is on the sockets themselves (``select``), which
    wake when the server closes one."""
    closed: list = []
    while len(closed) < wanted:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        waiting = [sock for sock in sockets if sock not in closed]
        readable, _, _ = select.select(waiting, [], [], remaining)
        for sock in readable:
            sock.setblocking(False)
            try:
                ended = sock.recv(4096) == b""
            except BlockingIOError:
                ended = False
            except ConnectionResetError:
                ended = True
            if ended:
                closed.append(sock)
    return closed


def test_connections_beyond_the_limit_replace_slow_ones_or_get_503(served):
    # Idle connections (no headers yet): each one past the limit closes the oldest.
    # Only the limit closes them before the header timeout could have: the wait ends there.
    opened = time.monotonic()
    idle = [raw_connection(served) for _ in range(MAX_CONNECTIONS + 10)]
    try:
        closed = closed_among(idle, 10, deadline=opened + HEADER_TIMEOUT)
        assert len(closed) >= 10, f"{len(closed)} closed before the header timeout"
        started = time.monotonic()
        assert served.client.get("/healthz").status_code == 200  # it takes a slow one's place
        assert time.monotonic() - started < 1.0
    finally:
        for sock in idle:
            sock.close()
    # Connections that are all busy (WebSockets here) leave no place to take: 503.
    ws_url = served.url.replace("http://", "ws://") + "ws"
    with ExitStack() as sockets:
        for _ in range(MAX_CONNECTIONS):
            sockets.enter_context(connect(ws_url))
        with closing(raw_connection(served)) as sock:
            reply = read_until_closed(sock, 5)
        assert reply.startswith(b"HTTP/1.1 503") and b"too many connections" in reply, reply
    deadline = time.monotonic() + 60
    while True:  # the server sees the sockets close a moment later
        with httpx.Client(base_url=served.url, timeout=5) as fresh:
            if fresh.get("/healthz").status_code == 200:
                break
        assert time.monotonic() < deadline
        time.sleep(0.1)


def test_a_slow_body_is_408(served):
    with closing(raw_connection(served)) as sock:
        sock.sendall(f"POST /api/presets/validate HTTP/1.1\r\nHost: {served.host}\r\n"
                     "Content-Type: application/json\r\nContent-Length: 400\r\n\r\n"
                     '{"name": '.encode())
        started = time.monotonic()
        sock.settimeout(BODY_TIMEOUT + 5)
        reply = sock.recv(65536)
        assert reply.startswith(b"HTTP/1.1 408"), reply[:200]
        assert BODY_TIMEOUT - 0.5 < time.monotonic() - started < BODY_TIMEOUT + 3
        # The rest of the body never comes: the connection is closed, not kept waiting.
        reply += read_until_closed(sock, HEADER_TIMEOUT + 5)
        assert b"did not arrive" in reply


# -- caches stay within their budgets ---------------------------------------------------------
@pytest.mark.skipif(not mesh_available(), reason="stylize.mesh / stylize.live not installed")
def test_live_frames_cache_stays_within_its_budget(served):
    budget = int(LIVE_CACHE_MB * (1 << 20))
    with connect(served.url.replace("http://", "ws://") + "ws") as ws:
        for index, width in enumerate(range(40, 200, 16)):  # each size: a post-processor
            ws.send(json.dumps({"type": "live", "id": index, "mesh": "plane",
                                "preset": "stipple", "azimuth": 10.0 * index,
                                "size": [width, 40]}))
            reply = ws.recv(timeout=60)
            assert isinstance(reply, bytes), reply
            live = served.health()["caches"]["live"]
            assert live["budget"] == budget
            assert live["bytes"] <= budget or live["entries"] == 1, live
    assert live["evictions"] >= 3, live
