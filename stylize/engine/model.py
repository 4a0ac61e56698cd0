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
from .composite_spec import COMPOSITE_FIELDS, validate_composite
from .fields import REQUIRED, PresetField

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

PRESET_FIELDS: dict[str, PresetField] = {
    "$schema": PresetField("text", "where the file's JSON Schema is (ignored)"),
    "name": PresetField("text", "the preset's name (default: its file's)"),
    "description": PresetField("text", "one line about the look", ""),
    "frequency": PresetField("number", "grid cells per unit of u and v", REQUIRED, 1e-3,
                             4096.0),
    "impulses_per_cell": PresetField("integer", "impulses drawn in each cell", REQUIRED, 1,
                                     MAX_IMPULSES_PER_CELL),
    "density": PresetField("number", "share of the impulses kept", REQUIRED, 0.0, 1.0),
    "jitter": PresetField("number", "how far an impulse strays from its cell's centre, in "
                          "cells", REQUIRED, 0.0, 1.0),
    "weights": PresetField("numbers", "the range [min, max] of an impulse's random weight",
                           REQUIRED, -100.0, 100.0, 2),
    "seed": PresetField("integer", "the hash seed", REQUIRED, 0, 2**32 - 1),
    "rotation": PresetField("number", "the kernel's rotation, radians", 0.0, -100.0, 100.0),
    "rotation_mode": PresetField("choice", "constant, or mirrored in odd cells", "constant",
                                 choices=ROTATION_MODES),
    "rotation_randomness": PresetField("number", "share of a random rotation per impulse", 0.0,
                                       0.0, 1.0),
    "thinning": PresetField("choice", "how the density test draws (module constants)",
                            "random", choices=THINNING_MODES),
    "scale": PresetField("number", "the kernel's scale", 1.0, 1e-3, 16.0),
    "scale_randomness": PresetField("number", "octaves of random scale per impulse", 0.0, 0.0,
                                    4.0),
    "background": PresetField("numbers", "linear RGB where no spot is", (0.0, 0.0, 0.0), -10.0,
                              10.0, 3),
    "color": PresetField("numbers", "linear RGB of the spots", (1.0, 1.0, 1.0), -10.0, 10.0, 3),
    "bump": PresetField("number", "bump strength α of paper Eq. 9", 0.02, 0.0, 100.0),
    "filter_reach": PresetField("number", "footprint standard deviations the analytic filter "
                                "covers before the far field", 1.5, 0.25, 4.0),
    "kernel": PresetField("kernel", "the spot: 1 to 16 elliptical Gaussians", REQUIRED,
                          length=MAX_GAUSSIANS),
    "size": PresetField("size", "output size, N or WxH"),
    "uv": PresetField("uv", "the uv window U0,V0,U1,V1"),
    "filter": PresetField("choice", "the texture filter", choices=FILTERS),
    "photo": PresetField("object", "how photographs are stylized (stylize.photo.style)"),
    "mesh": PresetField("object", "how meshes are shaded (stylize.mesh.settings)"),
    "composite": PresetField("object", "layers partitioned by the noise "
                             "(stylize.engine.composite)", fields=COMPOSITE_FIELDS),
}
"""Every key of a preset, in the order :func:`preset_from_dict` checks them: the one
declaration of the format (:class:`~stylize.engine.fields.PresetField`), which
:func:`preset_from_dict` validates by and :func:`stylize.engine.presets.schema.preset_schema`
writes as a JSON Schema. ``photo`` and ``mesh`` are declared in full by the modules that use
them (:data:`stylize.photo.style.PHOTO_SECTION`, :data:`stylize.mesh.settings.MESH_SECTION`),
above the engine."""

GAUSSIAN_FIELDS: dict[str, PresetField] = {
    "amplitude": PresetField("number", "peak value λ", REQUIRED, -100.0, 100.0),
    "offset": PresetField("numbers", "centre in the cell, cells", REQUIRED, -4.0, 4.0, 2),
    "scale": PresetField("numbers", "standard deviations along its axes, cells", REQUIRED,
                         1e-3, 4.0, 2),
    "angle": PresetField("number", "rotation of its axes, radians", REQUIRED, -100.0, 100.0),
    "color": PresetField("numbers", "its own linear RGB (default the preset's)", None, -10.0,
                         10.0, 3),
}
"""Every key of one Gaussian of a preset's ``kernel``."""


@dataclass(frozen=True)
class Gaussian:
    """One elliptical Gaussian of a kernel (paper Eq. 3), in cell units.

    Example:

    >>> from stylize import Gaussian
    >>> lobe = Gaussian(amplitude=1.0, offset=(0.0, 0.0), scale=(0.2, 0.1), angle=0.0)
    >>> lobe.covariance()  # scale: its standard deviations along u and v (turned by angle)
    array([[0.04, 0.  ],
           [0.  , 0.01]])
    """

    amplitude: float
    offset: tuple[float, float]
    scale: tuple[float, float]
    angle: float
    color: tuple[float, float, float] | None = None

    def covariance(self) -> np.ndarray:
        return gaussmath.covariance(self.angle, *self.scale)


