"""Plain-Python description of a local spot noise: the preset, its validation, and the
validators of single values (numbers, sizes, uv windows, choices) every job uses.

A :class:`Preset` is what a JSON preset file holds, validated: every range is here, and
every error names the field (:class:`~stylize.base.errors.FieldError`). Finding and loading
presets lives in :mod:`stylize.engine.presets`; the float32 layout the shaders read, in
:mod:`stylize.engine.kernel_pack`. Units: the kernel's offsets and standard deviations are in grid
cells; ``frequency`` is cells per unit of u and v.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field

import numpy as np

from ..base.errors import FieldError, PresetError
from ..base.limits import MAX_PIXELS, MAX_SIDE
from . import gaussmath
from .checks import choice, integer, ranged_number, ranged_vector, shown
from .composite_spec import validate_composite

MAX_GAUSSIANS = 16
MAX_IMPULSES_PER_CELL = 64
REACH_SIGMAS = 4.5
"""A Gaussian's support, in standard deviations (lcsn.glsl's LCSN_REACH_SIGMAS)."""

FILTERS = ("analytic", "none")
PARAMETERIZATIONS = ("covariance", "pavie")
"""Kernel forms: the paper's covariance form, and Pavie et al.'s homogeneous baseline."""
ROTATION_MODES = ("constant", "mirror")
THINNING_MODES = ("random", "even")
"""How the density test draws ξ: a uniform hash per impulse (paper §3), or the blue-noise rank
of its cell (:mod:`stylize.engine.thinning`), which keeps evenly spaced impulses at every
density."""

# (default, low, high) for every scalar key; None means "required".
_SCALARS: dict[str, tuple[float | None, float, float]] = {
    "frequency": (None, 1e-3, 4096.0),
    "density": (None, 0.0, 1.0),
    "jitter": (None, 0.0, 1.0),
    "rotation": (0.0, -100.0, 100.0),
    "rotation_randomness": (0.0, 0.0, 1.0),
    "scale": (1.0, 1e-3, 16.0),
    "scale_randomness": (0.0, 0.0, 4.0),
    "bump": (0.02, 0.0, 100.0),
    "filter_reach": (1.5, 0.25, 4.0),
}
_GAUSSIAN_LIMITS = {
    "amplitude": (-100.0, 100.0),
    "offset": (-4.0, 4.0),
    "scale": (1e-3, 4.0),
    "angle": (-100.0, 100.0),
    "color": (-10.0, 10.0),
}
_COLOR_LIMITS = (-10.0, 10.0)
_WEIGHT_LIMITS = (-100.0, 100.0)
_SEED_LIMITS = (0, 2**32 - 1)
_KNOWN_KEYS = set(_SCALARS) | {
    "name", "description", "impulses_per_cell", "weights", "seed", "kernel", "rotation_mode",
    "thinning", "background", "color", "size", "uv", "filter", "photo", "mesh", "composite",
}


@dataclass(frozen=True)
class Gaussian:
    """One elliptical Gaussian of a kernel (paper Eq. 3), in cell units."""

    amplitude: float
    offset: tuple[float, float]
    scale: tuple[float, float]
    angle: float
    color: tuple[float, float, float] | None = None

    def covariance(self) -> np.ndarray:
        return gaussmath.covariance(self.angle, *self.scale)


@dataclass(frozen=True)
class Preset:
    """A validated spot-noise description. Build with :func:`preset_from_dict`."""

    name: str
    frequency: float
    impulses_per_cell: int
    density: float
    jitter: float
    weights: tuple[float, float]
    seed: int
    kernel: tuple[Gaussian, ...]
    description: str = ""
    rotation: float = 0.0
    rotation_mode: str = "constant"
    rotation_randomness: float = 0.0
    thinning: str = "random"
    scale: float = 1.0
    scale_randomness: float = 0.0
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bump: float = 0.02
    filter_reach: float = 1.5
    size: tuple[int, int] | None = None
    uv: tuple[float, float, float, float] | None = None
    filter: str | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The preset as JSON-ready data; ``preset_from_dict(p.to_dict()) == p``."""
        data: dict = {
            "name": self.name,
            "description": self.description,
            "frequency": self.frequency,
            "impulses_per_cell": self.impulses_per_cell,
            "density": self.density,
            "jitter": self.jitter,
            "weights": list(self.weights),
            "seed": self.seed,
            "rotation": self.rotation,
            "rotation_mode": self.rotation_mode,
            "rotation_randomness": self.rotation_randomness,
            "thinning": self.thinning,
            "scale": self.scale,
            "scale_randomness": self.scale_randomness,
            "background": list(self.background),
            "color": list(self.color),
            "bump": self.bump,
            "filter_reach": self.filter_reach,
            "kernel": [],
        }
        for g in self.kernel:
            item = {
                "amplitude": g.amplitude,
                "offset": list(g.offset),
                "scale": list(g.scale),
                "angle": g.angle,
            }
            if g.color is not None:
                item["color"] = list(g.color)
            data["kernel"].append(item)
        if self.size is not None:
            data["size"] = list(self.size)
        if self.uv is not None:
            data["uv"] = list(self.uv)
        if self.filter is not None:
            data["filter"] = self.filter
        data.update(copy.deepcopy(self.extra))
        return data

    def canonical_json(self) -> str:
        """:meth:`to_dict` as JSON with sorted keys: equal for equal presets, a cache key."""
        return json.dumps(self.to_dict(), sort_keys=True)

    def gaussian_colors(self) -> np.ndarray:
        """(N, 3) linear colour of every Gaussian (the preset's ``color`` where unset)."""
        return np.array([g.color or self.color for g in self.kernel], dtype=np.float64)


