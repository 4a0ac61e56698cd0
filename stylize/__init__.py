"""stylize: filtered local spot noise (Cavalier, Gilet, Ghazanfarpour 2019) on the GPU.

The names below are loaded on first use (PEP 562), so that importing a pure module such as
:mod:`stylize.model` or :mod:`stylize.core` does not load the GPU stack.
"""

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "ControlMaps": "control_maps",
    "Gaussian": "model",
    "Preset": "model",
    "preset_from_dict": "model",
    "load_preset": "presets",
    "Renderer": "renderer",
    "TextureResult": "renderer",
    "StylizeError": "errors",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'stylize' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = [*sorted(_EXPORTS), "__version__"]
