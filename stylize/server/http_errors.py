"""Errors -> HTTP replies: every error is a status and a JSON body ``{"error": "..."}``.

:func:`status_for` maps the project's exceptions to 4xx/5xx statuses;
:func:`exception_handlers` is the table that :func:`stylize.server.create_app` gives
Starlette.
"""

from __future__ import annotations

import logging

from starlette.exceptions import HTTPException
from starlette.requests import ClientDisconnect, Request
from starlette.responses import JSONResponse

from ..base.errors import GLUnavailableError, NotFound, OverrideError, StylizeError
from .imaging import UploadTooLarge
from .jobs import PhotoUnavailable
from .request_bodies import BodyTimeout
from .scenes import SceneUnavailable
from .worker import Busy, Superseded, WorkerStopped

log = logging.getLogger("stylize.server")


def error_response(status: int, message: str, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status, headers=headers)


class ClientGone(Exception):
    """The client disconnected while its request waited; its job was cancelled."""


# -- errors -> JSON ----------------------------------------------------------------------
def status_for(exc: Exception) -> int:
    if isinstance(exc, UploadTooLarge):
        return 413
    if isinstance(exc, NotFound):
        return 404
    if isinstance(exc, BodyTimeout):
        return 408
    if isinstance(exc, PhotoUnavailable | SceneUnavailable | GLUnavailableError | WorkerStopped
                  | Busy):
        return 503
    return 400


def http_message(exc: StylizeError) -> str:
    """The error text of a JSON reply: fields are named by their JSON key (the core's field
    names), an override by its key inside ``overrides``."""
    if isinstance(exc, OverrideError):
        return f"overrides.{exc.key}: {exc.reason}"
    return str(exc)


async def _stylize_error(request: Request, exc: StylizeError) -> JSONResponse:
    headers = {"Retry-After": str(exc.retry_after)} if isinstance(exc, Busy) else None
    return error_response(status_for(exc), http_message(exc), headers)


async def _client_gone(request: Request, exc: Exception) -> JSONResponse:
    # Nobody reads this answer; it only ends the request without logging a failure.
    return error_response(400, "the client went away")


async def _http_error(request: Request, exc: HTTPException) -> JSONResponse:
    return error_response(exc.status_code, str(exc.detail))


async def _superseded(request: Request, exc: Superseded) -> JSONResponse:
    return error_response(409, "superseded by a newer preview from the same client")


async def _internal_error(request: Request, exc: Exception) -> JSONResponse:
    log.exception("internal error on %s %s", request.method, request.url.path)
    return error_response(500, f"internal error ({type(exc).__name__}); the server keeps running")


def exception_handlers() -> dict:
    """Exception class -> handler, for ``Starlette(exception_handlers=...)`` (a new dict
    per app)."""
    return {
        StylizeError: _stylize_error,
        HTTPException: _http_error,
        ClientDisconnect: _client_gone,
        ClientGone: _client_gone,
        Superseded: _superseded,
        Exception: _internal_error,
    }
