"""``stylize.mesh.SpotNoiseRenderer``, the drop-in for ``pyrender.OffscreenRenderer``.

The scene is built here with pyrender's classes: a sphere and a box at their own poses, a
perspective camera, a point and a spot light. pyrender's own render of it runs in a child
process (``python tests/test_pyrender_renderer.py KIND OUT.npz``): its ``OffscreenRenderer``
makes its own EGL context current, which must not happen in the process that holds the
session's context (``tests/conftest.py``).

Coverage and depth are compared at the pixel centre, where stylize samples, and at the
sample pyrender's depth comes from (``PYRENDER_DEPTH_SAMPLE``: a multisample resolve keeps
one sample), where they must agree to the depth buffer's precision. pyrender converts an
orthographic camera's depth buffer with its perspective formula, so only coverage is compared
there.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SIZE = (160, 120)


def build_scene(kind: str = "perspective", lights: bool = True):
    """The test scene; ``kind`` perspective or orthographic."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh

    from stylize.mesh.geometry import builtin

    scene = pyrender.Scene(bg_color=(0.2, 0.3, 0.4, 1.0), ambient_light=(0.03, 0.03, 0.03))
    positions, normals, uvs, faces = builtin("sphere", 32)
    sphere = pyrender.Mesh([pyrender.Primitive(
        positions=positions, normals=normals, texcoord_0=uvs, indices=faces,
        material=pyrender.MetallicRoughnessMaterial(baseColorFactor=(1.0, 0.8, 0.6, 1.0),
                                                    roughnessFactor=0.5))])
    pose = np.eye(4)
    pose[:3, 3] = (-0.75, 0.0, 0.0)
    scene.add(sphere, name="sphere", pose=pose)
    box = pyrender.Mesh.from_trimesh(trimesh.creation.box((1.2, 1.2, 1.0)))
    pose = trimesh.transformations.rotation_matrix(0.5, (0, 1, 0))
    pose[:3, 3] = (0.9, -0.1, -0.4)
    scene.add(box, name="box", pose=pose)
    if kind == "orthographic":
        camera = pyrender.OrthographicCamera(xmag=1.6, ymag=1.2, znear=0.1, zfar=20.0)
    else:
        camera = pyrender.PerspectiveCamera(yfov=np.radians(40.0), znear=0.1, zfar=30.0)
    pose = trimesh.transformations.rotation_matrix(-0.1, (1, 0, 0))
    pose[:3, 3] = (0.0, 0.3, 3.2)
    scene.add(camera, pose=pose, name="camera")
    if lights:
        pose = np.eye(4)
        pose[:3, 3] = (2.0, 2.0, 3.0)
        scene.add(pyrender.PointLight(color=(1.0, 1.0, 1.0), intensity=30.0), pose=pose,
                  name="point")
        pose = trimesh.transformations.rotation_matrix(-0.9, (1, 0, 0))
        pose[:3, 3] = (-1.0, 3.0, 2.0)
        scene.add(pyrender.SpotLight(color=(1.0, 0.9, 0.8), intensity=40.0,
                                     innerConeAngle=0.2, outerConeAngle=0.6),
                  pose=pose, name="spot")
    return scene


