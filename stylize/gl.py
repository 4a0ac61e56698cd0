"""Headless OpenGL contexts through EGL (a GPU when there is one, Mesa llvmpipe otherwise)."""

from __future__ import annotations

import ctypes
from collections.abc import Callable

import moderngl

from .errors import GLUnavailableError

GL_REQUIRED = 430
"""GL 4.3 core: compute shaders, explicit locations, texelFetch on float textures."""

INSTALL_HINT = (
    "install Mesa's EGL and software rasterizer (Debian/Ubuntu: "
    "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1), "
    "or run the README's set-up command"
)


def create_context() -> moderngl.Context:
    """A standalone EGL context of GL 4.3 or newer, current on the calling thread.

    ``gc_mode="context_gc"`` defers releasing dropped objects to :meth:`Context.gc`, called on
    the owning thread: Python's collector may run on any thread, where GL calls are invalid.
    """
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRED)
    except Exception as exc:  # moderngl raises plain Exception for every EGL failure
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise GLUnavailableError(
            f"cannot create an OpenGL {GL_REQUIRED // 100}.{GL_REQUIRED // 10 % 10} context "
            f"through EGL ({reason}): {INSTALL_HINT}"
        ) from None
    ctx.gc_mode = "context_gc"
    return ctx


def unlocked_finish(ctx: moderngl.Context) -> Callable[[], None]:
    """A ``glFinish`` for ``ctx``'s thread that releases Python's GIL while it waits.

    moderngl holds the GIL through every call, so a read-back waiting on a long draw (a
    second or more per tile on a CPU renderer) stalls every other Python thread, an event
    loop included. ctypes releases the GIL around foreign calls: waiting here first makes the
    read-back that follows quick. Falls back to ``ctx.finish`` (GIL held) without libEGL.
    """
    try:
        egl = ctypes.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        address = egl.eglGetProcAddress(b"glFinish")
    except (OSError, AttributeError):
        address = None
    if not address:
        return ctx.finish
    return ctypes.CFUNCTYPE(None)(address)


def collect(ctx: moderngl.Context) -> int:
    """Release the GL objects Python dropped since the last call; run on the owning thread.

    Like :meth:`moderngl.Context.gc`, but skips objects that were already released
    explicitly: moderngl 5.13 queues those too, as ``InvalidObject``s without ``release``.
    """
    count = 0
    while ctx.objects:
        obj = ctx.objects.popleft()
        release = getattr(obj, "release", None)
        if release is not None:
            release()
            count += 1
    return count


def context_info(ctx: moderngl.Context) -> dict[str, str]:
    """The GL renderer, vendor and version strings, for ``stylize doctor`` and benchmarks."""
    info = ctx.info
    return {
        "renderer": info.get("GL_RENDERER", "?"),
        "vendor": info.get("GL_VENDOR", "?"),
        "version": info.get("GL_VERSION", "?"),
        "version_code": str(ctx.version_code),
    }


def is_software(renderer: str) -> bool:
    """True for CPU rasterizers (llvmpipe, softpipe, lavapipe, SwiftShader)."""
    name = renderer.lower()
    return any(word in name for word in ("llvmpipe", "softpipe", "swiftshader", "software"))
