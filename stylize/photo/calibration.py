"""Measuring a photo preset's tone response (:class:`stylize.photo.tone.ToneCurve`) on the GPU.

The preset's layer stack (:func:`stylize.photo.layers.render_layers`, with no calibration,
contrast, fill or lines) renders a wedge: a 4 x 4 grid of uniform grey patches with tones
0, 1/15, ..., 1. The mean tone of each patch's interior (away from the patch edges, where
strokes from the neighbours reach in) is the response to that tone.

Scale: coverage depends on how many pixels a stroke spans (the pixel footprint filters the
height before the nonlinear coverage law, so strokes much smaller than a pixel cover a little
more, on average, than resolved ones). The wedge is therefore rendered with the output's
pixels per grid cell, each layer's frequency scaled by the same factor; that factor is
rounded to quarter octaves so that outputs of nearly the same size share a measurement, and
capped at :data:`RESOLVED_PIXELS` per cell, above which strokes are resolved and the response
no longer changes. Curves are kept in memory and on disk (``$STYLIZE_CACHE_DIR``, default
``$XDG_CACHE_HOME/stylize`` or ``~/.cache/stylize``; ``STYLIZE_CACHE_DIR=off`` keeps none), keyed
by everything in the preset that shapes strokes and tone.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..engine.renderer import Renderer
from ..io.images import srgb_decode
from .layers import render_layers
from .maps import PhotoAnalysis
from .style import PhotoStyle
from .tone import ToneCurve, tone_of

VERSION = 1
"""Changes whenever the measurement changes, so that old cached curves are not used."""

SIDE = 4
"""The wedge is SIDE x SIDE patches: SIDE² tone levels."""

CELLS_PER_PATCH = 10
"""Grid cells of the coarsest layer across a patch: with a margin of a fifth on each side, its
interior holds about 36 cells, a few hundred strokes, whose mean tone varies by about 1 % of
the range from seed to seed."""

MIN_PATCH = 40
"""Smallest patch side, pixels: fine presets still get enough pixels for a mean."""

RESOLVED_PIXELS = 6.0
"""Pixels per grid cell (of the coarsest layer) above which the response is measured at this
scale: strokes are then several pixels wide and the footprint no longer changes coverage."""

_MEMORY: dict[str, ToneCurve] = {}
_MEMORY_ENTRIES = 256
"""Curves kept in memory, oldest dropped first: a long-lived caller (the server) measures
one for every distinct preset its clients send."""


def calibration_scale(output_height: int, style: PhotoStyle) -> float:
    """Pixels per grid cell of the coarsest layer at which an output ``output_height`` pixels
    tall is measured: its own, in quarter octaves, capped at :data:`RESOLVED_PIXELS`."""
    coarsest = min(noise.frequency for noise in style.noise)
    pixels = max(output_height / coarsest, 1e-3)
    pixels = 2.0 ** (round(4.0 * math.log2(pixels)) / 4.0)
    return min(pixels, RESOLVED_PIXELS)


def _wedge_style(style: PhotoStyle, factor: float) -> PhotoStyle:
    """The style as the wedge renders it: frequencies times ``factor``, no contrast."""
    noise = tuple(replace(n, frequency=n.frequency * factor) for n in style.noise)
    return replace(style, noise=noise, levels=0.0, sharpen=0.0)


def _key(style: PhotoStyle, pixels: float) -> str:
    data = {
        "version": VERSION, "pixels": round(pixels, 6),
        "noise": [n.to_dict() for n in style.noise],
        "layers": [asdict(layer) for layer in style.layers],
        "canvas": [style.paper, style.base_photo, style.base_blur,
                   style.structure_sigma, style.structure_smoothing],
    }
    for entry in data["noise"]:
        entry.pop("name", None)
        entry.pop("description", None)
    text = json.dumps(data, sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _cache_dir() -> Path | None:
    value = os.environ.get("STYLIZE_CACHE_DIR")
    if value == "off":
        return None
    if value:
        return Path(value) / "tone"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "stylize" / "tone"


def _read(path: Path) -> ToneCurve | None:
    try:
        return ToneCurve.from_dict(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write(path: Path, curve: ToneCurve) -> None:
    # A cache that cannot be written is only slower: the curve is measured again next time.
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(json.dumps(curve.to_dict()))
        os.replace(temporary, path)
    except OSError:
        pass


def wedge_levels() -> np.ndarray:
    return np.linspace(0.0, 1.0, SIDE * SIDE)


def measure_response(renderer: Renderer, style: PhotoStyle, pixels: float) -> ToneCurve:
    """The stack's tone response measured on a wedge at ``pixels`` per coarsest grid cell."""
    coarsest = min(noise.frequency for noise in style.noise)
    patch = max(MIN_PATCH, math.ceil(CELLS_PER_PATCH * pixels))
    side = SIDE * patch
    wedge_style = _wedge_style(style, side / (pixels * coarsest))
    levels = wedge_levels()
    grey = srgb_decode(levels.astype(np.float32))
    photo = np.repeat(np.repeat(grey.reshape(SIDE, SIDE), patch, 0), patch, 1)
    photo = np.repeat(photo[..., None], 3, axis=2)
    work = PhotoAnalysis(photo, wedge_style)
    result = tone_of(render_layers(renderer, work, photo))
    margin = patch // 5
    outputs = []
    for index in range(len(levels)):
        row, column = divmod(index, SIDE)
        inner = result[row * patch + margin:(row + 1) * patch - margin,
                       column * patch + margin:(column + 1) * patch - margin]
        outputs.append(float(inner.mean()))
    return ToneCurve.measured(levels, outputs)


def tone_curve(renderer: Renderer, style: PhotoStyle, output_height: int) -> ToneCurve:
    """The tone response of ``style`` for outputs ``output_height`` pixels tall, measured
    once and then read from the cache."""
    pixels = calibration_scale(output_height, style)
    key = _key(style, pixels)
    curve = _MEMORY.get(key)
    if curve is not None:
        return curve
    folder = _cache_dir()
    path = folder / f"{key}.json" if folder is not None else None
    curve = _read(path) if path is not None and path.exists() else None
    if curve is None:
        curve = measure_response(renderer, style, pixels)
        if path is not None:
            _write(path, curve)
    while len(_MEMORY) >= _MEMORY_ENTRIES:
        _MEMORY.pop(next(iter(_MEMORY)))
    _MEMORY[key] = curve
    return curve
