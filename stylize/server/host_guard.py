"""The Host/Origin guard: ASGI middleware that keeps other sites from driving the server."""

from __future__ import annotations

from starlette.types import ASGIApp, Receive, Scope, Send

from .http_errors import error_response


# -- host and origin guard ---------------------------------------------------------------
def _host_name(host: str) -> str:
    """``"127.0.0.1:8000"`` -> ``"127.0.0.1"``; ``"[::1]:80"`` -> ``"[::1]"``."""
    if host.startswith("["):
        return host.split("]")[0] + "]"
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


class GuardMiddleware:
    """Refuses requests whose ``Host`` is not the server's (DNS rebinding: a web page that
    points its own name at 127.0.0.1) and cross-site writes and WebSockets (an ``Origin``
    other than the server's own): a page on the internet must not drive a local server."""

    def __init__(self, app: ASGIApp, allowed_hosts: tuple[str, ...]):
        self.app = app
        self.allowed = {h.lower() for h in allowed_hosts}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        host = headers.get("host", "")
        problem = None
        if "*" not in self.allowed and _host_name(host).lower() not in self.allowed:
            problem = (400, f"host {host[:80]!r} is not served here")
        origin = headers.get("origin")
        writes = scope["type"] == "websocket" or scope.get("method") not in ("GET", "HEAD")
        if problem is None and origin and writes:
            origin_host = origin.split("://", 1)[-1].rstrip("/")
            if origin_host.lower() != host.lower():
                problem = (403, f"requests from {origin[:80]!r} are not accepted")
        if problem is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem[1]})
        else:
            await error_response(*problem)(scope, receive, send)