def build_backface_scene():
    """Two unit quads side by side, turned away from the camera, so that it sees their back
    faces: "single" with pyrender's default (single-sided) material, "double" with
    ``doubleSided``."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh

    scene = build_scene(lights=False)
    for name in ("box", "sphere"):
        scene.remove_node(_node(scene, name))
    # Counter-clockwise seen from +z: the front face looks at +z, away from the camera once
    # the quad is turned half a turn about y.
    positions = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]],
                         np.float64)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    for name, x, double in (("single", -0.9, False), ("double", 0.9, True)):
        quad = pyrender.Mesh([pyrender.Primitive(
            positions=positions, normals=np.tile([0.0, 0.0, 1.0], (4, 1)), indices=faces,
            material=pyrender.MetallicRoughnessMaterial(doubleSided=double))])
        pose = trimesh.transformations.rotation_matrix(math.pi, (0, 1, 0))
        pose[:3, 3] = (x, 0.0, 0.0)
        scene.add(quad, name=name, pose=pose)
    return scene


def _node(scene, name):
    return next(n for n in scene.nodes if n.name == name)


@pytest.fixture(scope="module")
def pyrender_renders(tmp_path_factory):
    """pyrender's (color, depth) of the scene, per camera kind, from a child process."""
    folder = tmp_path_factory.mktemp("pyrender")
    renders = {}
    for kind in ("perspective", "orthographic", "backfaces", "backfaces-kept"):
        out = folder / f"{kind}.npz"
        env = {**os.environ, "PYOPENGL_PLATFORM": "egl",
               "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
        done = subprocess.run([sys.executable, __file__, kind, str(out)], capture_output=True,
                              text=True, env=env, timeout=300)
        if done.returncode != 0:
            if "egl" in done.stderr.lower() or "context" in done.stderr.lower():
                pytest.skip(f"pyrender cannot make an OpenGL context here: "
                            f"{done.stderr.strip().splitlines()[-1]}")
            raise AssertionError(done.stderr)
        with np.load(out) as data:
            renders[kind] = (data["color"], data["depth"])
    return renders


@pytest.fixture(scope="module")
def spot(renderer):
    from stylize.mesh import SpotNoiseRenderer

    with SpotNoiseRenderer(*SIZE, renderer=renderer, bake_size=256) as r:
        yield r


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def median_relative(ours: np.ndarray, theirs: np.ndarray) -> float:
    both = (ours > 0) & (theirs > 0)
    return float(np.median(np.abs(ours[both] - theirs[both]) / theirs[both]))


def test_arrays_are_shaped_as_pyrender_returns_them(spot):
    from pyrender import RenderFlags

    scene = build_scene()
    color, depth = spot.render(scene)
    assert color.shape == (SIZE[1], SIZE[0], 3) and color.dtype == np.uint8
    assert depth.shape == (SIZE[1], SIZE[0]) and depth.dtype == np.float32
    # Where nothing is drawn: depth 0 and bg_color as given.
    assert depth[0, 0] == 0.0
    assert tuple(color[0, 0]) == (51, 76, 102)
    rgba, _ = spot.render(scene, flags=RenderFlags.RGBA)
    assert rgba.shape == (SIZE[1], SIZE[0], 4)
    assert rgba[0, 0, 3] == 255 and np.all(rgba[depth > 0, 3] == 255)
    only = spot.render(scene, flags=RenderFlags.DEPTH_ONLY)
    assert np.array_equal(only, depth)


def test_coverage_and_depth_agree_with_pyrender(spot, pyrender_renders):
    from stylize.mesh.offscreen import PYRENDER_DEPTH_SAMPLE

    _, theirs = pyrender_renders["perspective"]
    scene = build_scene()
    _, depth = spot.render(scene)
    assert (theirs > 0).mean() > 0.2  # the meshes fill much of the frame
    assert iou(depth > 0, theirs > 0) >= 0.99
    assert median_relative(depth, theirs) <= 1e-3
    # Sampled where pyrender samples its depth, they agree to the depth buffer's precision.
    _, depth = spot.render(scene, pixel_offset=PYRENDER_DEPTH_SAMPLE)
    assert iou(depth > 0, theirs > 0) >= 0.999
    assert median_relative(depth, theirs) <= 1e-4


def test_orthographic_coverage_agrees_with_pyrender(spot, pyrender_renders):
    from stylize.mesh.offscreen import PYRENDER_DEPTH_SAMPLE

    _, theirs = pyrender_renders["orthographic"]
    scene = build_scene("orthographic")
    _, depth = spot.render(scene)
    assert iou(depth > 0, theirs > 0) >= 0.99
    _, depth = spot.render(scene, pixel_offset=PYRENDER_DEPTH_SAMPLE)
    assert iou(depth > 0, theirs > 0) >= 0.999
    # The depth is the distance along the view axis: the camera is 3.2 in front of z = 0.
    near = depth[depth > 0].min()
    assert 1.5 < near < 3.2


def test_back_faces_are_culled_as_pyrender_culls_them(spot, pyrender_renders):
    from pyrender import RenderFlags

    from stylize.mesh.offscreen import PYRENDER_DEPTH_SAMPLE

    scene = build_backface_scene()
    single = np.zeros((SIZE[1], SIZE[0]), bool)
    for flags, kind in ((0, "backfaces"), (RenderFlags.SKIP_CULL_FACES, "backfaces-kept")):
        _, theirs = pyrender_renders[kind]
        _, depth = spot.render(scene, flags=flags, pixel_offset=PYRENDER_DEPTH_SAMPLE)
        assert iou(depth > 0, theirs > 0) >= 0.999
        single ^= depth > 0
    # What SKIP_CULL_FACES adds is the single-sided quad, a unit square at 3.2 from a 40°
    # camera: about (120 / (2 · 3.2 · tan 20°))² ≈ 2650 pixels of the 160×120 frame.
    assert 2300 < single.sum() < 3000
    _node(scene, "single").mesh.is_visible = False
    _, kept = spot.render(scene, flags=RenderFlags.SKIP_CULL_FACES,
                          pixel_offset=PYRENDER_DEPTH_SAMPLE)
    assert not np.any(single & (kept > 0)), "the pixels added are the single-sided quad's"


def test_linear_float_colour_is_the_shading_before_encoding(spot):
    from pyrender import RenderFlags

    from stylize.io.images import srgb_encode
    from stylize.mesh.offscreen import LINEAR_FLOAT

    scene = build_scene()
    coded, depth = spot.render(scene, flags=RenderFlags.RGBA)
    linear, same = spot.render(scene, flags=RenderFlags.RGBA | LINEAR_FLOAT)
    assert linear.dtype == np.float32 and linear.shape == (SIZE[1], SIZE[0], 4)
    assert np.array_equal(depth, same)
    # Encoding the float colour and rounding it gives the 8-bit colour back, to the code
    # (the same numbers through the same encoding; clipping only above 1).
    again = np.round(np.clip(srgb_encode(linear[..., :3]), 0.0, 1.0) * 255.0)
    assert np.abs(again - coded[..., :3]).max() <= 1
    assert np.allclose(linear[..., 3], coded[..., 3] / 255.0, atol=0.5 / 255.0)
    # The background is bg_color decoded to linear light, as it is composited.
    assert np.allclose(srgb_encode(linear[0, 0, :3]), (0.2, 0.3, 0.4), atol=1e-6)


def test_sixteen_lights_shade_and_a_seventeenth_is_refused(spot):
    import pyrender

    from stylize.base.errors import StylizeError

    scene = build_scene(lights=False)
    _, depth = spot.render(scene)
    drawn = depth > 0
    brightness = []
    for count in range(1, 17):
        pose = np.eye(4)
        pose[:3, 3] = (np.cos(count), np.sin(count), 3.0)
        scene.add(pyrender.PointLight(intensity=2.0), pose=pose, name=f"point {count}")
        if count in (8, 16):
            color, _ = spot.render(scene)
            brightness.append(luminance(color)[drawn].mean())
    assert brightness[1] > brightness[0] + 5, "the lights past eight light too"
    scene.add(pyrender.PointLight(intensity=2.0), name="one too many")
    with pytest.raises(StylizeError, match="17 lights; the mesh pass shades with 16 at most"):
        spot.render(scene)


def test_moving_a_node_moves_its_pixels(spot):
    scene = build_scene()
    node = _node(scene, "sphere")
    box = _node(scene, "box").mesh

    def render():
        _, depth = spot.render(scene)
        box.is_visible = False
        _, alone = spot.render(scene)
        box.is_visible = True
        return depth, alone > 0

    before, sphere_before = render()
    pose = scene.get_pose(node).copy()
    pose[:3, 3] += (0.0, 0.5, 0.0)
    scene.set_pose(node, pose)
    after, sphere_after = render()
    rows = np.arange(SIZE[1])[:, None]
    centre_before = (rows * sphere_before).sum() / sphere_before.sum()
    centre_after = (rows * sphere_after).sum() / sphere_after.sum()
    assert centre_after < centre_before - 10  # up by 0.5 units: about 16 pixels here
    # Only pixels the sphere covered, before or after, changed.
    changed = before != after
    assert changed.sum() > 100
    assert not np.any(changed & ~(sphere_before | sphere_after))


def luminance(color: np.ndarray) -> np.ndarray:
    return color.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])


