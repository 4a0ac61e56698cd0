"""Mesh jobs: a mesh shaded with the spot noise (``stylize mesh``, ``stylize compare``), and
the app's two views built on it: the Mesh tab (built-in shapes orbited, filters side by
side) and the Live tab (a moving scene post-processed as a framebuffer).

Every default and range of those jobs is here. Plain values only: the GPU work is in
:mod:`stylize.mesh.shading` and :mod:`stylize.live.postprocess`, which the adapters call.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..base.errors import FieldError
from ..base.fields import requested, requested_choice, requested_number
from ..base.limits import MAX_SIDE
from ..engine.model import Preset, parse_size
from ..engine.presets import Override, bundled_preset_names, resolve_preset
from ..io.images import normals_as_data
from .camera import FILE_DEFAULT_CAMERA, CameraSpec, parse_camera
from .geometry import BUILTIN_SHAPES
from .settings import BAKE_SIZE, MAPPINGS, MESH_FILTERS, SHADES, MeshSettings, resolve

DEFAULT_MESH_PRESET = "hive"
MESH_FILTER_REACH = 4.0
"""Meshes' default ``filter_reach``: grazing footprints span many cells, so they are
evaluated exactly as far as the model allows (presets default to 1.5); the far field of
``lcsn.glsl`` takes over beyond."""
BACKGROUND = (0.02, 0.02, 0.02)
"""Linear grey behind the mesh in colour outputs (sRGB 0.15: silhouettes stay visible)."""
MIN_BAKE_SIZE = 16
COMPARE_SPP = 64
"""Reference samples per pixel of ``compare``."""
COMPARE_DEFAULTS = {"camera": "grazing", "size": (320, 240)}
"""``compare``'s settings where the caller and the preset give none: the grazing view,
small enough for the reference's many passes."""


def mesh_preset(source, overrides: list[Override] = (), *, seed: int | None = None,
                bump: float | None = None, files: bool = True) -> Preset:
    """The preset of a mesh job: an empty ``mesh`` section first (so an override such as
    ``mesh.camera=grazing`` works on any preset), the overrides, ``seed`` and ``bump``, then
    :data:`MESH_FILTER_REACH` unless the preset sets its own ``filter_reach``."""
    overrides = [*overrides, ("bump", bump)] if bump is not None else overrides
    return resolve_preset(source if source is not None else DEFAULT_MESH_PRESET, overrides,
                          seed=seed, files=files, sections=("mesh",),
                          defaults={"filter_reach": MESH_FILTER_REACH})


@dataclass(frozen=True)
class MeshJob:
    """One mesh render: the mesh (a file path or a built-in name), its preset and settings."""

    mesh: str
    preset: Preset
    settings: MeshSettings
    bake_size: int = BAKE_SIZE

    def params(self) -> dict:
        """Preset JSON with the render settings in its ``mesh`` section (``stylize info``
        prints it back as a preset that repeats the render)."""
        params = self.preset.to_dict()
        params["mesh"] = self.settings.to_dict()
        return params


def mesh_job(mesh: str, preset: Preset, request: dict | None = None,
             defaults: dict | None = None, bake_size: int = BAKE_SIZE) -> MeshJob:
    """A :class:`MeshJob`; ``request`` holds the caller's settings (names of
    :data:`stylize.mesh.settings.KEYS`), ``defaults`` replaces the built-in defaults."""
    if isinstance(bake_size, bool) or not isinstance(bake_size, int) or not (
            MIN_BAKE_SIZE <= bake_size <= MAX_SIDE):
        raise FieldError("bake_size", f"{bake_size} is out of range ({MIN_BAKE_SIZE} to "
                                      f"{MAX_SIDE})", "request")
    if mesh not in BUILTIN_SHAPES:
        # A file's own camera, when it has one, replaces this (``stylize mesh``'s file view).
        defaults = {"camera": FILE_DEFAULT_CAMERA, **(defaults or {})}
    return MeshJob(mesh, preset, resolve(preset, request or {}, defaults), bake_size)


def shaded_image(result, shade: str, coverage_weighted: bool = False) -> np.ndarray:
    """(H, W, 3) linear pixels of a :class:`~stylize.mesh.shading.MeshResult` as ``shade``
    shows it: lit or albedo over :data:`BACKGROUND`, or world normals stored as data
    (0.5 + 0.5 n where the surface is seen; weighted by coverage with
    ``coverage_weighted``, else by whether any sample hit)."""
    pixels = result.image(shade, background=BACKGROUND)
    if shade != "normals":
        return pixels
    weight = result.coverage if coverage_weighted else (result.coverage > 0)
    return normals_as_data(pixels, weight.astype(np.float32))


