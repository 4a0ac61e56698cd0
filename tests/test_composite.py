"""Composite presets: the ``composite`` section's validation, ``stylize texture`` on
composites, and what each bundled composite shows."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest

from stylize import load_preset
from stylize.base.errors import FieldError
from stylize.engine.composite import parse_composite
from stylize.engine.composite_render import render_composite
from stylize.engine.model import preset_from_dict
from stylize.io.images import read_image

COMPOSITES = ("cobblestones", "leopard_fur", "rust_metal")


def with_composite(section) -> dict:
    data = load_preset("hive").to_dict()
    data["composite"] = section
    return data


BASE = {"exemplar": "moss"}
OVER = {"color": [1, 0, 0], "mask": {"transfer": "threshold", "at": 0.5}}


@pytest.mark.parametrize(("section", "field", "words"), [
    ([BASE, OVER], "composite", "expected an object"),
    ({"layers": [BASE]}, "composite.layers", "2 to 4 layers"),
    ({"layers": [BASE, OVER, OVER, OVER, OVER]}, "composite.layers", "2 to 4 layers"),
    ({"layers": [BASE, OVER], "mask": 1}, "composite.mask", "unknown key"),
    ({"layers": [{"exemplar": "nope"}, OVER]}, "composite.layers.0.exemplar",
     "not a bundled exemplar"),
    ({"layers": [{"exemplar": "moss", "color": [1, 1, 1]}, OVER]}, "composite.layers.0",
     "exactly one of"),
    ({"layers": [{}, OVER]}, "composite.layers.0", "exactly one of"),
    ({"layers": [{**BASE, "mask": OVER["mask"]}, OVER]}, "composite.layers.0.mask",
     "has no mask"),
    ({"layers": [BASE, {"color": [1, 0, 0]}]}, "composite.layers.1.mask", "missing"),
    ({"layers": [BASE, {**OVER, "mask": {"transfer": "blur"}}]},
     "composite.layers.1.mask.transfer", "not one of"),
    ({"layers": [BASE, {**OVER, "mask": {"transfer": "threshold"}}]},
     "composite.layers.1.mask.at", "missing"),
    ({"layers": [BASE, {**OVER, "mask": {"transfer": "smoothstep", "edges": [1, 1]}}]},
     "composite.layers.1.mask.edges", "equal"),
    ({"layers": [BASE, {**OVER, "mask": {"transfer": "smoothstep", "at": 1}}]},
     "composite.layers.1.mask.at", "not used by a smoothstep"),
    ({"layers": [BASE, {**OVER, "mask": {"transfer": "threshold", "at": 1, "below": 1}}]},
     "composite.layers.1.mask.below", "true or false"),
    ({"layers": [{"color": [1, 0, 0], "tiles": 2}, OVER]}, "composite.layers.0.tiles",
     "only for exemplar layers"),
    ({"layers": [{**BASE, "tiles": 0}, OVER]}, "composite.layers.0.tiles", "out of range"),
    ({"layers": [{**BASE, "relief": 1}, OVER]}, "composite.layers.0.relief",
     "only for preset layers"),
    ({"layers": [BASE, {"preset": "nope", "mask": OVER["mask"]}]},
     "composite.layers.1.preset", "unknown preset"),
    ({"layers": [BASE, {"preset": "cobblestones", "mask": OVER["mask"]}]},
     "composite.layers.1.preset", "itself be a composite"),
    ({"layers": [BASE, {"preset": {"frequency": 2}, "mask": OVER["mask"]}]},
     "composite.layers.1.preset.density", "missing"),
    ({"layers": [{"color": [1, 0]}, OVER]}, "composite.layers.0.color", "list of 3"),
])
def test_bad_sections_name_the_field(section, field, words):
    with pytest.raises(FieldError) as error:
        preset_from_dict(with_composite(section))
    assert error.value.field == field
    assert words in error.value.reason


def test_a_valid_section_round_trips():
    section = {"layers": [BASE, {"exemplar": "gravel", "tiles": 2.5, "seed": 3,
                                 "tint": [1, 0.9, 0.8],
                                 "mask": {"transfer": "smoothstep", "edges": [0.6, 0.3]}},
                          {"preset": "fiber", "relief": 0.5,
                           "mask": {"transfer": "threshold", "at": 0.9, "below": True}}]}
    preset = preset_from_dict(with_composite(section))
    assert preset_from_dict(preset.to_dict()) == preset
    layers = parse_composite(preset.extra["composite"]).layers
    assert [layer.kind for layer in layers] == ["exemplar", "exemplar", "preset"]
    assert layers[1].transfer.edges == (0.6, 0.3) and layers[2].transfer.below


def stylize(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, "-m", "stylize", *args], capture_output=True,
                            text=True, timeout=120)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def test_texture_writes_a_composite_with_its_channels_and_normals(tmp_path):
    out, normal = tmp_path / "c.exr", tmp_path / "n.exr"
    stylize("texture", "cobblestones", "-o", str(out), "--size", "48x32", "--normal",
            str(normal))
    spec = oiio.ImageInput.open(str(out)).spec()
    assert sorted(spec.channelnames) == sorted(["R", "G", "B", "height", "dhdu", "dhdv"])
    pixels = read_image(out).pixels
    names = list(spec.channelnames)
    height = pixels[..., names.index("height")]
    assert height.std() > 0.05  # the stones' relief, not a flat plane
    n = read_image(normal).pixels
    assert np.allclose(np.linalg.norm(n, axis=2), 1.0, atol=1e-5)
    # The preset JSON with its composite section is kept, and renders the same image again.
    info = stylize("info", str(out))
    again_json = tmp_path / "p.json"
    again_json.write_text(info.stdout)
    again = tmp_path / "d.exr"
    stylize("texture", str(again_json), "-o", str(again))
    assert np.array_equal(read_image(again).pixels, pixels)


def test_bad_composite_exits_2_with_one_line(tmp_path):
    result = stylize("texture", "cobblestones", "-o", str(tmp_path / "x.png"), "--set",
                     "composite.layers.1.mask.edges=[1,1]", check=False)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "stylize: error: composite.layers.1.mask.edges: the two edges are equal "
        "(use a threshold)"]
    assert not (tmp_path / "x.png").exists()


def test_bands_equal_the_whole_image(renderer):
    # Each band is its own uv window over the same pixel centres: the same pixels.
    from stylize.engine.composite_render import render_composite_bands

    preset = load_preset("rust_metal")
    whole = render_composite(renderer, preset, (40, 30), (0.1, 0.2, 0.9, 0.8))
    bands = list(render_composite_bands(renderer, preset, (40, 30), (0.1, 0.2, 0.9, 0.8),
                                        band_rows=7))
    stacked = np.vstack([band.albedo for _, band in bands])
    # float32 pixel centres: v0 + (r + ½)Δv rounds differently from the band's own origin
    # by an ulp of v (1e-7), moving the pattern by far less than its detail (1e-5 of a
    # colour's range at the exemplars' steepest).
    assert np.abs(stacked - whole.albedo).max() < 1e-4


@pytest.mark.parametrize("name", COMPOSITES)
def test_each_bundled_composite_shows_all_its_layers(renderer, name):
    # Every layer covers a visible share of the texture (its weight over 0.5 on at least 3 %
    # of the pixels), and the stones', spots' or patches' slopes reach the normal map.
    preset = load_preset(name)
    result = render_composite(renderer, preset, (96, 96))
    assert 0.03 < float(np.mean(result.weight > 0.5)) < 0.97
    assert np.hypot(result.dhdu, result.dhdv).max() > 1.0
    assert result.albedo.std() > 0.02


def test_preset_layers_and_their_relief(renderer):
    # A spot-noise layer is the layer preset's own render at the same pixels, and its relief
    # is added where it covers: with a threshold the mask never passes (weight 0), the
    # composite is the base colour with the mask's height; with one it always passes
    # (weight 1), the layer's albedo and the mask's height plus relief x the layer's.
    fiber = load_preset("fiber")
    size, uv = (20, 16), (0.1, 0.1, 0.6, 0.5)
    layer = renderer.render_texture(fiber, size, uv)
    mask = renderer.render_texture(load_preset("hive"), size, uv)
    for at, covered in ((1000.0, False), (-1000.0, True)):
        preset = preset_from_dict(with_composite({"layers": [
            {"color": [0.2, 0.3, 0.4]},
            {"preset": "fiber", "relief": 0.5, "mask": {"transfer": "threshold", "at": at}}]}))
        result = render_composite(renderer, preset, size, uv)
        if covered:
            assert np.abs(result.albedo - layer.albedo).max() < 1e-6
            assert np.abs(result.height - (mask.height + 0.5 * layer.height)).max() < 1e-5
            assert np.abs(result.dhdu - (mask.dhdu + 0.5 * layer.dhdu)).max() < 1e-3
        else:
            assert np.abs(result.albedo - np.array([0.2, 0.3, 0.4])).max() < 1e-6
            assert np.abs(result.height - mask.height).max() < 1e-5


def test_the_app_renders_composites_and_their_thumbnails():
    # The app's Texture tab posts the preset by name or as an object, as for any preset.
    import cv2
    import httpx

    from stylize.server import BackgroundServer, RenderWorker, create_app

    with RenderWorker() as worker, BackgroundServer(create_app(worker=worker)) as server, \
            httpx.Client(base_url=server.url, timeout=60) as client:
        rows = {row["name"]: row for row in client.get("/api/presets").json()}
        assert set(COMPOSITES) <= set(rows)
        for body in ({"preset": "leopard_fur", "size": [40, 32]},
                     {"preset": rows["rust_metal"]["data"], "size": [40, 32], "view": "lit"}):
            response = client.post("/api/texture", json=body)
            assert response.status_code == 200, response.text
            image = cv2.imdecode(np.frombuffer(response.content, np.uint8), cv2.IMREAD_COLOR)
            assert image.shape == (32, 40, 3) and image.std() > 3
        thumbnail = client.get(rows["cobblestones"]["thumbnail"])
        assert thumbnail.status_code == 200
        bad = client.post("/api/texture", json={"preset": "cobblestones", "size": [8, 8],
                                                "overrides": {"composite.layers": []}})
        assert bad.status_code == 400 and "composite.layers" in bad.text
