"""Faults of the server's caches and process, apart from tests/test_faults_server.py's running
server: the mesh tab's bakes stay within their budget and the byte caches evict the least
recently used, Host is checked with ``--host 0.0.0.0``, and Ctrl+C ends the process in
seconds."""

from __future__ import annotations

import signal
import socket
import threading
import time
from contextlib import closing, contextmanager
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import connect

from stylize.server.caches import ByteLRU

from .test_faults_server import Served, raw_connection
from .test_server import mesh_available


def test_mipmap_bakes_stay_within_their_budget(renderer):
    """The mesh tab's path (SceneCache, mesh_job), in-process with small bakes: one bake per
    uv scale, the least recently used released beyond the budget."""
    if not mesh_available():
        pytest.skip("stylize.mesh / stylize.live not installed")
    from stylize.server.params import mesh_request
    from stylize.server.scenes import SceneCache, mesh_job

    class Resources:  # the part of RenderWorker that mesh_job uses
        def __init__(self):
            self.kept = {}

        def resource(self, key, factory):
            return self.kept.setdefault(key, factory())

    side = 64
    per_bake = 2 * side * side * 8 * 4 // 3
    worker = Resources()
    worker.kept["scenes"] = cache = SceneCache({"bakes": 3 * per_bake}, bake_size=side)
    seen = []
    try:
        for scale in (1.0, 1.5, 2.0, 3.0, 4.0, 6.0):
            job = mesh_request({"mesh": "plane", "filters": ["mipmap"], "uv_scale": scale,
                                "size": [24, 16], "preset": "hive"}, 10_000)
            mesh_job(worker, job)(renderer)
            bakes = cache.stats()["bakes"]
            assert bakes["bytes"] <= 3 * per_bake and bakes["entries"] <= 3, bakes
            seen.append(bakes["entries"])
        assert seen == [1, 2, 3, 3, 3, 3] and bakes["evictions"] == 3
        # The same preset again reuses its Preset object (and so its bake).
        job = mesh_request({"mesh": "plane", "filters": ["mipmap"], "uv_scale": 6.0,
                            "size": [24, 16], "preset": "hive"}, 10_000)
        mesh_job(worker, job)(renderer)
        assert cache.stats()["bakes"]["evictions"] == 3
    finally:
        cache.release()


def test_byte_lru_evicts_least_recent_and_releases():
    released = []
    cache = ByteLRU("test", 100, released.append)
    for key in "abcd":
        cache.put(key, key.upper(), 30)
    assert released == ["A"] and cache.bytes == 90 and len(cache) == 3
    assert cache.get("b") == "B"  # now the most recent
    cache.put("e", "E", 30)
    assert released == ["A", "C"] and "b" in cache
    cache.put("huge", "H", 500)  # alone over the budget: kept, everything else dropped
    assert len(cache) == 1 and cache.get("huge") == "H"
    assert sorted(released) == ["A", "B", "C", "D", "E"]
    cache.clear()
    assert cache.bytes == 0 and released[-1] == "H"


# -- Host checks beyond loopback, and Ctrl+C -------------------------------------------------
@contextmanager
def served_on_every_interface(tmp: Path):
    server = Served(tmp, "--host", "0.0.0.0", "--allow-host", "stylize.test",
                    "--header-timeout", "30")
    try:
        yield server
    finally:
        server.stop()


def test_host_is_checked_on_every_interface_and_ctrl_c_is_prompt(tmp_path):
    with served_on_every_interface(tmp_path) as server:
        def status(host: str) -> int:
            return httpx.get(server.url + "healthz", headers={"Host": host}).status_code

        port = server.port
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", "stylize.test",
                     f"{socket.gethostname()}:{port}", socket.getfqdn()):
            assert status(host) == 200, host
        for host in ("evil.example", f"evil.example:{port}", "127.0.0.1.evil.example", ""):
            assert status(host) == 400, host
        assert "answering to Host" in server.log.read_text()

        # Ctrl+C while a long render runs, a socket is open and a client is half-way
        # through its headers: the process ends in seconds, the render's client told.
        replies = []

        def render_big() -> None:
            try:
                replies.append(httpx.post(server.url + "api/texture", timeout=60,
                                          json={"preset": "hive", "size": [4096, 4096]}))
            except httpx.TransportError as exc:  # closed before the job reached a tile's end
                replies.append(exc)

        def thumbnail(name: str) -> None:
            try:
                replies.append(httpx.get(f"{server.url}api/presets/{name}/thumbnail.png",
                                         timeout=60))
            except httpx.TransportError as exc:
                replies.append(exc)

        big = threading.Thread(target=render_big)
        big.start()
        server.wait_for(lambda h: h["jobs"]["running"])
        # Thumbnails queued behind the render: their requests are answered too, not
        # cancelled under the server's feet (which it would log as crashes).
        names = ("weave", "leopard", "sparkles", "bubbles")
        queued = [threading.Thread(target=thumbnail, args=(name,)) for name in names]
        for thread in queued:
            thread.start()
        server.wait_for(lambda h: h["jobs"]["waiting"] >= len(names))
        with connect(server.url.replace("http://", "ws://") + "ws"), \
                closing(raw_connection(server)) as half:
            half.sendall(b"GET / HTTP/1.1\r\n")
            started = time.monotonic()
            server.process.send_signal(signal.SIGINT)
            code = server.process.wait(15)
            elapsed = time.monotonic() - started
        big.join(10)
        for thread in queued:
            thread.join(10)
        assert code == 128 + signal.SIGINT
        assert elapsed < 5.0, elapsed
        assert not big.is_alive() and len(replies) == 1 + len(names)
        for reply in replies:
            if isinstance(reply, httpx.Response):
                assert reply.status_code == 503, reply.text
        log = server.log.read_text()
        assert "Traceback" not in log and "Exception in ASGI" not in log, log[-3000:]
