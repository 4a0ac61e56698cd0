"""A glTF file's own camera and materials through ``stylize mesh``.

    .venv/bin/python samples/mesh/gltf_materials.py [--preset leopard] [-o OUT.png]

trimesh writes a small GLB here: a floor and three balls, each with its glTF material (a red
and a glossy green base colour, an amber emission on a dark ball) and UVs of its own, and a
perspective camera. ``stylize mesh scene.glb`` then sees it through the file's camera and
shades every primitive with the spot noise (at uv x3) tinted by its material; the file has
no lights, so the default directional light lights it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def sphere_uvs(vertices: np.ndarray, centre, radius: float) -> np.ndarray:
    """Longitude and latitude of each vertex, in [0, 1]: the sphere's own parameterization."""
    v = (vertices - centre) / radius
    return np.c_[np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) + 0.5,
                 np.arccos(np.clip(v[:, 1], -1.0, 1.0)) / np.pi]


def scene_glb() -> bytes:
    material = trimesh.visual.material.PBRMaterial
    scene = trimesh.Scene()
    floor = trimesh.creation.box((4.0, 0.1, 4.0))
    floor.apply_translation((0.0, -0.05, 0.0))
    floor.visual = trimesh.visual.TextureVisuals(
        uv=floor.vertices[:, [0, 2]] / 4.0 + 0.5,
        material=material(baseColorFactor=[235, 230, 220, 255], metallicFactor=0.0,
                          roughnessFactor=0.8))
    scene.add_geometry(floor, geom_name="floor")
    balls = [
        ("red", -1.1, dict(baseColorFactor=[230, 70, 50, 255], roughnessFactor=0.7)),
        ("green", 0.0, dict(baseColorFactor=[70, 200, 110, 255], roughnessFactor=0.3)),
        ("amber", 1.1, dict(baseColorFactor=[40, 40, 40, 255], roughnessFactor=0.6,
                            emissiveFactor=[0.4, 0.2, 0.03])),
    ]
    for name, x, factors in balls:
        centre = (x, 0.5, 0.0)
        ball = trimesh.creation.uv_sphere(radius=0.5, count=(48, 48))
        ball.apply_translation(centre)
        ball.visual = trimesh.visual.TextureVisuals(
            uv=sphere_uvs(ball.vertices, centre, 0.5),
            material=material(metallicFactor=0.0, **factors))
        scene.add_geometry(ball, geom_name=name)
    scene.camera = trimesh.scene.Camera(resolution=(640, 360), fov=(60.0, 36.0))
    scene.camera_transform = trimesh.transformations.compose_matrix(
        angles=(-0.35, 0.0, 0.0), translate=(0.0, 1.6, 3.6))
    return scene.export(file_type="glb")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="leopard")
    parser.add_argument("-o", "--output", default=str(HERE / "gltf_materials.png"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="stylize-gltf-") as folder:
        path = Path(folder) / "scene.glb"
        path.write_bytes(scene_glb())
        done = subprocess.run([sys.executable, "-m", "stylize", "mesh", str(path), "-o",
                               args.output, "--preset", args.preset, "--size", "640x360",
                               "--uv-scale", "3", "--overwrite"])
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