@dataclass(frozen=True)
class Preset:
    """A validated spot-noise description. Build with :func:`preset_from_dict`; the defaults
    are :data:`PRESET_FIELDS`'.

    Example:

    >>> from dataclasses import replace
    >>> from stylize import load_preset
    >>> hive = load_preset("hive")
    >>> hive.frequency, hive.impulses_per_cell, len(hive.kernel), hive.rotation_mode
    (12.0, 5, 1, 'mirror')
    >>> replace(hive, density=0.5).to_dict()["density"]  # frozen: a change is a copy
    0.5
    """

    name: str
    frequency: float
    impulses_per_cell: int
    density: float
    jitter: float
    weights: tuple[float, float]
    seed: int
    kernel: tuple[Gaussian, ...]
    description: str = PRESET_FIELDS["description"].default
    rotation: float = PRESET_FIELDS["rotation"].default
    rotation_mode: str = PRESET_FIELDS["rotation_mode"].default
    rotation_randomness: float = PRESET_FIELDS["rotation_randomness"].default
    thinning: str = PRESET_FIELDS["thinning"].default
    scale: float = PRESET_FIELDS["scale"].default
    scale_randomness: float = PRESET_FIELDS["scale_randomness"].default
    background: tuple[float, float, float] = PRESET_FIELDS["background"].default
    color: tuple[float, float, float] = PRESET_FIELDS["color"].default
    bump: float = PRESET_FIELDS["bump"].default
    filter_reach: float = PRESET_FIELDS["filter_reach"].default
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
    unknown = set(data) - set(GAUSSIAN_FIELDS)
    if unknown:
        raise FieldError(f"{where}.{sorted(unknown)[0]}", "unknown key")
    for key, spec in GAUSSIAN_FIELDS.items():
        if spec.required and key not in data:
            raise FieldError(f"{where}.{key}", "missing")
    values = {}
    for key, spec in GAUSSIAN_FIELDS.items():
        if key not in data:
            continue
        if spec.kind == "number":
            values[key] = ranged_number(data[key], f"{where}.{key}", spec.low, spec.high)
        else:
            values[key] = ranged_vector(data[key], f"{where}.{key}", spec.length, spec.low,
                                        spec.high)
    return Gaussian(**values)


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
    """Validate ``data`` (parsed JSON) into a :class:`Preset`; errors name the field.

    Example:

    >>> from stylize import preset_from_dict
    >>> spot = {"amplitude": 1, "offset": [0, 0], "scale": [0.2, 0.2], "angle": 0}
    >>> data = {"frequency": 4, "impulses_per_cell": 1, "density": 1, "jitter": 0.5,
    ...         "weights": [1, 1], "seed": 1, "kernel": [spot]}
    >>> preset_from_dict(data, name="dots").kernel[0].scale
    (0.2, 0.2)
    >>> preset_from_dict({**data, "kernel": [{**spot, "scale": [0.2, -1]}]})
    Traceback (most recent call last):
    ...
    stylize.base.errors.FieldError: kernel.0.scale.1: -1 is out of range (allowed 0.001 to 4)
    """
    if not isinstance(data, dict):
        raise PresetError("preset: expected a JSON object")
    unknown = set(data) - set(PRESET_FIELDS)
    if unknown:
        raise FieldError(f"{sorted(unknown)[0]}", "unknown key")
    fields = PRESET_FIELDS
    values: dict = {}
    for key, spec in fields.items():
        if spec.kind != "number":
            continue
        if key not in data:
            if spec.required:
                raise FieldError(key, "missing")
            values[key] = spec.default
        else:
            values[key] = ranged_number(data[key], key, spec.low, spec.high)
    for key, spec in fields.items():
        if spec.required and spec.kind != "number" and key not in data:
            raise FieldError(key, "missing")
    values["impulses_per_cell"] = integer(data["impulses_per_cell"], "impulses_per_cell",
                                          fields["impulses_per_cell"].low,
                                          fields["impulses_per_cell"].high)
    weights = ranged_vector(data["weights"], "weights", 2, fields["weights"].low,
                            fields["weights"].high)
    if weights[0] > weights[1]:
        raise FieldError("weights", f"min {weights[0]:g} is above max {weights[1]:g}")
    values["weights"] = weights
    values["seed"] = integer(data["seed"], "seed", fields["seed"].low, fields["seed"].high)
    kernel = data["kernel"]
    if not isinstance(kernel, list) or not 1 <= len(kernel) <= fields["kernel"].length:
        raise FieldError("kernel", f"expected a list of 1 to {MAX_GAUSSIANS} Gaussians")
    values["kernel"] = tuple(_gaussian(g, f"kernel.{i}") for i, g in enumerate(kernel))
    for key in ("rotation_mode", "thinning"):
        values[key] = choice(data.get(key, fields[key].default), key, fields[key].choices)
    for key in ("background", "color"):
        values[key] = (ranged_vector(data[key], key, 3, fields[key].low, fields[key].high)
                       if key in data else fields[key].default)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise FieldError(key, "expected text")
    values["name"] = data.get("name", name)
    values["description"] = data.get("description", fields["description"].default)
    if "size" in data:
        values["size"] = parse_size(data["size"])
    if "uv" in data:
        values["uv"] = parse_uv(data["uv"])
    if "filter" in data:
        values["filter"] = parse_filter(data["filter"])
    extra = {}
    for key in ("photo", "mesh"):  # validated where they are used
        if key in data:
            if not isinstance(data[key], dict):
                raise FieldError(key, "expected an object")
            extra[key] = copy.deepcopy(data[key])
    if "composite" in data:
        validate_composite(data["composite"], values["name"], preset_from_dict)
        extra["composite"] = copy.deepcopy(data["composite"])
    values["extra"] = extra
    return Preset(**values)
