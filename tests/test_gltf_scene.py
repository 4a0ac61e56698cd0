"""glTF files with their scene (``stylize.mesh.gltf``): the reader of cameras, node
hierarchies and ``KHR_lights_punctual`` lights, renders through the file's camera, and
``stylize mesh scene.glb``.

The files are written here: trimesh exports the geometry and its material as GLB, then the
test adds the camera, the lights and a parent node to the JSON chunk and packs the GLB again
(:func:`glb`, with :func:`stylize.mesh.gltf.pack_glb`), so the expected poses are known
independently of the reader.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from trimesh.transformations import quaternion_from_matrix, rotation_matrix

from stylize.mesh.errors import MeshError
from stylize.mesh.file_view import gltf_scene
from stylize.mesh.gltf import pack_glb, read_gltf

from .helpers import unpack_glb

SIZE = (96, 72)
ASPECT = SIZE[0] / SIZE[1]
YFOV = math.radians(35.0)
BASE_COLOR = (1.0, 0.25, 0.125)
# The camera hangs under a "rig" node: rig = translation (0, 0.5, 0) · rotation 30° about y;
# the camera's own node is 4.5 along its local +z, tilted down 6° about x.
RIG = rotation_matrix(math.radians(30.0), (0, 1, 0))
RIG[:3, 3] = (0.0, 0.5, 0.0)
CAMERA_LOCAL = rotation_matrix(math.radians(-6.0), (1, 0, 0))
CAMERA_LOCAL[:3, 3] = (0.0, 0.0, 4.5)
POINT_AT = (2.0, 2.5, 3.0)


def glb(camera=True, lights=("point",), orthographic=False, base_color=BASE_COLOR) -> bytes:
    """A red sphere of radius 1 at the origin; the camera (perspective, yfov 35°, aspect 4:3,
    or orthographic) under the rig node; a point light at POINT_AT and a spot light."""
    sphere = trimesh.creation.icosphere(subdivisions=4)
    factor = [round(255 * c) for c in base_color] + [255]
    sphere.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(baseColorFactor=factor))
    document, binary = unpack_glb(trimesh.Scene(sphere).export(file_type="glb"))
    nodes = document["nodes"]
    roots = document["scenes"][0]["nodes"]
    if camera:
        if orthographic:
            document["cameras"] = [{"type": "orthographic", "orthographic": {
                "xmag": 1.6, "ymag": 1.2, "znear": 0.1, "zfar": 20.0}}]
        else:
            document["cameras"] = [{"type": "perspective", "name": "view", "perspective": {
                "yfov": YFOV, "aspectRatio": ASPECT, "znear": 0.05, "zfar": 50.0}}]
        x, y, z, w = np.roll(quaternion_from_matrix(CAMERA_LOCAL), -1)  # glTF: x, y, z, w
        nodes.append({"name": "camera", "camera": 0, "translation": list(CAMERA_LOCAL[:3, 3]),
                      "rotation": [x, y, z, w]})
        # The rig's transform as a column-major matrix (glTF's order).
        nodes.append({"name": "rig", "matrix": list(RIG.T.ravel()), "children": [len(nodes) - 1]})
        roots.append(len(nodes) - 1)
    if lights:
        definitions = {
            "point": {"type": "point", "color": [1.0, 0.9, 0.8], "intensity": 40.0,
                      "range": 30.0},
            "spot": {"type": "spot", "intensity": 25.0,
                     "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}},
            "directional": {"type": "directional", "intensity": 2.0},
        }
        document["extensions"] = {"KHR_lights_punctual": {
            "lights": [definitions[kind] for kind in lights]}}
        document["extensionsUsed"] = ["KHR_lights_punctual"]
        for i, kind in enumerate(lights):
            node = {"name": kind, "extensions": {"KHR_lights_punctual": {"light": i}}}
            node["translation"] = list(POINT_AT) if kind == "point" else [0.0, 3.0, 0.0]
            if kind != "point":  # pointing down: -z turned onto -y
                node["rotation"] = [-math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)]
            nodes.append(node)
            roots.append(len(nodes) - 1)
    return pack_glb(document, binary)


def expected_camera_pose() -> np.ndarray:
    return RIG @ CAMERA_LOCAL


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gltf")
    paths = {}
    for key, kwargs in {"scene": {}, "dark": {"lights": ()}, "bare": {"camera": False},
                        "ortho": {"orthographic": True, "lights": ("spot", "directional")},
                        "white": {"base_color": (1.0, 1.0, 1.0)}}.items():
        paths[key] = folder / f"{key}.glb"
        paths[key].write_bytes(glb(**kwargs))
    return paths


# -- the reader ---------------------------------------------------------------------------
def test_reader_gives_the_camera_world_pose_and_intrinsics(files):
    view = read_gltf(files["scene"])
    camera = view.camera
    assert camera.kind == "perspective" and camera.name == "view"
    # The pose is rig · camera: rigid, so it must match to float64 round-off of the JSON.
    assert np.allclose(camera.pose, expected_camera_pose(), atol=1e-9)
    assert camera.yfov == pytest.approx(YFOV) and camera.aspect_ratio == pytest.approx(ASPECT)
    assert (camera.znear, camera.zfar) == (0.05, 50.0)


def test_reader_gives_the_lights_in_their_units(files):
    (point,) = read_gltf(files["scene"]).lights
    assert point.kind == "point" and point.intensity == 40.0 and point.range == 30.0
    assert point.color == (1.0, 0.9, 0.8)
    assert np.allclose(point.pose[:3, 3], POINT_AT)
    spot, directional = read_gltf(files["ortho"]).lights
    assert (spot.inner_cone, spot.outer_cone) == (0.2, 0.5) and spot.range is None
    # Turned -90° about x, the light's -z points down.
    assert np.allclose(-spot.pose[:3, 2], (0.0, -1.0, 0.0), atol=1e-12)
    assert directional.kind == "directional" and directional.intensity == 2.0
    assert read_gltf(files["dark"]).lights == []


def test_reader_reads_orthographic_cameras_and_files_without_one(files):
    camera = read_gltf(files["ortho"]).camera
    assert camera.kind == "orthographic" and (camera.xmag, camera.ymag) == (1.6, 1.2)
    assert read_gltf(files["bare"]).camera is None


def test_scale_in_a_camera_transform_is_dropped():
    document, binary = unpack_glb(glb(lights=()))
    rig = next(n for n in document["nodes"] if n.get("name") == "rig")
    rig["matrix"] = list((RIG @ np.diag([2.0, 2.0, 2.0, 1.0])).T.ravel())
    pose = read_gltf(pack_glb(document, binary)).camera.pose
    # Scale 2 moves the camera's position (its translation is scaled) but not its axes.
    assert np.allclose(pose[:3, :3], expected_camera_pose()[:3, :3], atol=1e-9)
    assert np.linalg.norm(pose[:3, 3] - RIG[:3, 3]) == pytest.approx(9.0)


def _broken(change) -> bytes:
    document, binary = unpack_glb(glb())
    change(document)
    return pack_glb(document, binary)


def _named(document: dict, name: str) -> dict:
    return next(node for node in document["nodes"] if node.get("name") == name)


def _cycle(document: dict):
    """The sphere's node becomes the rig's child and the rig the sphere's."""
    _named(document, "rig")["children"] = [0]
    document["nodes"][0]["children"] = [document["nodes"].index(_named(document, "rig"))]


