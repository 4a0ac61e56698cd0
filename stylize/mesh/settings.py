"""Settings of a mesh render: a preset's ``mesh`` section, then the caller's values on top.

The ``mesh`` object of a preset (``stylize.engine.model`` keeps it as
``Preset.extra["mesh"]``) may set any of :data:`KEYS` (declared, with their ranges and defaults, by
:data:`MESH_FIELDS`); outputs store the settings they were
made with there, so ``stylize info out.png > p.json; stylize mesh plane --preset p.json -o
again.png`` repeats a render, as ``stylize texture`` does with ``size``, ``uv`` and ``filter``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from ..base.errors import FieldError
from ..engine.fields import PresetField
from ..engine.model import PRESET_FIELDS, Preset, choice, parse_size, ranged_number
from .camera import (
    CAMERA_PATTERN,
    DEFAULT_LIGHTS,
    FILE_DEFAULT_CAMERA,
    LIGHT_PATTERN,
    CameraSpec,
    LightSpec,
    parse_camera,
    parse_light,
)

MAX_LIGHTS = 16
"""Lights one draw shades with (``MESH_MAX_LIGHTS`` of ``shaders/mesh.frag``, defined from
this): pyrender's own limit is 4 of each kind, 12 in all, and it drops the rest."""
MESH_FILTERS = ("analytic", "none", "mipmap")
SHADES = ("lit", "albedo", "normals")
MAPPINGS = ("uv", "triplanar", "object")
"""How the noise is laid on a mesh (``shaders/lib/triplanar.glsl``): by its UVs, by three
planar projections of object space blended by the normal, or by the projection along the
normal's dominant axis (blended only near a tie)."""
SLOPE_LOBES = ("two-part", "gaussian")
"""How the slope variance a pixel hides shapes the highlight (lib/brdf.glsl): ``two-part``
puts it on the share of the footprint the spots fill, over a flat rest; ``gaussian`` spreads it
as one Gaussian lobe (LEAN mapping's)."""
PIXEL_SIGMA = 0.5
"""Standard deviation of the Gaussian pixel filter, pixels (paper Eq. 5's σ)."""
BAKE_SIZE = 2048
ANISOTROPY = 16.0
MAX_SPP = 4096
DEFAULT_SIZE = (640, 480)

MESH_FIELDS: dict[str, PresetField] = {
    # In the order resolve() reads them: the light's default depends on the camera.
    "size": PresetField("size", "the render size", DEFAULT_SIZE),
    "camera": PresetField("text", "front, grazing or an orbit AZ,EL,DIST (degrees, degrees, "
                          "bounding radii); mesh files default to the orbit "
                          f"{FILE_DEFAULT_CAMERA}", "front", pattern=CAMERA_PATTERN),
    "light": PresetField("text", "one directional light AZ,EL or AZ,EL,INTENSITY, relative "
                         "to the camera (default: the camera's)", pattern=LIGHT_PATTERN),
    "filter": PresetField("choice", "the texture filter", "analytic", choices=MESH_FILTERS),
    "spp": PresetField("integer", "samples per pixel of the supersampled reference", None, 1,
                       MAX_SPP),
    "shade": PresetField("choice", "what is drawn", "lit", choices=SHADES),
    "uv_scale": PresetField("number", "multiplies the mesh's UVs (triplanar, object: the "
                            "noise coordinates)", 1.0, 1e-6, 1e6),
    "mapping": PresetField("choice", "how the noise is laid on the mesh: its UVs, or "
                           "projections of object space", "uv", choices=MAPPINGS),
    "mapping_unit": PresetField("number", "triplanar, object: the object-space length one "
                                "unit of noise coordinates spans (0: the bounding-sphere "
                                "radius)", 0.0, 0.0, 1e6),
    "triplanar_sharpness": PresetField("number", "triplanar: the exponent of the blend "
                                       "weights |n_k|^s", 4.0, 1.0, 64.0),
    # Beckmann α; below 0.01 the lobe is narrower than float32 slopes.
    "roughness": PresetField("number", "Beckmann roughness of the base material", 0.3, 0.01,
                             2.0),
    "specular": PresetField("number", "Fresnel reflectance at normal incidence (dielectric)",
                            0.04, 0.0, 1.0),
    "ambient": PresetField("number", "radiance per unit albedo from the surroundings", 0.1,
                           0.0, 100.0),
    "slope_variance": PresetField("flag", "analytic: the slope variance a pixel hides widens "
                                  "the highlight", True),
    "slope_lobe": PresetField("choice", "the shape of that highlight", "two-part",
                              choices=SLOPE_LOBES),
    "slope_pairs": PresetField("flag", "analytic: also the slope cross terms between "
                               "overlapping spots", False),
}
"""Every key of a preset's ``mesh`` section: :func:`resolve` validates by it."""
MESH_SECTION = PresetField("object", PRESET_FIELDS["mesh"].description, fields=MESH_FIELDS)
"""The ``mesh`` section as one field, for the complete JSON Schema
(:func:`stylize.engine.presets.schema.preset_schema`)."""
_NUMBERS = ("uv_scale", "mapping_unit", "triplanar_sharpness", "roughness", "specular",
            "ambient")
