"""Scaling of ``--ray`` on this machine's local cluster: a photo folder and a clip, local
against one and two workers, with the outputs compared to the local run's byte for byte, and
for the clip the warping error across the chunk seams against inside the chunks.

    .venv/bin/python benchmarks/cluster_eval.py [--photos 40] [--photo-size 256]
        [--photo-preset painterly] [--frames 120] [--size 160x120] [--preset stipple]
        [--workers 1,2] [--repeat 1] [--skip-photos]

One Ray cluster (this machine's cores) is started here and joined by every command through
RAY_ADDRESS, so the numbers leave out its start (2.5-3.6 s, README). Photos are crops of
samples/photos; the clip is a synthetic pan of (3, 1) pixels a frame (stylize.video.synthetic,
exact flow known), written as PNG frames. For each run it prints the wall time of the whole
command, the rate after the workers started (from the command's summary line), and how many
outputs are byte for byte the local run's; for the clip, the largest difference in 8-bit
levels of the others and the fraction of values that differ, then the warping error E
(1/255 of sRGB) of each seam pair and of the pairs inside the chunks, and the time to track a
frame without rendering it against stylizing it (the chunk plan's TRACKING_COST).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def command(kind: str, *args, env=None) -> tuple[float, str]:
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "stylize", kind, *map(str, args)],
                            capture_output=True, text=True, env=env, cwd=ROOT)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(f"{kind} {' '.join(map(str, args))} failed:\n{result.stderr}")
    return seconds, result.stderr


def rate(stderr: str) -> str:
    match = re.search(r"([\d.]+) (images|frames)/s", stderr)
    starting = re.search(r"([\d.]+) s of it starting", stderr)
    return (f"{match.group(1)} {match.group(2)}/s after {starting.group(1)} s starting"
            if match else "-")


def files(folder: Path) -> dict[str, Path]:
    return {p.name: p for p in sorted(folder.iterdir()) if not p.name.startswith(".")}


def make_photos(folder: Path, count: int, size: int) -> None:
    import cv2

    from stylize.io.images import read_image, write_image

    folder.mkdir()
    sources = [read_image(p).rgb() for p in sorted((ROOT / "samples" / "photos").glob("*.png"))]
    rng = np.random.default_rng(1)
    for index in range(count):
        image = sources[index % len(sources)]
        height, width = image.shape[:2]
        side = int(min(height, width) * rng.uniform(0.5, 0.9))
        y, x = rng.integers(0, height - side + 1), rng.integers(0, width - side + 1)
        crop = cv2.resize(image[y : y + side, x : x + side], (size, size * 3 // 4),
                          interpolation=cv2.INTER_AREA)
        write_image(folder / f"p{index:02d}.png", crop)


def photos(args, work: Path, env) -> None:
    inputs = work / "photos"
    make_photos(inputs, args.photos, args.photo_size)
    flags = ["--preset", args.photo_preset, "--quiet"]
    print(f"\n{args.photos} photos of {args.photo_size} px, --preset {args.photo_preset}")
    for repeat in range(args.repeat):
        seconds, _ = command("photo", inputs, "-o", work / "local", *flags, "--overwrite")
        reference = files(work / "local")
        print(f"  local: {seconds:.1f} s")
        for workers in args.workers:
            out = work / f"ray{workers}-{repeat}"
            seconds, stderr = command("photo", inputs, "-o", out, "--preset",
                                      args.photo_preset, "--ray", "--workers", workers,
                                      env=env)
            got = files(out)
            same = sum(got.get(n) is not None and got[n].read_bytes() == p.read_bytes()
                       for n, p in reference.items())
            print(f"  --workers {workers}: {seconds:.1f} s, {rate(stderr)}; "
                  f"{same} of {len(reference)} byte for byte the local run's")


def clip(args, work: Path, env) -> None:
    from stylize.cluster.pool import MANIFEST_NAME
    from stylize.io.images import read_image, srgb_encode, write_image
    from stylize.video.synthetic import MOTIONS, synthetic_clip, warping_error

    width, height = map(int, args.size.split("x"))
    source = read_image(ROOT / "samples" / "photos" / "astronaut.png").rgb()
    frames, flows, masks = synthetic_clip(source, (width, height), args.frames, MOTIONS["pan"])
    inputs = work / "clip"
    inputs.mkdir()
    for index, frame in enumerate(frames):
        write_image(inputs / f"f{index:04d}.png", frame)
    preset = ["--preset", args.preset] + (["--set", "frequency=60"]
                                          if args.preset == "stipple" else [])
    print(f"\n{args.frames} frames of {args.size} (pan), --preset {args.preset}")
    seconds, _ = command("video", inputs, "-o", work / "clip-local", *preset, "--quiet",
                         "--overwrite")
    print(f"  local: {seconds:.1f} s")
    reference = files(work / "clip-local")

    def levels(path: Path) -> np.ndarray:
        return np.round(srgb_encode(read_image(path).rgb()) * 255).astype(np.int32)

    for workers in args.workers:
        out = work / f"clip-ray{workers}"
        seconds, stderr = command("video", inputs, "-o", out, *preset, "--ray", "--workers",
                                  workers, "--overwrite", env=env)
        chunks = re.search(r"(\d+) chunks", stderr).group(1)
        got = files(out)
        same = sum(got[n].read_bytes() == p.read_bytes() for n, p in reference.items())
        deltas = [np.abs(levels(got[n]) - levels(p)) for n, p in reference.items()]
        print(f"  --workers {workers}: {seconds:.1f} s, {rate(stderr)}, {chunks} chunks; "
              f"{same} of {len(reference)} frames byte for byte the local run's; largest "
              f"difference {max(int(d.max()) for d in deltas)} levels, "
              f"{np.mean([np.mean(d > 0) for d in deltas]):.2e} of the values differ")
        records = [json.loads(line) for line in (out / MANIFEST_NAME).read_text().splitlines()]
        seams = sorted(r["first"] for r in records if r.get("chunk") and r["first"])
        outputs = [read_image(got[n]).rgb() for n in sorted(got)]
        local_outputs = [read_image(p).rgb() for p in reference.values()]

        def pair(images, t):
            return 255 * warping_error(images[t - 1 : t + 1], [None, flows[t]],
                                       [None, masks[t]])

        inside = [pair(outputs, t) for t in range(1, len(outputs)) if t not in seams]
        print(f"    E inside the chunks: mean {statistics.mean(inside):.3f}, sd "
              f"{statistics.pstdev(inside):.3f} (1/255); at the seams "
              + ", ".join(f"frame {t}: {pair(outputs, t):.3f} (local run there "
                          f"{pair(local_outputs, t):.3f})" for t in seams))
    seconds, _ = command("video", inputs, "-o", work / "clip-local.mp4", *preset, "--quiet",
                         "--overwrite")
    workers = max(args.workers)
    _, stderr = command("video", inputs, "-o", work / "clip-ray.mp4", *preset, "--ray",
                        "--workers", workers, "--overwrite", env=env)
    same = (work / "clip-local.mp4").read_bytes() == (work / "clip-ray.mp4").read_bytes()
    print(f"  mp4, --workers {workers}: {'byte for byte' if same else 'not'} the local file")
    tracking(frames, preset, (width, height))


def tracking(frames, preset_flags, size) -> None:
    from stylize.engine.presets import parse_assignment
    from stylize.engine.renderer import Renderer
    from stylize.photo.jobs import photo_preset
    from stylize.video.pipeline import ClipStylizer

    overrides = [parse_assignment(t) for t in preset_flags[3:4]]
    preset = photo_preset(preset_flags[1], overrides)
    count = min(len(frames), 24)
    with Renderer() as renderer, ClipStylizer(renderer, preset, size) as clip:
        clip.stylize(frames[0])  # shaders compiled, tone curve measured
        started = time.perf_counter()
        for frame in frames[1:count]:
            clip.skip(lambda frame=frame: frame)
        track = (time.perf_counter() - started) / (count - 1)
        started = time.perf_counter()
        for frame in frames[count : 2 * count]:
            clip.stylize(frame)
        render = (time.perf_counter() - started) / len(frames[count : 2 * count])
    print(f"  tracking a frame {1000 * track:.1f} ms, stylizing it {1000 * render:.1f} ms: "
          f"ratio {track / render:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=40)
    parser.add_argument("--photo-size", type=int, default=256)
    parser.add_argument("--photo-preset", default="painterly")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", default="160x120")
    parser.add_argument("--preset", default="stipple")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--skip-photos", action="store_true")
    args = parser.parse_args()
    args.workers = [int(w) for w in args.workers.split(",")]
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, logging_level=logging.WARNING,
             log_to_driver=False, object_store_memory=256 * 2**20)
    env = dict(os.environ, RAY_ADDRESS=ray.get_runtime_context().gcs_address)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    try:
        with tempfile.TemporaryDirectory() as folder:
            work = Path(folder)
            if not args.skip_photos:
                photos(args, work, env)
            clip(args, work, env)
    finally:
        ray.shutdown()
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
