"""Texture jobs (``stylize texture``, the app's Texture tab, the gallery): a preset rendered
flat over a uv window, its size, window and filter resolved in one place (:mod:`.jobs`).

The names below load on first use (PEP 562), so importing this package loads no GPU code.
"""

from importlib import import_module

_EXPORTS = {
    "DEFAULT_TEXTURE_PRESET": "jobs", "PREVIEW_SIZE": "jobs", "TextureJob": "jobs",
    "texture_job": "jobs",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
