"""Time and peak memory of ``stylize photo`` on a large photograph, per photo preset, beside
OpenCV's two stylization filters on the same image. A benchmark: it prints and records
numbers.

    .venv/bin/python benchmarks/photo_memory.py [--megapixels 12] [--presets stipple,hatching]
        [--opencv] [--json photo_memory.json]
    .venv/bin/python benchmarks/photo_memory.py --profile [--megapixels 3] [--presets hatching]

The photograph is made procedurally (:func:`make_photo`): soft gradients, discs and bars
with edges at every angle, and fine noise, so that the analysis finds structure everywhere,
written as an 8-bit PNG of the given size (4:3). Each run is its own child process, which records
its own peak resident memory (``VmHWM``, see :data:`PEAK_CHILD`), so neither this process
nor another run counts in it.

``--profile`` runs the pipeline in this process under :mod:`tracemalloc` (numpy reports its
buffers to it) and prints, stage by stage, the memory the stage leaves held and the peak
during it: where the full-size float arrays are.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

OPENCV = {
    # cv2.stylization and cv2.pencilSketch with OpenCV's documented defaults, on the 8-bit
    # photo as read: the edge-preserving filters OpenCV ships for "painterly" looks.
    "cv2.stylization": "cv2.stylization(img, sigma_s=60, sigma_r=0.45)",
    "cv2.pencilSketch": "cv2.pencilSketch(img, sigma_s=60, sigma_r=0.07, shade_factor=0.02)",
}
OPENCV_CHILD = """
import sys, cv2
img = cv2.imread(sys.argv[1], cv2.IMREAD_COLOR)
out = {call}
out = out[1] if isinstance(out, tuple) else out
cv2.imwrite(sys.argv[2], out)
"""
PEAK_CHILD = """
import atexit, runpy, sys
def report(path=sys.argv[1]):
    with open("/proc/self/status") as status:
        peak = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
    with open(path, "w") as out:
        out.write(peak)
atexit.register(report)
code, sys.argv = sys.argv[2], sys.argv[2:]
if code == "-m":
    sys.argv = sys.argv[1:]
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
else:
    exec(compile(code, "<child>", "exec"), {"__name__": "__main__"})
"""
"""Runs ``-m MODULE ARGS`` or ``CODE ARGS`` and writes its own peak resident memory (VmHWM,
KiB) to the file named first. Not ``ru_maxrss``: Linux carries the parent's high-water mark
over fork and exec into the child's (a child of a 270 MiB pytest reports 270 MiB for
``pass``), while VmHWM is the new program's own memory."""


def photo_size(megapixels: float) -> tuple[int, int]:
    """(W, H) of a 4:3 photo of about ``megapixels`` (12 -> 4000x3000)."""
    height = round((megapixels * 1e6 * 3 / 4) ** 0.5)
    return round(height * 4 / 3), height


