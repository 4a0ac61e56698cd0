"""``stylize.mesh.SpotNoiseRenderer`` and a pyrender scene's materials: base colour factor and
texture, emission, occlusion and normal maps, each against what the material says, on the
scene of tests/test_pyrender_renderer.py."""

from __future__ import annotations

import numpy as np
import pytest

from .test_pyrender_renderer import (
    _node,
    build_scene,
    spot,  # noqa: F401  (fixtures)
)


def test_base_color_factor_tints_the_albedo(spot):  # noqa: F811
    scene = build_scene()
    primitive = _node(scene, "box").mesh.primitives[0]
    primitive.material.baseColorFactor = np.array([1.0, 0.0, 0.0, 1.0])
    _node(scene, "sphere").mesh.is_visible = False
    color, depth = spot.render(scene, shade="albedo")
    box = depth > 0
    assert np.all(color[box][:, 1:] == 0) and color[box][:, 0].mean() > 20


def test_base_color_texture_tints_the_albedo_at_the_mesh_uv(spot):  # noqa: F811
    import pyrender

    scene = build_scene()
    _node(scene, "box").mesh.is_visible = False
    plain, depth = spot.render(scene, shade="albedo")
    # Top half of the image red, bottom half blue. pyrender puts the image's top row at v = 1;
    # the built-in sphere's v runs from 0 (north pole) to 0.5 (south pole): all blue.
    image = np.zeros((8, 8, 3), np.uint8)
    image[:4, :, 0] = 255
    image[4:, :, 2] = 255
    material = _node(scene, "sphere").mesh.primitives[0].material
    material.baseColorTexture = pyrender.Texture(source=image, source_channels="RGB")
    color, _ = spot.render(scene, shade="albedo")
    drawn = depth > 0
    assert np.all(color[drawn][:, 1] == 0)
    assert color[drawn][:, 2].mean() > 5 * max(color[drawn][:, 0].mean(), 1)
    assert np.any(plain[drawn][:, 1] > 0)


def test_emission_adds_the_emissive_factor_times_its_texture(spot):  # noqa: F811
    import pyrender

    from stylize.mesh.offscreen import LINEAR_FLOAT

    scene = build_scene(lights=False)
    scene.ambient_light = np.zeros(3)
    _node(scene, "box").mesh.is_visible = False
    material = _node(scene, "sphere").mesh.primitives[0].material
    factor = np.array([0.2, 0.5, 0.1])
    material.emissiveFactor = factor
    color, depth = spot.render(scene, flags=LINEAR_FLOAT)
    drawn = depth > 0
    # Nothing else lights it: the light leaving it is the emission, exactly (float32).
    assert drawn.mean() > 0.1
    assert np.allclose(color[drawn], factor, atol=1e-6)
    # A texture multiplies the factor, decoded from sRGB: code 128 is 0.2159 in linear light.
    # The texture is uniform, so its filtering changes nothing.
    material.emissiveTexture = pyrender.Texture(source=np.full((4, 4, 3), 128, np.uint8),
                                                source_channels="RGB")
    textured, _ = spot.render(scene, flags=LINEAR_FLOAT)
    assert np.allclose(textured[drawn], factor * ((128 / 255 + 0.055) / 1.055) ** 2.4,
                       atol=1e-5)


@pytest.mark.slow
def test_occlusion_scales_the_ambient_light_only(spot):  # noqa: F811
    import pyrender

    from stylize.mesh.offscreen import LINEAR_FLOAT

    scene = build_scene(lights=False)
    _node(scene, "box").mesh.is_visible = False
    material = _node(scene, "sphere").mesh.primitives[0].material
    open_sky, depth = spot.render(scene, flags=LINEAR_FLOAT)
    material.occlusionTexture = pyrender.Texture(source=np.full((4, 4, 3), 128, np.uint8),
                                                 source_channels="RGB")
    occluded, _ = spot.render(scene, flags=LINEAR_FLOAT)
    drawn = depth > 0
    # Ambient light only: the red channel (linear data, not sRGB) scales all of it.
    assert np.allclose(occluded[drawn], open_sky[drawn] * 128 / 255, rtol=1e-5, atol=1e-7)
    # With a light, the direct part is left as it was: glTF's occlusion is of indirect light.
    pose = np.eye(4)
    pose[:3, 3] = (2.0, 2.0, 3.0)
    scene.add(pyrender.PointLight(intensity=30.0), pose=pose, name="point")
    lit_occluded, _ = spot.render(scene, flags=LINEAR_FLOAT)
    material.occlusionTexture = None
    lit, _ = spot.render(scene, flags=LINEAR_FLOAT)
    direct = lit - open_sky
    assert np.allclose(lit_occluded[drawn], direct[drawn] + occluded[drawn], atol=1e-5)


def test_a_normal_map_turns_the_frame_as_tilted_vertex_normals_do(spot):  # noqa: F811
    import pyrender
    from trimesh.transformations import rotation_matrix

    from stylize.mesh.offscreen import LINEAR_FLOAT

    # One tangent-space normal, exactly as 8-bit codes decode it (2 c / 255 - 1).
    codes = np.array([160, 100, 240])
    m = 2.0 * codes / 255.0 - 1.0
    tilted = m / np.linalg.norm(m)
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
    uvs = (quad[:, :2] + 1.0) / 2.0  # u along +x, v along +y: T = x, B = y, N = z
    faces = np.array([[0, 1, 2], [0, 2, 3]])

    def render(normals, normal_texture=None):
        scene = pyrender.Scene(bg_color=(0, 0, 0, 1), ambient_light=(0.05, 0.05, 0.05))
        material = pyrender.MetallicRoughnessMaterial(roughnessFactor=0.6,
                                                      normalTexture=normal_texture)
        scene.add(pyrender.Mesh([pyrender.Primitive(
            positions=quad, normals=np.tile(normals, (4, 1)), texcoord_0=uvs, indices=faces,
            material=material)]), name="quad")
        pose = np.eye(4)
        pose[2, 3] = 2.5
        scene.add(pyrender.PerspectiveCamera(yfov=np.radians(40.0)), pose=pose)
        light = rotation_matrix(-0.6, (1, 0, 0)) @ rotation_matrix(0.4, (0, 1, 0))
        scene.add(pyrender.DirectionalLight(intensity=3.0), pose=light)
        return spot.render(scene, preset="hive", flags=LINEAR_FLOAT)

    flat, depth = render((0.0, 0.0, 1.0))
    texel = np.broadcast_to(codes.astype(np.uint8), (4, 4, 3)).copy()
    mapped, _ = render((0.0, 0.0, 1.0), pyrender.Texture(source=texel, source_channels="RGB"))
    reference, _ = render(tilted)
    drawn = depth > 0
    assert drawn.mean() > 0.5
    # The same frame either way (one Gram-Schmidt of the same vectors), so the same shading,
    # noise bumps included, to float32 rounding; and a visibly different one from the flat map.
    assert np.abs(mapped[drawn] - reference[drawn]).max() < 1e-4
    assert np.abs(flat[drawn] - reference[drawn]).mean() > 0.01
