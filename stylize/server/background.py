"""Listening sockets, the uvicorn server with this app's connection limits, and a server in a
background thread (tests, notebooks).

uvicorn's h11 protocol bounds the size of a request's headers and closes idle keep-alive
connections, but it waits for the headers themselves for ever: a client that sends a byte now
and then holds a connection (and its buffer) as long as it likes. :class:`GuardedH11Protocol`
gives each request a deadline for its headers, drops a body nobody reads after the response,
and bounds the open connections: at the limit a new connection takes the place of the one
that has waited longest for its headers (a slow client, or an idle keep-alive one), and only
when none waits is the new one answered 503. So slow clients cannot lock others out: a real
client sends its headers in milliseconds.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections import OrderedDict

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from ..base.errors import StylizeError
from .config import ServerConfig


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
    """The ``http://`` address a bound socket serves at (an IPv6 host in brackets)."""
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def _raw_response(status: str, message: str, *headers: str) -> bytes:
    """A whole HTTP/1.1 reply with a JSON error, for the moments h11 cannot write one (no
    request has been parsed)."""
    body = json.dumps({"error": message}).encode()
    head = [f"HTTP/1.1 {status}", "content-type: application/json", "connection: close",
            f"content-length: {len(body)}", *headers]
    return ("\r\n".join(head) + "\r\n\r\n").encode() + body


_TOO_MANY = _raw_response("503 Service Unavailable", "too many connections; retry shortly",
                          "retry-after: 1")
_TOO_SLOW = _raw_response("408 Request Timeout", "the request headers came too slowly")


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol plus :attr:`header_timeout` and :attr:`max_connections`
    (subclassed per server by :func:`guarded_protocol`)."""

    header_timeout: float = 10.0
    max_connections: int = 128
    waiting: OrderedDict  # this server's connections waiting for headers, oldest first

    def connection_made(self, transport) -> None:
        self._header_timer = None
        self._received = False
        super().connection_made(transport)
        if len(self.connections) > self.max_connections:
            oldest = next(iter(self.waiting.values()), None)
            if oldest is None:
                transport.write(_TOO_MANY)
                transport.close()
                return
            oldest._drop_waiting()
        self._arm_header_timer()

    def connection_lost(self, exc) -> None:
        self._cancel_header_timer()
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        self._received = True
        super().data_received(data)

    def handle_events(self) -> None:
        super().handle_events()
        # Headers complete (a request in progress, or upgraded to a WebSocket, whose
        # transport is no longer ours to close): the body timeout takes over in the app.
        if self.conn.their_state is not h11.IDLE and self.conn.our_state is not h11.DONE:
            self._cancel_header_timer()

    def on_response_complete(self) -> None:
        # The next request's headers (or the rest of a body nobody read) get a deadline of
        # their own; armed first, since a pipelined request may start inside the call.
        self._received = False
        self._arm_header_timer()
        super().on_response_complete()

    def _arm_header_timer(self) -> None:
        self._cancel_header_timer()
        self._header_timer = self.loop.call_later(self.header_timeout, self._header_timed_out)
        self.waiting[id(self)] = self

    def _cancel_header_timer(self) -> None:
        self.waiting.pop(id(self), None)
        timer = getattr(self, "_header_timer", None)
        if timer is not None:
            timer.cancel()
            self._header_timer = None

    def _header_timed_out(self) -> None:
        self._header_timer = None
        self.waiting.pop(id(self), None)
        if self.transport.is_closing():
            return
        waiting_for_headers = self.conn.their_state is h11.IDLE
        unread_body = self.conn.our_state is h11.DONE and self.conn.their_state is h11.SEND_BODY
        if waiting_for_headers or unread_body:
            self._drop_waiting()

    def _drop_waiting(self) -> None:
        """Close a connection that has no request in progress (a 408 if it sent a part)."""
        self._cancel_header_timer()
        if self.transport.is_closing():
            return
        if self._received and self.conn.our_state is h11.IDLE:
            self.transport.write(_TOO_SLOW)
        self.transport.close()


def guarded_protocol(header_timeout: float, max_connections: int) -> type[GuardedH11Protocol]:
    return type("StylizeH11Protocol", (GuardedH11Protocol,),
                {"header_timeout": float(header_timeout),
                 "max_connections": int(max_connections), "waiting": OrderedDict()})


class StylizeUvicorn(uvicorn.Server):
    """uvicorn's server that, on Ctrl+C, first tells the app to stop its render work (the
    app's ``state.begin_shutdown``): requests waiting on jobs are answered at once instead of
    holding the shutdown for as long as a job runs."""

    def handle_exit(self, sig, frame) -> None:
        super().handle_exit(sig, frame)
        app = self.config.app
        begin = getattr(getattr(app, "state", None), "begin_shutdown", None)
        if begin is not None:
            begin()


def uvicorn_server(app, log_level: str = "warning",
                   config: ServerConfig | None = None) -> uvicorn.Server:
    """A uvicorn server for ``app`` with the connection limits of ``config`` (default: the
    app's own config)."""
    config = config or getattr(getattr(getattr(app, "state", None), "server", None), "config",
                               None) or ServerConfig()
    settings = uvicorn.Config(
        app, log_level=log_level, lifespan="on",
        # Frames are at most a few hundred kB; the limit bounds what a client may send us.
        ws_max_size=1 << 20,
        http=guarded_protocol(config.header_timeout, config.max_connections),
        h11_max_incomplete_event_size=config.max_header_bytes,
        timeout_keep_alive=max(1, round(config.keep_alive_timeout)),
        # uvicorn's own bound (it answers 503 beyond it) on requests and WebSockets.
        limit_concurrency=config.max_connections + 8,
        timeout_graceful_shutdown=2,
    )
    return StylizeUvicorn(settings)


class BackgroundServer:
    """``with BackgroundServer(create_app()) as server: httpx.get(server.url + "healthz")``.

    Example:

    >>> import httpx
    >>> from stylize.server import BackgroundServer, create_app
    >>> with BackgroundServer(create_app(warm=False)) as server:  # on a free local port
    ...     health = httpx.get(server.url + "healthz", timeout=60).json()
    ...     png = httpx.post(server.url + "api/texture", json={"size": [16, 8]}, timeout=60)
    >>> server.url.startswith("http://127.0.0.1:"), health["status"], png.headers["content-type"]
    (True, 'ok', 'image/png')
    """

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