SHADING_RANGES = {**{key: MESH_FIELDS[key].limits for key in _NUMBERS},
                  "bump": PRESET_FIELDS["bump"].limits}
"""Allowed (low, high) of each numeric :class:`Shading` field (the bump is the preset's)."""


@dataclass(frozen=True)
class Shading:
    """Material and mapping parameters of the mesh pass (plain values, no GPU)."""

    bump: float
    uv_scale: float = MESH_FIELDS["uv_scale"].default
    mapping: str = MESH_FIELDS["mapping"].default
    mapping_unit: float = MESH_FIELDS["mapping_unit"].default
    triplanar_sharpness: float = MESH_FIELDS["triplanar_sharpness"].default
    roughness: float = MESH_FIELDS["roughness"].default
    specular: float = MESH_FIELDS["specular"].default
    ambient: float = MESH_FIELDS["ambient"].default
    slope_variance: bool = MESH_FIELDS["slope_variance"].default
    slope_lobe: str = MESH_FIELDS["slope_lobe"].default
    slope_pairs: bool = MESH_FIELDS["slope_pairs"].default

    def validate(self) -> None:
        for name, (low, high) in SHADING_RANGES.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise FieldError(name, f"{value:g} is out of range ({low:g} to {high:g})")
        if self.mapping not in MAPPINGS:
            raise FieldError("mapping", f"{self.mapping!r} is not one of {', '.join(MAPPINGS)}")


SHADING_DEFAULTS = Shading(bump=0.0)
"""Where the material defaults live (the bump always comes from the preset)."""
KEYS = tuple(MESH_FIELDS)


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
            "mapping": self.shading.mapping,
            "mapping_unit": self.shading.mapping_unit,
            "triplanar_sharpness": self.shading.triplanar_sharpness,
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

    values = {}
    for key, spec in MESH_FIELDS.items():
        if key == "light":
            default = DEFAULT_LIGHTS[values["camera"].kind]
        elif key == "camera":
            default = parse_camera(spec.default)
        else:
            default = spec.default
        values[key] = get(key, _parser(key, spec), default)
    size, camera, light, filter_, spp, shade = (
        values[key] for key in ("size", "camera", "light", "filter", "spp", "shade"))
    numbers = {key: values[key] for key in _NUMBERS}
    slope_variance, slope_lobe, slope_pairs = (
        values[key] for key in ("slope_variance", "slope_lobe", "slope_pairs"))
    if spp is not None and given.get("filter") not in (None, "none"):
        raise FieldError("spp", "renders the point-sampled reference: it cannot be combined "
                                f"with {{other}} {given['filter']}", "request", other="filter")
    shading = Shading(bump=preset.bump, slope_variance=slope_variance, slope_lobe=slope_lobe,
                      slope_pairs=slope_pairs, mapping=values["mapping"], **numbers)
    return MeshSettings(size=size, camera=camera, light=light, filter=filter_, spp=spp,
                        shade=shade, shading=shading)


_TEXT_PARSERS = {"camera": parse_camera, "light": parse_light}


def _parser(key: str, spec: PresetField):
    """``parse(value, where)`` of one key by its declaration. Sizes, cameras and lights the
    caller gave already parsed (a tuple, a spec) pass as they are."""
    if spec.kind == "size":
        return lambda v, w: v if isinstance(v, tuple) else parse_size(v, w)
    if spec.kind == "text":
        text = _TEXT_PARSERS[key]
        return lambda v, w: text(v, w) if isinstance(v, str) else v
    if spec.kind == "choice":
        return lambda v, w: choice(v, w, spec.choices)
    if spec.kind == "integer":
        return lambda v, w: _samples(v, w, spec)
    if spec.kind == "number":
        return lambda v, w: ranged_number(v, w, spec.low, spec.high)
    if spec.kind == "flag":
        return _flag
    raise ValueError(f"no parser for a mesh key of kind {spec.kind!r}")


def _samples(value, where: str, spec: PresetField) -> int:
    if (isinstance(value, bool) or not isinstance(value, int)
            or not spec.low <= value <= spec.high):
        raise FieldError(where, f"expected a whole number of samples {spec.low} to "
                                f"{spec.high}, got {json.dumps(value)}")
    return value


def _flag(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise FieldError(where, f"expected true or false, got {json.dumps(value)}")
    return value
