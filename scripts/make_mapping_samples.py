"""Regenerate the mapping samples of samples/mesh/ (run from the repo root):

    .venv/bin/python scripts/make_mapping_samples.py

- mapping_charts.png: a sphere whose UVs are cut into 32 charts, each turned, scaled and moved
  (:func:`stylize.mesh.geometry.cut_into_charts`), shaded with Hive by its UVs and with
  ``--mapping triplanar``, side by side (480x360 each, analytic filter, lit);
- mapping_no_uvs.png: a capsule with no UVs at all, by the box-projected UVs ``stylize mesh``
  falls back to and with ``--mapping triplanar``;
- mapping.json: the seam measure of each (:func:`stylize.mesh.comparison.seam_jump`, the
  colour step across the UV seams over the step between other neighbouring pixels; 1 is no
  seam) and the shading time.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from stylize import Renderer
from stylize.cli.commands.gallery import labelled
from stylize.io.images import write_image
from stylize.mesh.comparison import seam_jump
from stylize.mesh.geometry import builtin, cut_into_charts
from stylize.mesh.jobs import BACKGROUND, mesh_preset
from stylize.mesh.scene import load_scene
from stylize.mesh.settings import Shading
from stylize.mesh.shading import MeshRenderer

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "samples" / "mesh"
SIZE = (480, 360)
CAMERA = "30,25,2.2"


def meshes(folder: Path) -> dict[str, Path]:
    positions, normals, uvs, faces = cut_into_charts(*builtin("sphere", 32), charts=(4, 8))
    # A dielectric of the mesh pass's default roughness (α = roughness², glTF's convention),
    # which trimesh would otherwise export as a metal.
    material = trimesh.visual.material.PBRMaterial(
        baseColorFactor=(255, 255, 255, 255), metallicFactor=0.0, roughnessFactor=0.3**0.5)
    charts = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                             visual=trimesh.visual.TextureVisuals(uv=uvs, material=material))
    paths = {"charts": folder / "charts.glb", "no_uvs": folder / "capsule.obj"}
    paths["charts"].write_bytes(charts.export(file_type="glb"))
    trimesh.creation.capsule(height=1.2, radius=0.6, count=(48, 48)).export(paths["no_uvs"])
    return paths


def main() -> None:
    preset = mesh_preset("hive")
    numbers = {}
    with tempfile.TemporaryDirectory() as folder, Renderer() as renderer, \
            MeshRenderer(renderer) as renderer_meshes:
        for name, path in meshes(Path(folder)).items():
            scene = load_scene(str(path), CAMERA)
            panels = []
            for mapping in ("uv", "triplanar"):
                shading = Shading(bump=preset.bump, mapping=mapping)
                result = renderer_meshes.render(scene, preset, SIZE, shading=shading)
                jump, pairs = seam_jump(result.albedo, result.uv, result.covered())
                numbers[f"{name} {mapping}"] = {"seam_jump": round(jump, 3),
                                                "seam_pairs": pairs,
                                                "seconds": round(result.seconds, 3)}
                label = "by its UVs" if mapping == "uv" else "--mapping triplanar"
                panels.append(labelled(result.image("lit", background=BACKGROUND), label))
            write_image(OUT / f"mapping_{name}.png", np.hstack(panels))
    (OUT / "mapping.json").write_text(json.dumps(numbers, indent=2) + "\n")
    print(json.dumps(numbers, indent=2))


if __name__ == "__main__":
    main()
