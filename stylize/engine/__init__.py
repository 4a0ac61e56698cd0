"""The engine, the bottom of the spot-noise stack: it imports nothing above it (only
:mod:`stylize.io` and :mod:`stylize.base`), and every job package is built on it.

The preset, plain Python and numpy:

- :mod:`.model`: :class:`Preset` and :class:`Gaussian`, validated from JSON;
- :mod:`.presets`: the bundled presets, files and ``--set`` overrides;
- :mod:`.composite`: the ``composite`` section (layers and their masks) and the joint
  filter's float64 maths; :mod:`.byexample`: the by-example noise of exemplar layers
  (:mod:`.exemplars` holds the images);
- :mod:`.control_maps`: per-pixel control of rotation, scale, density and colour;
- :mod:`.gaussmath`, :mod:`.kernel_pack`, :mod:`.thinning` (:mod:`.thinning_ranks`):
  Gaussian maths, the kernel as the shaders read it, impulse thinning;
- :mod:`.reference`: the float64 evaluator the GPU output is tested against.

The GPU, ModernGL:

- :mod:`.gl`: the context (EGL, a GPU or llvmpipe); :mod:`.glsl`: the shader loader;
- :mod:`.renderer`: :class:`Renderer`, the sole owner of GPU objects, with
  :mod:`.resources`, the sets of them a pass makes through it;
- :mod:`.composite_render`: a composite preset's layers rendered and blended.

The names below load on first use (PEP 562), so importing the plain parts loads no GPU code.
"""

from importlib import import_module

_EXPORTS = {
    "ControlMaps": "control_maps",
    "Gaussian": "model",
    "Preset": "model",
    "preset_from_dict": "model",
    "load_preset": "presets",
    "Renderer": "renderer",
    "TextureResult": "renderer",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = sorted(_EXPORTS)
