"""Triplanar and object-space mapping (``--mapping triplanar|object``): filtered as well as the
UVs are, blind to the UVs' seams, fixed to the object, and chosen like any mesh setting.

Tolerances. As in ``test_mesh_render``: an exact filter's albedo error is the reference's
Monte Carlo noise, the signal's spread in the footprint / √64 at most, so 1/8 of point
sampling's; 0.25 leaves a factor 2 for the far field and the footprint's linearisation. The
uv and triplanar renders of the plane see the same process (the same cell size) but not the
same pattern (the projection's offset and orientation), so "no worse" allows 25% for the
difference between two samples of it (measured: 0.0037 against 0.0039 albedo, 0.062 against
0.058 lit).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from stylize.base.errors import StylizeError
from stylize.mesh.comparison import rmse, seam_jump
from stylize.mesh.geometry import builtin, cut_into_charts
from stylize.mesh.jobs import mesh_job, mesh_preset
from stylize.mesh.scene import MeshDraw, load_scene
from stylize.mesh.settings import Shading
from stylize.mesh.shading import MeshRenderer

SIZE = (64, 48)
SPP = 64


@pytest.fixture(scope="module")
def meshes(renderer):
    with MeshRenderer(renderer, bake_size=64) as mesh_renderer:
        yield mesh_renderer


@pytest.fixture(scope="module")
def hive():
    return mesh_preset("hive")


def errors(meshes, scene, preset, shading) -> dict[str, float]:
    """Albedo and lit RMSE of ``none`` and ``analytic`` against the reference."""
    reference = meshes.render(scene, preset, SIZE, spp=SPP, shading=shading)
    mask = reference.covered()
    found = {}
    for mode in ("none", "analytic"):
        result = meshes.render(scene, preset, SIZE, filter=mode, shading=shading)
        for shade in ("albedo", "lit"):
            found[f"{mode} {shade}"] = rmse(getattr(result, shade), getattr(reference, shade),
                                            mask)
    return found


def turned_plane(scene, degrees: float):
    """The grazing plane, the same in the world, drawn from a model space turned by
    ``degrees`` about y (pose = that turn): its object-space normal is (sin, 0, cos), so
    triplanar blends the x and z projections."""
    a = math.radians(degrees)
    turn = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])
    mesh = scene.mesh
    back = turn.T  # model_from_world
    model = replace(mesh, positions=(mesh.positions @ back.T).astype(np.float32),
                    normals=(mesh.normals @ back.T).astype(np.float32),
                    tangents=np.c_[mesh.tangents[:, :3] @ back.T,
                                   mesh.tangents[:, 3]].astype(np.float32))
    pose = np.eye(4)
    pose[:3, :3] = turn
    return replace(scene, draws=[MeshDraw(model, pose=pose)])


@pytest.mark.slow
@pytest.mark.parametrize("mapping, degrees", [("triplanar", 0.0), ("triplanar", 45.0),
                                              ("object", 30.0)])
def test_filtering_at_a_grazing_angle_matches_the_reference(meshes, hive, mapping, degrees):
    """At 45° triplanar blends two projections with equal weights; at 30° object mapping
    keeps the dominant one. Each projection's own Jacobian sizes its footprint."""
    scene = load_scene("plane", "grazing")
    if degrees:
        scene = turned_plane(scene, degrees)
    found = errors(meshes, scene, hive, Shading(bump=0.004, uv_scale=4.0, mapping=mapping,
                                                mapping_unit=2.0))
    assert found["analytic albedo"] <= 0.25 * found["none albedo"]
    # Lit shading is non-linear in the slope: "much closer" is twice as close.
    assert found["analytic lit"] <= 0.5 * found["none lit"]


@pytest.mark.slow
def test_triplanar_on_the_plane_is_no_worse_than_uv(meshes, hive):
    """mapping_unit 2 makes a noise unit 2 world units, as one uv unit is on the plane."""
    scene = load_scene("plane", "grazing")
    uv = errors(meshes, scene, hive, Shading(bump=0.004, uv_scale=4.0))
    triplanar = errors(meshes, scene, hive, Shading(bump=0.004, uv_scale=4.0,
                                                     mapping="triplanar", mapping_unit=2.0))
    for key in ("analytic albedo", "analytic lit"):
        assert triplanar[key] <= 1.25 * uv[key], key


