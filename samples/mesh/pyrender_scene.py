"""A pyrender scene rendered by ``stylize.mesh.SpotNoiseRenderer``, beside pyrender's own render.

    .venv/bin/python samples/mesh/pyrender_scene.py [--size 480x320] [-o OUT.png]

The scene is plain pyrender: a floor, a sphere, a torus and a cube at their node poses (the
cube twice, one mesh at two nodes), a perspective camera, a directional, a point and a spot
light, an ambient term and a background colour. ``SpotNoiseRenderer`` takes it as pyrender's
``OffscreenRenderer`` would, with one preset per node. pyrender's own render runs first and
deletes its context before stylize makes its own (one context at a time).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")  # before pyrender imports PyOpenGL

import cv2
import numpy as np
import pyrender
import trimesh

from stylize.mesh import SpotNoiseRenderer
from stylize.mesh.geometry import builtin

HERE = Path(__file__).resolve().parent
PRESETS = {"floor": "weave", "sphere": "hive", "torus": "fiber", "cube_left": "sparkles",
           "cube_right": "bubbles"}


def shape(name: str, color, uv_scale: float = 1.0) -> pyrender.Mesh:
    positions, normals, uvs, faces = builtin(name)
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(*color, 1.0),
                                                  roughnessFactor=0.6, metallicFactor=0.0)
    return pyrender.Mesh([pyrender.Primitive(positions=positions, normals=normals,
                                             texcoord_0=uvs * uv_scale, indices=faces,
                                             material=material)])


def pose(translation=(0.0, 0.0, 0.0), angle: float = 0.0, axis=(0, 1, 0), scale: float = 1.0):
    matrix = trimesh.transformations.rotation_matrix(angle, axis)
    matrix[:3, :3] *= scale
    matrix[:3, 3] = translation
    return matrix


def build_scene() -> pyrender.Scene:
    scene = pyrender.Scene(bg_color=(0.75, 0.8, 0.86, 1.0), ambient_light=(0.04, 0.04, 0.05))
    # The built-in plane faces +z: turned to face up, 8 × 8 units, its uv repeated 4 times.
    scene.add(shape("plane", (0.9, 0.9, 0.9), 4.0), name="floor",
              pose=pose((0, -1, 0), -np.pi / 2, (1, 0, 0), 4.0))
    scene.add(shape("sphere", (1.0, 0.85, 0.7)), name="sphere", pose=pose((-1.3, 0, 0)))
    scene.add(shape("torus", (0.8, 0.9, 1.0)), name="torus",
              pose=pose((1.2, -0.35, 0.3), 0.5, (1, 0, 0), 0.9))
    cube = shape("cube", (1.0, 1.0, 1.0))
    scene.add(cube, name="cube_left", pose=pose((-2.1, -0.6, 1.6), 0.6, scale=0.4))
    scene.add(cube, name="cube_right", pose=pose((0.2, -0.6, 1.7), -0.3, scale=0.4))
    camera = pyrender.PerspectiveCamera(yfov=np.radians(40.0), znear=0.1, zfar=40.0)
    scene.add(camera, name="camera", pose=pose((-0.3, 2.0, 6.6), -0.3, (1, 0, 0)))
    scene.add(pyrender.DirectionalLight(color=(1.0, 0.97, 0.9), intensity=2.0), name="sun",
              pose=pose(angle=-0.9, axis=(1, 0.6, 0)))
    scene.add(pyrender.PointLight(color=(1.0, 0.6, 0.3), intensity=6.0), name="lamp",
              pose=pose((1.8, 0.8, 1.8)))
    scene.add(pyrender.SpotLight(color=(0.5, 0.7, 1.0), intensity=25.0, innerConeAngle=0.15,
                                 outerConeAngle=0.45), name="spot",
              pose=pose((-1.3, 3.0, 1.5), -1.1, (1, 0, 0)))
    return scene


def label(image: np.ndarray, text: str) -> np.ndarray:
    out = np.ascontiguousarray(image)
    cv2.putText(out, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="480x320")
    parser.add_argument("-o", "--output", default=str(HERE / "pyrender_scene.png"))
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    scene = build_scene()

    theirs = pyrender.OffscreenRenderer(width, height)
    try:
        pyrender_color, _ = theirs.render(scene)
    finally:
        theirs.delete()

    with SpotNoiseRenderer(width, height) as ours:
        color, depth = ours.render(scene, preset="hive", presets=PRESETS)
    covered = depth > 0
    print(f"{covered.mean():.0%} of the pixels covered, nearest at {depth[covered].min():.2f}")

    picture = np.hstack([label(color, "stylize SpotNoiseRenderer"),
                         label(pyrender_color, "pyrender OffscreenRenderer")])
    cv2.imwrite(args.output, cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
