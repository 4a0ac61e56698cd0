"""Headless OpenGL contexts through EGL (a GPU when there is one, Mesa llvmpipe otherwise),
on the EGL device the driver picks first or on one named by index."""

from __future__ import annotations

import ctypes
import os
import subprocess
from collections.abc import Callable

import moderngl

from ..base.errors import GLUnavailableError

GL_REQUIRED = 430
"""GL 4.3 core: compute shaders, explicit locations, texelFetch on float textures."""

INSTALL_HINT = (
    "install Mesa's EGL and software rasterizer (Debian/Ubuntu: "
    "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1), "
    "or run the README's set-up command"
)


def create_context(device: int | None = None) -> moderngl.Context:
    """A standalone EGL context of GL 4.3 or newer, current on the calling thread, on EGL
    device number ``device`` (:func:`egl_devices`' order) or, without one, the default.

    ``gc_mode="context_gc"`` defers releasing dropped objects to :meth:`Context.gc`, called on
    the owning thread: Python's collector may run on any thread, where GL calls are invalid.
    """
    options = {} if device is None else {"device_index": int(device)}
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRED,
                                      **options)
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


# -- EGL devices -----------------------------------------------------------------------------
_EGL_EXTENSIONS = 0x3055
_EGL_DRM_DEVICE_FILE = 0x3233
_EGL_CUDA_DEVICE_NV = 0x323A


def egl_devices() -> list[dict]:
    """The EGL devices in the order glcontext's ``device_index`` counts them, each as
    ``{"index", "extensions", "drm" (the /dev/dri file or None), "cuda" (NVIDIA's CUDA
    ordinal or None), "software"}``; empty without libEGL or EGL_EXT_device_enumeration."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]

        def proc(name, restype, *argtypes):
            address = egl.eglGetProcAddress(name)
            return ctypes.CFUNCTYPE(restype, *argtypes)(address) if address else None

        query_devices = proc(b"eglQueryDevicesEXT", ctypes.c_uint, ctypes.c_int,
                             ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int))
        query_string = proc(b"eglQueryDeviceStringEXT", ctypes.c_char_p, ctypes.c_void_p,
                            ctypes.c_int)
        query_attrib = proc(b"eglQueryDeviceAttribEXT", ctypes.c_uint, ctypes.c_void_p,
                            ctypes.c_int, ctypes.POINTER(ctypes.c_ssize_t))
    except (OSError, AttributeError):
        return []
    if not query_devices or not query_string:
        return []
    handles = (ctypes.c_void_p * 32)()
    count = ctypes.c_int(0)
    if not query_devices(32, handles, ctypes.byref(count)):
        return []
    devices = []
    for index in range(count.value):
        handle = handles[index]
        extensions = (query_string(handle, _EGL_EXTENSIONS) or b"").decode().split()
        drm = query_string(handle, _EGL_DRM_DEVICE_FILE) if "EGL_EXT_device_drm" in \
            extensions else None
        cuda = None
        if query_attrib and "EGL_NV_device_cuda" in extensions:
            value = ctypes.c_ssize_t(-1)
            if query_attrib(handle, _EGL_CUDA_DEVICE_NV, ctypes.byref(value)):
                cuda = int(value.value)
        devices.append({"index": index, "extensions": extensions,
                        "drm": drm.decode() if drm else None, "cuda": cuda,
                        "software": "EGL_MESA_device_software" in extensions})
    return devices


def _nvidia_bus_ids() -> list[str]:
    """PCI addresses of the NVIDIA GPUs in NVML's order (the ids Ray and nvidia-smi give),
    lower-case with a 4-digit domain; empty without nvidia-smi."""
    try:
        done = subprocess.run(["nvidia-smi", "--query-gpu=pci.bus_id", "--format=csv,noheader"],
                              capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return []
    # nvidia-smi writes an 8-digit domain (00000000:1B:00.0); sysfs a 4-digit one.
    return [line.strip().lower()[-12:] for line in done.stdout.splitlines() if line.strip()]


def _drm_bus_id(drm_file: str | None) -> str | None:
    """The PCI address behind a /dev/dri/cardN (or renderD) file, from sysfs."""
    if not drm_file:
        return None
    device = f"/sys/class/drm/{os.path.basename(drm_file)}/device"
    return os.path.basename(os.path.realpath(device)).lower() if os.path.exists(device) else None


def egl_device_for_gpu(gpu: int | str) -> int | None:
    """The EGL device index of GPU number ``gpu`` as NVML and cluster schedulers number
    them (Ray's ``get_gpu_ids()``), or None when it cannot be told (use the default).

    EGL enumerates every GPU whatever CUDA_VISIBLE_DEVICES says, in an order of its own,
    so the index is matched by the GPU's PCI address (sysfs against nvidia-smi) first, by
    NVIDIA's CUDA ordinal next (NVML's order under CUDA_DEVICE_ORDER=PCI_BUS_ID when no
    CUDA_VISIBLE_DEVICES renumbers them), and last taken as the ``gpu``-th hardware
    device."""
    try:
        number = int(gpu)
    except (TypeError, ValueError):
        return None
    devices = egl_devices()
    hardware = [d for d in devices if not d["software"]]
    if not hardware:
        return None
    bus_ids = _nvidia_bus_ids()
    if 0 <= number < len(bus_ids):
        for device in hardware:
            if _drm_bus_id(device["drm"]) == bus_ids[number]:
                return device["index"]
    if (os.environ.get("CUDA_DEVICE_ORDER") == "PCI_BUS_ID"
            and "CUDA_VISIBLE_DEVICES" not in os.environ):  # else ordinals are renumbered
        for device in hardware:
            if device["cuda"] == number:
                return device["index"]
    return hardware[number]["index"] if number < len(hardware) else None