def test_switching_a_light_off_darkens_what_it_lit(spot):
    scene = build_scene()
    lit, depth = spot.render(scene)
    _node(scene, "spot").light.intensity = 0.0
    dark, _ = spot.render(scene)
    drawn = depth > 0
    difference = luminance(lit) - luminance(dark)
    assert np.all(difference[~drawn] == 0)
    assert np.all(difference[drawn] >= -1e-9)  # nothing brighter
    assert (difference[drawn] > 5).mean() > 0.1  # and much of what the spot lit darker


def test_a_node_preset_changes_only_that_nodes_pixels(spot):
    scene = build_scene()
    color, depth = spot.render(scene, preset="hive")
    woven, woven_depth = spot.render(scene, preset="hive", presets={"box": "weave"})
    assert np.array_equal(depth, woven_depth)
    _node(scene, "sphere").mesh.is_visible = False
    _, box_alone = spot.render(scene)
    box = (box_alone > 0) & (np.abs(box_alone - depth) < 1e-6)
    changed = np.any(color != woven, axis=-1)
    assert changed.sum() > 0.3 * box.sum()
    assert not np.any(changed & ~box)


def test_a_preset_for_no_node_is_refused(spot):
    from stylize.base.errors import StylizeError

    with pytest.raises(StylizeError, match="'boxx' is not the name of a mesh node"):
        spot.render(build_scene(), presets={"boxx": "weave"})


