"""Live framebuffer post-processing (paper Fig. 10e): :class:`FramePostProcessor` stylizes
another program's frames on its own ModernGL context, frame after frame
(:mod:`.postprocess`).

The name below loads on first use (PEP 562), so importing this package loads no GPU code.
"""

from importlib import import_module


def __getattr__(name: str):
    if name == "FramePostProcessor":
        return import_module(".postprocess", __name__).FramePostProcessor
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FramePostProcessor"]