@pytest.mark.parametrize("data, words", [
    (b"glTF\x01\x00\x00\x00\x14\x00\x00\x00" + b"\0" * 8, "GLB version 1"),
    (glb()[:-8], "header says"),
    (b"PK\x03\x04 not a glTF", "not a glTF file"),
    (_broken(lambda d: _named(d, "camera").update(rotation=[0, 0, 0, 2])),
     "not a unit quaternion"),
    (_broken(lambda d: d["nodes"][-1]["extensions"]["KHR_lights_punctual"].update(light=5)),
     "is not the index of one of the 1 lights"),
    (_broken(lambda d: d["cameras"][0]["perspective"].update(zfar=0.01)),
     "must be greater than znear"),
    (_broken(lambda d: d["extensions"]["KHR_lights_punctual"]["lights"][0].update(
        type="area")), '"area" is not one of directional, point, spot'),
    (_broken(_cycle), "is reached twice"),
    (_broken(lambda d: d["asset"].update(version="1.0")), "is not glTF 2.x"),
])
def test_bad_files_give_one_line_naming_the_problem(data, words):
    with pytest.raises(MeshError) as caught:
        read_gltf(data, "bad.glb")
    message = str(caught.value)
    assert words in message and message.startswith("bad.glb: ") and "\n" not in message


# -- rendering ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def spot(renderer):
    from stylize.mesh import SpotNoiseRenderer

    with SpotNoiseRenderer(*SIZE, renderer=renderer, bake_size=256) as r:
        yield r


