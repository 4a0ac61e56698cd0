"""What one server accepts: :class:`ServerConfig`, its limits, budgets, timeouts, host names
and features; :func:`machine_hosts`, the names a server bound beyond loopback answers to."""

from __future__ import annotations

import contextlib
import ipaddress
import socket
from dataclasses import dataclass
from pathlib import Path

from ..texture.jobs import PREVIEW_SIZE

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")
MIB = 1 << 20


@dataclass
class ServerConfig:
    """What one server accepts. Defaults suit one person's machine; ``stylize serve`` flags
    change them (README: "Safety and limits").

    Example:

    >>> from stylize.server import ServerConfig, create_app
    >>> config = ServerConfig(max_texture_pixels=256 * 256, allowed_hosts=("*",))
    >>> config.max_upload_bytes >> 20, config.default_texture_size  # MiB, pixels
    (32, (512, 512))
    >>> app = create_app(config)  # a server that renders at most 256² a texture
    """

    max_upload_bytes: int = 32 << 20
    max_upload_pixels: int = 25_000_000
    """25 Mpx: a 6000x4000 camera photo. Far below :data:`stylize.base.limits.MAX_PIXELS`: the
    server holds several float32 copies of every upload while stylizing it."""
    max_texture_pixels: int = 4096 * 4096
    max_stream_pixels: int = 1600 * 1200
    """Live frames: about a full-screen view at a device pixel ratio of 1."""
    max_queued_pixels: int = 50_000_000
    """Pixels of work (uploads being decoded, queued or rendered, textures, frames) in flight
    at once; beyond it requests get 503 with ``Retry-After``. Twice the upload limit: one
    full-size photo renders while the next waits, decoded (12 bytes a pixel)."""
    allowed_hosts: tuple[str, ...] = LOOPBACK_HOSTS
    """Host names (and addresses) the server answers to (DNS rebinding: a page must not
    reach the server through a name of its own); ``("*",)`` turns the check off."""
    meshes: bool = True
    """The mesh and live tabs (when stylize.mesh and stylize.live.postprocess are installed)."""
    photo: object = "auto"
    """The photo stylizer: "auto" imports ``stylize.photo.stylize_photo``; None disables it;
    a callable with its signature replaces it (tests)."""
    default_texture_size: tuple[int, int] = PREVIEW_SIZE

    # -- caches: bytes each may hold (least recently used entries dropped beyond) ----------
    bake_cache_bytes: int = 256 * MIB
    """Mesh tab's mipmap bakes: each preset and uv scale is a bake of two 2048² half-float
    textures with mip chains, about 85 MiB, so three are kept."""
    scene_cache_bytes: int = 64 * MIB
    """Loaded built-in meshes (a few MB each: all four fit)."""
    live_cache_bytes: int = 192 * MIB
    """Live tab's post-processors, one per preset and frame size: 84 bytes a pixel of the
    frame (its float targets and control textures), 154 MiB for the largest frame."""
    thumbnail_cache_bytes: int = 4 * MIB
    """Gallery thumbnails (PNG, a few kB each)."""
    preset_cache_bytes: int = 1 * MIB
    """Presets the mesh tab keeps by content (so an unchanged preset reuses its bake)."""
    upload_cache_bytes: int = 96 * MIB
    """Uploaded glTF files the mesh tab renders, kept by content digest (three at the upload
    limit); their loaded scenes count against ``scene_cache_bytes``."""

    video_cache_bytes: int = 256 * MIB
    """Uploaded clips, and separately rendered videos, kept as files by the Video tab (each
    cache this many bytes; an upload is at most ``max_upload_bytes``)."""

    # -- the Video tab ---------------------------------------------------------------------
    max_video_frames: int = 600
    """Frames of an uploaded clip (25 s at 24 fps): a longer one is refused (413)."""
    max_video_frame_pixels: int = 1920 * 1080
    """Pixels of each frame of an uploaded clip (Full HD)."""
    max_video_jobs: int = 2
    """Video renders under way at once; more are answered 503 with ``Retry-After``."""

    # -- connections ---------------------------------------------------------------------
    header_timeout: float = 10.0
    """Seconds a connection may take to send a request's headers (from its opening or the
    previous response) before it is closed: slow clients cannot hold connections."""
    body_timeout: float = 60.0
    """Seconds a request may take to send its whole body (32 MiB at 0.5 MiB/s)."""
    keep_alive_timeout: float = 5.0
    """Seconds an idle keep-alive connection stays open."""
    max_connections: int = 128
    """Open connections (HTTP and WebSocket) beyond which new ones are answered 503 and
    closed."""
    max_header_bytes: int = 16 << 10
    """Largest request line plus headers."""

    def caches(self) -> dict[str, int]:
        return {"bakes": self.bake_cache_bytes, "scenes": self.scene_cache_bytes,
                "live": self.live_cache_bytes, "thumbnails": self.thumbnail_cache_bytes,
                "presets": self.preset_cache_bytes, "uploads": self.upload_cache_bytes}


def _bracketed(address: str) -> str:
    return f"[{address}]" if ":" in address else address


def interface_addresses() -> set[str]:
    """Addresses of this machine's network interfaces that the standard library can find:
    those its names resolve to, the ones outgoing traffic would use, and on Linux each
    interface's IPv4 address (``SIOCGIFADDR``) and IPv6 addresses (``/proc/net/if_inet6``)."""
    found: set[str] = set()
    names = {socket.gethostname(), socket.getfqdn()}
    for name in names:
        with contextlib.suppress(OSError, UnicodeError):
            for info in socket.getaddrinfo(name, None):
                found.add(str(info[4][0]).split("%")[0])
    # connect() on a UDP socket sends nothing; it picks the address a route would use.
    for family, target in ((socket.AF_INET, "192.0.2.1"), (socket.AF_INET6, "2001:db8::1")):
        with contextlib.suppress(OSError), socket.socket(family, socket.SOCK_DGRAM) as probe:
            probe.connect((target, 9))
            found.add(probe.getsockname()[0].split("%")[0])
    with contextlib.suppress(OSError, ImportError, AttributeError):
        import fcntl
        import struct

        for _, name in socket.if_nameindex():
            with contextlib.suppress(OSError), \
                    socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
                request = struct.pack("256s", name.encode()[:15])
                reply = fcntl.ioctl(probe.fileno(), 0x8915, request)  # SIOCGIFADDR
                found.add(socket.inet_ntoa(reply[20:24]))
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/net/if_inet6").read_text().splitlines():
            found.add(str(ipaddress.IPv6Address(int(line.split()[0], 16))))
    return {a for a in found if a and a not in ("0.0.0.0", "::")}


def machine_hosts(bound: str | None = None) -> tuple[str, ...]:
    """The Host names a server listening beyond loopback answers to by default: loopback,
    this machine's host name and fully qualified name, the addresses of its interfaces, and
    the address it is bound to (if it is one)."""
    hosts = list(LOOPBACK_HOSTS)
    for name in (socket.gethostname(), socket.getfqdn()):
        if name:
            hosts.append(name.lower())
    for address in sorted(interface_addresses()):
        hosts.append(_bracketed(address))
    if bound and bound not in ("0.0.0.0", "::", ""):
        hosts.append(_bracketed(bound.strip("[]")).lower())
    return tuple(dict.fromkeys(hosts))
