"""`stylize mesh` and `stylize compare`: their CLI contract (README, "Meshes").

Renders run in child processes, as tests/test_cli_texture.py does: the CLI makes its own GL
context, and this process keeps the session's one. Errors that stop before any rendering
(broken files, bad settings) are tested in-process in tests/test_mesh_geometry.py.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest
import trimesh

from stylize.io.images import read_image, read_params


def stylize(*args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, "-m", "stylize", *args], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result


@pytest.mark.slow
def test_mesh_without_uvs_to_exr_says_so_and_keeps_linear_channels(tmp_path):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(subdivisions=2).export(mesh)
    out = tmp_path / "ball.exr"
    result = stylize("mesh", str(mesh), "-o", str(out), "--size", "40x30", "--shade", "albedo")
    assert "has no UVs: using box-projected UVs" in result.stderr
    spec = oiio.ImageInput.open(str(out)).spec()
    assert sorted(spec.channelnames) == ["A", "B", "G", "R"] and spec.format == oiio.FLOAT
    image = read_image(out)
    alpha = image.pixels[..., image.channel_names.index("A")]
    rgb = image.pixels[..., [image.channel_names.index(c) for c in "RGB"]]
    covered = alpha == 1.0
    # Seen from 3 bounding radii (the box's: √3 the sphere's), the sphere fills about
    # π/4 · (1/(3√3))² / (4/3 · tan²20°) ≈ 16% of the frame.
    assert 0.1 < covered.mean() < 0.4
    assert np.all(np.isfinite(rgb)) and rgb[covered].std() > 0.0


@pytest.mark.slow
def test_png_settings_round_trip_through_info(tmp_path):
    first = tmp_path / "a.png"
    stylize("mesh", "plane", "-o", str(first), "--size", "48x36", "--camera", "grazing",
            "--uv-scale", "3", "--bump", "0.005", "--set", "mesh.roughness=0.4", "--slope-pairs",
            "--quiet")
    params = read_params(first)  # what `stylize info` prints

    assert params["bump"] == 0.005 and params["filter_reach"] == 4.0
    assert params["mesh"]["camera"] == "grazing" and params["mesh"]["uv_scale"] == 3.0
    assert params["mesh"]["roughness"] == 0.4 and params["mesh"]["size"] == [48, 36]
    assert params["mesh"]["slope_pairs"] is True
    preset = tmp_path / "p.json"
    preset.write_text(json.dumps(params))
    again = tmp_path / "b.png"
    stylize("mesh", "plane", "--preset", str(preset), "-o", str(again), "--quiet")
    assert np.array_equal(read_image(first).pixels, read_image(again).pixels)
    image = read_image(first).pixels
    # A lit plane under a sky: neither blank nor saturated everywhere.
    assert 0.05 < image.mean() < 0.9 and image.std() > 0.02


@pytest.mark.slow
def test_compare_writes_the_figure_and_the_metrics(tmp_path):
    out = tmp_path / "fig.png"
    result = stylize("compare", "plane", "-o", str(out), "--size", "32x24", "--spp", "8",
                     "--uv-scale", "4", "--bake-size", "128")
    metrics = json.loads((tmp_path / "fig.json").read_text())
    assert set(metrics["modes"]) == {"none", "mipmap", "analytic_mean_slopes",
                                     "analytic_gaussian_lobe", "analytic",
                                     "analytic_spot_pairs"}
    for entry in metrics["modes"].values():
        assert entry["albedo_rmse"] >= 0 and entry["lit_rmse"] >= 0
    assert metrics["camera"] == "grazing" and metrics["spp"] == 8
    assert metrics["mipmap"] == {"bake_size": 128, "anisotropy": 16.0}
    assert "analytic" in result.stderr
    # Seven columns (reference + six modes) of 32 pixels; label strips add rows.
    figure = read_image(out).pixels
    assert figure.shape[1] == 7 * 32 and figure.shape[0] > 4 * 24