def equivalent_scene(lights: bool = True):
    """What the file describes, built with pyrender's classes from the test's own numbers."""
    from stylize.mesh.loading import import_pyrender

    pyrender = import_pyrender()
    scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=(0.1, 0.1, 0.1))
    sphere = trimesh.creation.icosphere(subdivisions=4)
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(*BASE_COLOR, 1.0))
    scene.add(pyrender.Mesh.from_trimesh(sphere, material=material), name="sphere")
    scene.add(pyrender.PerspectiveCamera(yfov=YFOV, znear=0.05, zfar=50.0, aspectRatio=ASPECT),
              pose=expected_camera_pose())
    if lights:
        pose = np.eye(4)
        pose[:3, 3] = POINT_AT
        scene.add(pyrender.PointLight(color=(1.0, 0.9, 0.8), intensity=40.0, range=30.0),
                  pose=pose)
    return scene


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_the_files_camera_sees_what_the_equivalent_pyrender_scene_sees(spot, files):
    ours, depth = spot.render(gltf_scene(files["scene"]))
    theirs, their_depth = spot.render(equivalent_scene())
    drawn = depth > 0
    assert 0.1 < drawn.mean() < 0.9  # the sphere is in view, not filling it
    assert iou(drawn, their_depth > 0) >= 0.99
    # Same triangles, camera and light: depth to float32 round-off (the file stores float32
    # positions; the equivalent scene float64 ones).
    assert np.median(np.abs(depth[drawn] - their_depth[drawn]) / their_depth[drawn]) <= 1e-5
    lum = ours.astype(float) @ (0.2126, 0.7152, 0.0722)
    their_lum = theirs.astype(float) @ (0.2126, 0.7152, 0.0722)
    # Lit by the same point light: the mean brightness of the sphere agrees to a few codes.
    assert abs(lum[drawn].mean() - their_lum[drawn].mean()) < 3.0


def test_the_material_colour_tints_the_albedo(spot, files):
    color, depth = spot.render(gltf_scene(files["scene"]), shade="albedo")
    drawn = depth > 0
    red, green, blue = (color[drawn][:, i].astype(float).mean() for i in range(3))
    # baseColorFactor (1, 0.25, 0.125) multiplies the noise's grey albedo in linear light:
    # green and blue are far darker than red (sRGB codes of 0.25 and 0.125 of it).
    assert red > 20 and green < 0.65 * red and blue < green


def test_a_scene_without_lights_is_lit_by_the_ambient_light_only(spot, files):
    from stylize.io.images import srgb_decode, srgb_encode

    scene = gltf_scene(files["dark"], ambient=(0.1, 0.1, 0.1))
    assert not scene.light_nodes
    lit, depth = spot.render(scene)
    albedo, _ = spot.render(scene, shade="albedo")
    drawn = depth > 0
    # lit = ambient · albedo in linear light (nothing else lights it); both are rounded to
    # 8-bit codes, so predicting lit from the rounded albedo is off by about one code.
    expected = np.round(255 * srgb_encode(0.1 * srgb_decode(albedo / 255.0)))
    assert np.abs(lit[drawn].astype(float) - expected[drawn]).max() <= 2
    assert lit[drawn].mean() < 0.6 * albedo[drawn].mean()


def test_a_file_without_a_camera_is_refused_by_gltf_scene(files):
    with pytest.raises(MeshError, match="bare.glb: the file has no camera"):
        gltf_scene(files["bare"])


# -- the command --------------------------------------------------------------------------
def stylize(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stylize", "mesh", *args],
                          capture_output=True, text=True, timeout=120)


def test_the_cli_uses_the_files_camera_and_lights(spot, files, tmp_path):
    from stylize.io.images import read_image, read_params

    out = tmp_path / "scene.exr"
    done = stylize(str(files["scene"]), "-o", str(out), "--size", f"{SIZE[0]}x{SIZE[1]}",
                   "--shade", "albedo")
    assert done.returncode == 0, done.stderr
    assert "scene.glb: using its perspective camera and its 1 light (point)" in done.stderr
    assert "file camera" in done.stderr
    image = read_image(out)
    alpha = image.pixels[..., image.channel_names.index("A")]
    _, depth = spot.render(equivalent_scene())
    # Seen through the file's camera, it covers what the equivalent scene's camera sees.
    assert iou(alpha > 0.5, depth > 0) >= 0.99
    # The output's settings leave the camera and light to the file, so a repeat uses them.
    assert {"camera", "light"}.isdisjoint(read_params(out)["mesh"])


