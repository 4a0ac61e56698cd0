"""stylize: filtered local spot noise (Cavalier, Gilet, Ghazanfarpour 2019) on the GPU."""

__version__ = "0.1.0"

from .control_maps import ControlMaps  # noqa: E402
from .errors import StylizeError  # noqa: E402
from .model import Gaussian, Preset, preset_from_dict  # noqa: E402
from .presets import load_preset  # noqa: E402
from .renderer import Renderer, TextureResult  # noqa: E402

__all__ = [
    "ControlMaps", "Gaussian", "Preset", "Renderer", "StylizeError", "TextureResult",
    "load_preset", "preset_from_dict", "__version__",
]
