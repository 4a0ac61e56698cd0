"""Video: the advected noise pass, coherence on synthetic clips of known motion, and
``stylize video`` end to end (in subprocesses, as the photo command's tests).

Clips are 160x120 and a few frames long, with a cheap preset (stipple, one Gaussian)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from stylize.io.images import read_image, read_params, srgb_encode, write_image

ROOT = Path(__file__).resolve().parent.parent
SIZE = (160, 120)
FAST = ["--preset", "stipple", "--set", "frequency=60"]


@pytest.fixture(scope="module")
def source():
    return read_image(ROOT / "samples" / "photos" / "astronaut.png").rgb()


@pytest.fixture(scope="module")
def preset():
    from stylize.engine.presets import parse_assignment
    from stylize.photo.jobs import photo_preset

    return photo_preset("stipple", [parse_assignment("frequency=60")])


def clip(source, name: str, frames: int):
    from stylize.video.synthetic import MOTIONS, synthetic_clip

    return synthetic_clip(source, SIZE, frames, MOTIONS[name])


def coherent(renderer, preset, frames):
    from stylize.video.coherent import CoherentStylizer

    with CoherentStylizer(renderer, preset, SIZE) as stylizer:
        return [stylizer.stylize(frame) for frame in frames]


def screen_fixed(renderer, preset, frames, reseed: bool = False):
    from stylize.photo import stylize_photo

    return [stylize_photo(renderer, frame,
                          dataclasses.replace(preset, seed=preset.seed + 7 * i) if reseed
                          else preset)
            for i, frame in enumerate(frames)]


# -- the advected noise pass ---------------------------------------------------------------
def test_screen_grid_coordinates_give_the_photo_noise(renderer, preset):
    """At the screen grid's coordinates the advected pass is the photo's noise: the
    Jacobian from differences is the grid's own step up to float32 rounding (uv ~ 1, so
    ~1e-7 relative). The maps are uniform, where the advected pass's bilinear lookups and
    the photo's nearest texels agree."""
    from stylize.engine.control_maps import ControlMaps
    from stylize.video.coherent import screen_coords
    from stylize.video.noise import AdvectedNoisePass

    width, height = SIZE
    maps = ControlMaps(rotation=np.full((height, width), 0.4, np.float32),
                       color=np.full((height, width, 3), (0.9, 0.5, 0.2), np.float32))
    reference = renderer.render_texture(preset, size=SIZE, uv=(0, 0, width / height, 1),
                                        controls=maps)
    noise_pass = AdvectedNoisePass(renderer, SIZE)
    try:
        result = noise_pass.render(preset, screen_coords(SIZE), maps)
    finally:
        noise_pass.release()
    spread = float(np.ptp(reference.height))
    assert np.max(np.abs(result.height - reference.height)) < 1e-3 * spread
    assert np.max(np.abs(result.albedo - reference.albedo)) < 1e-3 * spread


def test_control_maps_are_read_through_the_coordinates(renderer, preset):
    """Coordinates shifted by 10 pixels with the maps shifted alike give the same noise
    shifted: the maps, which cover the screen, are read at each impulse's screen position
    (the map's local inverse), not at its noise position. Compared away from the edges,
    where the shifted maps wrap around."""
    from stylize.engine.control_maps import ControlMaps
    from stylize.video.coherent import screen_coords
    from stylize.video.noise import AdvectedNoisePass

    width, height = SIZE
    rng = np.random.default_rng(3)
    rotation = np.fromfunction(lambda y, x: 0.01 * x + 0.02 * y, (height, width))
    color = rng.random((height, width, 3))
    shift = 10
    noise_pass = AdvectedNoisePass(renderer, SIZE)
    try:
        base = noise_pass.render(preset, screen_coords(SIZE), ControlMaps(
            rotation=rotation.astype(np.float32), color=color.astype(np.float32)))
        moved = noise_pass.render(
            preset, screen_coords(SIZE) + np.float32(shift / height) * np.float32([1, 0]),
            ControlMaps(rotation=np.roll(rotation, -shift, axis=1).astype(np.float32),
                        color=np.roll(color, -shift, axis=1).astype(np.float32)))
    finally:
        noise_pass.release()
    margin = 2 * shift
    spread = float(np.ptp(base.height))
    difference = moved.height[:, margin:-margin] - base.height[:, margin + shift:-margin + shift]
    # float32 positions (~1e-6 cells) can move a nearest-texel rotation lookup across a texel
    # edge for the rare impulse sitting on it: a few pixels, not the field.
    assert np.mean(np.abs(difference) < 1e-3 * spread) > 0.99


