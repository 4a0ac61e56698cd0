"""Where the camera and the lights of a mesh render are: the specs a caller gives
(``front``, ``grazing`` or an orbit, and lights relative to the camera), parsed, and the poses
they make for a mesh's bounding box. Plain numpy: the mesh settings parse these without
loading a scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import FieldError

CAMERAS = ("front", "grazing")
_NUMBER = r"\s*[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\s*"


def _any_case(word: str) -> str:
    # JSON Schema's regular expressions (ECMA-262) have no case-insensitive flag.
    return "".join(f"[{c.upper()}{c}]" for c in word)


CAMERA_PATTERN = (rf"^\s*({'|'.join(_any_case(c) for c in CAMERAS)}|"
                  rf"{_NUMBER},{_NUMBER},{_NUMBER})\s*$")
"""What :func:`parse_camera` reads, as a JSON Schema pattern (the ranges it checks aside)."""
LIGHT_PATTERN = rf"^{_NUMBER},{_NUMBER}(,{_NUMBER})?$"
"""What :func:`parse_light` reads, as a JSON Schema pattern (the ranges it checks aside)."""
YFOV = math.radians(40.0)
"""Vertical field of view of every camera; with the pose it fixes the view for an aspect."""
FRONT_DISTANCE = 2.8
"""Front and orbit distances are in bounding-sphere radii: 2.8 frames a sphere in a 40° fov."""
FILE_DEFAULT_CAMERA = "40,30,3"
"""The default view of a mesh file (the built-in shapes keep ``front``): an orbit 40° to the
right of the front and 30° above it, so a model lying flat (a plate in the xz plane) is seen
from above at three-quarters instead of edge-on, 3 bounding-sphere radii away, where the
sphere's angular radius, asin(1/3) = 19.5°, fits inside the 20° half of the vertical field of
view: the whole model is in the frame at any aspect of 1 or wider."""
GRAZING_HEIGHT = 0.026
"""Grazing eye height above the surface, in lengths of the surface ahead: the far edge is
atan(0.026) = 1.5° below the horizon, so the last rows show the horizon's far field."""
GRAZING_PITCH = math.radians(10.0)
"""Downward tilt of the grazing camera: the horizon sits at 10°/20° = half-way up the top half."""


@dataclass(frozen=True)
class CameraSpec:
    """``front``, ``grazing`` or an orbit ``AZ,EL,DIST`` (degrees, degrees, bounding radii)."""

    kind: str  # "front" | "grazing" | "orbit"
    azimuth: float = 0.0
    elevation: float = 0.0
    distance: float = FRONT_DISTANCE

    def __str__(self) -> str:
        if self.kind == "orbit":
            return f"{self.azimuth:g},{self.elevation:g},{self.distance:g}"
        return self.kind


def parse_camera(text: str, where: str = "camera") -> CameraSpec:
    text = str(text).strip().lower()
    if text in CAMERAS:
        return CameraSpec(text)
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise FieldError(where, f"expected front, grazing or AZ,EL,DIST (degrees, "
                           f"degrees, bounding radii), got {text!r}")
    azimuth, elevation, distance = values
    if not -90.0 < elevation < 90.0:
        raise FieldError(where, f"elevation {elevation:g} must be between -90 and 90")
    if not 1.05 <= distance <= 1000.0:
        raise FieldError(where, f"distance {distance:g} must be 1.05 to 1000 bounding "
                           f"radii (the eye must stay outside the mesh's bounding sphere)")
    return CameraSpec("orbit", azimuth, elevation, distance)


@dataclass(frozen=True)
class LightSpec:
    """A directional light: azimuth and elevation in degrees, relative to the camera.

    Azimuth 0 lights the scene from behind the camera, 90 from its right, 180 from straight
    ahead (a back light); elevation is above the camera's horizontal plane.
    """

    azimuth: float
    elevation: float
    intensity: float = 3.0


DEFAULT_LIGHTS = {
    "front": LightSpec(-35.0, 35.0),
    "orbit": LightSpec(-35.0, 35.0),
    # Ahead and low: the specular glint lies on the far plane, where filtering matters most;
    # dimmer, since the Fresnel term and 1/(4 cos θ_v) make grazing glints bright.
    "grazing": LightSpec(160.0, 20.0, 2.0),
}


def parse_light(text: str, where: str = "light") -> LightSpec:
    parts = str(text).split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise FieldError(where, f"expected AZ,EL or AZ,EL,INTENSITY, got {text!r}")
    if not -90.0 <= values[1] <= 90.0:
        raise FieldError(where, f"elevation {values[1]:g} must be between -90 and 90")
    if len(values) == 3 and not 0.0 <= values[2] <= 1000.0:
        raise FieldError(where, f"intensity {values[2]:g} must be 0 to 1000")
    return LightSpec(*values)


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """world_from_camera for a camera at ``eye`` looking at ``target`` (OpenGL: -z forward)."""
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, true_up, -forward, eye
    return pose


def view_up(spec: CameraSpec) -> np.ndarray:
    """The world direction that is image-up for a camera (+z along the grazed face, else +y)."""
    return np.array([0.0, 0.0, 1.0]) if spec.kind == "grazing" else np.array([0.0, 1.0, 0.0])


def camera_pose(spec: CameraSpec, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, float]:
    """(world_from_camera, distance to the far side of the bounds) for the bounds [lo, hi].

    Depends on the mesh bounds only, never on the image size; with the fixed vertical field
    of view and the image's aspect ratio this fixes every pixel's ray, so renders at two sizes
    of the same aspect line up pixel for pixel.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
    if spec.kind == "grazing":
        # Along the front (+z) face from its bottom edge toward its top edge: on the built-in
        # plane, the paper's grazing view of a surface running to its horizon. Image-up is +z
        # (the surface normal), so the horizon is horizontal.
        length = max(float(hi[1] - lo[1]), 1e-6)
        eye = np.array([centre[0], lo[1] + 0.02 * length, hi[2] + GRAZING_HEIGHT * length])
        ahead = np.array([0.0, math.cos(GRAZING_PITCH), -math.sin(GRAZING_PITCH)])
        pose = _look_at(eye, eye + ahead, view_up(spec))
        return pose, float(np.linalg.norm(hi - eye)) + radius
    if spec.kind == "front":
        azimuth, elevation, distance = 0.0, 0.0, FRONT_DISTANCE
    else:
        azimuth, elevation, distance = spec.azimuth, spec.elevation, spec.distance
    az, el = math.radians(azimuth), math.radians(elevation)
    direction = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    eye = centre + distance * radius * direction
    pose = _look_at(eye, centre, view_up(spec))
    return pose, (distance + 1.0) * radius


def light_pose(light: LightSpec, world_from_camera: np.ndarray, up: np.ndarray) -> np.ndarray:
    """world_from_light for a pyrender DirectionalLight (it shines along its local -z).

    The light's azimuth turns about the view's up direction ``up`` from the camera's back
    (toward the viewer) and its elevation rises from the plane normal to ``up``, so a tilted
    camera does not tilt the light.
    """
    az, el = math.radians(light.azimuth), math.radians(light.elevation)
    right = world_from_camera[:3, 0]
    back = np.cross(right, up)
    toward = (math.cos(el) * (math.sin(az) * right + math.cos(az) * back) + math.sin(el) * up)
    other = np.array([1.0, 0.0, 0.0]) if abs(toward[1]) > 0.99 else np.array([0.0, 1.0, 0.0])
    return _look_at(np.zeros(3), -toward, other)