# -- the app's Mesh view ---------------------------------------------------------------------
VIEW_MESH = "sphere"
VIEW_FILTERS = ("analytic", "none")
VIEW_SIZE = (640, 360)
VIEW_CAMERA = (30.0, 20.0, 2.8)
VIEW_UV_SCALE = (0.01, 1000.0)
ORBIT_ELEVATION = (-85.0, 85.0)
ORBIT_DISTANCE = (1.2, 12.0)
"""Orbit distance in bounding-sphere radii (inside 1.0 the camera would be in the mesh)."""


def orbit_camera(azimuth: float, elevation: float, distance: float) -> CameraSpec:
    """An orbit camera, azimuth wrapped to [-180, 180), elevation and distance clamped to
    the orbit's range (a drag past the pole stops there instead of failing)."""
    elevation = min(max(elevation, ORBIT_ELEVATION[0]), ORBIT_ELEVATION[1])
    distance = min(max(distance, ORBIT_DISTANCE[0]), ORBIT_DISTANCE[1])
    return parse_camera(f"{(azimuth + 180.0) % 360.0 - 180.0:g},{elevation:g},{distance:g}")


def _view_camera(value) -> CameraSpec:
    """``"front"``, ``"grazing"`` or ``[azimuth, elevation, distance]`` (degrees, radii)."""
    if isinstance(value, list | tuple) and len(value) == 3:
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            raise FieldError("camera", "expected [azimuth, elevation, distance] numbers",
                             "request")
        return orbit_camera(*(float(v) for v in value))
    if isinstance(value, str):
        return requested("camera", parse_camera, value)
    raise FieldError("camera", 'expected "front", "grazing" or [azimuth, elevation, distance]',
                     "request")


def _builtin(value) -> str:
    if value not in BUILTIN_SHAPES:
        raise FieldError("mesh", f"{json.dumps(value)[:40]} is not one of "
                                 f"{', '.join(BUILTIN_SHAPES)}", "request")
    return value


@dataclass(frozen=True)
class MeshViewJob:
    """One frame of the Mesh view: ``filters`` rendered side by side, each
    ``size[0] // len(filters)`` wide, of ``mesh`` (a built-in, or an upload's name) seen by
    ``camera`` (or by the uploaded file's camera)."""

    preset: Preset
    mesh: str
    camera: CameraSpec
    filters: tuple[str, ...]
    size: tuple[int, int]
    shade: str
    uv_scale: float = 1.0
    file_camera: bool = False  # an uploaded glTF file's camera instead of ``camera``
    mapping: str = "uv"

    def panel_settings(self, filter: str) -> MeshSettings:
        return resolve(self.preset, {"camera": str(self.camera), "filter": filter,
                                     "uv_scale": self.uv_scale, "mapping": self.mapping})


def mesh_view_job(preset: Preset, *, mesh=None, filters=None, size=None, camera=None,
                  shade=None, uv_scale=None, mapping=None, max_pixels: int) -> MeshViewJob:
    """A :class:`MeshViewJob`; every value defaults to the view's own (``VIEW_*``)."""
    filters = list(VIEW_FILTERS) if filters is None else filters
    if (not isinstance(filters, list) or not 1 <= len(filters) <= 3
            or len(set(filters)) != len(filters) or any(f not in MESH_FILTERS for f in filters)):
        raise FieldError("filters", f"expected 1 to 3 of {', '.join(MESH_FILTERS)}", "request")
    size = requested("size", parse_size, size if size is not None else list(VIEW_SIZE))
    if size[0] * size[1] > max_pixels or size[0] < len(filters):
        raise FieldError("size", f"{size[0]}x{size[1]} is out of this server's range",
                         "request")
    shade = requested_choice("shade", shade if shade is not None else "lit", SHADES)
    uv_scale = requested_number("uv_scale", uv_scale if uv_scale is not None else 1.0,
                                *VIEW_UV_SCALE)
    mapping = requested_choice("mapping", mapping if mapping is not None else "uv", MAPPINGS)
    if mapping != "uv" and "mipmap" in filters:
        raise FieldError("mapping", f"{mapping}: the mipmap panel bakes the UVs (choose uv, "
                                    f"or the analytic and none panels)", "request")
    mesh = _view_mesh(mesh if mesh is not None else VIEW_MESH)
    file_camera = camera == FILE_CAMERA
    if file_camera and not mesh.startswith(UPLOAD_PREFIX):
        raise FieldError("camera", f'"{FILE_CAMERA}" needs an uploaded glTF mesh', "request")
    camera = CameraSpec("front") if file_camera else _view_camera(
        camera if camera is not None else list(VIEW_CAMERA))
    return MeshViewJob(preset, mesh, camera, tuple(filters), size, shade, uv_scale,
                       file_camera, mapping)