def test_the_cli_tints_the_albedo_with_the_files_material(files, tmp_path):
    from stylize.io.images import read_image

    albedo = {}
    for key in ("scene", "white"):
        out = tmp_path / f"{key}.exr"
        done = stylize(str(files[key]), "-o", str(out), "--size", f"{SIZE[0]}x{SIZE[1]}",
                       "--shade", "albedo")
        assert done.returncode == 0, done.stderr
        image = read_image(out)
        albedo[key] = (image.pixels[..., :3], image.pixels[..., image.channel_names.index("A")])
    (red, alpha), (white, white_alpha) = albedo["scene"], albedo["white"]
    assert np.array_equal(alpha, white_alpha)
    covered = alpha >= 1.0
    assert covered.mean() > 0.1
    # Same file but for the material, same camera: the albedo is the noise's times
    # baseColorFactor in linear light, pixel by pixel (the factor as stored, in 8-bit codes).
    ratio = red[covered] / np.maximum(white[covered], 1e-6)
    factor = np.round(255 * np.array(BASE_COLOR)) / 255
    assert np.allclose(np.median(ratio, axis=0), factor, rtol=1e-4)
    assert (np.abs(ratio - factor) <= 1e-3 * factor).all(axis=1).mean() >= 0.99


@pytest.mark.parametrize("container", ["glb", "gltf"])
def test_a_primitive_without_a_material_keeps_its_uvs_and_takes_the_preset_alone(
        tmp_path, container):
    from stylize.mesh.scene import load_scene

    sphere = trimesh.creation.uv_sphere(count=(12, 16))
    sphere.visual = trimesh.visual.TextureVisuals(uv=sphere.vertices[:, :2] * 0.5 + 0.5)
    document, binary = unpack_glb(sphere.export(file_type="glb"))
    for key in ("materials", "textures", "images", "samplers"):
        document.pop(key, None)
    for primitive in document["meshes"][0]["primitives"]:
        primitive.pop("material", None)
        assert "TEXCOORD_0" in primitive["attributes"]
    if container == "glb":
        path = tmp_path / "bare.glb"
        path.write_bytes(pack_glb(document, binary))
    else:  # a .gltf text with its buffer in a file beside it
        (tmp_path / "bare.bin").write_bytes(binary)
        document["buffers"] = [{"byteLength": len(binary), "uri": "bare.bin"}]
        path = tmp_path / "bare.gltf"
        path.write_text(json.dumps(document))
    scene = load_scene(str(path))
    (draw,) = scene.draws
    # trimesh drops the UVs of a primitive without a material; the placeholder keeps them.
    assert draw.mesh.uv_source == "mesh"
    assert np.allclose(np.sort(draw.mesh.uvs[:, 0]), np.sort(sphere.visual.uv[:, 0]), atol=1e-6)
    # Nothing of the file's tints it: not pyrender's grey for uncoloured meshes either.
    assert (draw.tint, draw.roughness, draw.metallic, draw.base_color_texture) == (
        (1.0, 1.0, 1.0), None, 0.0, None)


def test_camera_flag_overrides_the_files_camera(files, tmp_path):
    out = tmp_path / "front.png"
    done = stylize(str(files["scene"]), "-o", str(out), "--size", "40x30", "--camera", "front")
    assert done.returncode == 0, done.stderr
    assert "its camera replaced by --camera" in done.stderr
    assert "using its 1 light (point)" in done.stderr


def test_the_default_size_takes_the_cameras_aspect(files, tmp_path):
    from stylize.io.images import read_image

    document, binary = unpack_glb(glb(lights=()))
    document["cameras"][0]["perspective"]["aspectRatio"] = 2.0
    path = tmp_path / "wide.glb"
    path.write_bytes(pack_glb(document, binary))
    out = tmp_path / "wide.png"
    done = stylize(str(path), "-o", str(out), "--quiet", "--filter", "none")
    assert done.returncode == 0, done.stderr
    assert read_image(out).pixels.shape[:2] == (320, 640)