def test_base_color_factor_tints_the_albedo(spot):
    scene = build_scene()
    primitive = _node(scene, "box").mesh.primitives[0]
    primitive.material.baseColorFactor = np.array([1.0, 0.0, 0.0, 1.0])
    _node(scene, "sphere").mesh.is_visible = False
    color, depth = spot.render(scene, shade="albedo")
    box = depth > 0
    assert np.all(color[box][:, 1:] == 0) and color[box][:, 0].mean() > 20


def test_base_color_texture_tints_the_albedo_at_the_mesh_uv(spot):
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


def test_emission_adds_the_emissive_factor_times_its_texture(spot):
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


def test_occlusion_scales_the_ambient_light_only(spot):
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


def test_a_normal_map_turns_the_frame_as_tilted_vertex_normals_do(spot):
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


def test_ambient_light_alone(spot):
    scene = build_scene(lights=False)
    color, depth = spot.render(scene)
    drawn = depth > 0
    assert drawn.mean() > 0.2
    scene.ambient_light = np.zeros(3)
    black, _ = spot.render(scene)
    assert luminance(color)[drawn].mean() > luminance(black)[drawn].mean() + 5
    assert np.all(black[drawn] == 0)


@pytest.mark.parametrize("filter, shade", [("none", "lit"), ("mipmap", "lit"),
                                           ("analytic", "normals")])
def test_every_filter_and_shade_draws_the_same_pixels(spot, filter, shade):
    scene = build_scene()
    _, depth = spot.render(scene)
    color, other = spot.render(scene, filter=filter, shade=shade)
    assert np.array_equal(depth, other)
    assert luminance(color)[depth > 0].std() > 1.0  # shaded, not flat


def _pyrender_main(kind: str, out: str) -> None:
    import pyrender

    renderer = pyrender.OffscreenRenderer(*SIZE)
    try:
        if kind.startswith("backfaces"):
            flags = pyrender.RenderFlags.SKIP_CULL_FACES if kind == "backfaces-kept" else 0
            color, depth = renderer.render(build_backface_scene(), flags=flags)
        else:
            color, depth = renderer.render(build_scene(kind))
    finally:
        renderer.delete()
    np.savez(out, color=color, depth=depth)


if __name__ == "__main__":
    _pyrender_main(sys.argv[1], sys.argv[2])