@pytest.fixture(scope="module")
def charted_sphere(tmp_path_factory):
    """A sphere whose UVs are cut into 32 charts, each turned, scaled and moved (a GLB)."""
    positions, normals, uvs, faces = cut_into_charts(*builtin("sphere", 16), charts=(4, 8))
    path = tmp_path_factory.mktemp("charts") / "charts.glb"
    mesh = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uvs))
    path.write_bytes(mesh.export(file_type="glb"))
    return load_scene(str(path), "30,25,1.5")


@pytest.mark.parametrize("mapping", ["triplanar", "object"])
def test_no_jump_at_the_charts_edges(meshes, hive, charted_sphere, mapping):
    """seam_jump: the colour step across the UV seams over the step beside them. With ~600
    comparisons the mean's own sampling error is ~4% (a step's spread is about its mean):
    1.2 is above 1 by five of those. uv shows the seams (5.4 measured), triplanar and object
    do not (0.98, 0.96)."""
    jumps = {}
    for name in ("uv", mapping):
        result = meshes.render(charted_sphere, hive, SIZE, shading=Shading(
            bump=hive.bump, mapping=name))
        jumps[name], pairs = seam_jump(result.albedo, result.uv, result.covered())
        assert pairs > 400
    assert jumps["uv"] >= 2.0
    assert jumps[mapping] <= 1.2


