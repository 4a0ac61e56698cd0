"""Plain-Python description of a local spot noise: presets, validation and kernel packing.

Nothing here touches the GPU. A :class:`Preset` is what a JSON preset file holds; a
:class:`KernelPack` is the float32 layout the shaders read (``shaders/lib/lcsn.glsl``), derived
once per preset on the CPU. Units: the kernel's offsets and standard deviations are in grid
cells; ``frequency`` is cells per unit of u and v.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import gaussmath
from .errors import PresetError

MAX_GAUSSIANS = 16
MAX_IMPULSES_PER_CELL = 64
REACH_SIGMAS = 4.5
"""A Gaussian's support, in standard deviations (lcsn.glsl's LCSN_REACH_SIGMAS)."""

FILTERS = ("analytic", "none")
ROTATION_MODES = ("constant", "mirror")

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
    "background", "color", "size", "uv", "filter", "photo", "mesh",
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

    def gaussian_colors(self) -> np.ndarray:
        """(N, 3) linear colour of every Gaussian (the preset's ``color`` where unset)."""
        return np.array([g.color or self.color for g in self.kernel], dtype=np.float64)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PresetError(f"{where}: expected a number, got {json.dumps(value)}")
    if not math.isfinite(value):
        raise PresetError(f"{where}: must be finite")
    return float(value)


def ranged_number(value, where: str, low: float, high: float) -> float:
    """``value`` as a float in [low, high]; the error names the field ``where``."""
    number = _number(value, where)
    if not low <= number <= high:
        raise PresetError(f"{where}: {number:g} is out of range (allowed {low:g} to {high:g})")
    return number


def ranged_vector(value, where: str, length: int, low: float, high: float) -> tuple[float, ...]:
    """A list of ``length`` numbers in [low, high]; errors name the element (``where.i``)."""
    if not isinstance(value, list | tuple) or len(value) != length:
        raise PresetError(f"{where}: expected a list of {length} numbers")
    return tuple(ranged_number(v, f"{where}.{i}", low, high) for i, v in enumerate(value))


def _integer(value, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise PresetError(f"{where}: expected a whole number, got {json.dumps(value)}")
    if not low <= value <= high:
        raise PresetError(f"{where}: {value} is out of range (allowed {low} to {high})")
    return value


def _gaussian(data, where: str) -> Gaussian:
    if not isinstance(data, dict):
        raise PresetError(f"{where}: expected an object with amplitude, offset, scale, angle")
    unknown = set(data) - {"amplitude", "offset", "scale", "angle", "color"}
    if unknown:
        raise PresetError(f"{where}.{sorted(unknown)[0]}: unknown key")
    for key in ("amplitude", "offset", "scale", "angle"):
        if key not in data:
            raise PresetError(f"{where}.{key}: missing")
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
    from .limits import MAX_PIXELS, MAX_SIDE

    if isinstance(value, str):
        text = value.lower().strip()
        parts = text.split("x") if "x" in text else [text, text]
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise PresetError(f"{where}: expected N or WxH, got {value!r}")
        size = (int(parts[0]), int(parts[1]))
    elif isinstance(value, int) and not isinstance(value, bool):
        size = (value, value)
    elif isinstance(value, list | tuple) and len(value) == 2:
        size = (_integer(value[0], f"{where}.0", 1, MAX_SIDE),
                _integer(value[1], f"{where}.1", 1, MAX_SIDE))
    else:
        raise PresetError(f"{where}: expected N or WxH, got {json.dumps(value)}")
    w, h = size
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        raise PresetError(f"{where}: {w}x{h} is out of range (each side 1 to {MAX_SIDE})")
    if w * h > MAX_PIXELS:
        raise PresetError(f"{where}: {w}x{h} is over the limit of {MAX_PIXELS} pixels")
    return size


def parse_uv(value, where: str = "uv") -> tuple[float, float, float, float]:
    """``"U0,V0,U1,V1"`` or a list of four -> a tuple; U0 != U1 and V0 != V1."""
    if isinstance(value, str):
        try:
            value = [float(v) for v in value.split(",")]
        except ValueError:
            raise PresetError(f"{where}: expected U0,V0,U1,V1, got {value!r}") from None
    uv = ranged_vector(value, where, 4, -1e7, 1e7)
    if uv[0] == uv[2] or uv[1] == uv[3]:
        raise PresetError(f"{where}: the range is empty ({uv[0]:g},{uv[1]:g} to "
                          f"{uv[2]:g},{uv[3]:g})")
    return uv


def choice(value, where: str, choices) -> str:
    """``value`` if it is one of ``choices``; the error names the field and lists them."""
    if value not in choices:
        raise PresetError(f"{where}: {json.dumps(value)} is not one of {', '.join(choices)}")
    return value


def parse_filter(value, where: str = "filter") -> str:
    return choice(value, where, FILTERS)


def preset_from_dict(data, name: str = "custom") -> Preset:
    """Validate ``data`` (parsed JSON) into a :class:`Preset`; errors name the field."""
    if not isinstance(data, dict):
        raise PresetError("preset: expected a JSON object")
    unknown = set(data) - _KNOWN_KEYS
    if unknown:
        raise PresetError(f"{sorted(unknown)[0]}: unknown key")
    values: dict = {}
    for key, (default, low, high) in _SCALARS.items():
        if key not in data:
            if default is None:
                raise PresetError(f"{key}: missing")
            values[key] = default
        else:
            values[key] = ranged_number(data[key], key, low, high)
    for key in ("impulses_per_cell", "weights", "seed", "kernel"):
        if key not in data:
            raise PresetError(f"{key}: missing")
    values["impulses_per_cell"] = _integer(
        data["impulses_per_cell"], "impulses_per_cell", 1, MAX_IMPULSES_PER_CELL
    )
    weights = ranged_vector(data["weights"], "weights", 2, *_WEIGHT_LIMITS)
    if weights[0] > weights[1]:
        raise PresetError(f"weights: min {weights[0]:g} is above max {weights[1]:g}")
    values["weights"] = weights
    values["seed"] = _integer(data["seed"], "seed", *_SEED_LIMITS)
    kernel = data["kernel"]
    if not isinstance(kernel, list) or not 1 <= len(kernel) <= MAX_GAUSSIANS:
        raise PresetError(f"kernel: expected a list of 1 to {MAX_GAUSSIANS} Gaussians")
    values["kernel"] = tuple(_gaussian(g, f"kernel.{i}") for i, g in enumerate(kernel))
    values["rotation_mode"] = choice(data.get("rotation_mode", "constant"), "rotation_mode",
                                     ROTATION_MODES)
    for key in ("background", "color"):
        if key in data:
            values[key] = ranged_vector(data[key], key, 3, *_COLOR_LIMITS)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise PresetError(f"{key}: expected text")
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
                raise PresetError(f"{key}: expected an object")
            extra[key] = copy.deepcopy(data[key])
    values["extra"] = extra
    return Preset(**values)


def _parse_override_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_overrides(data: dict, assignments: list[str]) -> dict:
    """A copy of ``data`` with ``KEY=VALUE`` assignments applied (dotted keys, JSON values).

    ``kernel.0.angle=0.5`` sets the first Gaussian's angle; ``weights=[0.5,1]`` a list. A key
    that does not exist yet may be added at the last level only, so typos in the middle of a
    path are reported rather than silently creating objects.
    """
    result = copy.deepcopy(data)
    for assignment in assignments:
        key, sep, text = assignment.partition("=")
        if not sep or not key:
            raise PresetError(f"--set {assignment!r}: expected KEY=VALUE")
        parts = key.split(".")
        node = result
        for depth, part in enumerate(parts[:-1]):
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise PresetError(f"--set {key}: {where} is not an index of the list")
                node = node[int(part)]
            elif isinstance(node, dict):
                if part not in node:
                    raise PresetError(f"--set {key}: {where} does not exist")
                node = node[part]
            else:
                raise PresetError(f"--set {key}: {where} is not an object or list")
        last = parts[-1]
        value = _parse_override_value(text)
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise PresetError(f"--set {key}: {last} is not an index of the list")
            node[int(last)] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise PresetError(f"--set {key}: cannot set inside a {type(node).__name__}")
    return result


def bundled_preset_names() -> list[str]:
    """Names of the presets that ship with stylize, sorted."""
    folder = resources.files("stylize.presets")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def load_preset_data(spec: str) -> dict:
    """JSON data for a bundled preset name or a path to a JSON file."""
    if spec in bundled_preset_names():
        text = resources.files("stylize.presets").joinpath(f"{spec}.json").read_text("utf-8")
        where = f"bundled preset {spec!r}"
    else:
        path = Path(spec)
        if not path.suffix and not path.exists():
            names = ", ".join(bundled_preset_names())
            raise PresetError(f"unknown preset {spec!r} (bundled: {names}; or a .json path)")
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise PresetError(f"cannot read preset {spec!r}: {exc.strerror or exc}") from None
        where = f"preset file {spec!r}"
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise PresetError(f"{where}: malformed JSON at line {exc.lineno} column {exc.colno}: "
                          f"{exc.msg}") from None


def load_preset(spec: str, overrides: list[str] | None = None) -> Preset:
    """Load, override and validate a preset: ``load_preset("hive", ["density=0.5"])``."""
    data = load_preset_data(spec)
    if overrides:
        data = apply_overrides(data, overrides)
    default_name = spec if spec in bundled_preset_names() else Path(spec).stem
    return preset_from_dict(data, name=default_name)


@dataclass(frozen=True)
class KernelPack:
    """The float32 arrays and scalars ``lcsn.glsl`` reads for one preset (see its uniforms)."""

    mean_amp: np.ndarray  # (N, 4): μ.xy, λ, |μ| + 4.5 σmax
    cov: np.ndarray  # (N, 4): Σ xx, xy, yy, σmax²
    inv: np.ndarray  # (N, 4): Σ⁻¹ a, b, c, √|Σ|
    color: np.ndarray  # (N, 4): rgb, 0
    pavie_inverse: np.ndarray  # (N, 3, 3): (M R S)^-T diag(1,1,0) (M R S)^-1
    kernel_reach: float
    kernel_variance: float
    mean_height_unit: float
    mean_albedo_unit: np.ndarray  # (3,)
    mean_weight: float
    scale_square_factor: float
    footprint_limit: float
    seed_base: int

    @property
    def count(self) -> int:
        return self.mean_amp.shape[0]


def seed_base(seed: int) -> int:
    """Spread consecutive seeds over 32 bits (Knuth's multiplicative hash; odd, so bijective)."""
    return (seed * 0x9E3779B1) & 0xFFFFFFFF


def pavie_inverse(g: Gaussian) -> np.ndarray:
    """Pavie et al.'s homogeneous V⁻¹ for one Gaussian (paper Eq. 2).

    With p = (q, 1), pᵀ V⁻¹ p = (q-μ)ᵀ Σ⁻¹ (q-μ) + 1 for V⁻¹ = (MRS)^-T (MRS)^-1: the
    homogeneous row adds a constant e^-½ to every Gaussian. Dropping it (diag(1, 1, 0) in the
    middle) makes both parameterizations the same function, so benchmarks compare like with like.
    """
    c, s = math.cos(g.angle), math.sin(g.angle)
    translate = np.array([[1.0, 0.0, g.offset[0]], [0.0, 1.0, g.offset[1]], [0.0, 0.0, 1.0]])
    rotate = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    scale = np.diag([g.scale[0], g.scale[1], 1.0])
    inverse = np.linalg.inv(translate @ rotate @ scale)
    return inverse.T @ np.diag([1.0, 1.0, 0.0]) @ inverse


def pack_kernel(preset: Preset, dtype=np.float32) -> KernelPack:
    """Derive every per-preset constant the shader needs, in float64, stored as ``dtype``
    (float32 for the GPU, float64 for :mod:`stylize.reference`)."""
    n = len(preset.kernel)
    mean_amp = np.zeros((n, 4))
    cov = np.zeros((n, 4))
    inv = np.zeros((n, 4))
    color = np.zeros((n, 4))
    colors = preset.gaussian_colors()
    pavie = np.zeros((n, 3, 3))
    masses = np.zeros(n)
    variances = np.zeros(n)
    for j, g in enumerate(preset.kernel):
        sigma_max = max(g.scale)
        mean_amp[j] = (*g.offset, g.amplitude, math.hypot(*g.offset) + REACH_SIGMAS * sigma_max)
        sigma = g.covariance()
        cov[j] = (sigma[0, 0], sigma[0, 1], sigma[1, 1], sigma_max**2)
        a, b, c = gaussmath.inverse_coefficients(g.angle, *g.scale)
        inv[j] = (a, b, c, g.scale[0] * g.scale[1])
        color[j, :3] = colors[j]
        pavie[j] = pavie_inverse(g)
        masses[j] = gaussmath.gaussian_integral(g.amplitude, sigma)
        variances[j] = 0.5 * (g.scale[0] ** 2 + g.scale[1] ** 2)
    weights = np.abs(masses)
    kernel_variance = float(np.sum(weights * variances) / max(np.sum(weights), 1e-30))
    reach = float(mean_amp[:, 3].max())
    low, high = preset.weights
    return KernelPack(
        mean_amp=mean_amp.astype(dtype),
        cov=cov.astype(dtype),
        inv=inv.astype(dtype),
        color=color.astype(dtype),
        pavie_inverse=pavie.astype(dtype),
        kernel_reach=reach,
        kernel_variance=kernel_variance,
        mean_height_unit=float(masses.sum()),
        mean_albedo_unit=(masses[:, None] * colors).sum(axis=0),
        mean_weight=0.5 * (low + high),
        scale_square_factor=gaussmath.mean_square_scale(1.0, preset.scale_randomness),
        footprint_limit=(preset.filter_reach / REACH_SIGMAS) ** 2,
        seed_base=seed_base(preset.seed),
    )


def analytic_mean(preset: Preset) -> tuple[float, np.ndarray]:
    """(height, albedo) expectation of the noise with no control maps (MATH.md, far field)."""
    pack = pack_kernel(preset)
    amount = (preset.impulses_per_cell * preset.density * pack.mean_weight
              * pack.scale_square_factor * preset.scale**2)
    height = amount * pack.mean_height_unit
    albedo = np.asarray(preset.background) + amount * pack.mean_albedo_unit
    return height, albedo