UPLOAD_PREFIX = "upload:"
"""Mesh names of uploaded files: the prefix, then :data:`UPLOAD_DIGEST_CHARS` lowercase hex
digits of the file's SHA-256."""
UPLOAD_DIGEST_CHARS = 32
FILE_CAMERA = "file"
"""The Mesh view's ``camera`` that sees through an uploaded glTF file's own camera."""


def upload_name(digest: str) -> str:
    """The mesh name of an uploaded file whose SHA-256 is ``digest`` (hex)."""
    return UPLOAD_PREFIX + digest[:UPLOAD_DIGEST_CHARS]


def _view_mesh(value) -> str:
    """A built-in name or an upload's name (:func:`upload_name`)."""
    if isinstance(value, str) and value.startswith(UPLOAD_PREFIX):
        digest = value[len(UPLOAD_PREFIX):]
        if len(digest) == UPLOAD_DIGEST_CHARS and all(c in "0123456789abcdef" for c in digest):
            return value
        raise FieldError("mesh", f"{json.dumps(value)[:60]} is not the name of an upload",
                         "request")
    return _builtin(value)


# -- the app's Live view ---------------------------------------------------------------------
LIVE_MESH = "torus"
LIVE_SIZE = (480, 360)
LIVE_ELEVATION = (20.0, 30.0)
"""The live camera's elevation, degrees: 20 + 30 sin(azimuth), so the orbit also rocks up
and down (orbiting a torus about its own axis alone would show the same picture)."""
LIVE_DISTANCE = 2.8
LIVE_BACKGROUND = (1.0, 1.0, 1.0)
"""White behind the live scene: blank paper for the presets whose ink follows darkness."""
LIVE_MATERIAL = (0.6, 0.6, 0.6)
"""The live scene's plain grey surface: its shading alone drives the post-process."""


LIVE_STROKES = ("motion", "uv", "screen")
"""What the Live view's strokes follow: the mesh's exact motion vectors (the app's choice at
first), its own uv, or the screen (fixed, the mesh sliding under them: a request that names
none, as before the choice existed)."""


LIVE_PRESET = "stipple"
"""The Live view's preset when a request names none: stippling, the cheapest photo look to
keep moving on a software renderer."""


def default_live_preset() -> str:
    """:data:`LIVE_PRESET` when it ships, else the default photo preset."""
    from ..photo.jobs import default_photo_preset  # photo analysis: loaded only when needed

    return LIVE_PRESET if LIVE_PRESET in bundled_preset_names() else default_photo_preset()


@dataclass(frozen=True)
class LiveViewJob:
    """One frame of the Live view: the built-in ``mesh`` orbited to ``azimuth``, shaded
    plain grey, then post-processed with ``preset`` as another program's frame would be,
    its strokes following ``strokes`` (:data:`LIVE_STROKES`)."""

    preset: Preset
    mesh: str
    azimuth: float
    size: tuple[int, int]
    strokes: str = "screen"

    def camera(self) -> CameraSpec:
        base, swing = LIVE_ELEVATION
        elevation = base + swing * np.sin(np.radians(self.azimuth))
        return parse_camera(f"{(self.azimuth + 180.0) % 360.0 - 180.0:g},{elevation:g},"
                            f"{LIVE_DISTANCE:g}")


def live_view_job(preset: Preset, *, mesh=None, azimuth=None, size=None, strokes=None,
                  max_pixels: int) -> LiveViewJob:
    """A validated :class:`LiveViewJob`; a value left out (None) takes the Live view's
    default, and a size over ``max_pixels`` is the caller's error."""
    azimuth = 0.0 if azimuth is None else azimuth
    if isinstance(azimuth, bool) or not isinstance(azimuth, int | float) or not np.isfinite(
            azimuth):
        raise FieldError("azimuth", "expected a number of degrees", "request")
    size = requested("size", parse_size, size if size is not None else list(LIVE_SIZE))
    if size[0] * size[1] > max_pixels:
        raise FieldError("size", f"{size[0]}x{size[1]} is over this server's limit", "request")
    strokes = "screen" if strokes is None else strokes
    if strokes not in LIVE_STROKES:
        raise FieldError("strokes", f"expected one of {', '.join(LIVE_STROKES)}", "request")
    return LiveViewJob(preset, _builtin(mesh if mesh is not None else LIVE_MESH),
                       float(azimuth), size, strokes)


def live_material() -> Preset:
    """A spot noise with no spots: the mesh pass then shades a plain grey surface."""
    return resolve_preset(DEFAULT_MESH_PRESET, [("density", 0.0),
                                                ("background", list(LIVE_MATERIAL)),
                                                ("name", "plain")])