def test_the_noise_stays_on_the_object_when_it_turns(meshes, hive):
    """A torus turned with its camera and light: the same image under triplanar mapping (the
    coordinates are the model's, slopes turn with the pose), to float32 round-off."""
    scene = load_scene("torus", "30,25,3")
    a = math.radians(70.0)
    turn = np.eye(4)
    turn[:3, :3] = [[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                    [0.0, 0.0, 1.0]]
    shading = Shading(bump=hive.bump, mapping="triplanar")
    still = meshes.render(scene, hive, SIZE, filter="none", shading=shading)
    pyrender_scene = scene.scene
    for node in (pyrender_scene.main_camera_node, *pyrender_scene.light_nodes):
        pyrender_scene.set_pose(node, turn @ pyrender_scene.get_pose(node))
    turned = replace(scene, draws=[MeshDraw(scene.mesh, pose=turn)])
    moved = meshes.render(turned, hive, SIZE, filter="none", shading=shading)
    covered = still.covered() & moved.covered()
    assert covered.mean() > 0.1  # the torus is in view (15% of the frame)
    assert np.abs(still.lit[covered] - moved.lit[covered]).max() <= 1e-3 * still.lit.max()


def test_the_mapping_is_a_mesh_setting(hive):
    job = mesh_job("sphere", hive, {"mapping": "triplanar", "triplanar_sharpness": 8.0})
    section = job.params()["mesh"]
    assert (section["mapping"], section["triplanar_sharpness"], section["mapping_unit"]) == (
        "triplanar", 8.0, 0.0)
    again = mesh_job("sphere", mesh_preset({**hive.to_dict(), "mesh": section}))
    assert again.settings.shading == job.settings.shading
    assert mesh_job("sphere", hive).settings.shading.mapping == "uv"
    with pytest.raises(StylizeError, match="mapping"):
        mesh_job("sphere", hive, {"mapping": "spherical"})


def test_mipmap_is_refused_with_other_mappings(meshes, hive):
    scene = load_scene("plane")
    with pytest.raises(StylizeError, match="mapping triplanar: the mipmap bake"):
        meshes.render(scene, hive, SIZE, filter="mipmap",
                      shading=Shading(bump=hive.bump, mapping="triplanar"))


def test_the_seam_measure_sees_a_step_at_a_uv_jump_and_nothing_else():
    """A smooth random image over a uv ramp with a jump of 5 at column 20: a colour step of
    the image's own size at that column reads as a seam, no step as about 1 (the colour steps
    beside are drawn from the same smooth noise; 1 ± 0.3 covers its spread over 48 rows)."""
    rng = np.random.default_rng(3)
    height, width = 48, 40
    x = np.arange(width, dtype=float)
    uv = np.zeros((height, width, 2))
    uv[..., 0] = 0.01 * x + 5.0 * (x >= 20)
    smooth = np.cumsum(rng.normal(0.0, 0.01, (height, width, 3)), axis=1)
    covered = np.ones((height, width), bool)
    plain, pairs = seam_jump(smooth, uv, covered)
    assert pairs == 2 * height and abs(plain - 1.0) < 0.3
    broken = smooth + 0.2 * (x >= 20)[None, :, None]
    assert seam_jump(broken, uv, covered)[0] > 5.0


def test_the_mesh_view_takes_a_mapping_but_not_with_the_mipmap_panel(hive):
    from stylize.mesh.jobs import mesh_view_job

    job = mesh_view_job(hive, mapping="object", max_pixels=1 << 20)
    assert job.panel_settings("analytic").shading.mapping == "object"
    assert mesh_view_job(hive, max_pixels=1 << 20).mapping == "uv"
    with pytest.raises(StylizeError, match="mipmap panel bakes the UVs"):
        mesh_view_job(hive, mapping="triplanar", filters=["analytic", "mipmap"],
                      max_pixels=1 << 20)


@pytest.mark.slow
@pytest.mark.parametrize("distance", [3.0, 8.0])
def test_sharp_blends_on_a_distant_sphere_are_filtered(meshes, hive, distance):
    """Sharpness 64: the blends between projections are narrow, and on a sphere 3 or 8
    bounding radii away (23 and 8 pixels wide) the normal turns by 0.1 to 0.3 rad a pixel, so
    the weights change within a pixel. Filtered noise and weights together stay within the
    0.25 bound of the grazing test (measured 0.07 and 0.08)."""
    scene = load_scene("sphere", f"30,25,{distance:g}")
    found = errors(meshes, scene, hive, Shading(bump=0.004, mapping="triplanar",
                                                triplanar_sharpness=64.0))
    assert found["analytic albedo"] <= 0.25 * found["none albedo"]


def test_compare_leaves_the_mipmap_column_out_with_other_mappings(meshes, hive):
    from stylize.mesh.comparison import MODES, compare, figure

    scene = load_scene("plane", "grazing")
    size = (32, 24)
    comparison = compare(meshes, scene, hive, size, 4, Shading(bump=0.004, mapping="object"))
    assert set(comparison.results) == set(MODES) - {"mipmap"}
    assert comparison.metrics["mapping"] == "object"
    # One column per render: the reference and the five modes left.
    assert figure(comparison).shape[1] == (1 + len(MODES) - 1) * size[0]


@pytest.mark.slow
@pytest.mark.parametrize("mapping, degrees", [("triplanar", 45.0), ("object", 30.0)])
def test_hidden_slope_covariance_of_the_blend_matches_the_reference(meshes, mapping, degrees):
    """test_mesh_render's isolated-spots check through the projections: at 45° triplanar's
    covariance is the weights' squares times each projection's, taken to the shading frame.
    The same tolerances (a 128-sample covariance is ~12% off per pixel, ~0.3% over ~2000
    pixels; 5% for the linearised footprint); measured 0.99 and 1.03 of the reference's mean
    trace, r 0.97 and 0.98."""
    from .test_mesh_render import ISOLATED_KERNELS

    sparse = mesh_preset({
        "frequency": 6, "impulses_per_cell": 1, "density": 1.0, "jitter": 0.4,
        "weights": [1, 1], "seed": 3, "bump": 0.004, "color": [0.8, 0.6, 0.3],
        "kernel": ISOLATED_KERNELS["ellipse"]})
    scene = turned_plane(load_scene("plane", "grazing"), degrees)
    shading = Shading(bump=0.004, uv_scale=4.0, mapping=mapping, mapping_unit=2.0)
    spp = 128
    reference = meshes.render(scene, sparse, SIZE, spp=spp, shading=shading)
    analytic = meshes.render(scene, sparse, SIZE, shading=shading)
    covered = reference.covered()
    ref_trace = spp / (spp - 1) * (reference.slope_covariance[..., 0]
                                   + reference.slope_covariance[..., 2])[covered]
    gpu_trace = (analytic.slope_covariance[..., 0] + analytic.slope_covariance[..., 2])[covered]
    assert abs(gpu_trace.mean() - ref_trace.mean()) < 0.05 * ref_trace.mean()
    assert np.corrcoef(gpu_trace, ref_trace)[0, 1] > 0.9
    slope_error = np.sqrt(np.mean((analytic.slope - reference.slope)[covered] ** 2))
    assert slope_error < 0.15 * np.sqrt(np.mean(reference.slope[covered] ** 2))
