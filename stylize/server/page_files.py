"""The page's files (``stylize.app``: HTML, scripts, styles, images), the bundled sample
photographs, and the headers every page file is served with (its Content-Security-Policy)."""

from __future__ import annotations

import json
import mimetypes
from importlib import resources
from pathlib import Path

from starlette.responses import Response

STATIC_SUFFIXES = {".html", ".js", ".css", ".svg", ".png", ".jpg", ".jpeg", ".webp", ".ico",
                   ".txt", ".json"}
SAMPLE_SUFFIXES = (".jpg", ".jpeg", ".png", ".webp")

mimetypes.add_type("text/javascript", ".js")

PAGE_HEADERS = {
    # The page needs nothing from elsewhere: every script, style and image is served here.
    "Content-Security-Policy": ("default-src 'self'; img-src 'self' blob: data:; "
                                "connect-src 'self'; style-src 'self'; script-src 'self'; "
                                "frame-ancestors 'none'"),
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-cache",
}


# -- static files: a fixed list, so no path in a URL can name any other file --------------
def app_root() -> Path:
    return Path(str(resources.files("stylize.app")))


def static_files(root: Path) -> dict[str, Path]:
    """URL path (no leading slash) -> file, for every servable file of the page."""
    files = {}
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root)
        if (path.is_file() and path.suffix.lower() in STATIC_SUFFIXES
                and not any(part.startswith((".", "_")) for part in relative.parts)
                and path.resolve().is_relative_to(root.resolve())):
            files[relative.as_posix()] = path
    return files


def page_file_response(file: Path) -> Response:
    """One of :func:`static_files`, with its media type and :data:`PAGE_HEADERS`."""
    media = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
    return Response(file.read_bytes(), media_type=media, headers=PAGE_HEADERS)


def sample_photos(files: dict[str, Path]) -> list[dict]:
    """The bundled photographs (``app/static/samples``) with their credits."""
    credits = {}
    credits_file = files.get("static/samples/CREDITS.json")
    if credits_file is not None:
        credits = json.loads(credits_file.read_text("utf-8"))
    samples = []
    for url_path in files:
        folder, _, name = url_path.rpartition("/")
        if folder == "static/samples" and name.lower().endswith(SAMPLE_SUFFIXES):
            stem = name.rsplit(".", 1)[0]
            samples.append({"name": stem, "url": "/" + url_path,
                            "credit": credits.get(stem, "")})
    # In the order CREDITS.json lists them: the first is the one the page opens on.
    order = list(credits)
    samples.sort(key=lambda s: order.index(s["name"]) if s["name"] in order else len(order))
    return samples
