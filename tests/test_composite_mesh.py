"""Composite textures on meshes, evaluated per pixel (``MESH_COMPOSITE`` in shaders/mesh.frag).

The grazing plane is ``stylize compare``'s (``--uv-scale 4``, the composite's own bump,
``filter_reach`` 4 as ``stylize mesh`` sets it) at 64×48 pixels, its reference 64 stratified
samples in two independent halves (as :func:`stylize.mesh.comparison.compare` renders it), which
point-sample the whole composite, mask and exemplars.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from stylize import load_preset, preset_from_dict
from stylize.engine.composite_render import render_composite
from stylize.mesh.comparison import GOLDEN_SHIFT, rmse
from stylize.mesh.jobs import COMPARE_DEFAULTS, mesh_preset
from stylize.mesh.scene import load_scene
from stylize.mesh.settings import Shading
from stylize.mesh.shading import MeshRenderer, pixel_filter_offsets

SIZE = (64, 48)
SPP = 64

# Albedo and lit RMSE of the joint filter against the reference, measured with this module's
# own set-up (llvmpipe), beside the reference's own noise (half the RMS difference of its
# halves) at that time; benchmarks/composite_mesh_eval.py measures the same at 320×200.
MEASURED = {
    "cobblestones": {"albedo": 0.0128, "lit": 0.0979, "noise": (0.0060, 0.0267)},
    "leopard_fur": {"albedo": 0.0158, "lit": 0.0222, "noise": (0.0082, 0.0154)},
}


@pytest.fixture(scope="module")
def meshes(renderer):
    with MeshRenderer(renderer, bake_size=64) as mesh_renderer:
        yield mesh_renderer


def grazing_renders(meshes, name: str) -> dict:
    """The reference (and its noise) and the per-pixel modes of ``name`` on the grazing plane."""
    preset = mesh_preset(name)
    scene = load_scene("plane", COMPARE_DEFAULTS["camera"])
    shading = Shading(bump=preset.bump, uv_scale=4.0)
    halves = [meshes.render(scene, preset, SIZE, shading=shading,
                            offsets=pixel_filter_offsets(SPP // 2, shift=shift))
              for shift in ((0.0, 0.0), GOLDEN_SHIFT)]
    covered = halves[0].covered() & halves[1].covered()
    out = {"covered": covered}
    for shade in ("albedo", "lit"):
        a, b = (getattr(h, shade) for h in halves)
        out[f"reference {shade}"] = 0.5 * (a + b)
        out[f"noise {shade}"] = 0.5 * rmse(a, b, covered)
    out["none"] = meshes.render(scene, preset, SIZE, filter="none", shading=shading)
    out["layers"] = meshes.render(scene, preset, SIZE, shading=shading, hierarchy="layers")
    out["joint"] = meshes.render(scene, preset, SIZE, shading=shading)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MEASURED))
def test_the_joint_filter_against_the_supersampled_reference_on_the_grazing_plane(meshes, name):
    """Each mode's RMSE against the reference is its error plus the reference's own noise
    (independent, so they add in squares: RMSE² ≈ e² + noise²).

    - Against the measurement: the joint filter's RMSE is held to what it measured plus twice
      the reference noise measured now (the margin for another driver's rounding: a different
      reference is a different noise draw, within about its noise of the old one), in albedo
      and in lit shading.
    - Against point sampling: a point sample's error is the spread of the composite inside
      the footprint, an exact filter's only the reference's noise, so the ideal ratio is that
      noise over the spread (measured 0.16 for both): at most 0.25, the composites' spec.
    - Against the paper's filter (each layer filtered, the transfer function of the filtered
      mask): closer (measured 0.51 for the cobblestones, whose gravel and moss are close in
      colour, so that a wrong partition costs little and both share the exemplars' own
      filtering error; 0.25 for leopard fur), and at most half for leopard fur, whose spots and
      fur differ most.
    """
    renders = grazing_renders(meshes, name)
    covered = renders["covered"]
    errors = {mode: {shade: rmse(getattr(renders[mode], shade), renders[f"reference {shade}"],
                                 covered) for shade in ("albedo", "lit")}
              for mode in ("none", "layers", "joint")}
    measured = MEASURED[name]
    for shade in ("albedo", "lit"):
        noise = renders[f"noise {shade}"]
        assert errors["joint"][shade] <= measured[shade] + 2.0 * noise, (shade, errors, noise)
    albedo = {mode: errors[mode]["albedo"] for mode in errors}
    assert albedo["joint"] <= 0.25 * albedo["none"], albedo
    assert albedo["joint"] < albedo["layers"], albedo
    if name == "leopard_fur":
        assert albedo["joint"] <= 0.5 * albedo["layers"], albedo


@pytest.mark.slow
def test_point_sampling_on_a_front_facing_plane_equals_the_flat_point_samples(meshes, renderer):
    """Seen from the front, the plane's uv is affine in the pixel: the flat composite's point
    samples (``render_composite(filter="none")``) over the window that fits the mesh's own uv
    are at the same uv, up to the float32 rounding of the interpolated uv (the fit's residual
    r, measured 5e-8). Both evaluate the same functions there, so they differ by at most the
    composite's steepest change per uv, L (taken from point samples 1/30 texel apart: about 200
    for the cobblestones' exemplars), times r along each of the two axes; 4 L r leaves a factor
    √2 for the axes and nearly 3 for gradients steeper elsewhere than where L was measured."""
    preset = load_preset("cobblestones")
    scene = load_scene("plane", "front")
    mesh = meshes.render(scene, preset, SIZE, filter="none", shading=Shading(bump=preset.bump))
    covered = mesh.covered()
    rows, columns = np.nonzero(covered)
    design = np.stack([np.ones(len(rows)), columns + 0.5, rows + 0.5], 1)
    uv = mesh.uv[covered].astype(np.float64)
    fits = [np.linalg.lstsq(design, uv[:, axis], rcond=None)[0] for axis in (0, 1)]
    residual = max(float(np.abs(design @ fit - uv[:, axis]).max())
                   for axis, fit in enumerate(fits))
    assert residual < 1e-6 and abs(fits[0][2]) < 1e-9 and abs(fits[1][1]) < 1e-9, fits
    (u0, du, _), (v0, _, dv) = fits
    width, height = SIZE
    flat = render_composite(renderer, preset, SIZE, (u0, v0, u0 + width * du, v0 + height * dv),
                            filter="none")
    side = 256
    fine = render_composite(renderer, preset, (side, side), (0.3, 0.3, 0.31, 0.31),
                            filter="none").albedo
    steepest = max(float(np.abs(np.diff(fine, axis=axis)).max()) for axis in (0, 1)) / (
        0.01 / side)
    tolerance = 4.0 * steepest * residual
    difference = np.abs(flat.albedo[covered] - mesh.albedo[covered])
    assert difference.max() <= tolerance, (difference.max(), tolerance)
    # The mask's point-sampled slopes, through the bump, as the flat normal map's.
    slope = np.stack([flat.dhdu, flat.dhdv], -1)[covered] * preset.bump
    np.testing.assert_allclose(mesh.slope[covered], slope, rtol=1e-4,
                               atol=1e-4 * float(np.abs(slope).max()))


def preset_layer_composite() -> dict:
    data = load_preset("cobblestones").to_dict()
    data["composite"]["layers"].append(
        {"preset": "hive", "relief": 0.5, "mask": {"transfer": "threshold", "at": 0.9}})
    data["name"] = "stones_with_spots"
    return data


@pytest.mark.slow
def test_a_composite_with_a_preset_layer_is_shaded_from_its_bake(meshes, tmp_path):
    """A spot-noise preset layer is not evaluated per pixel: the analytic filter shades the
    mipmapped bake, the very same render as the mipmap filter, and the run says so."""
    preset = preset_from_dict(preset_layer_composite())
    scene = load_scene("plane", "front")
    shading = Shading(bump=preset.bump)
    analytic = meshes.render(scene, preset, SIZE, shading=shading)
    baked = meshes.render(scene, preset, SIZE, filter="mipmap", shading=shading)
    assert analytic.mode == "mipmap" and np.array_equal(analytic.lit, baked.lit)
    path = tmp_path / "stones.json"
    path.write_text(json.dumps(preset_layer_composite()))
    result = subprocess.run(
        [sys.executable, "-m", "stylize", "mesh", "plane", "-o", str(tmp_path / "s.png"),
         "--size", "32x24", "--preset", str(path), "--bake-size", "64"],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert ("stones_with_spots is a composite texture with a spot-noise preset layer: meshes "
            "shade a 64² bake of it") in result.stderr


@pytest.mark.slow
def test_a_composite_without_preset_layers_is_evaluated_per_pixel_and_the_run_says_so(
        meshes, tmp_path):
    """The analytic filter no longer shades the bake (its render differs from mipmap's), and
    the note on stderr says how each mode shades it."""
    preset = mesh_preset("cobblestones")
    scene = load_scene("plane", "front")
    shading = Shading(bump=preset.bump)
    analytic = meshes.render(scene, preset, SIZE, shading=shading)
    baked = meshes.render(scene, preset, SIZE, filter="mipmap", shading=shading)
    assert analytic.mode == "analytic" and not np.array_equal(analytic.albedo, baked.albedo)
    result = subprocess.run(
        [sys.executable, "-m", "stylize", "mesh", "plane", "-o", str(tmp_path / "c.png"),
         "--size", "32x24", "--preset", "cobblestones", "--bake-size", "64"],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "cobblestones is a composite texture, evaluated per pixel" in result.stderr
    assert "mipmap shades a 64² bake of it" in result.stderr