def _gaussian(data, where: str) -> Gaussian:
    if not isinstance(data, dict):
        raise FieldError(where, "expected an object with amplitude, offset, scale, angle")
    unknown = set(data) - {"amplitude", "offset", "scale", "angle", "color"}
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    for key in ("amplitude", "offset", "scale", "angle"):
        if key not in data:
            raise FieldError(f"{where}.{key}", "missing")
    limits = _GAUSSIAN_LIMITS
    color = data.get("color")
    return Gaussian(
        amplitude=ranged_number(data["amplitude"], f"{where}.amplitude", *limits["amplitude"]),
        offset=ranged_vector(data["offset"], f"{where}.offset", 2, *limits["offset"]),
        scale=ranged_vector(data["scale"], f"{where}.scale", 2, *limits["scale"]),
        angle=ranged_number(data["angle"], f"{where}.angle", *limits["angle"]),
        color=(None if color is None
               else ranged_vector(color, f"{where}.color", 3, *limits["color"])),
    )


def parse_size(value, where: str = "size") -> tuple[int, int]:
    """``N``, ``"N"``, ``"WxH"`` or ``[W, H]`` -> (W, H), each 1..MAX_SIDE."""
    if isinstance(value, str):
        text = value.lower().strip()
        parts = text.split("x") if "x" in text else [text, text]
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise FieldError(where, f"expected N or WxH, got {shown(value)}")
        if any(len(p.strip()) > len(str(MAX_SIDE)) for p in parts):
            raise FieldError(where, f"{shown(value)} is out of range (each side 1 to "
                                    f"{MAX_SIDE})")
        size = (int(parts[0]), int(parts[1]))
    elif isinstance(value, int) and not isinstance(value, bool):
        size = (value, value)
    elif isinstance(value, list | tuple) and len(value) == 2:
        size = (integer(value[0], f"{where}.0", 1, MAX_SIDE),
                integer(value[1], f"{where}.1", 1, MAX_SIDE))
    else:
        raise FieldError(where, f"expected N or WxH, got {shown(value)}")
    w, h = size
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        label = f"{w}x{h}" if max(abs(w), abs(h)).bit_length() <= 128 else shown(max(w, h))
        raise FieldError(where, f"{label} is out of range (each side 1 to {MAX_SIDE})")
    if w * h > MAX_PIXELS:
        raise FieldError(where, f"{w}x{h} is over the limit of {MAX_PIXELS} pixels")
    return size


