"""Temporal coherence of ``stylize video``: warping error on synthetic clips of known motion,
time per frame, and the before/after strip of samples/video/.

    .venv/bin/python benchmarks/video_eval.py [--size 320x240] [--frames 12]
        [--preset painterly,stipple] [--time-size 640x360] [--time-frames 6]
        [--live-frames 16] [--strip samples/video/pan_strip.jpg] [--no-strip]

Clips (stylize.video.synthetic): samples/photos/astronaut.png seen through a camera that
stands still, pans by (3, 1) pixels a frame, zooms in by 1 % a frame or turns by half a degree
a frame. For each clip and preset it prints the warping error E (Lai et al. 2018) with the
clip's exact flow, in 1/255 of the sRGB-encoded range, of:

- ``auto``: ``--flow auto`` (DIS optical flow, advected layers);
- ``none``: ``--flow none`` (the strokes fixed to the screen);
- ``reseed``: ``--flow none`` with a new seed every frame (boiling);
- ``cv2``: OpenCV's edge-preserving ``cv2.stylization`` per frame (a filter, no strokes);
- ``input``: the clip itself (the floor that resampling the previous frame puts under E);

and the largest mean change between consecutive frames (the still clip's must be <= 2/255).
Then the time per frame of ``auto`` and ``none`` at ``--time-size`` (median of the frames
after the first, which pays for compiling shaders and measuring the tone curve), and live
frames (``FramePostProcessor``) on the pan clip: screen-fixed, with its exact motion vectors
and with a uv that slides with the picture, their warping error and time per frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from stylize.engine.model import parse_size  # noqa: E402
from stylize.engine.renderer import Renderer  # noqa: E402
from stylize.io.images import read_image, srgb_decode, srgb_encode  # noqa: E402
from stylize.photo import stylize_photo  # noqa: E402
from stylize.photo.evaluation_report import contact_sheet, labelled_tile  # noqa: E402
from stylize.photo.jobs import photo_preset  # noqa: E402
from stylize.video.coherent import CoherentStylizer  # noqa: E402
from stylize.video.flow import sample_grid  # noqa: E402
from stylize.video.synthetic import MOTIONS, synthetic_clip, warping_error  # noqa: E402

SOURCE = ROOT / "samples" / "photos" / "astronaut.png"


def opencv_stylized(frame: np.ndarray) -> np.ndarray:
    bgr = np.round(srgb_encode(frame[..., ::-1]) * 255).astype(np.uint8)
    out = cv2.stylization(bgr, sigma_s=60, sigma_r=0.45)
    return srgb_decode(out[..., ::-1].astype(np.float32) / 255.0)


def largest_change(outputs: list[np.ndarray]) -> float:
    encoded = [srgb_encode(o) for o in outputs]
    return max(float(np.mean(np.abs(b - a))) for a, b in zip(encoded, encoded[1:],
                                                              strict=False))


def run_methods(renderer, preset, frames):
    out = {"input": frames}
    with CoherentStylizer(renderer, preset, (frames[0].shape[1], frames[0].shape[0])) as c:
        out["auto"] = [c.stylize(f) for f in frames]
    out["none"] = [stylize_photo(renderer, f, preset) for f in frames]
    out["reseed"] = [stylize_photo(renderer, f, dataclasses.replace(preset, seed=preset.seed
                                                                    + 7919 * i))
                     for i, f in enumerate(frames)]
    out["cv2"] = [opencv_stylized(f) for f in frames]
    return out


def timing(renderer, preset, frames) -> dict[str, float]:
    """Median seconds per frame of auto and none, frame by frame in turn (so that other
    jobs on the machine slow both alike), the first frame left out."""
    size = (frames[0].shape[1], frames[0].shape[0])
    spent = {"auto": [], "none": []}
    with CoherentStylizer(renderer, preset, size) as c:
        for f in frames:
            t0 = time.perf_counter()
            c.stylize(f)
            t1 = time.perf_counter()
            stylize_photo(renderer, f, preset)
            t2 = time.perf_counter()
            spent["auto"].append(t1 - t0)
            spent["none"].append(t2 - t1)
    return {name: statistics.median(values[1:]) for name, values in spent.items()}


def live_report(renderer, preset, source, size, count):
    """The pan clip through three FramePostProcessors, frame by frame in turn (so that other
    jobs on the machine slow all three alike): screen-fixed, with the exact motion vectors,
    and with the surface's uv; warping error and median time per frame after the first
    (each frame read back, so the GPU's work is included)."""
    from stylize.live.postprocess import FramePostProcessor
    from stylize.video.coherent import screen_coords

    frames, flows, masks = synthetic_clip(source, size, count, MOTIONS["pan"])
    pan = np.float32(MOTIONS["pan"].pan) / np.float32(size[1])
    width, height = size
    kinds = ("fixed", "motion", "uv")
    out = {k: [] for k in kinds}
    spent = {k: [] for k in kinds}
    with renderer.resources() as scope:
        posts = {k: FramePostProcessor(renderer, preset, size) for k in kinds}
        try:
            for t, frame in enumerate(frames):
                rgba = np.dstack([frame, np.ones((height, width, 1), np.float32)])
                color = scope.texture(size, 4, rgba.astype(np.float32))
                extra = {
                    "fixed": {},
                    "motion": {"motion_texture": scope.texture(
                        size, 2, np.ascontiguousarray(flows[t]))},
                    "uv": {"uv_texture": scope.texture(
                        size, 2, np.ascontiguousarray(screen_coords(size) - np.float32(t) * pan))},
                }
                for kind in kinds:
                    t0 = time.perf_counter()
                    posts[kind].process(color, **extra[kind])
                    pixels = np.frombuffer(posts[kind].output_texture.read(), np.float32)
                    spent[kind].append(time.perf_counter() - t0)
                    out[kind].append(pixels.reshape(height, width, 4)[..., :3].copy())
                for texture in (color, *(v for e in extra.values() for v in e.values())):
                    scope.release_object(texture)
        finally:
            for post in posts.values():
                post.release()
    errors = {k: warping_error(out[k], flows, masks) * 255 for k in kinds}
    times = {k: statistics.median(spent[k][1:]) for k in kinds}
    print(f"live, pan, {width}x{height}: E screen-fixed {errors['fixed']:.2f}, motion vectors "
          f"{errors['motion']:.2f} ({errors['motion'] / errors['fixed']:.2f}x), surface uv "
          f"{errors['uv']:.2f} ({errors['uv'] / errors['fixed']:.2f}x); time per frame "
          f"{times['fixed'] * 1000:.0f} ms, {times['motion'] * 1000:.0f} ms "
          f"({times['motion'] / times['fixed']:.2f}x), {times['uv'] * 1000:.0f} ms "
          f"({times['uv'] / times['fixed']:.2f}x)", flush=True)


def error_map(outputs, flows, masks, t):
    now = srgb_encode(outputs[t])
    carried = cv2.remap(srgb_encode(outputs[t - 1]), *sample_grid(flows[t]), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
    error = np.abs(now - carried).mean(axis=2) * masks[t]
    # Shown 4x brighter, in red: error 1/4 of the range is full red.
    heat = np.clip(4.0 * error, 0.0, 1.0)
    return srgb_decode(np.dstack([heat, 0.15 * heat, 0.15 * heat]))


def rgb8(linear: np.ndarray) -> np.ndarray:
    return np.round(np.clip(srgb_encode(linear), 0.0, 1.0) * 255.0).astype(np.uint8)


def strip(path: Path, renderer, preset, source, size, count=4, step=3):
    """Frames of the pan clip in columns; in rows the input, ``--flow none`` and its warping
    error, ``--flow auto`` and its warping error, each tile labelled (what it is, the frame,
    the pair's E) as the photo evaluation's sheets are."""
    frames, flows, masks = synthetic_clip(source, size, 1 + step * count, MOTIONS["pan"])
    with CoherentStylizer(renderer, preset, size) as c:
        auto = [c.stylize(f) for f in frames]
    none = [stylize_photo(renderer, f, preset) for f in frames]
    picks = [step * (i + 1) for i in range(count)]
    rows = [("input", frames, False), ("--flow none", none, False),
            ("--flow none: error x4", none, True), ("--flow auto", auto, False),
            ("--flow auto: error x4", auto, True)]
    tiles = []
    for title, outputs, error in rows:
        for t in picks:
            if error:
                pair = warping_error(outputs[t - 1 : t + 1], flows[t - 1 : t + 1],
                                     masks[t - 1 : t + 1])
                picture, detail = (error_map(outputs, flows, masks, t),
                                   f"frames {t - 1}-{t}: E {pair * 255:.1f}/255")
            else:
                picture, detail = outputs[t], f"frame {t}"
            tiles.append(labelled_tile(rgb8(picture), title, detail))
    sheet = contact_sheet(tiles, columns=count)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR),
                       [cv2.IMWRITE_JPEG_QUALITY, 90]):
        raise OSError(f"could not write {path}")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--preset", default="painterly,stipple")
    parser.add_argument("--time-size", default="640x360")
    parser.add_argument("--time-frames", type=int, default=6)
    parser.add_argument("--live-frames", type=int, default=16)
    parser.add_argument("--strip", default=str(ROOT / "samples" / "video" / "pan_strip.jpg"))
    parser.add_argument("--no-strip", action="store_true")
    args = parser.parse_args(argv)
    size = parse_size(args.size)
    time_size = parse_size(args.time_size)
    source = read_image(SOURCE).rgb()
    methods = ("auto", "none", "reseed", "cv2", "input")
    with Renderer() as renderer:
        print(f"renderer: {renderer.info.get('renderer', '?')}")
        for name in args.preset.split(","):
            preset = photo_preset(name)
            print(f"\n{name}, {size[0]}x{size[1]}, {args.frames} frames; E in 1/255 "
                  f"(auto/none: ratio); largest frame-to-frame change in 1/255")
            print("| clip | " + " | ".join(methods) + " | auto/none | change auto |")
            print("|---" * (len(methods) + 3) + "|")
            for clip_name in ("still", "pan", "zoom", "rotate"):
                frames, flows, masks = synthetic_clip(source, size, args.frames,
                                                      MOTIONS[clip_name])
                outputs = run_methods(renderer, preset, frames)
                errors = {m: warping_error(outputs[m], flows, masks) * 255 for m in methods}
                ratio = errors["auto"] / errors["none"] if errors["none"] > 1e-9 else float("nan")
                cells = " | ".join(f"{errors[m]:.2f}" for m in methods)
                print(f"| {clip_name} | {cells} | {ratio:.2f} | "
                      f"{largest_change(outputs['auto']) * 255:.2f} |", flush=True)
            frames, _, _ = synthetic_clip(source, time_size, args.time_frames, MOTIONS["pan"])
            times = timing(renderer, preset, frames)
            print(f"time per frame at {time_size[0]}x{time_size[1]}: auto {times['auto']:.3f} s, "
                  f"none {times['none']:.3f} s, ratio {times['auto'] / times['none']:.2f}",
                  flush=True)
            live_report(renderer, preset, source, size, args.live_frames)
        if not args.no_strip:
            preset = photo_preset(args.preset.split(",")[0])
            print("strip:", strip(Path(args.strip), renderer, preset, source, (240, 180)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
