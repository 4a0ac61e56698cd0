"""Settings of a mesh render: a preset's ``mesh`` section, then the caller's values on top.

The ``mesh`` object of a preset (``stylize.engine.model`` keeps it as
``Preset.extra["mesh"]``) may set any of :data:`KEYS`; outputs store the settings they were
made with there, so ``stylize info out.png > p.json; stylize mesh plane --preset p.json -o
again.png`` repeats a render, as ``stylize texture`` does with ``size``, ``uv`` and ``filter``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from ..base.errors import FieldError
from ..engine.model import Preset, choice, parse_size, ranged_number
from .camera import DEFAULT_LIGHTS, CameraSpec, LightSpec, parse_camera, parse_light

MAX_LIGHTS = 16
"""Lights one draw shades with (``MESH_MAX_LIGHTS`` of ``shaders/mesh.frag``, defined from
this): pyrender's own limit is 4 of each kind, 12 in all, and it drops the rest."""
MESH_FILTERS = ("analytic", "none", "mipmap")
SHADES = ("lit", "albedo", "normals")
SLOPE_LOBES = ("two-part", "gaussian")
"""How the slope variance a pixel hides shapes the highlight (lib/brdf.glsl): ``two-part``
puts it on the share of the footprint the spots fill, over a flat rest; ``gaussian`` spreads it
as one Gaussian lobe (LEAN mapping's)."""
PIXEL_SIGMA = 0.5
"""Standard deviation of the Gaussian pixel filter, pixels (paper Eq. 5's σ)."""
BAKE_SIZE = 2048
ANISOTROPY = 16.0
MAX_SPP = 4096
SHADING_RANGES = {
    "uv_scale": (1e-6, 1e6),
    "roughness": (0.01, 2.0),  # Beckmann α; below 0.01 the lobe is narrower than float32 slopes
    "specular": (0.0, 1.0),
    "ambient": (0.0, 100.0),
    "bump": (0.0, 100.0),  # the preset's own range (stylize.engine.model)
}
"""Allowed (low, high) of each numeric :class:`Shading` field."""


@dataclass(frozen=True)
class Shading:
    """Material and mapping parameters of the mesh pass (plain values, no GPU)."""

    bump: float
    uv_scale: float = 1.0
    roughness: float = 0.3  # Beckmann α of the base material
    specular: float = 0.04  # Fresnel reflectance at normal incidence (dielectric)
    ambient: float = 0.1  # radiance per unit albedo from the surroundings
    slope_variance: bool = True  # analytic only: hidden slope variance widens the lobe
    slope_lobe: str = "two-part"  # one of SLOPE_LOBES
    slope_pairs: bool = False  # analytic: also the slope cross terms between overlapping spots

    def validate(self) -> None:
        for name, (low, high) in SHADING_RANGES.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise FieldError(name, f"{value:g} is out of range ({low:g} to {high:g})")



DEFAULT_SIZE = (640, 480)
SHADING_DEFAULTS = Shading(bump=0.0)
"""Where the material defaults live (the bump always comes from the preset)."""
KEYS = ("size", "camera", "light", "filter", "spp", "shade", "uv_scale", "roughness",
        "specular", "ambient", "slope_variance", "slope_lobe", "slope_pairs")


@dataclass(frozen=True)
class MeshSettings:
    size: tuple[int, int]
    camera: CameraSpec
    light: LightSpec
    filter: str
    spp: int | None
    shade: str
    shading: Shading

    def to_dict(self) -> dict:
        """The preset ``mesh`` section that reproduces these settings."""
        data = {
            "size": list(self.size),
            "camera": str(self.camera),
            "light": f"{self.light.azimuth:g},{self.light.elevation:g},{self.light.intensity:g}",
            "filter": self.filter,
            "shade": self.shade,
            "uv_scale": self.shading.uv_scale,
            "roughness": self.shading.roughness,
            "specular": self.shading.specular,
            "ambient": self.shading.ambient,
            "slope_variance": self.shading.slope_variance,
            "slope_lobe": self.shading.slope_lobe,
            "slope_pairs": self.shading.slope_pairs,
        }
        if self.spp is not None:
            data["spp"] = self.spp
        return data


def resolve(preset: Preset, request: dict, defaults: dict | None = None) -> MeshSettings:
    """Settings from ``preset.extra["mesh"]`` overridden by the non-None values in ``request``.

    ``request`` holds the caller's values under the names of :data:`KEYS` (strings as typed,
    numbers as parsed); errors name the key, as ``mesh.KEY`` when it came from the preset and
    as ``KEY`` (origin "request") when the caller gave it. ``defaults`` replaces built-in
    defaults (``compare`` starts from the grazing camera).
    """
    section = preset.extra.get("mesh", {})
    unknown = set(section) - set(KEYS)
    if unknown:
        raise FieldError(f"mesh.{sorted(unknown)[0]}",
                         f"unknown key (allowed: {', '.join(KEYS)})")
    given = {key: request[key] for key in KEYS if request.get(key) is not None}

    def get(key, parse, default):
        """``parse(value, where)`` of the caller's value, else the preset's, else the
        caller's default; else ``default``."""
        if key in given:
            try:
                return parse(given[key], key)
            except FieldError as exc:
                raise exc.requested() from None
        if key in section:
            return parse(section[key], f"mesh.{key}")
        if key in (defaults or {}):
            return parse(defaults[key], key)
        return default

    size = get("size", lambda v, w: v if isinstance(v, tuple) else parse_size(v, w),
               DEFAULT_SIZE)
    camera = get("camera", lambda v, w: parse_camera(v, w) if isinstance(v, str) else v,
                 CameraSpec("front"))
    light = get("light", lambda v, w: parse_light(v, w) if isinstance(v, str) else v,
                DEFAULT_LIGHTS[camera.kind])
    filter_ = get("filter", lambda v, w: choice(v, w, MESH_FILTERS), "analytic")
    spp = get("spp", _samples, None)
    shade = get("shade", lambda v, w: choice(v, w, SHADES), "lit")
    numbers = {key: get(key, lambda v, w, k=key: ranged_number(v, w, *SHADING_RANGES[k]),
                        getattr(SHADING_DEFAULTS, key))
               for key in ("uv_scale", "roughness", "specular", "ambient")}
    slope_variance = get("slope_variance", _flag, True)
    slope_lobe = get("slope_lobe", lambda v, w: choice(v, w, SLOPE_LOBES), "two-part")
    slope_pairs = get("slope_pairs", _flag, False)
    if spp is not None and given.get("filter") not in (None, "none"):
        raise FieldError("spp", "renders the point-sampled reference: it cannot be combined "
                                f"with {{other}} {given['filter']}", "request", other="filter")
    shading = Shading(bump=preset.bump, slope_variance=slope_variance, slope_lobe=slope_lobe,
                      slope_pairs=slope_pairs, **numbers)
    return MeshSettings(size=size, camera=camera, light=light, filter=filter_, spp=spp,
                        shade=shade, shading=shading)


def _samples(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SPP:
        raise FieldError(where, f"expected a whole number of samples 1 to {MAX_SPP}, got "
                                f"{json.dumps(value)}")
    return value


def _flag(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise FieldError(where, f"expected true or false, got {json.dumps(value)}")
    return value
