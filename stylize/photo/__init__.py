"""Photographs as spot-noise control maps (paper Figs. 7 and 9): analysis of a photo into
rotation, scale, density and colour maps, photo presets, and :func:`stylize_photo`."""

from ..presets import photo_preset_names
from .maps import parse_mapping
from .pipeline import photo_uv, stylize_photo
from .style import LayerStyle, PhotoStyle, photo_style

__all__ = [
    "LayerStyle", "PhotoStyle", "parse_mapping", "photo_preset_names", "photo_style",
    "photo_uv", "stylize_photo",
]
