"""The error a mesh file or a built-in mesh name raises when it cannot be used. A module of
its own because the glTF reader, the file loader and the scene all raise it, and the loader
reads glTF files.
"""

from __future__ import annotations

from ..base.errors import StylizeError


class MeshError(StylizeError):
    """A mesh file or built-in name that cannot be used; the message names it."""
