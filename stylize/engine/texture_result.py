"""What a flat render returns (:meth:`stylize.engine.renderer.Renderer.render_texture`):
plain numpy arrays, apart from the renderer so that code that only reads results (photo
composition, videos, the benchmark) does not import the GPU module for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class TextureResult:
    """A flat render; every array is float32, row 0 first (v = V0 + ½ Δv).

    Example:

    >>> import numpy as np
    >>> from stylize import load_preset
    >>> result = renderer.render_texture(load_preset("fiber"), size=(16, 16), uv=(0, 0, 2, 2))
    >>> normals = result.normals(bump=0.02)  # the bump map's normals, paper Eq. 9
    >>> normals.shape, bool(np.allclose(np.linalg.norm(normals, axis=2), 1, atol=1e-6))
    ((16, 16, 3), True)
    >>> result.channels()[1]  # the stack an .exr texture holds
    ['R', 'G', 'B', 'height', 'dhdu', 'dhdv']
    """

    albedo: np.ndarray  # (H, W, 3) linear RGB
    height: np.ndarray  # (H, W)
    dhdu: np.ndarray  # (H, W), height per unit of u
    dhdv: np.ndarray  # (H, W)
    evaluated: np.ndarray | None = None  # (H, W) Gaussians evaluated, when counted

    def normals(self, bump: float) -> np.ndarray:
        """(H, W, 3) tangent-space unit normals normalize(-α ∂h/∂u, -α ∂h/∂v, 1) (paper Eq. 9)."""
        n = np.dstack([-bump * self.dhdu, -bump * self.dhdv, np.ones_like(self.height)])
        return (n / np.linalg.norm(n, axis=2, keepdims=True)).astype(np.float32)

    def channels(self) -> tuple[np.ndarray, list[str]]:
        """(H, W, 6) stack and the EXR channel names of the texture contract."""
        stack = np.dstack([self.albedo, self.height, self.dhdu, self.dhdv])
        return stack.astype(np.float32), ["R", "G", "B", "height", "dhdu", "dhdv"]
