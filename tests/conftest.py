"""Shared fixtures: one GL context for the whole session (creating contexts is slow and
llvmpipe has a per-process limit), a renderer on it, and a check that fails any test that
leaves a GL error behind (as moderngl's own test-suite does)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ARTIFACTS = ROOT / "test-artifacts"


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Measured tone curves go to a folder of this run, never the user's cache."""
    previous = os.environ.get("STYLIZE_CACHE_DIR")
    os.environ["STYLIZE_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if previous is None:
        os.environ.pop("STYLIZE_CACHE_DIR", None)
    else:
        os.environ["STYLIZE_CACHE_DIR"] = previous


@pytest.fixture(scope="session")
def gl_context():
    from stylize.engine import gl

    ctx = gl.create_context()
    yield ctx
    gl.collect(ctx)
    ctx.release()


@pytest.fixture(scope="session")
def renderer(gl_context):
    from stylize.engine.renderer import Renderer

    with Renderer(ctx=gl_context) as r:
        yield r


@pytest.fixture(autouse=True)
def _no_gl_error(request):
    yield
    if "gl_context" in request.fixturenames or "renderer" in request.fixturenames:
        ctx = request.getfixturevalue("gl_context")
        error = ctx.error
        assert error == "GL_NO_ERROR", f"test left a GL error: {error}"


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for pictures tests keep for people to look at (git-ignored)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
