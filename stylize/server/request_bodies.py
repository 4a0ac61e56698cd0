"""Request bodies with limits: raw bytes, JSON and multipart forms, refused with 413 as soon
as they are known to be too large (before anything parses them)."""

from __future__ import annotations

import json

from starlette.requests import Request

from ..errors import StylizeError
from .imaging import UploadTooLarge

JSON_BODY_LIMIT = 1 << 20
"""Largest JSON request body: a preset with 16 Gaussians is about 3 kB."""


# -- bodies with limits ------------------------------------------------------------------
async def read_body(request: Request, limit: int, what: str = "request") -> bytes:
    """The body, refused with 413 as soon as it is known to exceed ``limit`` bytes: from
    ``Content-Length`` before reading anything, else while streaming."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise UploadTooLarge(f"{what} of {int(declared)} bytes is over this server's limit "
                             f"of {limit} bytes")
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise UploadTooLarge(f"{what} is over this server's limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def read_json(request: Request) -> object:
    body = await read_body(request, JSON_BODY_LIMIT, "JSON body")
    try:
        return json.loads(body)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StylizeError(f"the body is not JSON ({exc})") from None


async def read_form(request: Request, limit: int):
    """Multipart form data, the whole body bounded by ``limit`` before it is parsed."""
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise StylizeError("expected multipart/form-data with a field 'image'")
    body = await read_body(request, limit, "upload")
    delivered = False

    async def replay() -> dict:
        nonlocal delivered
        if delivered:
            return {"type": "http.disconnect"}
        delivered = True
        return {"type": "http.request", "body": body, "more_body": False}

    return await Request(request.scope, replay).form(max_files=2, max_fields=8)


def text_field(form, name: str) -> str | None:
    value = form.get(name)
    if value is not None and not isinstance(value, str):
        raise StylizeError(f"the form field {name!r} must be text, not a file")
    return value