def test_footprint_follows_the_coordinates_jacobian(renderer, preset):
    """Coordinates that shrink the picture 3x (a zoom out; under the pass's STEP_LIMIT of 4)
    must be filtered like a render of a 3x wider window: the footprint comes from the map's
    Jacobian, not from the screen."""
    from stylize.video.coherent import screen_coords
    from stylize.video.noise import AdvectedNoisePass

    width, height = SIZE
    factor = 3.0
    plain = dataclasses.replace(preset, extra={})
    reference = renderer.render_texture(plain, size=SIZE,
                                        uv=(0, 0, factor * width / height, factor))
    point = renderer.render_texture(plain, size=SIZE, filter="none",
                                    uv=(0, 0, factor * width / height, factor))
    noise_pass = AdvectedNoisePass(renderer, SIZE)
    try:
        result = noise_pass.render(plain, screen_coords(SIZE) * np.float32(factor))
    finally:
        noise_pass.release()
    error = np.mean(np.abs(result.height - reference.height))
    aliasing = np.mean(np.abs(point.height - reference.height))
    # The same footprint up to float32 differences: far below what point sampling leaves.
    assert error < 0.01 * aliasing, (error, aliasing)


def test_blend_keeps_mean_and_contrast(renderer, preset):
    """Two independent layers mixed half and half, with the variance correction, keep one
    layer's mean and standard deviation (Var(Σ wᵢ Dᵢ) = Σ wᵢ² Var D for independent
    deviations); without it the contrast would drop by sqrt(½). Tolerance: 5 %, the
    sampling error of a standard deviation over the ~5000 cells of the frame."""
    from stylize.video.coherent import blend, screen_coords
    from stylize.video.noise import AdvectedNoisePass

    plain = dataclasses.replace(preset, extra={})
    noise_pass = AdvectedNoisePass(renderer, SIZE)
    try:
        layers = [noise_pass.render(dataclasses.replace(plain, seed=seed), screen_coords(SIZE))
                  for seed in (11, 12)]
    finally:
        noise_pass.release()
    mixed = blend(layers, [0.5, 0.5])
    one = layers[0].height
    assert abs(mixed.height.mean() - one.mean()) < 0.05 * one.std()
    assert abs(mixed.height.std() / one.std() - 1.0) < 0.05
    naive = 0.5 * (layers[0].height + layers[1].height)
    assert naive.std() / one.std() < 0.8


# -- coherence on clips of known motion ----------------------------------------------------
def test_still_clip_stays_still(renderer, preset, source):
    """A still shot must give still frames: change from frame to frame <= 2/255."""
    frames, _, _ = clip(source, "still", 4)
    out = [srgb_encode(o) for o in coherent(renderer, preset, frames)]
    for before, now in zip(out, out[1:], strict=False):
        assert np.mean(np.abs(now - before)) <= 2.0 / 255.0


def test_pan_strokes_move_with_the_picture(renderer, preset, source):
    """Warping error with the exact flow: the strokes follow the pan (at most 0.35x the
    screen-fixed strokes' error, the goal of the design)."""
    from stylize.video.synthetic import warping_error

    frames, flows, masks = clip(source, "pan", 4)
    auto = warping_error(coherent(renderer, preset, frames), flows, masks)
    fixed = warping_error(screen_fixed(renderer, preset, frames), flows, masks)
    assert auto <= 0.35 * fixed, (auto, fixed)


def test_zoom_does_not_boil(renderer, preset, source):
    """On a zoom the coherent strokes change less than screen-fixed ones and far less than
    strokes re-seeded every frame (boiling). Zooms move by fractions of a pixel, so E keeps
    a floor from resampling the sharp dots: the bound against boiling is 0.5x, not 0.35x."""
    from stylize.video.synthetic import warping_error

    frames, flows, masks = clip(source, "zoom", 4)
    auto = warping_error(coherent(renderer, preset, frames), flows, masks)
    fixed = warping_error(screen_fixed(renderer, preset, frames), flows, masks)
    boiling = warping_error(screen_fixed(renderer, preset, frames, reseed=True), flows, masks)
    assert auto < fixed, (auto, fixed)
    assert auto <= 0.5 * boiling, (auto, boiling)


def test_renewal_fades_without_a_jump_in_tone(renderer, preset, source):
    """A fast zoom (8 % a frame, the exact flow given) stretches the strokes past the 1.5x
    limit within a few frames: a fresh layer fades in, and through the fade the frame keeps
    the mean and contrast a single layer gives (the screen-fixed stylization of the same
    frame). Tolerance 0.025 in luminance: two stroke patterns of one frame with different
    seeds differ by about 0.01 in mean and spread at 160x120."""
    from stylize.photo.analysis import luminance
    from stylize.video.coherent import CoherentStylizer
    from stylize.video.synthetic import Motion, synthetic_clip

    frames, flows, masks = synthetic_clip(source, SIZE, 12, Motion(zoom=1.08))
    with CoherentStylizer(renderer, preset, SIZE) as stylizer:
        out = [stylizer.stylize(f, (b, m)) for f, b, m in zip(frames, flows, masks,
                                                               strict=True)]
        assert stylizer.renewals >= 1
    fixed = screen_fixed(renderer, preset, frames)
    for ours, theirs in zip(out, fixed, strict=True):
        assert abs(luminance(ours).mean() - luminance(theirs).mean()) < 0.025
        assert abs(luminance(ours).std() - luminance(theirs).std()) < 0.025


