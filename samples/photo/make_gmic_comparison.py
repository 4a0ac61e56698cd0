"""Side-by-side sheets of the photo presets and the G'MIC filters they are set against, from
a ``stylize evaluate photos`` run that had G'MIC (``benchmarks/photo_eval.py`` with the
``gmic`` program installed).

    .venv/bin/python benchmarks/photo_eval.py          # build/eval-photos -> build/eval
    .venv/bin/python samples/photo/make_gmic_comparison.py [--results build/eval]
        [--photos-dir build/eval-photos] [--photos astronaut,camera] [-o samples/photo/evaluation]

For each photo and G'MIC filter of :data:`SHEETS` (or every filter on each photo of
``--photos``), ``PHOTO-vs-gmic-FILTER.jpg``: the photo, the presets that filter is set
against and the filter, whole in the first row and, in the
second, the photo's most detailed region (``stylize.photo.evaluation_report.detail_window``,
outlined in the photo) magnified three times, pixel for pixel; each labelled with its tone
error, SSIM and time from results.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from stylize.io.images import read_image
from stylize.photo import evaluation as ev
from stylize.photo import evaluation_report as report
from stylize.photo.analysis import resize_map
from stylize.photo.jobs import output_size

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SHEETS = {
    "astronaut": ("gmic pencilbw", "gmic kuwahara", "gmic cartoon"),
    "camera": ("gmic pencilbw",),
    "coffee-highkey": ("gmic pencilbw",),
    "coffee": ("gmic kuwahara",),
}
"""The sheets written by default: photo -> the G'MIC filters to compare on it."""


def photo8(source: Path, size: str) -> np.ndarray:
    """The photo as the evaluation measured it: scaled to its size, 8-bit sRGB."""
    rgb = read_image(source).rgb()
    return ev.to_srgb8(resize_map(rgb, output_size((rgb.shape[1], rgb.shape[0]), size,
                                                   str(source))))


def detail(row: dict) -> str:
    metrics = row["metrics"]
    return f"tone {metrics['tone_error']:.1f}  SSIM {metrics['ssim']:.3f}  {row['seconds']:.2f}s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default=str(ROOT / "build" / "eval"),
                        help="the evaluation's output folder (default build/eval)")
    parser.add_argument("--photos-dir", default=str(ROOT / "build" / "eval-photos"),
                        help="the photos it evaluated (default build/eval-photos)")
    parser.add_argument("--photos", metavar="A,B",
                        help="photos to compare with every G'MIC filter, comma-separated "
                             f"(default: {', '.join(SHEETS)}, each with some of them)")
    parser.add_argument("-o", "--output", default=str(HERE / "evaluation"),
                        help="folder for the sheets (default samples/photo/evaluation)")
    parser.add_argument("--quality", type=int, default=75, help="JPEG quality (default 75)")
    args = parser.parse_args(argv)

    folder = Path(args.results)
    results = json.loads((folder / "results.json").read_text())
    if results.get("gmic") is None:
        print(f"{folder}/results.json has no G'MIC rows: run the evaluation with the gmic "
              "program installed", file=sys.stderr)
        return 2
    rows = {(row["photo"], row["method"]): row for row in results["rows"]}
    sources = {p.stem: p for p in Path(args.photos_dir).iterdir() if p.is_file()}
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    written = 0
    wanted = ({n.strip(): tuple(ev.GMIC_FILTERS) for n in args.photos.split(",") if n.strip()}
              if args.photos else SHEETS)
    for name, looks in wanted.items():
        if name not in sources:
            print(f"{name}: not in {args.photos_dir} (skipped)", file=sys.stderr)
            continue
        picture = photo8(sources[name], str(results["size"]))
        window = report.detail_window(picture, max(1, round(picture.shape[1] / report.ZOOM)))
        for look in looks:
            spec = ev.GMIC_FILTERS[look]
            methods = [m for m in (*spec.rivals, look) if (name, m) in rows]
            if look not in methods or len(methods) < 2:
                continue
            shown = []
            for method in methods:
                row = rows[(name, method)]
                result = ev.to_srgb8(read_image(folder / row["output"]).rgb())
                shown.append((method, result, detail(row)))
            sheet = report.comparison_sheet(picture, shown, name, window=window)
            target = out / f"{name}-vs-{look.replace(' ', '-')}.jpg"
            # The sheet is 8-bit sRGB already; OpenCV writes it as it is, at a quality that
            # keeps the files small (stylize's own writer always uses 95).
            if not cv2.imwrite(str(target), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, args.quality]):
                print(f"{target}: could not be written", file=sys.stderr)
                return 1
            written += 1
            print(f"wrote {target}", file=sys.stderr)
    print(f"{written} sheets", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
