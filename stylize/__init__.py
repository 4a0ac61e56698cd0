"""stylize: filtered local spot noise (Cavalier, Gilet, Ghazanfarpour 2019) on the GPU.

The names below are loaded on first use (PEP 562), so that importing a pure module such as
:mod:`stylize.engine.model` or a job description such as :mod:`stylize.photo.jobs`
does not load the GPU stack.
"""

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "ControlMaps": "engine.control_maps",
    "Gaussian": "engine.model",
    "Preset": "engine.model",
    "preset_from_dict": "engine.model",
    "load_preset": "engine.presets",
    "Renderer": "engine.renderer",
    "TextureResult": "engine.texture_result",
    "StylizeError": "base.errors",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'stylize' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = [*sorted(_EXPORTS), "__version__"]