def make_photo(path: Path, size: tuple[int, int], seed: int = 0) -> Path:
    """A procedural photograph of ``size``: drawn at a quarter of the size, upsampled
    bilinearly, fine noise added band by band (so this process never holds the float image)."""
    from stylize.io.images import ImageWriter

    width, height = size
    small_w, small_h = max(1, width // 4), max(1, height // 4)
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:small_h, 0:small_w].astype(np.float32)
    base = np.dstack([0.2 + 0.6 * x / small_w, 0.3 + 0.4 * y / small_h,
                      0.5 + 0.3 * np.sin(x / 40.0) * np.cos(y / 55.0)]).astype(np.float32)
    for _ in range(40):
        cx, cy = rng.uniform(0, small_w), rng.uniform(0, small_h)
        radius = rng.uniform(0.02, 0.12) * small_h
        colour = rng.uniform(0.02, 0.95, 3).astype(np.float32)
        if rng.random() < 0.5:
            inside = (x - cx) ** 2 + (y - cy) ** 2 < radius ** 2
        else:  # a bar at a random angle
            angle = rng.uniform(0, np.pi)
            along = (x - cx) * np.cos(angle) + (y - cy) * np.sin(angle)
            across = -(x - cx) * np.sin(angle) + (y - cy) * np.cos(angle)
            inside = (np.abs(along) < 3 * radius) & (np.abs(across) < radius / 3)
        base[inside] = colour
    rows = max(1, (1 << 20) // width)
    with ImageWriter(path, size, 3, ["R", "G", "B"]) as writer:
        for y0 in range(0, height, rows):
            band_h = min(rows, height - y0)
            # Rows y0..y0+band_h of the upsampled image: the source rows that bilinear
            # interpolation reads, resized on their own (the sub-pixel offset kept).
            lo = max(0, int(y0 / 4) - 1)
            hi = min(small_h, int((y0 + band_h) / 4) + 2)
            ys = (np.arange(y0, y0 + band_h) + 0.5) / 4 - 0.5 - lo
            xs = (np.arange(width) + 0.5) / 4 - 0.5
            map_x, map_y = np.meshgrid(xs.astype(np.float32), ys.astype(np.float32))
            band = cv2.remap(base[lo:hi], map_x, map_y, cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
            band += rng.normal(0, 0.03, band.shape).astype(np.float32)
            writer.write(np.clip(band, 0.0, 1.0) ** 2.2)
    return path


def child_run(args: list[str]) -> dict:
    """Run ``args`` (``[python, "-m", module, ...]`` or ``[python, "-c", code, ...]``): its
    wall time, exit status and own peak resident memory, MiB (see :data:`PEAK_CHILD`)."""
    with tempfile.NamedTemporaryFile(prefix="peak-", suffix=".txt") as peak:
        python, flag, *rest = args
        wrapped = [python, "-c", PEAK_CHILD, peak.name] + (rest if flag == "-c" else [flag, *rest])
        start = time.perf_counter()
        done = subprocess.run(wrapped, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        seconds = time.perf_counter() - start
        text = Path(peak.name).read_text().strip()
    err = done.stderr.decode(errors="replace").strip()
    return {"seconds": round(seconds, 2), "peak_mib": round(int(text) / 1024) if text else -1,
            "status": done.returncode,
            "error": err.splitlines()[-1] if done.returncode and err else ""}


def measure(photo: Path, out: Path, presets: list[str], opencv: bool,
            extra: list[str]) -> list[dict]:
    width, height = map(int, photo_size_of(photo))
    megapixels = width * height / 1e6
    rows = []
    runs = [(name, [sys.executable, "-m", "stylize", "photo", str(photo), "-o", str(out),
                    "--preset", name, "--quiet", "--overwrite", *extra]) for name in presets]
    if opencv:
        runs += [(name, [sys.executable, "-c", OPENCV_CHILD.format(call=call), str(photo),
                         str(out)]) for name, call in OPENCV.items()]
    for name, args in runs:
        row = {"name": name, "size": f"{width}x{height}", **child_run(args)}
        row["s_per_mp"] = round(row["seconds"] / megapixels, 2)
        rows.append(row)
        print(f"{name:18s} {row['size']:>11s} {row['seconds']:8.1f} s "
              f"{row['s_per_mp']:6.2f} s/Mpx {row['peak_mib']:6d} MiB"
              + (f"  FAILED: {row['error']}" if row["status"] else ""), flush=True)
    return rows


def photo_size_of(path: Path) -> tuple[int, int]:
    from stylize.io.images import read_header

    spec = read_header(path)
    return spec.width, spec.height


def profile(photo: Path, out: Path, preset_name: str) -> list[tuple[str, float, float]]:
    """(stage, MiB held after it, MiB peak during it) of one run in this process."""
    import tracemalloc

    from stylize.engine.renderer import Renderer
    from stylize.photo import jobs, pipeline
    from stylize.photo.jobs import PhotoFile, photo_preset, stylize_photo_file

    stages: list[tuple[str, float, float]] = []

    def traced(name, module, attribute):
        original = getattr(module, attribute)

        def wrapper(*args, **kwargs):
            tracemalloc.reset_peak()
            result = original(*args, **kwargs)
            current, peak = tracemalloc.get_traced_memory()
            stages.append((name, current / 2**20, peak / 2**20))
            return result

        setattr(module, attribute, wrapper)
        return original

    from stylize.io import images

    patched = [(module, attribute, traced(name, module, attribute)) for name, module, attribute in (
        ("read (float32 RGB)", jobs, "read_image_quietly"),
        ("tone curve", pipeline, "tone_curve"),
        ("working image + analysis", pipeline, "PhotoAnalysis"),
        ("output photo + target tone", pipeline, "output_photo"),
        ("layers (canvas, renders)", pipeline, "render_layers"),
        ("ink fill and lines", pipeline, "finished"),
        ("write", images, "write_image"),
    )]
    preset = photo_preset(preset_name)
    try:
        with Renderer() as renderer:
            tracemalloc.start()
            stylize_photo_file(renderer, PhotoFile(photo, out), preset)
            tracemalloc.stop()
    finally:
        for module, attribute, original in patched:
            setattr(module, attribute, original)
    # Each stage resets the peak: the run's peak is the largest of theirs.
    stages.append(("whole run", float("nan"), max(peak for _, _, peak in stages)))
    return stages


def main(argv: list[str] | None = None) -> int:
    from stylize.engine.presets import photo_preset_names

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--megapixels", type=float, default=12.0)
    parser.add_argument("--presets",
                        help="comma-separated (default: every photo preset; \"\": none)")
    parser.add_argument("--opencv", action="store_true",
                        help="also cv2.stylization and cv2.pencilSketch")
    parser.add_argument("--profile", action="store_true",
                        help="memory by stage under tracemalloc, in this process")
    parser.add_argument("--photo", type=Path, help="use this photograph instead")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("extra", nargs="*", help="more `stylize photo` options, after --")
    args = parser.parse_args(argv)
    presets = (photo_preset_names() if args.presets is None
               else [name for name in args.presets.split(",") if name])
    with tempfile.TemporaryDirectory(prefix="photo-memory-") as folder:
        folder = Path(folder)
        photo = args.photo or make_photo(folder / "photo.png", photo_size(args.megapixels))
        out = folder / "out.png"
        if args.profile:
            for name in presets:
                print(f"{name} on {'x'.join(map(str, photo_size_of(photo)))}:")
                for stage, held, peak in profile(photo, out, name):
                    print(f"  {stage:28s} held {held:8.0f} MiB   peak {peak:8.0f} MiB")
            return 0
        rows = measure(photo, out, presets, args.opencv, args.extra)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 1 if any(row["status"] for row in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
