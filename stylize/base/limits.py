"""Documented limits on what one request may ask for (README: "Limits").

Example:

>>> from stylize.base import limits
>>> limits.MAX_SIDE, limits.MAX_PIXELS == limits.MAX_SIDE ** 2, limits.MAX_JSON_DEPTH
(8192, True, 64)
"""

MAX_SIDE = 8192
"""Largest output width or height, in pixels."""

MAX_PIXELS = 8192 * 8192
"""Largest output area, in pixels (64 Mpx: 1.5 GiB of float32 channels)."""

MAX_JSON_DEPTH = 64
"""Deepest nesting of objects and lists in JSON a user gives (presets are 4 deep)."""
