"""Temporal coherence of live frames: the sample scene of samples/live_demo.py through
:class:`stylize.live.FramePostProcessor`, its strokes fixed to the screen, following the
scene's exact motion vectors, or drawn in its surfaces' uv.

    .venv/bin/python benchmarks/live_eval.py [--preset stipple,hatching] [--size 480x320]
        [--frames 24] [--step 0.1]

The scene program renders each frame once (colour, normals, depth, motion vectors, uv); the
three post-processors stylize it in turn, so that other jobs on the machine slow all three
alike. For each it prints the warping error E (Lai et al. 2018, :mod:`stylize.video.synthetic`)
with the exact motion vectors as the flow, over the pixels seen in both frames (the point's
distance in the frame before, which the scene writes beside its motion vector, matches the
depth buffer there to 1 %), in 1/255 of the sRGB-encoded range; the mean time per frame
after the first of ``process`` (the mean, not the median: frames in a fade evaluate both
layers) (GPU work included: ``ctx.finish``), and of the scene's own
pass; and how many times the advected layers were renewed. ``floor`` is E of strokes that
move exactly by a fraction of a pixel (:func:`resampling_floor`): what resampling the frame
before at fractional motion puts under E whatever the strokes do; ``input``, E of the
scene's own frames.

Every E is given twice, both by :func:`stylize.video.synthetic.warping_error`: with the
metric's bilinear resampling of the frame before (the columns ``E``) and with bicubic
resampling (``E°``, ``cv2.INTER_CUBIC``), for every method and the floor alike. A stroke
about a pixel wide, moved by a fraction of a pixel, is smeared by bilinear
resampling far more than by bicubic, so ``E°`` shows more of what the strokes do and less of
the resampler. The time of the motion-vector frames is also split into those that evaluate
one layer and those in a fade (two layers), each against the screen-fixed time of the same
frames, with the share of the latter. ``stretch`` is how far the strokes drawn with motion
vectors are distorted: per frame, the 90th percentile over the pixels seen in both frames of
max |log σ| of each layer's map against the screen grid (:func:`stylize.video.coherent.stretch`,
the quantity the renewal bounds), averaged over the layers with their blend weights, as a
factor; the mean and the largest over the frames.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "samples"))

from live_demo import FAR, NEAR, STROKES, Scene, stylize_frame  # noqa: E402

from stylize.engine import gl  # noqa: E402
from stylize.engine.model import parse_size  # noqa: E402
from stylize.engine.presets import load_preset  # noqa: E402
from stylize.engine.renderer import Renderer  # noqa: E402
from stylize.live.postprocess import FramePostProcessor  # noqa: E402
from stylize.video.coherent import stretch  # noqa: E402
from stylize.video.flow import sample_grid  # noqa: E402
from stylize.video.synthetic import warping_error  # noqa: E402

SEEN_BOTH = 0.01
"""Relative distance within which the depth buffer of the frame before shows the point."""


def distance(window_depth: np.ndarray) -> np.ndarray:
    """View distance of perspective depth-buffer values (the demo's NEAR, FAR)."""
    return NEAR * FAR / (FAR - window_depth * (FAR - NEAR))


def read(texture, channels: int | None = None) -> np.ndarray:
    width, height = texture.size
    dtype = "f4" if texture.dtype == "f4" else None
    values = np.frombuffer(texture.read(), np.float32 if dtype else np.float32)
    values = values.reshape(height, width, -1)
    return values[..., :channels].copy() if channels else values.copy()


def seen_both(motion: np.ndarray, depth_before: np.ndarray) -> np.ndarray:
    """Pixels whose point (its distance one frame earlier in ``motion[..., 2]``) is what the
    frame before's depth buffer shows at x + m, inside that frame."""
    flow = np.ascontiguousarray(motion[..., :2])
    map_x, map_y = sample_grid(flow)
    height, width = depth_before.shape
    inside = (map_x >= 0) & (map_x <= width - 1) & (map_y >= 0) & (map_y <= height - 1)
    shown = cv2.remap(distance(depth_before).astype(np.float32), map_x, map_y,
                      cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    expected = distance(motion[..., 2])
    return inside & (np.abs(shown - expected) <= SEEN_BOTH * expected)


SHIFT = (0.4, 0.3)
"""Sub-pixel shift of the resampling floor, pixels: about the demo's motion per frame."""


def errors(outputs, flows, masks) -> tuple[float, float]:
    """(E, E°) in 1/255: bilinear and bicubic resampling of the frame before."""
    return (warping_error(outputs, flows, masks) * 255,
            warping_error(outputs, flows, masks, cv2.INTER_CUBIC) * 255)


def resampling_floor(ctx, renderer, preset, scene: Scene, size) -> tuple[float, float]:
    """E (1/255) of strokes that move exactly: the scene's current frame stylized through a
    uv of the screen grid, then through that uv shifted by SHIFT pixels (the strokes move by
    SHIFT, the frame and its control maps stay). What remains is the metric's resampling of
    the frame before at that fractional motion, which no method escapes where the scene moves
    by about as much (it moves by less in places, the sky not at all); (E, E°)."""
    from stylize.video.coherent import screen_coords

    width, height = size
    outputs = []
    with FramePostProcessor(renderer, preset, size, depth_range=(NEAR, FAR)) as post, \
            renderer.resources() as scope:
        for shift in ((0.0, 0.0), SHIFT):
            uv = scope.texture(size, 2, screen_coords(size) - np.float32(shift) / height)
            post.process(scene.color, depth_texture=scene.depth, normal_texture=scene.normal,
                         uv_texture=uv)
            ctx.finish()
            outputs.append(read(post.output_texture, 3))
    flow = np.full((height, width, 2), [-SHIFT[0], -SHIFT[1]], np.float32)
    seen = np.zeros((height, width), bool)
    seen[1:, 1:] = True  # x - SHIFT lies inside the frame
    return errors(outputs, [flow, flow], [seen, seen])


def fade_weights(state: np.ndarray) -> tuple[float, float]:
    """The two layers' blend weights of a renewal state (its two texels, live_renew.frag;
    lib/advect.glsl's advect_fade_weights)."""
    s = 0.0
    if state[1] >= 0.0:
        s = (state[1] + 0.5) / state[5]
        s = s * s * (3.0 - 2.0 * s)
    return (1.0 - s, s) if state[0] < 0.5 else (s, 1.0 - s)


def drawn_stretch(post: FramePostProcessor, state: np.ndarray, seen: np.ndarray) -> float:
    """The blend-weighted 90th percentile of the advected layers' stretch (a factor)."""
    coords = read(post._coords[post._advected % 2])
    height = post.size[1]
    return math.exp(sum(w * stretch(coords[..., 2 * k:2 * k + 2], height, seen)
                        for k, w in enumerate(fade_weights(state)) if w > 0.0))


def evaluate(ctx, renderer, preset_name: str, size, frames: int, step: float) -> dict:
    preset = load_preset(preset_name)
    scene = Scene(ctx, size)
    posts = {s: FramePostProcessor(renderer, preset, size, depth_range=(NEAR, FAR))
             for s in STROKES}
    out = {s: [] for s in (*STROKES, "input")}
    spent = {s: [] for s in (*STROKES, "scene")}
    flows, masks = [], []
    depth_before = None
    renewals = 0
    fading = []
    stretches = []
    try:
        scene.render(0.0)
        floor = resampling_floor(ctx, renderer, preset, scene, size)
        for frame in range(frames):
            t0 = time.perf_counter()
            scene.render(frame * step)
            ctx.finish()
            spent["scene"].append(time.perf_counter() - t0)
            motion = read(scene.motion)
            depth = np.frombuffer(scene.depth.read(alignment=4), np.float32).reshape(
                size[1], size[0])
            flows.append(np.ascontiguousarray(motion[..., :2]))
            masks.append(seen_both(motion, depth_before) if depth_before is not None
                         else np.zeros(depth.shape, bool))
            depth_before = depth.copy()
            out["input"].append(read(scene.color, 3))
            for strokes in STROKES:
                t0 = time.perf_counter()
                stylize_frame(posts[strokes], scene, strokes, None)
                ctx.finish()
                spent[strokes].append(time.perf_counter() - t0)
                out[strokes].append(read(posts[strokes].output_texture, 3))
            state = np.frombuffer(posts["motion"]._states[posts["motion"]._advected % 2]
                                  .read(), np.float32)
            renewals += int(state[1] == 0.0)
            fading.append(bool(state[1] >= 0.0))
            if frame > 0:
                stretches.append(drawn_stretch(posts["motion"], state, masks[-1]))
    finally:
        for post in posts.values():
            post.release()
        scene.release()
    timed = list(zip(spent["motion"][1:], spent["screen"][1:], fading[1:], strict=True))
    return {
        "errors": {s: errors(out[s], flows, masks) for s in out},
        "times": {s: statistics.mean(v[1:]) for s, v in spent.items()},
        "seen": float(np.mean([m.mean() for m in masks[1:]])),
        "floor": floor,
        "renewals": renewals,
        # Mean time of the motion-vector frames with one layer (False) and in a fade (True),
        # and of the screen-fixed ones on the same frames.
        "layers": {kind: (statistics.mean([m for m, _, f in timed if f == kind] or [np.nan]),
                          statistics.mean([s for _, s, f in timed if f == kind] or [np.nan]))
                   for kind in (False, True)},
        "fade_share": float(np.mean([f for _, _, f in timed])),
        "stretch": (statistics.mean(stretches), max(stretches)),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="stipple,hatching")
    parser.add_argument("--size", default="480x320", help="the demo's default size")
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--step", type=float, default=0.1,
                        help="scene time per frame (the demo's: 0.1)")
    args = parser.parse_args(argv)
    size = parse_size(args.size)
    ctx = gl.create_context()
    try:
        with Renderer(ctx=ctx) as renderer:
            print(f"renderer: {renderer.info.get('renderer', '?')}; {size[0]}x{size[1]}, "
                  f"{args.frames} frames; E in 1/255, time per frame in ms")
            print("| preset | E floor | E input | E screen | E motion (ratio) | E uv (ratio) | "
                  "E° floor | E° screen | E° motion (ratio) | E° uv (ratio) | "
                  "ms screen | ms motion (ratio) | ms uv (ratio) | ms motion, one layer | "
                  "ms motion, fade | fade share | stretch mean, max | ms scene pass | renewals | "
                  "seen |")
            print("|---" * 20 + "|")
            for name in args.preset.split(","):
                r = evaluate(ctx, renderer, name, size, args.frames, args.step)
                e, t = r["errors"], r["times"]
                cells = [name]
                for k in (0, 1):  # bilinear, then bicubic
                    cells += [f"{r['floor'][k]:.2f}"]
                    if k == 0:
                        cells += [f"{e['input'][k]:.2f}"]
                    cells += [f"{e['screen'][k]:.2f}"] + [
                        f"{e[s][k]:.2f} ({e[s][k] / e['screen'][k]:.2f}x)"
                        for s in ("motion", "uv")]
                cells += [f"{t['screen'] * 1000:.0f}"] + [
                    f"{t[s] * 1000:.0f} ({t[s] / t['screen']:.2f}x)" for s in ("motion", "uv")]
                cells += [f"{r['layers'][kind][0] * 1000:.0f} "
                          f"({r['layers'][kind][0] / r['layers'][kind][1]:.2f}x)"
                          if np.isfinite(r["layers"][kind][0]) else "-" for kind in (False, True)]
                cells += [f"{r['fade_share']:.2f}",
                          "{:.2f}x, {:.2f}x".format(*r["stretch"]), f"{t['scene'] * 1000:.1f}",
                          str(r["renewals"]), f"{r['seen']:.2f}"]
                print("| " + " | ".join(cells) + " |", flush=True)
    finally:
        gl.collect(ctx)
        ctx.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
