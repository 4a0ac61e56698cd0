"""``stylize doctor``: what this machine gives stylize (GL renderer, versions, what is missing)."""

from __future__ import annotations

from ...base.errors import GLUnavailableError

PACKAGES = ("numpy", "moderngl", "glcontext", "OpenImageIO", "opencv-contrib-python-headless",
            "pyrender-maintained", "trimesh", "PyOpenGL", "starlette", "uvicorn", "playwright")


def register(subparsers) -> None:
    p = subparsers.add_parser("doctor", help="show the GL renderer, versions and what is missing")
    p.set_defaults(run=run)


def run(args) -> int:
    import importlib.metadata
    import platform
    import shutil

    from ... import __version__
    from ...engine import gl

    print(f"stylize      {__version__}")
    print(f"python       {platform.python_version()} ({platform.machine()})")
    missing = []
    for name in PACKAGES:
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            version = "missing"
            missing.append(name)
        print(f"{name:<12} {version}" if len(name) <= 12 else f"{name} {version}")
    status = 0
    try:
        ctx = gl.create_context()
        info = gl.context_info(ctx)
        ctx.release()
        kind = "software (CPU)" if gl.is_software(info["renderer"]) else "hardware"
        print(f"GL renderer  {info['renderer']} [{kind}]")
        print(f"GL version   {info['version']}")
        print(f"GL context   {info['version_code']} core (needs {gl.GL_REQUIRED})")
    except GLUnavailableError as exc:
        print(f"GL           unavailable: {exc}")
        status = 1
    browser = shutil.which("chromium")
    print(f"chromium     {browser or 'missing (browser tests: apt-get install chromium)'}")
    if missing:
        print("missing      " + ", ".join(missing) + " (pip install -e '.[mesh,app,dev]')")
    return status
