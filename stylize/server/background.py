"""Listening sockets and a uvicorn server in a background thread (tests, notebooks)."""

from __future__ import annotations

import socket
import threading
import time

import uvicorn

from ..errors import StylizeError


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: any free one); a busy port or a bad
    host is a :class:`StylizeError` that says what to do."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise StylizeError(f"--host {host!r}: {exc.strerror}") from None
    family, _, _, _, address = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        hint = f" (try --port {port + 1})" if port else ""
        raise StylizeError(f"cannot listen on {host}:{port}: {exc.strerror}{hint}") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def uvicorn_server(app, log_level: str = "warning") -> uvicorn.Server:
    # Frames are at most a few hundred kB; the limit bounds what a client may send us.
    config = uvicorn.Config(app, log_level=log_level, lifespan="on", ws_max_size=1 << 20,
                            timeout_graceful_shutdown=2)
    return uvicorn.Server(config)


class BackgroundServer:
    """``with BackgroundServer(create_app()) as server: httpx.get(server.url + "healthz")``."""

    def __init__(self, app, host: str = "127.0.0.1", port: int = 0, start_timeout: float = 60):
        self.app = app
        self.host, self.port = host, port
        self.start_timeout = start_timeout
        self.url = ""
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> BackgroundServer:
        sock = bind_socket(self.host, self.port)
        self.url = url_of(sock)
        self._server = uvicorn_server(self.app)
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]},
                                        name="stylize-http", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + self.start_timeout
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise StylizeError("the server did not start")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        if self._server is not None:
            self._server.should_exit = True
            self._thread.join(30)
            self._server = None

    def __enter__(self) -> BackgroundServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
