"""The mesh shading pass on the GPU: filtering at grazing angles, the horizon, normals, frames.

The grazing plane (the paper's hardest case, Figs. 2, 3 and 8) is rendered once per module by
:func:`stylize.mesh.comparison.compare`, the code behind ``stylize compare``: the reference with
256 stratified samples per pixel (two independent halves, which also estimate its own noise),
then ``none``, ``mipmap``, ``analytic`` with mean slopes and ``analytic`` with the slope
variance. 64×48 pixels keep it fast on llvmpipe; the plane's 48 cells still run from ~20 pixels
wide at the bottom to a fraction of a pixel at the horizon, through the engine's far field.

Scene choices. ``filter_reach`` 4 is what ``stylize mesh`` uses by default. The bump is 0.004
(slopes up to ~0.6) rather than the hive's 0.01 (up to ~1.45, 55°): the slope-variance lobe
models the slopes inside a pixel as Gaussian (LEAN mapping), which steep sparse spots on a flat
background are not; the README's mesh section shows the default bump too. The mipmap bake is 1024²,
not the CLI's 2048², to save 4 s: at 64×48 it changes mipmap's RMSE by about 10% (measured),
inside the margins below.

Tolerances. A point sample's error is the spread of the signal inside the pixel footprint; an
exact filter's would be only the reference's Monte Carlo noise, that spread / √256 at most
(stratification does better), so the ideal albedo ratio is below 1/16: 0.25 leaves a factor 4
for the far field and the footprint's linearisation. Lit shading is a non-linear function of the
slope, so no filtered mean is exact; "much closer" is taken as at least twice as close.
Against mipmap the claim is only "closer": 0.8 keeps a 25% margin. Each RMSE averages ~2000
pixels, so its own sampling error is ~2% of it; the reference noise (estimated from the two
halves) is also checked to be smaller than the gap between mipmap and analytic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from stylize import load_preset, preset_from_dict
from stylize.engine.kernel_pack import analytic_mean
from stylize.engine.reference import evaluate
from stylize.io.images import write_image
from stylize.mesh.camera import LightSpec
from stylize.mesh.comparison import compare, figure
from stylize.mesh.geometry import builtin
from stylize.mesh.gltf import pack_glb
from stylize.mesh.scene import load_scene
from stylize.mesh.settings import Shading
from stylize.mesh.shading import MeshRenderer

from .helpers import RINGS, unpack_glb

SIZE = (64, 48)
SPP = 256
GRAZING_SHADING = Shading(bump=0.004, uv_scale=4.0)


@pytest.fixture(scope="module")
def meshes(renderer):
    with MeshRenderer(renderer, bake_size=1024) as mesh_renderer:
        yield mesh_renderer


@pytest.fixture(scope="module")
def grazing(meshes):
    preset = load_preset("hive", ["filter_reach=4"])
    scene = load_scene("plane", "grazing")
    return compare(meshes, scene, preset, SIZE, SPP, GRAZING_SHADING)


def luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


@pytest.mark.slow
@pytest.mark.parametrize("shade, versus_none", [("albedo", 0.25), ("lit", 0.5)])
def test_grazing_analytic_beats_none_and_mipmap(grazing, artifacts, shade, versus_none):
    modes = grazing.metrics["modes"]
    analytic = modes["analytic"][f"{shade}_rmse"]
    assert analytic < versus_none * modes["none"][f"{shade}_rmse"], modes
    assert analytic < 0.8 * modes["mipmap"][f"{shade}_rmse"], modes
    # The reference's own noise is below every difference asserted here.
    noise = grazing.metrics["reference_noise"][shade]
    assert noise < modes["mipmap"][f"{shade}_rmse"] - analytic
    # Most of the frame is the plane (the rest is sky above its far edge).
    assert grazing.metrics["pixels_compared"] > 0.5 * SIZE[0] * SIZE[1]
    write_image(artifacts / "mesh_grazing_compare.png", figure(grazing))


@pytest.mark.slow
def test_slope_variance_brings_grazing_lit_closer(grazing):
    modes = grazing.metrics["modes"]
    assert modes["analytic"]["lit_rmse"] < 0.8 * modes["analytic_mean_slopes"]["lit_rmse"]
    # It only widens the specular lobe: albedo is the same filtered albedo.
    assert modes["analytic"]["albedo_rmse"] == modes["analytic_mean_slopes"]["albedo_rmse"]


@pytest.mark.slow
def test_slope_variance_of_a_signed_kernel_beats_mean_slopes(meshes):
    """Rings, differences of two Gaussians (helpers.RINGS), at their own bump (0.01): the
    cross terms between a kernel's Gaussians cancel most of their separate slope variances.
    Without them the widened lobe dimmed the distant glint below mean-slope and even
    point-sampled shading (320×200: lit RMSE 0.165 against 0.060 and 0.153; with them 0.028).
    64 samples per pixel keep it short: the reference's noise (~0.005) stays well inside the
    0.8 margin."""
    preset = preset_from_dict(dict(RINGS, filter_reach=4))
    scene = load_scene("plane", "grazing")
    shading = Shading(bump=0.01, uv_scale=4.0)
    modes = compare(meshes, scene, preset, SIZE, 64, shading).metrics["modes"]
    lit = {mode: entry["lit_rmse"] for mode, entry in modes.items()}
    assert lit["analytic"] < 0.8 * lit["analytic_mean_slopes"], lit
    assert lit["analytic"] < 0.8 * lit["none"], lit


@pytest.mark.slow
def test_no_dark_horizon_band(meshes, grazing):
    """Far-field handling on a mesh (paper Fig. 3): the rows nearest the horizon are the
    analytic mean, not darker. Checked with the engine's default filter_reach (1.5), where the
    far field covers the most rows, and with the mesh default (4)."""
    scene = load_scene("plane", "grazing")
    mask = grazing.mask
    rows = np.nonzero(mask.all(axis=1))[0]
    top, lower = rows[:4], rows[12:24]
    reference = luminance(grazing.reference.albedo)
    for reach in (1.5, 4.0):
        preset = load_preset("hive", [f"filter_reach={reach}"])
        expected = float(luminance(analytic_mean(preset)[1]))
        result = meshes.render(scene, preset, SIZE, shading=GRAZING_SHADING)
        albedo = luminance(result.albedo)
        # 256 pixels whose residual contrast is < 15% of the mean (the far field scales it
        # down): their mean is within 15%/√256 ≈ 1% of the truth; 3% allows for the far
        # field's approximate contrast. A dark band (paper Fig. 3, top) is tens of percent.
        horizon = float(albedo[top].mean())
        assert abs(horizon - expected) < 0.03 * expected, (reach, horizon, expected)
        assert abs(float(reference[top].mean()) - expected) < 0.03 * expected
        # Converging: contrast falls toward the horizon instead of aliasing.
        assert albedo[top].std() < 0.5 * albedo[lower].std()


def _bump_preset(bump: float) -> dict:
    """One isotropic Gaussian bump at the centre of each of 2×2 cells over the plane."""
    return {
        "frequency": 2, "impulses_per_cell": 1, "density": 1.0, "jitter": 0.0,
        "weights": [1.0, 1.0], "seed": 1, "bump": bump, "color": [0.5, 0.5, 0.5],
        "kernel": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.12, 0.12], "angle": 0.0}],
    }


def test_normals_are_unit_and_match_the_cpu_reference(meshes):
    """Point-sampled normals of the front plane against stylize.engine.reference through the frame
    T = +x, B = -y (v down), N = +z: checks slopes, the uv chain rule, Eq. 9 and handedness."""
    preset = preset_from_dict(_bump_preset(0.06) | {"jitter": 0.6, "density": 0.8})
    scene = load_scene("plane", "front")
    result = meshes.render(scene, preset, SIZE, filter="none", shading=Shading(bump=0.06))
    covered = result.covered()
    normal = result.normal[covered]
    assert np.abs(np.linalg.norm(normal, axis=1) - 1).max() < 1e-5
    uv = result.uv[covered].astype(np.float64)
    slope = evaluate(preset, uv * preset.frequency)["slope"] * preset.frequency * 0.06
    tangent = np.column_stack([-slope, np.ones(len(slope))])
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    world = tangent * [1.0, -1.0, 1.0]
    # float32 noise against float64: slopes agree to ~1e-5 relative; uv read back as float32.
    assert np.abs(normal - world).max() < 1e-3
    # Not a flat plane: slopes reach ~0.6, normals tilt by ~30° somewhere.
    assert normal[:, 2].min() < 0.9


@pytest.mark.parametrize("azimuth, elevation, axis, sign", [
    (90.0, 20.0, 0, 1.0),    # from the camera's right: +x = +u
    (-90.0, 20.0, 0, -1.0),  # from its left: -u
    (0.0, -60.0, 1, 1.0),    # from below the camera: -y = +v (v grows downward)
])
def test_a_bump_lit_from_a_side_brightens_the_side_facing_it(meshes, azimuth, elevation, axis,
                                                             sign):
    preset = preset_from_dict(_bump_preset(0.06))
    scene = load_scene("plane", "front", LightSpec(azimuth, elevation))
    shading = Shading(bump=0.06, specular=0.0, ambient=0.0)
    result = meshes.render(scene, preset, (96, 96), filter="analytic", shading=shading)
    lit = luminance(result.lit)
    covered = result.covered()
    # Offsets from the nearest bump centre (cells are 0.5 uv, centres at 0.25 and 0.75).
    offset = (result.uv % 0.5) - 0.25
    along, across = offset[..., axis], offset[..., 1 - axis]
    near = covered & (np.abs(across) < 0.02)
    facing = near & (sign * along > 0.02) & (sign * along < 0.08)
    away = near & (sign * along < -0.02) & (sign * along > -0.08)
    assert facing.sum() > 20 and away.sum() > 20
    # Flank slopes reach α f max|∂h/∂p| = 0.06 · 2 · e^-½/0.12 ≈ 0.6 (31°): the facing flank's
    # diffuse cosine rises and the far flank's falls by far more than 20% (the albedo, the
    # Gaussian itself, is symmetric about the centre and cancels).
    assert lit[facing].mean() > 1.2 * lit[away].mean()
    tilt = result.normal[..., axis] * (1.0 if axis == 0 else -1.0)  # world +x = +u, -y = +v
    assert np.all(sign * tilt[facing] > 0)


@pytest.mark.parametrize("material", ["neutral", "none"])
def test_loaded_gltf_renders_like_the_builtin(meshes, tmp_path, material):
    positions, normals, uvs, faces = builtin("torus")
    path = tmp_path / "torus.glb"
    preset = load_preset("hive")
    shading = Shading(bump=preset.bump, uv_scale=2.0)
    # neutral: a white, dielectric material with the render's roughness (α = roughness²), so
    # the material changes nothing; none: the file declares no material, and the preset
    # alone shades it (trimesh writes its own default material, taken out of the JSON here).
    neutral = trimesh.visual.material.PBRMaterial(
        baseColorFactor=[255, 255, 255, 255], metallicFactor=0.0,
        roughnessFactor=math.sqrt(shading.roughness))
    data = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uvs, material=neutral)
                           ).export(file_type="glb")
    if material == "none":
        document, binary = unpack_glb(data)
        for key in ("materials", "textures", "images", "samplers"):
            document.pop(key, None)
        for mesh in document["meshes"]:
            for primitive in mesh["primitives"]:
                primitive.pop("material", None)
        data = pack_glb(document, binary)
    path.write_bytes(data)
    images = []
    for spec in ("torus", str(path)):
        scene = load_scene(spec, "20,35,2.6")
        images.append(meshes.render(scene, preset, SIZE, shading=shading))
    builtin_result, gltf_result = images
    assert np.array_equal(builtin_result.coverage, gltf_result.coverage)
    assert builtin_result.coverage.mean() > 0.2
    # glTF keeps float32 vertices (differences of a few ulps): the frames, hence the shading
    # normals, agree to ~1e-5; the noise sees the same uv.
    for name in ("normal", "albedo", "lit"):
        difference = np.abs(getattr(builtin_result, name) - getattr(gltf_result, name)).max()
        assert difference < 1e-4, name


def test_renders_at_two_sizes_line_up(meshes):
    # Front view of the plane: screen to plane is affine (constant depth), so the centre of a
    # 2×2 block of the double-size render is exactly the single pixel's centre.
    scene = load_scene("plane", "front")
    preset = load_preset("hive")
    small = meshes.render(scene, preset, SIZE, filter="none")
    large = meshes.render(scene, preset, (2 * SIZE[0], 2 * SIZE[1]), filter="none")
    blocks = large.uv.reshape(SIZE[1], 2, SIZE[0], 2, 2).mean(axis=(1, 3))
    full = large.covered().reshape(SIZE[1], 2, SIZE[0], 2).all(axis=(1, 3)) & small.covered()
    assert full.mean() > 0.3
    assert np.abs(blocks[full] - small.uv[full]).max() < 1e-5


ISOLATED_KERNELS = {
    "ellipse": [{"amplitude": 1.0, "offset": [0, 0], "scale": [0.12, 0.07], "angle": 0.3}],
    # A ring, as in helpers.RINGS: two concentric Gaussians of opposite signs and an off-centre
    # highlight. The cross terms between one spot's Gaussians cancel most of their separate
    # slope variances; dropping them overstated this spot's hidden variance several times.
    "ring": [{"amplitude": 2.0, "offset": [0, 0], "scale": [0.12, 0.12], "angle": 0},
             {"amplitude": -2.0, "offset": [0, 0], "scale": [0.085, 0.085], "angle": 0},
             {"amplitude": 0.5, "offset": [-0.06, -0.06], "scale": [0.02, 0.02], "angle": 0}],
}


@pytest.mark.parametrize("kernel", ISOLATED_KERNELS)
def test_hidden_slope_covariance_matches_the_reference_on_isolated_spots(meshes, kernel):
    """The LCSN_MOMENTS closed form on the GPU against the sample covariance of the
    supersampled reference's point-sampled slopes. Spots here never overlap, where the sum
    over spots of each spot's covariance (its Gaussians' cross terms included) is exact: a
    per-pixel sample covariance from 128 samples has ~12% relative error, averaged over ~2000
    pixels ~0.3%; 5% leaves room for the linearised footprint."""
    sparse = preset_from_dict({
        "frequency": 6, "impulses_per_cell": 1, "density": 1.0, "jitter": 0.4,
        "weights": [1, 1], "seed": 3, "bump": 0.004, "color": [0.8, 0.6, 0.3],
        "kernel": ISOLATED_KERNELS[kernel],
    })
    scene = load_scene("plane", "grazing")
    spp = 128
    reference = meshes.render(scene, sparse, SIZE, spp=spp, shading=GRAZING_SHADING)
    analytic = meshes.render(scene, sparse, SIZE, shading=GRAZING_SHADING)
    covered = reference.covered()
    unbiased = spp / (spp - 1)

    def trace(covariance):
        return covariance[..., 0] + covariance[..., 2]

    ref_trace = unbiased * trace(reference.slope_covariance)[covered]
    gpu_trace = trace(analytic.slope_covariance)[covered]
    assert abs(gpu_trace.mean() - ref_trace.mean()) < 0.05 * ref_trace.mean()
    assert np.corrcoef(gpu_trace, ref_trace)[0, 1] > 0.9
    slope_error = np.sqrt(np.mean((analytic.slope - reference.slope)[covered] ** 2))
    assert slope_error < 0.15 * np.sqrt(np.mean(reference.slope[covered] ** 2))


def test_lobe_share_matches_the_reference_on_isolated_spots(meshes):
    """The two-part lobe's share q (mesh.frag's out_slope_covariance.w) against the share that
    matches the supersampled slopes' own fourth moment, G(C)/E|s - m|⁴ per pixel, on the
    isolated ellipses of the test above, where one spot per footprint makes the model exact
    but for the mean slope (tests/test_mesh_moments.py). A 128-sample fourth moment of such
    heavy-tailed slopes is ~40 % off per pixel and biased low; the variance-weighted mean over
    ~1400 pixels (measured 0.72 against 0.70) is held to 10 % and the pattern to r > 0.85."""
    sparse = preset_from_dict({
        "frequency": 6, "impulses_per_cell": 1, "density": 1.0, "jitter": 0.4,
        "weights": [1, 1], "seed": 3, "bump": 0.004, "color": [0.8, 0.6, 0.3],
        "kernel": ISOLATED_KERNELS["ellipse"],
    })
    scene = load_scene("plane", "grazing")
    reference = meshes.render(scene, sparse, SIZE, spp=128, shading=GRAZING_SHADING)
    analytic = meshes.render(scene, sparse, SIZE, shading=GRAZING_SHADING)
    hidden = reference.slope_covariance[..., 0] + reference.slope_covariance[..., 2]
    covered = reference.covered()
    hiding = covered & (hidden > 1e-3 * np.median(hidden[covered]))
    assert hiding.sum() > 1000
    weights = hidden[hiding]
    gpu, ref = analytic.slope_share[hiding], reference.slope_share[hiding]
    assert np.all((gpu > 0.0) & (gpu <= 1.0))
    assert np.average(gpu, weights=weights) == pytest.approx(
        np.average(ref, weights=weights), rel=0.1)
    assert np.corrcoef(gpu, ref)[0, 1] > 0.85


@pytest.mark.slow
def test_two_part_lobe_on_sparse_steep_spots(meshes):
    """Sparkles at bump 0.01 on the grazing plane: sparse steep stars on a dark ground, whose
    pixels near the horizon are a spike of flat ground plus a wide tail. One Gaussian lobe of
    the right variance is too dim at the spike (64×48: lit RMSE 0.25, no better than the
    mipmapped bake's 0.21); the two-part lobe 0.09. Bounds: at most half the mipmapped
    bake's and the mean slopes', and below 0.6 of the one-lobe's; the reference's own noise
    (0.035) is under each margin."""
    preset = load_preset("sparkles", ["filter_reach=4"])
    scene = load_scene("plane", "grazing")
    metrics = compare(meshes, scene, preset, SIZE, 64, Shading(bump=0.01, uv_scale=4.0)).metrics
    lit = {mode: entry["lit_rmse"] for mode, entry in metrics["modes"].items()}
    assert lit["analytic"] <= 0.5 * lit["mipmap"], lit
    assert lit["analytic"] <= 0.5 * lit["analytic_mean_slopes"], lit
    assert lit["analytic"] <= 0.6 * lit["analytic_gaussian_lobe"], lit
    assert metrics["reference_noise"]["lit"] < 0.5 * lit["analytic"]


def test_a_mesh_without_uvs_renders_with_box_projection(meshes, tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=3).export(path)
    scene = load_scene(str(path), "front")
    assert scene.mesh.uv_source == "box"
    preset = load_preset("hive")
    result = meshes.render(scene, preset, SIZE)
    covered = result.covered()
    assert covered.mean() > 0.15
    albedo = luminance(result.albedo)[covered]
    assert np.all(np.isfinite(albedo))
    expected = float(luminance(analytic_mean(preset)[1]))
    # ~12 cells across: a few hundred pixels average the noise to within ~25% of its mean.
    assert abs(albedo.mean() - expected) < 0.25 * expected
    assert albedo.std() > 0.1 * expected


@pytest.mark.slow
@pytest.mark.parametrize("pairs", [False, True])
@pytest.mark.parametrize("uv_scale", [0.6, 1.8])
def test_slope_covariance_with_spot_pairs_matches_float64(meshes, pairs, uv_scale):
    """lib/lcsn_pairs.glsl on the GPU against moments.noise_slope_covariance in float64, on
    hive's overlapping spots (5 a cell): with LCSN_SPOT_PAIRS the exact covariance, without it
    each spot's own. The front view of the plane is affine, so each pixel's footprint is
    Σ_P = σ² J Jᵀ with J from the uv of its neighbours (σ = ½ pixel, as mesh.frag), 0.11 and
    0.32 cells. The two differ by 0.3 to 0.5 of the covariance on hive; measured agreement
    1e-5 to 1e-4, bounded at 1e-3 for float32 sums of ~100 terms that partly cancel."""
    from stylize.mesh.moments import noise_slope_covariance

    preset = load_preset("hive")
    scene = load_scene("plane", "front")
    shading = Shading(bump=preset.bump, uv_scale=uv_scale, slope_pairs=pairs)
    result = meshes.render(scene, preset, SIZE, shading=shading)
    p = result.uv.astype(np.float64) * preset.frequency
    to_surface2 = (preset.bump * preset.frequency) ** 2
    rng = np.random.default_rng(4)
    gpu, cpu, other = [], [], []
    for row, column in zip(rng.integers(8, SIZE[1] - 8, 12), rng.integers(8, SIZE[0] - 8, 12),
                           strict=True):
        jacobian = np.stack([p[row, column + 1] - p[row, column],
                             p[row + 1, column] - p[row, column]], axis=1)
        footprint = 0.25 * jacobian @ jacobian.T
        gpu.append(result.slope_covariance[row, column] / to_surface2)
        exact = noise_slope_covariance(preset, p[row, column], footprint, between_spots=pairs)
        cpu.append([exact[0, 0], exact[0, 1], exact[1, 1]])
        alternative = noise_slope_covariance(preset, p[row, column], footprint,
                                             between_spots=not pairs)
        other.append([alternative[0, 0], alternative[0, 1], alternative[1, 1]])
    gpu, cpu, other = np.array(gpu), np.array(cpu), np.array(other)
    scale = np.abs(cpu[:, [0, 2]]).mean()
    assert np.abs(gpu - cpu).max() < 1e-3 * scale, (gpu, cpu)
    assert np.abs(other - cpu).mean() > 0.1 * scale  # the test tells the two apart


def test_plane_slopes_are_the_noise_point_sampled_over_the_plane(meshes):
    """MeshRenderer.plane_slopes against the float64 reference at the same points: pixel
    (c, r) of its window is at noise position spacing (c + 1, r + 1). float32 slopes of hive
    (up to ~20 per noise unit) agree to 1e-3 of their spread."""
    from stylize.mesh.plane_slopes import STATIONARY_SLOPE_WINDOW

    preset = load_preset("hive")
    side, spacing = STATIONARY_SLOPE_WINDOW
    slopes = meshes.plane_slopes(preset)
    assert slopes.shape == (side * side, 2)
    index = np.random.default_rng(1).choice(side * side, 200, replace=False)
    rows, columns = np.divmod(index, side)
    points = spacing * np.stack([columns + 1.0, rows + 1.0], axis=1)
    expected = evaluate(preset, points)["slope"]
    assert np.abs(slopes[index] - expected).max() < 1e-3 * expected.std()
    assert meshes.plane_slopes(preset) is slopes  # measured once
