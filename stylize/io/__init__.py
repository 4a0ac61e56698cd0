"""Files and images, above :mod:`stylize.base` and below everything else: images read and
written with their parameters (:mod:`.images`, OpenImageIO), files written atomically and the
checks of what a run reads and writes (:mod:`.files`), JSON text parsed with its limits
(:mod:`.jsontext`), native libraries' complaints kept off standard error (:mod:`.stderr`).

Import the modules themselves: this package loads nothing on its own.
"""

__all__ = ["files", "images", "jsontext", "stderr"]
