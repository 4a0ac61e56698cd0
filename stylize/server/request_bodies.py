"""Request bodies with limits: raw bytes, JSON and multipart forms, refused with 413 as soon
as they are known to be too large (before anything parses them), and with 408 when the
client takes longer than the body timeout to send them (a slow client holds a connection and
the bytes received so far)."""

from __future__ import annotations

import asyncio
import time

from starlette.requests import Request

from ..base.errors import StylizeError
from .imaging import UploadTooLarge
from .params import parse_json

JSON_BODY_LIMIT = 1 << 20
"""Largest JSON request body: a preset with 16 Gaussians is about 3 kB."""


class BodyTimeout(StylizeError):
    """The client did not send the whole body in time (HTTP 408)."""


# -- bodies with limits ------------------------------------------------------------------
async def read_body(request: Request, limit: int, what: str = "request",
                    timeout: float | None = None) -> bytes:
    """The body, refused with 413 as soon as it is known to exceed ``limit`` bytes: from
    ``Content-Length`` before reading anything, else while streaming; and with 408 unless
    all of it arrives within ``timeout`` seconds (None: no limit; the server passes its
    config's ``body_timeout``)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise UploadTooLarge(f"{what} of {int(declared)} bytes is over this server's limit "
                             f"of {limit} bytes")
    deadline = time.monotonic() + (timeout if timeout is not None else float("inf"))
    chunks, total = [], 0
    stream = request.stream().__aiter__()
    while True:
        try:
            left = deadline - time.monotonic()
            async with asyncio.timeout(None if left == float("inf") else max(0.0, left)):
                chunk = await anext(stream)
        except StopAsyncIteration:
            break
        except TimeoutError:
            raise BodyTimeout(f"{what}: the body did not arrive within {timeout:g} s") from None
        total += len(chunk)
        if total > limit:
            raise UploadTooLarge(f"{what} is over this server's limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def read_json(request: Request, timeout: float | None = None) -> object:
    body = await read_body(request, JSON_BODY_LIMIT, "JSON body", timeout)
    return parse_json(body, "the body")


async def read_form(request: Request, limit: int, timeout: float | None = None,
                    field: str = "image"):
    """Multipart form data, the whole body bounded by ``limit`` before it is parsed;
    ``field`` names the file field the route wants, for the error."""
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise StylizeError(f"expected multipart/form-data with a file field {field!r}")
    body = await read_body(request, limit, "upload", timeout)
    delivered = False

    async def replay() -> dict:
        nonlocal delivered
        if delivered:
            return {"type": "http.disconnect"}
        delivered = True
        return {"type": "http.request", "body": body, "more_body": False}

    return await Request(request.scope, replay).form(max_files=2, max_fields=8)


def file_field(form, name: str):
    """The form's uploaded file ``name``; an error when it is missing or text."""
    upload = form.get(name)
    if upload is None or isinstance(upload, str):
        raise StylizeError(f"the form has no file field {name!r}")
    return upload


def text_field(form, name: str) -> str | None:
    value = form.get(name)
    if value is not None and not isinstance(value, str):
        raise StylizeError(f"the form field {name!r} must be text, not a file")
    return value