def test_a_bad_glb_exits_2_with_one_line(files, tmp_path):
    path = tmp_path / "cut.glb"
    path.write_bytes(files["scene"].read_bytes()[:-100])
    done = stylize(str(path), "-o", str(tmp_path / "x.png"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "cut.glb: the GLB header says" in lines[0]


# -- the server ---------------------------------------------------------------------------
UPLOAD_LIMIT = 400_000


@pytest.fixture(scope="module")
def served():
    """A real server (uvicorn on a free port, its own render worker) with a small upload
    limit, as tests/test_server.py runs them."""
    from stylize.server import BackgroundServer, RenderWorker, ServerConfig, create_app

    config = ServerConfig(max_upload_bytes=UPLOAD_LIMIT, photo=None)
    with RenderWorker() as worker, BackgroundServer(create_app(config, worker=worker)) as s:
        yield s


def upload(server, data: bytes, filename: str = "scene.glb"):
    import httpx

    return httpx.post(server.url + "api/mesh", timeout=60,
                      files={"mesh": (filename, data, "model/gltf-binary")})


def mesh_frame(server, **message) -> tuple[dict, np.ndarray] | dict:
    """One mesh frame from the stream (header, RGB pixels), or the error message."""
    import cv2
    from websockets.sync.client import connect

    from stylize.server.stream import unpack_frame

    with connect(server.url.replace("http://", "ws://") + "ws") as ws:
        ws.send(json.dumps({"type": "mesh", "id": 1, "preset": "hive", "filters": ["none"],
                            "size": list(SIZE), **message}))
        reply = ws.recv(timeout=60)
    if isinstance(reply, str):
        return json.loads(reply)
    header, jpeg = unpack_frame(reply)
    return header, cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]


def test_upload_route_checks_keeps_and_describes_the_file(served, files):
    import hashlib

    import httpx

    data = files["scene"].read_bytes()
    first = upload(served, data)
    assert first.status_code == 200, first.text
    summary = first.json()
    assert summary["mesh"] == "upload:" + hashlib.sha256(data).hexdigest()[:32]
    # An icosphere of 4 subdivisions: 20 · 4⁴ triangles.
    assert summary | {"mesh": None} == {"mesh": None, "name": "scene.glb", "bytes": len(data),
                                        "triangles": 5120, "camera": "perspective",
                                        "lights": ["point"]}
    again = upload(served, data, "renamed.glb")
    assert again.json()["mesh"] == summary["mesh"]  # kept by content, not by name
    uploads = httpx.get(served.url + "healthz").json()["caches"]["uploads"]
    assert uploads["entries"] == 1 and uploads["hits"] >= 1


def test_an_uploaded_file_renders_through_its_camera(served, files, spot):
    name = upload(served, files["scene"].read_bytes()).json()["mesh"]
    header, pixels = mesh_frame(served, mesh=name, camera="file", shade="normals")
    assert header["camera"] == "file" and header["mesh"] == name
    _, depth = spot.render(equivalent_scene())
    # World normals stored as 0.5 + 0.5 n: some channel of a unit n is at least
    # 0.5 + 0.5/√3 ≈ 0.79 where the sphere is, the background is black; JPEG only blurs the
    # one-pixel rim, which the threshold halfway splits as coverage does.
    seen = pixels.max(axis=2) > 100
    assert iou(seen, depth > 0) >= 0.95
    header, orbit = mesh_frame(served, mesh=name, camera=[0, 0, 2.8], shade="normals")
    assert header["camera"] == "0,0,2.8"
    # The orbit is 2.8 bounding radii (the box's half diagonal, √3) from the centre with the
    # mesh pass's 40° field of view: the sphere is a disc of radius tan(asin(1/d)) / tan 20°
    # half-heights; the one-pixel rim, split halfway, moves the area by under 0.01.
    distance = 2.8 * math.sqrt(3.0)
    radius = SIZE[1] / 2 * math.tan(math.asin(1 / distance)) / math.tan(math.radians(20.0))
    disc = math.pi * radius ** 2 / (SIZE[0] * SIZE[1])
    assert abs((orbit.max(axis=2) > 100).mean() - disc) < 0.015


@pytest.mark.parametrize("data, status, words", [
    (b"solid cube\nendsolid cube\n", 400, "cube.stl: not a GLB file"),
    (b"glTF\x02\x00\x00\x00\x10\x00\x00\x00abcd", 400, "cube.stl: not a GLB file (shorter"),
    (b"\0" * (UPLOAD_LIMIT + 1), 413, "over this server's limit"),
])
def test_bad_uploads_are_refused_with_one_clear_error(served, data, status, words):
    reply = upload(served, data, "cube.stl")
    assert reply.status_code == status
    assert words in reply.json()["error"]


def test_a_cut_glb_is_refused_and_the_stream_names_missing_uploads(served, files):
    reply = upload(served, files["scene"].read_bytes()[:-40])
    assert reply.status_code == 400 and "scene.glb: the GLB header says" in reply.json()["error"]
    gone = mesh_frame(served, mesh="upload:" + "0" * 32)
    assert gone["type"] == "error" and "upload the file again" in gone["error"]
    builtin = mesh_frame(served, mesh="sphere", camera="file")
    assert builtin["type"] == "error" and "needs an uploaded glTF mesh" in builtin["error"]
    bare = upload(served, files["bare"].read_bytes(), "bare.glb").json()
    assert bare["camera"] is None
    no_camera = mesh_frame(served, mesh=bare["mesh"], camera="file")
    assert "bare.glb has no camera" in no_camera["error"]