def parse_uv(value, where: str = "uv") -> tuple[float, float, float, float]:
    """``"U0,V0,U1,V1"`` or a list of four -> a tuple; U0 != U1 and V0 != V1."""
    if isinstance(value, str):
        try:
            value = [float(v) for v in value.split(",")]
        except ValueError:
            raise FieldError(where, f"expected U0,V0,U1,V1, got {shown(value)}") from None
    uv = ranged_vector(value, where, 4, -1e7, 1e7)
    if uv[0] == uv[2] or uv[1] == uv[3]:
        raise FieldError(where, f"the range is empty ({uv[0]:g},{uv[1]:g} to "
                          f"{uv[2]:g},{uv[3]:g})")
    return uv


def parse_filter(value, where: str = "filter") -> str:
    """``value`` if it is one of :data:`FILTERS`; the error names the field ``where``."""
    return choice(value, where, FILTERS)


def preset_from_dict(data, name: str = "custom") -> Preset:
    """Validate ``data`` (parsed JSON) into a :class:`Preset`; errors name the field."""
    if not isinstance(data, dict):
        raise PresetError("preset: expected a JSON object")
    unknown = set(data) - _KNOWN_KEYS
    if unknown:
        raise FieldError(f"{sorted(unknown)[0]}", "unknown key")
    values: dict = {}
    for key, (default, low, high) in _SCALARS.items():
        if key not in data:
            if default is None:
                raise FieldError(key, "missing")
            values[key] = default
        else:
            values[key] = ranged_number(data[key], key, low, high)
    for key in ("impulses_per_cell", "weights", "seed", "kernel"):
        if key not in data:
            raise FieldError(key, "missing")
    values["impulses_per_cell"] = integer(
        data["impulses_per_cell"], "impulses_per_cell", 1, MAX_IMPULSES_PER_CELL
    )
    weights = ranged_vector(data["weights"], "weights", 2, *_WEIGHT_LIMITS)
    if weights[0] > weights[1]:
        raise FieldError("weights", f"min {weights[0]:g} is above max {weights[1]:g}")
    values["weights"] = weights
    values["seed"] = integer(data["seed"], "seed", *_SEED_LIMITS)
    kernel = data["kernel"]
    if not isinstance(kernel, list) or not 1 <= len(kernel) <= MAX_GAUSSIANS:
        raise FieldError("kernel", f"expected a list of 1 to {MAX_GAUSSIANS} Gaussians")
    values["kernel"] = tuple(_gaussian(g, f"kernel.{i}") for i, g in enumerate(kernel))
    values["rotation_mode"] = choice(data.get("rotation_mode", "constant"), "rotation_mode",
                                     ROTATION_MODES)
    values["thinning"] = choice(data.get("thinning", "random"), "thinning", THINNING_MODES)
    for key in ("background", "color"):
        if key in data:
            values[key] = ranged_vector(data[key], key, 3, *_COLOR_LIMITS)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise FieldError(key, "expected text")
    values["name"] = data.get("name", name)
    values["description"] = data.get("description", "")
    if "size" in data:
        values["size"] = parse_size(data["size"])
    if "uv" in data:
        values["uv"] = parse_uv(data["uv"])
    if "filter" in data:
        values["filter"] = parse_filter(data["filter"])
    extra = {}
    for key in ("photo", "mesh"):
        if key in data:
            if not isinstance(data[key], dict):
                raise FieldError(key, "expected an object")
            extra[key] = copy.deepcopy(data[key])
    if "composite" in data:
        validate_composite(data["composite"], values["name"], preset_from_dict)
        extra["composite"] = copy.deepcopy(data["composite"])
    values["extra"] = extra
    return Preset(**values)
