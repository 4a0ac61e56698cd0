"""Photographs as spot-noise control maps (paper Figs. 7 and 9): analysis of a photo into
rotation, scale, density and colour maps, photo presets, and :func:`stylize_photo`.

- :mod:`.analysis`: luminance, structure tensor, orientation, resampling (OpenCV);
- :mod:`.cues`: detail, tone and saliency cues built on it;
- :mod:`.style`: the preset's ``photo`` section, validated (plain Python);
- :mod:`.maps`: one photo's control maps per layer;
- :mod:`.compose`: the canvas and how each layer is laid on it;
- :mod:`.pipeline`: :func:`stylize_photo`, the pass that renders every layer on the GPU;
- :mod:`.evaluation` (with :mod:`.evaluation_report`): ``stylize evaluate photos``.

The names below load on first use, so the plain modules import no GPU code.
"""

from importlib import import_module

_EXPORTS = {
    "LayerStyle": "style", "PhotoStyle": "style", "photo_style": "style", "photo_uv": "style",
    "stylize_photo": "pipeline",
}


def __getattr__(name: str):
    if name == "photo_preset_names":
        return import_module("..engine.presets", __name__).photo_preset_names
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'stylize.photo' has no attribute {name!r}")


__all__ = [*sorted(_EXPORTS), "photo_preset_names"]
