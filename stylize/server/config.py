"""What one server accepts: :class:`ServerConfig`, its limits, host names and features."""

from __future__ import annotations

from dataclasses import dataclass

from ..core.texture import PREVIEW_SIZE

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")


@dataclass
class ServerConfig:
    """What one server accepts. Defaults suit one person's machine; ``stylize serve`` flags
    change the upload limits."""

    max_upload_bytes: int = 32 << 20
    max_upload_pixels: int = 25_000_000
    """25 Mpx: a 6000x4000 camera photo. Far below :data:`stylize.limits.MAX_PIXELS`: the
    server holds several float32 copies of every upload while stylizing it."""
    max_texture_pixels: int = 4096 * 4096
    max_stream_pixels: int = 1600 * 1200
    """Live frames: about a full-screen view at a device pixel ratio of 1."""
    allowed_hosts: tuple[str, ...] = LOOPBACK_HOSTS
    """Host names the server answers to; ``("*",)`` for any (``--host 0.0.0.0``)."""
    meshes: bool = True
    """The mesh and live tabs (when stylize.mesh and stylize.live are installed)."""
    photo: object = "auto"
    """The photo stylizer: "auto" imports ``stylize.photo.stylize_photo``; None disables it;
    a callable with its signature replaces it (tests)."""
    default_texture_size: tuple[int, int] = PREVIEW_SIZE
