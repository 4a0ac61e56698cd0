"""What is timed: the five variants of Fig. 5 (and the floor), the sweep's presets and the
scenes of one run. Plain Python: no GPU here.

``gaussians_per_pixel`` is window cells × kept impulses × Gaussians per kernel; the sweep's
kernels (:func:`sweep_preset`) make the window exactly 3×3 cells and keep every impulse, so
there it is 9 × N for N Gaussians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..engine.model import REACH_SIGMAS, Preset, preset_from_dict
from .paper import PAPER_TABLE1_MS


@dataclass(frozen=True)
class Variant:
    """One curve of the paper's Fig. 5."""

    name: str
    label: str
    parameterization: str
    filter: str
    slopes: bool


VARIANTS = (
    Variant("pavie", "Pavie et al.", "pavie", "none", False),
    Variant("ours", "Ours", "covariance", "none", False),
    Variant("ours_filtered", "Ours (Filtered)", "covariance", "analytic", False),
    Variant("ours_partials", "Ours + Partials", "covariance", "none", True),
    Variant("ours_partials_filtered", "Ours + Partials (Filtered)", "covariance", "analytic",
            True),
)
VARIANT_NAMES = tuple(v.name for v in VARIANTS)
"""The curves of Fig. 5 (``--variants``): Pavie et al.'s parameterization, then the paper's,
with the analytic filter, the slopes, or both.

Example:

>>> from stylize.benchmark import VARIANT_NAMES
>>> VARIANT_NAMES
('pavie', 'ours', 'ours_filtered', 'ours_partials', 'ours_partials_filtered')
"""
FLOOR = "floor"
"""The ``variant`` of the floor's rows (``shaders/bench_floor.frag``)."""
FULL_MODEL = "ours_partials_filtered"
"""The variant Table 1 is compared on: everything the engine computes by default."""

TABLE1_SCENES = tuple(PAPER_TABLE1_MS)
"""The bundled presets of the paper's Table 1: hive, fiber, sparkles."""

SWEEP_KERNELS = (1, 2, 3, 4, 6, 8, 11)
"""Gaussians per kernel of the Fig. 5 sweep: 9 to 99 Gaussians per pixel (9 cells, 1 impulse)."""
SWEEP_FREQUENCY = 16.0
"""Cells per unit of u in the sweep's presets."""
SWEEP_PIXELS_PER_CELL = 120.0
"""The sweep's scale at every size: 16 cells across 1920 pixels, as a full-size run; a smaller
--size renders a corner of that image, so the footprint (σ_P = 1/240 cell) stays the same."""
SWEEP_SIGMAS = (0.15, 0.05)
"""Standard deviations of each sweep Gaussian, cells."""
WINDOW_MARGIN = 1e-3
"""The sweep kernel's reach |μ| + 4.5σmax is 1 - WINDOW_MARGIN cells: floor(p ± reach) spans 3
cells per axis except on a 1e-3 fraction of pixels, so the unfiltered window is 3×3 cells (the
filtered one adds 4.5σ_P, about 1/50 cell, so about 3.04² cells)."""


@dataclass(frozen=True)
class BenchScene:
    """A preset rendered at one size over one uv window; ``group`` is "fig5" or "table1"."""

    name: str
    group: str
    preset: Preset
    size: tuple[int, int]
    uv: tuple[float, float, float, float]

    @property
    def gaussians_per_kernel(self) -> int:
        return len(self.preset.kernel)


def sweep_preset(gaussians_per_kernel: int) -> Preset:
    """The Fig. 5 preset with ``gaussians_per_kernel`` Gaussians.

    One impulse per cell, always kept (density 1); N Gaussians of standard deviations
    SWEEP_SIGMAS, the j-th at radius r and angle 2πj/N, turned by πj/N, with r + 4.5σmax = 1 -
    WINDOW_MARGIN. Without culling every pixel then evaluates 3×3 cells × 1 impulse × N
    Gaussians, Pavie et al.'s evaluation; with culling, the pixels an impulse's kernel cannot
    reach (about 2/3 of the window) and the Gaussians farther than 4.5σ are skipped.

    Example:

    >>> from stylize.benchmark import sweep_preset
    >>> preset = sweep_preset(4)
    >>> preset.name, len(preset.kernel), preset.impulses_per_cell, preset.density
    ('sweep4', 4, 1, 1.0)
    """
    radius = 1.0 - WINDOW_MARGIN - REACH_SIGMAS * max(SWEEP_SIGMAS)
    n = gaussians_per_kernel
    kernel = []
    for j in range(n):
        around = 2.0 * math.pi * j / n
        kernel.append({
            "amplitude": 1.0,
            "offset": [radius * math.cos(around), radius * math.sin(around)],
            "scale": list(SWEEP_SIGMAS),
            "angle": math.pi * j / n,
        })
    return preset_from_dict({
        "name": f"sweep{n}",
        "description": f"stylize bench Fig. 5 sweep, {n} Gaussians per kernel",
        "frequency": SWEEP_FREQUENCY,
        "impulses_per_cell": 1,
        "density": 1.0,
        "jitter": 1.0,
        "weights": [0.5, 1.0],
        "seed": 5,
        "rotation_randomness": 1.0,
        "color": [0.8, 0.6, 0.3],
        "kernel": kernel,
    })

