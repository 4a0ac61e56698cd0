"""Build the standard photo evaluation set and run ``stylize evaluate photos`` on it.

    .venv/bin/python benchmarks/photo_eval.py [--photos build/eval-photos] [-o build/eval]
                                              [--size 512] [--preset A,B]

The set (written to ``--photos``, default build/eval-photos/, rebuilt on every run):

- the four bundled photographs of samples/photos/, unchanged: astronaut, chelsea, coffee,
  rocket;
- three pictures from scikit-image's ``skimage.data``: ``camera`` (grey, mid-key, fine
  detail), ``immunohistochemistry`` as ``ihc`` (low contrast, pale) and
  ``hubble_deep_field`` as ``hubble`` (low key: small bright spots on black);
- chelsea and coffee (the cat's mid-tone fur, the cup's white china and black coffee) made
  high key and low contrast, each curve applied to the sRGB-encoded channels v in 0..1:

  - ``*-highkey``: v' = 0.3 + 0.7 (1 - (1 - v)^2), shadows lifted to 0.3 (77 of 255) and the
    mid-tones pushed up, so the mean grey comes out bright (182 of 255 for coffee, 201 for
    chelsea, against 103 and 119);
  - ``*-lowcontrast``: v' = 0.5 + 0.3 (v - 0.5), every tone squeezed toward mid-grey
    (from 89 to 166 of 255).

Then ``stylize evaluate photos`` writes its sheets and tables to ``-o`` (default build/eval/),
with the goals tone error <= 15, SSIM >= 0.8 and faint >= 0.45 marked, and G'MIC's filters
beside the presets when the ``gmic`` program is installed
(samples/photo/make_gmic_comparison.py then draws the side-by-side sheets). scikit-image
must be installed (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = ROOT / "samples" / "photos"
FROM_SKIMAGE = {"camera": "camera", "ihc": "immunohistochemistry",
                "hubble": "hubble_deep_field"}
VARIED = ("chelsea", "coffee")


def high_key(v):
    return 0.3 + 0.7 * (1.0 - (1.0 - v) ** 2)


def low_contrast(v):
    return 0.5 + 0.3 * (v - 0.5)


def build_set(folder: Path) -> list[Path]:
    """Write the evaluation set into ``folder`` (made if missing); the files written."""
    import numpy as np
    import skimage.data

    from stylize.io.images import read_image, srgb_decode, srgb_encode, write_image

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for source in sorted(BUNDLED.iterdir()):
        if source.suffix.lower() in (".png", ".jpg", ".jpeg"):
            written.append(Path(shutil.copy2(source, folder / source.name)))
    for name, loader in FROM_SKIMAGE.items():
        encoded = np.asarray(getattr(skimage.data, loader)(), dtype=np.float32) / 255.0
        written.append(write_image(folder / f"{name}.png", srgb_decode(encoded)))
    for stem in VARIED:
        (source,) = [p for p in BUNDLED.iterdir() if p.stem == stem]
        encoded = srgb_encode(read_image(source).rgb())
        for suffix, curve in (("highkey", high_key), ("lowcontrast", low_contrast)):
            target = folder / f"{stem}-{suffix}.png"
            written.append(write_image(target, srgb_decode(curve(encoded))))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Build the standard photo evaluation set and measure every photo preset "
                    "on it (stylize evaluate photos).")
    parser.add_argument("--photos", default=str(ROOT / "build" / "eval-photos"),
                        help="folder for the evaluation set (default build/eval-photos)")
    parser.add_argument("-o", "--output", default=str(ROOT / "build" / "eval"),
                        help="folder for the results (default build/eval)")
    parser.add_argument("--size", default="512", help="longer side (default 512)")
    parser.add_argument("--preset", help="photo presets, comma-separated (default: all)")
    parser.add_argument("--goal-tone", default="15", help="tone error goal (default 15)")
    parser.add_argument("--goal-ssim", default="0.8", help="SSIM goal (default 0.8)")
    parser.add_argument("--goal-faint", default="0.45",
                        help="faint-structure goal (default 0.45)")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        import skimage.data  # noqa: F401
    except ImportError:
        print("photo_eval.py: scikit-image is missing; the set needs its camera, "
              "immunohistochemistry and hubble_deep_field pictures. Install it with "
              "`pip install -e '.[bench]'` (or `pip install scikit-image`).", file=sys.stderr)
        return 2

    sys.path.insert(0, str(ROOT))
    from stylize.cli.command_line import main as stylize

    start = time.perf_counter()
    photos = build_set(Path(args.photos))
    print(f"built {len(photos)} photos in {args.photos}", file=sys.stderr)
    command = ["evaluate", "photos", args.photos, "-o", args.output, "--size", args.size,
               "--goal-tone", args.goal_tone, "--goal-ssim", args.goal_ssim,
               "--goal-faint", args.goal_faint]
    if args.preset:
        command += ["--preset", args.preset]
    if args.quiet:
        command.append("--quiet")
    status = stylize(command)
    print(f"total {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
