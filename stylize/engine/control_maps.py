"""Control maps: images, aligned with the output, that drive the noise per impulse.

Each map is sampled at the impulse position x_i (nearest texel), not at the shaded pixel, so
every spot stays a sum of whole Gaussians and the analytic filter stays exact (docs/MATH.md,
"The model"). The jitter map is the exception: it decides where x_i is, so it is read at
the cell centre.

Semantics, per map (all float32 arrays of shape (H, W), colour (H, W, 3)):
- ``rotation``: radians added to the preset's rotation (edge tangent angles for photos);
- ``scale``: multiplies the preset's kernel scale;
- ``density``: multiplies the preset's density (a probability, so keep it in [0, 1]);
- ``randomness``: replaces the preset's rotation randomness, 0..1;
- ``color``: multiplies each spot's colour (linear RGB);
- ``jitter``: replaces the preset's jitter, 0..1.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..base.errors import StylizeError

FLAG_ROTATION = 1
FLAG_SCALE = 2
FLAG_DENSITY = 4
FLAG_RANDOMNESS = 8
FLAG_COLOR = 16
FLAG_JITTER = 32

PARAMETERS = ("rotation", "scale", "density", "randomness", "color", "jitter")


def control_transform(uv: tuple[float, float, float, float],
                      frequency: float) -> tuple[float, float, float, float]:
    """(scale.x, scale.y, offset.x, offset.y) with control uv = p * scale + offset for noise
    position p = uv * frequency: control maps span exactly the output window ``uv``."""
    u0, v0, u1, v1 = uv
    return (1.0 / (frequency * (u1 - u0)), 1.0 / (frequency * (v1 - v0)),
            -u0 / (u1 - u0), -v0 / (v1 - v0))


@dataclass
class ControlMaps:
    """Per-impulse control maps, each (H, W) float32 or None, aligned with the output
    window; every map given must have the same size (:meth:`shape`).

    Example:

    >>> import numpy as np
    >>> from stylize import ControlMaps, load_preset
    >>> ramp = ControlMaps(density=np.array([[0.0, 1.0]] * 2, np.float32))  # none, then all
    >>> result = renderer.render_texture(load_preset("hive"), size=(16, 8), controls=ramp)
    >>> ramp.shape(), bool(result.height[:, :4].std() < result.height[:, -4:].std())
    ((2, 2), True)
    """

    rotation: np.ndarray | None = None
    scale: np.ndarray | None = None
    density: np.ndarray | None = None
    randomness: np.ndarray | None = None
    color: np.ndarray | None = None
    jitter: np.ndarray | None = None

    def present(self) -> list[str]:
        return [f.name for f in fields(self) if getattr(self, f.name) is not None]

    def shape(self) -> tuple[int, int] | None:
        """(H, W) shared by every map, or None when there is none."""
        shapes = {getattr(self, name).shape[:2] for name in self.present()}
        if len(shapes) > 1:
            raise StylizeError(f"control maps differ in size: {sorted(shapes)}")
        return shapes.pop() if shapes else None

    def flags(self) -> int:
        bits = {
            "rotation": FLAG_ROTATION, "scale": FLAG_SCALE, "density": FLAG_DENSITY,
            "randomness": FLAG_RANDOMNESS, "color": FLAG_COLOR, "jitter": FLAG_JITTER,
        }
        return sum(bits[name] for name in self.present())

    def max_scale(self) -> float:
        """The largest scale factor any impulse can get (sizes the evaluation window)."""
        return float(np.max(self.scale)) if self.scale is not None else 1.0

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """Two (H, W, 4) float32 arrays: params (rotation, scale, density, randomness) and
        colour (r, g, b, jitter), with neutral values where a map is absent."""
        shape = self.shape() or (1, 1)
        params = np.zeros((*shape, 4), dtype=np.float32)
        params[..., 1] = 1.0
        params[..., 2] = 1.0
        color = np.ones((*shape, 4), dtype=np.float32)
        for index, name in enumerate(("rotation", "scale", "density", "randomness")):
            value = getattr(self, name)
            if value is not None:
                params[..., index] = value
        if self.color is not None:
            color[..., :3] = self.color[..., :3]
        if self.jitter is not None:
            color[..., 3] = self.jitter
        return params, color

    def validate(self) -> None:
        for name in self.present():
            value = np.asarray(getattr(self, name))
            want = 3 if name == "color" else 2
            if value.ndim != want or (name == "color" and value.shape[2] < 3):
                raise StylizeError(f"control map {name}: expected {want} dimensions, "
                                   f"got shape {value.shape}")
            if not np.all(np.isfinite(value)):
                raise StylizeError(f"control map {name}: contains NaN or infinity")
        if self.scale is not None and np.min(self.scale) <= 0:
            raise StylizeError("control map scale: values must be positive")
        # Impulses must stay inside their cell (the evaluation window relies on it).
        if self.jitter is not None and not 0.0 <= np.min(self.jitter) <= np.max(self.jitter) <= 1:
            raise StylizeError("control map jitter: values must be in [0, 1]")
        self.shape()
