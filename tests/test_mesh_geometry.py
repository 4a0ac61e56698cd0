"""Meshes, tangent frames, loading and cameras of ``stylize mesh`` (no GPU)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stylize.cli.command_line import main
from stylize.mesh.camera import parse_camera
from stylize.mesh.errors import MeshError
from stylize.mesh.geometry import BUILTIN_SHAPES, MeshArrays, builtin, triangle_uv_derivatives
from stylize.mesh.scene import load_scene
from stylize.mesh.settings import PIXEL_SIGMA
from stylize.mesh.shading import pixel_filter_offsets


def frame_consistency(mesh: MeshArrays) -> dict[str, float]:
    """How well the vertex frames agree with each triangle's own uv parameterisation.

    For every triangle with a usable uv map and a non-zero area (a UV sphere's pole triangles
    have none), the cosines between each corner's T and the triangle's ∂P/∂u, and its
    B = w N × T and ∂P/∂v; plus how far T is from unit length and from ⟂ N.
    """
    p = mesh.positions.astype(np.float64)
    faces = mesh.indices.astype(np.int64)
    dpdu, dpdv, usable = triangle_uv_derivatives(p, mesh.uvs.astype(np.float64), faces)
    area = np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]],
                                   p[faces[:, 2]] - p[faces[:, 0]]), axis=1)
    keep = (usable > 0) & (area > 1e-9 * area.max())
    t = mesh.tangents[:, :3].astype(np.float64)
    n = mesh.normals.astype(np.float64)
    b = mesh.tangents[:, 3:4] * np.cross(n, t)

    def cosines(vectors, directions):
        unit = directions[keep] / np.linalg.norm(directions[keep], axis=1, keepdims=True)
        return np.einsum("tcj,tj->tc", vectors[faces[keep]], unit)

    return {
        "t_along_dpdu": float(cosines(t, dpdu).min()),
        "b_along_dpdv": float(cosines(b, dpdv).min()),
        "t_unit": float(np.abs(np.linalg.norm(t, axis=1) - 1).max()),
        "t_perpendicular": float(np.abs(np.sum(t * n, axis=1)).max()),
        "handedness": float(np.abs(np.abs(mesh.tangents[:, 3]) - 1).max()),
    }


def assert_consistent(mesh: MeshArrays) -> None:
    found = frame_consistency(mesh)
    # Vertex frames average the triangles around a vertex: on the 64-ring sphere and torus
    # neighbouring triangles' ∂P/∂u differ by one ring step (2π/128 ≈ 2.8°, cos 0.9988), so
    # every corner stays within cos 0.99 of its triangle; flat shapes are exact.
    assert found["t_along_dpdu"] > 0.99, found
    assert found["b_along_dpdv"] > 0.99, found
    # float32 storage of unit vectors: a few ulps.
    assert found["t_unit"] < 1e-6 and found["t_perpendicular"] < 1e-6, found
    assert found["handedness"] == 0.0, found


@pytest.mark.parametrize("name", BUILTIN_SHAPES)
def test_builtin_tangent_frames_follow_the_uvs(name):
    mesh = load_scene(name).mesh
    assert mesh.uv_source == "mesh"
    assert_consistent(mesh)
    # Outward winding: the geometric normal of every triangle agrees with its vertex normals.
    p = mesh.positions.astype(np.float64)
    f = mesh.indices.astype(np.int64)
    geometric = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert np.all(np.sum(geometric * mesh.normals[f].sum(axis=1), axis=1) >= 0)


def test_plane_maps_u_to_x_and_v_downward():
    # The front view of the plane reads like the `stylize texture` image: u right, v down.
    mesh = load_scene("plane").mesh
    assert np.allclose(mesh.tangents[:, :3], [1, 0, 0])
    assert np.all(mesh.tangents[:, 3] == -1)  # B = -N × T = -y: v grows downward
    positions, _, uvs, _ = builtin("plane")
    assert np.allclose(uvs[:, 0], (positions[:, 0] + 1) / 2)
    assert np.allclose(uvs[:, 1], (1 - positions[:, 1]) / 2)


def test_gltf_round_trip_keeps_geometry_uvs_and_frames(tmp_path):
    positions, normals, uvs, faces = builtin("torus")
    path = tmp_path / "torus.glb"
    trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                    visual=trimesh.visual.TextureVisuals(uv=uvs)).export(path)
    loaded = load_scene(str(path)).mesh
    original = load_scene("torus").mesh
    assert_consistent(loaded)
    # glTF stores float32 and flips v on export and import (trimesh): a few ulps apart.
    for name in ("positions", "uvs", "normals", "tangents"):
        assert np.abs(getattr(loaded, name) - getattr(original, name)).max() < 1e-6, name


def test_gltf_node_pose_is_applied(tmp_path):
    box = trimesh.creation.box()
    box.visual = trimesh.visual.TextureVisuals(uv=np.random.default_rng(0).random((8, 2)))
    scene = trimesh.Scene()
    pose = trimesh.transformations.translation_matrix([3.0, 0.0, 0.0])
    scene.add_geometry(box, transform=pose)
    path = tmp_path / "moved.glb"
    scene.export(path)
    lo, hi = load_scene(str(path)).mesh.bounds()
    assert np.allclose(lo, [2.5, -0.5, -0.5]) and np.allclose(hi, [3.5, 0.5, 0.5])


def test_mesh_without_uvs_gets_box_projected_uvs(tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2).export(path)
    mesh = load_scene(str(path)).mesh
    assert mesh.uv_source == "box"
    # Divided by the largest bounding-box side: uv spans [0, 1] along the widest axes.
    assert mesh.uvs.min() >= 0.0 and mesh.uvs.max() <= 1.0 + 1e-6
    # Unwelded triangles: each corner's T is its own triangle's ∂P/∂u, made ⟂ to the smooth
    # normal (an icosphere's are within 12° of its faces: cos > 0.97). B is ⟂ T, while a box
    # projection's ∂P/∂v is oblique on faces tilted from the axis: at worst the (1,1,1)
    # diagonal, 60° from ∂P/∂u, so cos(B, ∂P/∂v) ≥ sin 60° = 0.87, less that 12° tilt.
    found = frame_consistency(mesh)
    assert found["t_along_dpdu"] > 0.97 and found["b_along_dpdv"] > 0.8, found


@pytest.mark.parametrize("content, suffix, reason", [
    (b"glTF-not-really" * 4, ".glb", "GLB version 1953459757 is not supported"),
    (b"", ".obj", "the file is empty"),
    (b"this is not an obj file\n", ".obj", "no triangles"),
    (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
     b"property float z\nend_header\n0 0 0\n1 0 0\n", ".ply", "no triangles"),
    (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n2\n", ".ply",
     "cannot load the mesh (KeyError"),
])
def test_broken_mesh_files_are_named_with_the_reason(tmp_path, content, suffix, reason):
    path = tmp_path / f"broken{suffix}"
    path.write_bytes(content)
    with pytest.raises(MeshError) as caught:
        load_scene(str(path))
    assert str(path) in str(caught.value) and reason in str(caught.value)


def test_broken_mesh_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "broken.glb"
    path.write_bytes(b"\x00" * 64)
    out = tmp_path / "out.png"
    assert main(["mesh", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stylize: error: ") and str(path) in err[0]
    assert not out.exists()
    assert main(["mesh", "teapot", "-o", str(out)]) == 2
    assert "not a built-in mesh (plane, sphere, torus, cube)" in capsys.readouterr().err
    assert main(["mesh", str(tmp_path), "-o", str(out)]) == 2
    assert "is not a file" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--camera", "above"], "expected front, grazing or AZ,EL,DIST"),
    (["--camera", "0,95,3"], "elevation 95"),
    (["--spp", "0"], "--spp: expected a whole number of samples 1 to 4096"),
    (["--spp", "4", "--filter", "mipmap"], "cannot be combined with --filter mipmap"),
    (["--uv-scale", "-1"], "out of range"),
    (["--bump", "1e9"], "bump"),
    (["--set", "mesh.shade=shiny"], "mesh.shade"),
    (["--set", "mesh.zoom=2"], "mesh.zoom: unknown key"),
])
def test_bad_settings_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out.png"
    assert main(["mesh", "plane", "-o", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_camera_depends_on_the_aspect_ratio_only():
    scene = load_scene("torus", "grazing")
    small, eye_small = scene.view((64, 48))
    large, eye_large = scene.view((640, 480))
    assert np.array_equal(small, large) and np.array_equal(eye_small, eye_large)
    wide, _ = scene.view((64, 36))
    assert not np.allclose(small, wide)
    assert str(parse_camera(" 30,20,3 ")) == "30,20,3"


def test_pixel_filter_offsets_are_a_stratified_gaussian():
    assert np.array_equal(pixel_filter_offsets(1), np.zeros((1, 2)))
    offsets = pixel_filter_offsets(256)
    # One sample per stratum of the normal CDF along each axis (the Hammersley property).
    from statistics import NormalDist

    cdf = np.vectorize(NormalDist(0.0, PIXEL_SIGMA).cdf)
    for axis in range(2):
        strata = np.floor(cdf(offsets[:, axis]) * 256).astype(int)
        assert sorted(strata) == list(range(256))
    # Moments: stratified to one part in N, so a 2% bound on σ² is loose.
    assert np.abs(offsets.mean(axis=0)).max() < 1e-3
    assert np.allclose(offsets.var(axis=0), PIXEL_SIGMA**2, rtol=0.02)