# -- the command ---------------------------------------------------------------------------
def stylize(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stylize", "video", *map(str, args)],
                          capture_output=True, text=True, timeout=180)


def make_mp4(path: Path, frames: list[np.ndarray], rate: int = 25, audio: bool = True) -> Path:
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=Fraction(rate))
        stream.width, stream.height = frames[0].shape[1], frames[0].shape[0]
        stream.pix_fmt = "yuv420p"
        stream.bit_rate = 2_000_000
        sound = container.add_stream("aac", rate=44100) if audio else None
        for frame in frames:
            encoded = np.round(srgb_encode(frame) * 255).astype(np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(encoded, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
        if sound is not None:
            samples = 44100 * len(frames) // rate
            tone = (0.1 * np.sin(np.arange(samples) * 0.06)).astype(np.float32)[None]
            chunk = av.AudioFrame.from_ndarray(tone, format="flt", layout="mono")
            chunk.sample_rate = 44100
            chunk.pts = 0
            for packet in sound.encode(chunk):
                container.mux(packet)
            for packet in sound.encode():
                container.mux(packet)
    return path


def probe(path: Path) -> dict:
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        return {"frames": len(frames), "size": (stream.codec_context.width,
                                                 stream.codec_context.height),
                "rate": stream.average_rate, "audio": len(container.streams.audio),
                "pixels": frames}


def test_mp4_round_trip(tmp_path, source):
    from stylize.video.io import read_video_params

    frames, _, _ = clip(source, "pan", 5)
    movie = make_mp4(tmp_path / "in.mp4", frames)
    out = tmp_path / "out.mp4"
    done = stylize(movie, "-o", out, *FAST)
    assert done.returncode == 0, done.stderr
    got = probe(out)
    assert (got["frames"], got["size"], got["rate"]) == (5, SIZE, Fraction(25))
    assert got["audio"] == 1
    # Decodable pictures, not blank: stipple draws dark dots on light paper.
    assert np.ptp(got["pixels"][0]) > 100
    params = read_video_params(out)
    assert params["photo"]["source"]["video"]["flow"] == "auto"
    assert params["size"] == list(SIZE)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_folder_in_folder_out(tmp_path, source):
    frames, _, _ = clip(source, "pan", 3)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(frames):
        write_image(folder / f"shot_{i:03d}.png", frame)
    done = stylize(folder, "-o", tmp_path / "out", *FAST, "--flow", "none")
    assert done.returncode == 0, done.stderr
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["shot_000.png", "shot_001.png", "shot_002.png"]
    params = read_params(tmp_path / "out" / "shot_001.png")
    assert params["photo"]["source"] == {"input": "frames", "video": {
        "flow": "none", "fps": "24", "start": 0.0, "frame": 1}}
    # The stored parameters are a preset the command takes back.
    info = subprocess.run([sys.executable, "-m", "stylize", "info",
                           tmp_path / "out" / "shot_001.png"],
                          capture_output=True, text=True, timeout=60)
    (tmp_path / "p.json").write_text(info.stdout)
    again = stylize(folder, "-o", tmp_path / "again", "--preset", tmp_path / "p.json",
                    "--flow", "none", "--frames", "1")
    assert again.returncode == 0, again.stderr


def test_exr_sequence_stays_linear(tmp_path, source):
    """EXR in, EXR out: float, linear. The tone calibration keeps the picture's mean
    luminance (about 0.28 for this crop), which sRGB-encoded values would lift to ~0.5."""
    frames, _, _ = clip(source, "still", 3)
    (tmp_path / "in").mkdir()
    for i, frame in enumerate(frames):
        write_image(tmp_path / "in" / f"a.{i + 1:04d}.exr", frame, ["R", "G", "B"])
    done = stylize(tmp_path / "in" / "a.%04d.exr", "-o", tmp_path / "out" / "b.%04d.exr", *FAST)
    assert done.returncode == 0, done.stderr
    outputs = sorted((tmp_path / "out").iterdir())
    assert [p.name for p in outputs] == ["b.0001.exr", "b.0002.exr", "b.0003.exr"]
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(outputs[0]))
    assert spec.spec().format.basetype == oiio.FLOAT
    spec.close()
    result = read_image(outputs[0]).rgb()
    assert abs(result.mean() - frames[0].mean()) < 0.06


def test_resume_keeps_the_frames_already_written(tmp_path, source):
    frames, _, _ = clip(source, "pan", 3)
    (tmp_path / "in").mkdir()
    for i, frame in enumerate(frames):
        write_image(tmp_path / "in" / f"f{i}.png", frame)
    out = tmp_path / "out"
    assert stylize(tmp_path / "in", "-o", out, *FAST).returncode == 0
    kept = (out / "f0.png").stat().st_mtime_ns
    (out / "f2.png").unlink()
    done = stylize(tmp_path / "in", "-o", out, *FAST, "--resume")
    assert done.returncode == 0, done.stderr
    assert "2 already there" in done.stderr
    assert (out / "f2.png").is_file() and (out / "f0.png").stat().st_mtime_ns == kept


def one_error_line(done: subprocess.CompletedProcess) -> str:
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    return lines[0]


def test_truncated_video_exits_2(tmp_path, source):
    frames, _, _ = clip(source, "pan", 5)
    movie = make_mp4(tmp_path / "in.mp4", frames, audio=False)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(movie.read_bytes()[: movie.stat().st_size // 2])
    line = one_error_line(stylize(cut, "-o", tmp_path / "out.mp4", *FAST))
    assert "cut.mp4" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mp4", "in.mp4"]


def test_broken_frame_is_named(tmp_path, source):
    frames, _, _ = clip(source, "still", 3)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(frames):
        write_image(folder / f"f{i}.png", frame)
    (folder / "f1.png").write_bytes(b"not a picture")
    line = one_error_line(stylize(folder, "-o", tmp_path / "out", *FAST))
    assert "f1.png" in line
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_unwritable_output_exits_2(tmp_path, source):
    frames, _, _ = clip(source, "still", 2)
    movie = make_mp4(tmp_path / "in.mp4", frames, audio=False)
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    line = one_error_line(stylize(movie, "-o", blocker / "out.mp4", *FAST))
    assert "out.mp4" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "in.mp4"]


# -- live frames ---------------------------------------------------------------------------
def live_frames(renderer, preset, frames, motions=None, uvs=None):
    """Each frame through a FramePostProcessor, with the given per-frame motion or uv maps."""
    from stylize.live.postprocess import FramePostProcessor

    width, height = SIZE
    out = []
    with renderer.resources() as scope, FramePostProcessor(renderer, preset, SIZE) as post:
        for t, frame in enumerate(frames):
            rgba = np.dstack([frame, np.ones((height, width, 1), np.float32)])
            color = scope.texture(SIZE, 4, rgba.astype(np.float32))
            extra = {}
            if motions is not None:
                extra["motion_texture"] = scope.texture(SIZE, 2, np.ascontiguousarray(motions[t]))
            if uvs is not None:
                extra["uv_texture"] = scope.texture(SIZE, 2, np.ascontiguousarray(uvs[t]))
            post.process(color, **extra)
            pixels = np.frombuffer(post.output_texture.read(), np.float32).reshape(height, width, 4)
            out.append(pixels[..., :3].copy())
    return out


def test_live_strokes_follow_motion_vectors(renderer, preset, source):
    """A picture moving by known amounts, its exact motion vectors given: the strokes move
    with it (warping error at most 0.35x the screen-fixed strokes'); without them the
    processor draws as before, strokes fixed (a still frame gives identical frames)."""
    from stylize.video.synthetic import warping_error

    frames, flows, masks = clip(source, "pan", 5)
    moving = warping_error(live_frames(renderer, preset, frames, motions=flows), flows, masks)
    fixed = warping_error(live_frames(renderer, preset, frames), flows, masks)
    assert moving <= 0.35 * fixed, (moving, fixed)
    still = live_frames(renderer, preset, [frames[0]] * 2)
    assert np.array_equal(still[0], still[1])


def test_live_strokes_on_the_surface_uv(renderer, preset, source):
    """With the surface's own parameterization (a quad sliding with the picture) the strokes
    are drawn in it: the same bound as with motion vectors."""
    from stylize.video.coherent import screen_coords
    from stylize.video.synthetic import MOTIONS, warping_error

    frames, flows, masks = clip(source, "pan", 5)
    pan = np.float32(MOTIONS["pan"].pan) / np.float32(SIZE[1])
    uvs = [screen_coords(SIZE) - np.float32(t) * pan for t in range(len(frames))]
    on_surface = warping_error(live_frames(renderer, preset, frames, uvs=uvs), flows, masks)
    fixed = warping_error(live_frames(renderer, preset, frames), flows, masks)
    assert on_surface <= 0.35 * fixed, (on_surface, fixed)
