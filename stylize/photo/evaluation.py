"""How far a stylized photo strays from its photograph (``stylize evaluate photos``): tone
error and SSIM on blurred 8-bit greys, crushed shadows and dimmed highlights, the OpenCV
filters and (when its ``gmic`` program is installed) G'MIC's for comparison, time and memory
of a job, labelled contact sheets, side-by-side sheets with magnified crops, and the results
tables. Plain NumPy and OpenCV, no GPU.

Both pictures are compared as a viewer sees them from a little way off: 8-bit sRGB, grey by
``cv2.cvtColor(RGB2GRAY)``, blurred by a Gaussian of :data:`BLUR_SIGMA` pixels. The blur
takes the strokes, dots and paper grain out, so what is left is the picture's tone and its
large shapes, which a good stylization keeps.

- tone error: the mean absolute difference of the blurred greys, in grey levels (0-255);
- SSIM: the mean structural similarity index of the blurred greys (Wang, Bovik, Sheikh and
  Simoncelli 2004, "Image quality assessment: from error visibility to structural
  similarity"), Gaussian window sigma 1.5, C1 = (0.01 L)^2, C2 = (0.03 L)^2, L = 255; the
  same numbers as ``skimage.metrics.structural_similarity(gaussian_weights=True,
  sigma=1.5, use_sample_covariance=False, data_range=255)``;
- black lifted: of the photo's black pixels (blurred grey <= 10), the share whose result is
  lighter than 30: shadows turned grey;
- white dimmed: of the photo's white pixels (>= 245), the share whose result is darker than
  230: highlights washed grey.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..io.images import srgb_encode

BLUR_SIGMA = 4.0
"""Pixels; at 512 px this is about the size of a stroke of the coarser presets."""
SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
"""Window radius in sigmas, scikit-image's (and scipy's gaussian_filter's) choice."""
BLACK, BLACK_LIFTED = 10, 30
WHITE, WHITE_DIMMED = 245, 230
TILE_SIDE = 512
"""Longest side of a contact-sheet tile; the full-size results are written beside it."""
SHEET_COLUMNS = 4
"""The photo and the three OpenCV filters fill the first row, the presets the next ones, then
G'MIC's filters when they ran."""


# -- metrics ---------------------------------------------------------------------------------
def to_srgb8(linear: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear RGB -> 8-bit sRGB, as an 8-bit file would store it."""
    return np.round(srgb_encode(linear) * 255.0).astype(np.uint8)


def grey8(rgb8: np.ndarray) -> np.ndarray:
    """8-bit sRGB -> 8-bit grey (Rec. 601 weights, OpenCV's); a grey image as it is."""
    rgb8 = np.asarray(rgb8, dtype=np.uint8)
    if rgb8.ndim == 2:
        return rgb8
    if rgb8.shape[2] == 1:
        return rgb8[..., 0]
    return cv2.cvtColor(np.ascontiguousarray(rgb8[..., :3]), cv2.COLOR_RGB2GRAY)


def blurred(grey: np.ndarray, sigma: float = BLUR_SIGMA) -> np.ndarray:
    """A grey image blurred by a Gaussian of ``sigma`` pixels, float32 (no rounding back to
    8 bits, which would add a half-level of noise to the tone error)."""
    grey = np.asarray(grey, dtype=np.float32)
    if sigma <= 0:
        return grey.copy()
    return cv2.GaussianBlur(grey, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def tone_error(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two grey images, in their units."""
    return float(np.mean(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def ssim(a: np.ndarray, b: np.ndarray, sigma: float = SSIM_SIGMA,
         data_range: float = 255.0) -> float:
    """Mean SSIM of two grey images (Wang et al. 2004, Gaussian-weighted statistics,
    population covariances). As scikit-image does, the window's radius of border pixels,
    where the reflected statistics are made up, is left out of the mean (unless the image
    is too small to spare it)."""
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 2:
        raise ValueError(f"ssim needs two grey images of one shape, got {x.shape} and "
                         f"{y.shape}")
    radius = int(SSIM_TRUNCATE * sigma + 0.5)
    side = 2 * radius + 1

    def mean(z: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(z, (side, side), sigma, borderType=cv2.BORDER_REFLECT)

    mx, my = mean(x), mean(y)
    vx = mean(x * x) - mx * mx
    vy = mean(y * y) - my * my
    cxy = mean(x * y) - mx * my
    c1 = (0.01 * data_range) ** 2
    c2 = (0.03 * data_range) ** 2
    index = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    if min(index.shape) > 2 * radius:
        index = index[radius:-radius, radius:-radius]
    return float(index.mean())


@dataclass(frozen=True)
class Metrics:
    """How one result compares with its photo (see the module's docstring)."""

    tone_error: float
    ssim: float
    black_share: float
    """Share of the photo's pixels that are black."""
    black_lifted: float | None
    """Share of those that came out grey; None when the photo has none."""
    white_share: float
    white_dimmed: float | None

    def to_dict(self) -> dict:
        return asdict(self)


def photo_metrics(photo8: np.ndarray, result8: np.ndarray,
                  sigma: float = BLUR_SIGMA) -> Metrics:
    """Compare a result with its photo, both 8-bit sRGB (or grey) of one size."""
    if photo8.shape[:2] != result8.shape[:2]:
        raise ValueError(f"the photo is {photo8.shape[1]}x{photo8.shape[0]} and the result "
                         f"{result8.shape[1]}x{result8.shape[0]}")
    a = blurred(grey8(photo8), sigma)
    b = blurred(grey8(result8), sigma)
    black = a <= BLACK
    white = a >= WHITE
    return Metrics(
        tone_error=tone_error(a, b),
        ssim=ssim(a, b),
        black_share=float(black.mean()),
        black_lifted=float(np.mean(b[black] > BLACK_LIFTED)) if black.any() else None,
        white_share=float(white.mean()),
        white_dimmed=float(np.mean(b[white] < WHITE_DIMMED)) if white.any() else None,
    )


# -- what a job costs ------------------------------------------------------------------------
@dataclass(frozen=True)
class Cost:
    seconds: float
    """Wall time."""
    peak_bytes: int
    """tracemalloc's peak during the call, above what was traced when it started: Python
    objects and NumPy arrays (NumPy reports its buffers to tracemalloc); not OpenCV's own
    temporary buffers, nor GPU or driver memory."""


def measured(work: Callable[[], object]) -> tuple[object, Cost]:
    """``work()``, its wall time and peak traced memory. Tracing stays on when it already
    was (``python -X tracemalloc``); its overhead is small next to the arrays' work."""
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    baseline = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    start = time.perf_counter()
    try:
        value = work()
    finally:
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1] - baseline
        if not was_tracing:
            tracemalloc.stop()
    return value, Cost(seconds, max(0, peak))


# -- the OpenCV filters, for comparison ------------------------------------------------------
def _scale(rgb8: np.ndarray) -> float:
    """Their spatial parameters are OpenCV's defaults at 512 px, scaled with the picture so a
    filter looks the same at every --size."""
    return max(rgb8.shape[:2]) / 512


def _stylization(rgb8: np.ndarray) -> np.ndarray:
    bgr = cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR)
    sigma_s = float(np.clip(60 * _scale(rgb8), 1, 200))
    return cv2.cvtColor(cv2.stylization(bgr, sigma_s=sigma_s, sigma_r=0.45), cv2.COLOR_BGR2RGB)


def _pencil_sketch(rgb8: np.ndarray) -> np.ndarray:
    sigma_s = float(np.clip(60 * _scale(rgb8), 1, 200))
    grey, _colour = cv2.pencilSketch(cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR), sigma_s=sigma_s,
                                     sigma_r=0.07, shade_factor=0.02)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB)


def _oil_painting(rgb8: np.ndarray) -> np.ndarray:
    # A brush of 7 px at 512 px with grey levels in bins of 1: OpenCV's sample settings.
    bgr = cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR)
    brush = max(2, round(7 * _scale(rgb8)))
    return cv2.cvtColor(cv2.xphoto.oilPainting(bgr, brush, 1), cv2.COLOR_BGR2RGB)


OPENCV_FILTERS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "cv2.stylization": _stylization,
    "cv2.pencilSketch": _pencil_sketch,
    "cv2.xphoto.oilPainting": _oil_painting,
}
"""Name -> filter of (H, W, 3) 8-bit sRGB RGB to the same (the pencil sketch's grey result
repeated in the three channels)."""


# -- G'MIC's filters, for comparison when the gmic executable is installed --------------------
@dataclass(frozen=True)
class GmicFilter:
    """One G'MIC command line look and the presets it is set against."""

    command: str
    arguments: Callable[[float], str]
    """The picture's :func:`_scale` -> the command's arguments."""
    rivals: tuple[str, ...]
    """The bundled presets that aim at the same kind of picture."""

    def pipeline(self, rgb8: np.ndarray) -> list[str]:
        """G'MIC's commands for this picture (its size sets the spatial parameters)."""
        # G'MIC computes in float; the result is clamped and rounded to 8 bits before it is
        # written, so the PNG holds what the filter drew, not G'MIC's rescaled range.
        return [self.command, self.arguments(_scale(rgb8)), "cut", "0,255", "round"]


def _gmic_size(value: float, scale: float, least: float) -> str:
    return f"{max(least, value * scale):.3g}"


GMIC_FILTERS: dict[str, GmicFilter] = {
    # G'MIC's defaults (size 0.3 px of blur, amplitude 60 of sharpening): a grey drawing with
    # the photo's tones kept, G'MIC's black-and-white pencil.
    "gmic pencilbw": GmicFilter(
        "pencilbw", lambda s: f"{_gmic_size(0.3, s, 0.1)},60", ("hatching", "sketch")),
    # Kuwahara has no default size; 7 px at 512 px is the brush cv2.xphoto.oilPainting is
    # given above, a flat patch about a painterly stroke's width.
    "gmic kuwahara": GmicFilter(
        "kuwahara", lambda s: _gmic_size(7, s, 2), ("painterly",)),
    # G'MIC's defaults (smoothness 3, sharpening 150, edge threshold 20, line thickness 0.25,
    # colour boost 1.5, 8 levels a channel): flat colour areas with dark outlines, the nearest
    # G'MIC look to tiles or dots of flat colour.
    "gmic cartoon": GmicFilter(
        "cartoon", lambda s: f"{_gmic_size(3, s, 0.5)},150,20,0.25,1.5,8",
        ("mosaic", "pointillism")),
}
"""Name -> G'MIC command; its spatial parameters are given at 512 px and scaled with the
picture, as the OpenCV filters' are."""

GMIC_TIMEOUT_S = 300.0
"""A G'MIC run that takes longer is stopped and reported (about 1 s at 512 px here)."""


def gmic_executable() -> str | None:
    """The ``gmic`` command line program on PATH, or None (G'MIC is optional)."""
    return shutil.which("gmic")


def gmic_version(executable: str) -> str:
    """G'MIC's version as it prints it (``2.9.4``), or "unknown"."""
    try:
        done = subprocess.run([executable, "-v", "-", "echo_stdout", "$_version"],
                              capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    digits = done.stdout.strip()
    # $_version is e.g. 294: major, minor and patch one digit each.
    if done.returncode == 0 and digits.isdigit() and len(digits) == 3:
        return ".".join(digits)
    return digits or "unknown"


class GmicError(RuntimeError):
    """G'MIC failed on a picture; the message is its own error line."""


def run_gmic(rgb8: np.ndarray, pipeline: Sequence[str], executable: str,
             timeout: float = GMIC_TIMEOUT_S) -> np.ndarray:
    """(H, W, 3) 8-bit sRGB RGB through ``gmic input.png PIPELINE output result.png`` to the
    same shape (a grey result repeated in the three channels). The picture travels by
    lossless PNG files in a temporary folder."""
    rgb8 = np.ascontiguousarray(np.asarray(rgb8, dtype=np.uint8)[..., :3])
    with tempfile.TemporaryDirectory(prefix="stylize-gmic-") as folder:
        source = os.path.join(folder, "input.png")
        target = os.path.join(folder, "result.png")
        if not cv2.imwrite(source, cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR)):
            raise GmicError("could not write the picture for G'MIC")
        try:
            done = subprocess.run([executable, "-v", "-", source, *pipeline, "output", target],
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise GmicError(f"G'MIC took more than {timeout:g} s") from exc
        except OSError as exc:
            raise GmicError(f"could not run G'MIC: {exc}") from exc
        result = cv2.imread(target, cv2.IMREAD_COLOR) if os.path.exists(target) else None
        if done.returncode != 0 or result is None:
            lines = [line for line in done.stderr.splitlines() if line.strip()]
            raise GmicError(_plain(lines[-1]) if lines else
                            f"G'MIC exited with status {done.returncode} and no picture")
    if result.shape[:2] != rgb8.shape[:2]:
        raise GmicError(f"G'MIC returned {result.shape[1]}x{result.shape[0]} for "
                        f"{rgb8.shape[1]}x{rgb8.shape[0]}")
    return cv2.cvtColor(result, cv2.COLOR_BGR2RGB)


def _plain(line: str) -> str:
    """G'MIC's message without its terminal colour codes."""
    return re.sub(r"\x1b\[[0-9;]*m", "", line).strip()


def rivals(methods: Sequence[str]) -> list[tuple[str, str]]:
    """(preset, G'MIC filter) pairs among ``methods``, in :data:`GMIC_FILTERS` order."""
    present = set(methods)
    return [(preset, name) for name, look in GMIC_FILTERS.items() if name in present
            for preset in look.rivals if preset in present]


# -- contact sheets --------------------------------------------------------------------------
def tile_size(size: tuple[int, int], side: int = TILE_SIDE) -> tuple[int, int]:
    """(W, H) scaled down so the longer side is at most ``side``."""
    width, height = size
    factor = min(1.0, side / max(width, height))
    return max(1, round(width * factor)), max(1, round(height * factor))


def labelled_tile(rgb8: np.ndarray, title: str, detail: str = "", size: tuple[int, int]
                  | None = None, flagged: bool = False) -> np.ndarray:
    """The picture scaled to ``size`` (W, H) over a black strip with ``title`` and, below it,
    ``detail`` (in red when ``flagged``: it misses a goal)."""
    picture = np.asarray(rgb8, dtype=np.uint8)
    if picture.ndim == 2:
        picture = np.repeat(picture[..., None], 3, axis=2)
    width, height = size or (picture.shape[1], picture.shape[0])
    if (width, height) != (picture.shape[1], picture.shape[0]):
        shrink = width <= picture.shape[1] and height <= picture.shape[0]
        picture = cv2.resize(picture, (width, height),
                             interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    scale = max(0.3, min(1.0, width / 400))
    line = max(10, round(22 * scale))
    strip = np.zeros((line * (2 if detail else 1) + max(2, line // 4), width, 3), np.uint8)
    font, weight = cv2.FONT_HERSHEY_SIMPLEX, 1
    cv2.putText(strip, title, (max(2, line // 3), line - line // 4), font, 0.55 * scale,
                (255, 255, 255), weight, cv2.LINE_AA)
    if detail:
        colour = (255, 110, 90) if flagged else (190, 190, 190)
        cv2.putText(strip, detail, (max(2, line // 3), 2 * line - line // 4), font,
                    0.5 * scale, colour, weight, cv2.LINE_AA)
    return np.vstack([picture, strip])


def contact_sheet(tiles: Sequence[np.ndarray], columns: int = SHEET_COLUMNS,
                  gap: int = 4) -> np.ndarray:
    """Tiles of one size in rows of ``columns``, ``gap`` pixels of dark grey between."""
    if not tiles:
        raise ValueError("a contact sheet needs at least one tile")
    height, width = tiles[0].shape[:2]
    columns = max(1, min(columns, len(tiles)))
    rows = math.ceil(len(tiles) / columns)
    sheet = np.full((rows * height + (rows + 1) * gap, columns * width + (columns + 1) * gap,
                     3), 40, np.uint8)
    for index, tile in enumerate(tiles):
        if tile.shape[:2] != (height, width):
            raise ValueError("contact-sheet tiles must all have one size")
        row, column = divmod(index, columns)
        y = gap + row * (height + gap)
        x = gap + column * (width + gap)
        sheet[y : y + height, x : x + width] = tile
    return sheet


ZOOM = 3
"""Magnification of the comparison sheets' crops: at 512 px a 2-3 px stroke becomes 6-9
screen pixels, enough to see how it is drawn."""


def detail_window(photo8: np.ndarray, side: int) -> tuple[int, int]:
    """(x, y) of the ``side`` x ``side`` window of the photo with the most detail: the
    largest mean gradient magnitude of its grey (Sobel), the place where a stylization's
    strokes must carry the most. A window that does not fit is clamped to the picture."""
    grey = grey8(photo8).astype(np.float32)
    height, width = grey.shape
    side = max(1, min(side, height, width))
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    # The window's mean of |gradient| for every top-left corner: box filter anchored at the
    # corner, over the positions where the whole window lies inside.
    energy = cv2.boxFilter(np.hypot(gx, gy), -1, (side, side), anchor=(0, 0), normalize=True,
                           borderType=cv2.BORDER_CONSTANT)
    valid = energy[: height - side + 1, : width - side + 1]
    y, x = np.unravel_index(int(np.argmax(valid)), valid.shape)
    return int(x), int(y)


def comparison_sheet(photo8: np.ndarray, results: Sequence[tuple[str, np.ndarray, str]],
                     photo_title: str, zoom: int = ZOOM, side: int = TILE_SIDE,
                     window: tuple[int, int] | None = None) -> np.ndarray:
    """Photo and results side by side, whole (scaled so the longer side is ``side``) in the
    first row and, below, the photo's most detailed region (:func:`detail_window`, outlined
    in the photo) magnified ``zoom`` times, pixels as squares so strokes are seen as drawn.
    ``results``: (title, 8-bit RGB of the photo's size, detail line) each."""
    height, width = photo8.shape[:2]
    size = tile_size((width, height), side)
    # The crop's side, in the photo's pixels, fills a tile's width once magnified.
    crop = max(1, min(round(width / zoom), height))
    x, y = window if window is not None else detail_window(photo8, crop)
    outlined = np.array(photo8[..., :3] if photo8.ndim == 3 else
                        np.repeat(photo8[..., None], 3, axis=2), dtype=np.uint8)
    line = max(1, round(max(width, height) / side))
    cv2.rectangle(outlined, (x, y), (x + crop - 1, y + crop - 1), (255, 220, 0), line)
    whole = [labelled_tile(outlined, photo_title, f"{width}x{height}", size)]
    pictures = [(photo_title, np.asarray(photo8), f"{zoom}x crop at {x},{y}")]
    for title, picture, detail in results:
        whole.append(labelled_tile(picture, title, detail, size))
        pictures.append((title, picture, f"{zoom}x crop"))
    zoomed = []
    for title, picture, detail in pictures:
        piece = np.asarray(picture, dtype=np.uint8)[y : y + crop, x : x + crop]
        piece = cv2.resize(piece, (size[0], size[0]), interpolation=cv2.INTER_NEAREST)
        zoomed.append(labelled_tile(piece, title, detail))
    return np.vstack([contact_sheet(whole, columns=len(whole)),
                      contact_sheet(zoomed, columns=len(zoomed))[4:]])


# -- results tables --------------------------------------------------------------------------
MISS = "✗"


@dataclass(frozen=True)
class Goals:
    """Marks for the tables: a tone error above ``tone`` or an SSIM below ``ssim`` misses."""

    tone: float | None = None
    ssim: float | None = None

    def misses(self, tone: float, ssim_value: float) -> list[str]:
        missed = []
        if self.tone is not None and tone > self.tone:
            missed.append("tone_error")
        if self.ssim is not None and ssim_value < self.ssim:
            missed.append("ssim")
        return missed


def _share(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


def _mark(text: str, missed: bool) -> str:
    return f"{text} {MISS}" if missed else text


HEADER = ["photo", "method", "tone error", "SSIM", "black lifted", "white dimmed", "time s",
          "peak MB"]


def table_cells(rows: Sequence[dict], goals: Goals) -> list[list[str]]:
    """One line of cells per result row (``rows`` as in results.json)."""
    cells = []
    for row in rows:
        metrics = row["metrics"]
        missed = goals.misses(metrics["tone_error"], metrics["ssim"])
        cells.append([
            row["photo"], row["method"],
            _mark(f"{metrics['tone_error']:.1f}", "tone_error" in missed),
            _mark(f"{metrics['ssim']:.3f}", "ssim" in missed),
            _share(metrics["black_lifted"]), _share(metrics["white_dimmed"]),
            f"{row['seconds']:.2f}",
            "–" if row.get("peak_bytes") is None else f"{row['peak_bytes'] / 1e6:.0f}",
        ])
    return cells


SUMMARY_HEADER = ["method", "photos", "mean tone error", "mean SSIM", "misses", "mean time s",
                  "max peak MB"]


def summary(rows: Sequence[dict], goals: Goals) -> list[dict]:
    """Per method, in first-seen order: means over the photos and how many rows miss."""
    methods: dict[str, list[dict]] = {}
    for row in rows:
        methods.setdefault(row["method"], []).append(row)
    out = []
    for method, group in methods.items():
        peaks = [r["peak_bytes"] for r in group if r.get("peak_bytes") is not None]
        out.append({
            "method": method,
            "kind": group[0]["kind"],
            "photos": len(group),
            "tone_error": float(np.mean([r["metrics"]["tone_error"] for r in group])),
            "ssim": float(np.mean([r["metrics"]["ssim"] for r in group])),
            "misses": sum(bool(goals.misses(r["metrics"]["tone_error"], r["metrics"]["ssim"]))
                          for r in group),
            "seconds": float(np.mean([r["seconds"] for r in group])),
            "peak_bytes": max(peaks) if peaks else None,
        })
    return out


def summary_cells(entries: Sequence[dict], goals: Goals) -> list[list[str]]:
    cells = []
    for entry in entries:
        missed = goals.misses(entry["tone_error"], entry["ssim"])
        cells.append([
            entry["method"], str(entry["photos"]),
            _mark(f"{entry['tone_error']:.1f}", "tone_error" in missed),
            _mark(f"{entry['ssim']:.3f}", "ssim" in missed),
            str(entry["misses"]) if goals.tone is not None or goals.ssim is not None else "–",
            f"{entry['seconds']:.2f}",
            "–" if entry["peak_bytes"] is None else f"{entry['peak_bytes'] / 1e6:.0f}",
        ])
    return cells


RIVAL_HEADER = ["photo", "preset", "tone error", "SSIM", "time s", "G'MIC", "tone error",
                "SSIM", "time s"]


def rival_cells(rows: Sequence[dict], goals: Goals) -> list[list[str]]:
    """Each preset beside the G'MIC look it is set against (:data:`GMIC_FILTERS`' rivals),
    photo by photo."""
    by_key = {(row["photo"], row["method"]): row for row in rows}
    photos = list(dict.fromkeys(row["photo"] for row in rows))
    cells = []
    for preset, look in rivals(list(dict.fromkeys(row["method"] for row in rows))):
        for photo in photos:
            ours, theirs = by_key.get((photo, preset)), by_key.get((photo, look))
            if ours is None or theirs is None:
                continue
            line = [photo, preset]
            for index, row in enumerate((ours, theirs)):
                metrics = row["metrics"]
                missed = goals.misses(metrics["tone_error"], metrics["ssim"])
                if index:
                    line.append(look)
                line += [_mark(f"{metrics['tone_error']:.1f}", "tone_error" in missed),
                         _mark(f"{metrics['ssim']:.3f}", "ssim" in missed),
                         f"{row['seconds']:.2f}"]
            cells.append(line)
    return cells


def markdown_table(header: Sequence[str], cells: Sequence[Sequence[str]]) -> str:
    numeric = [i for i in range(len(header))
               if cells and all(_numeric(row[i]) for row in cells)]
    rule = ["---:" if i in numeric else "---" for i in range(len(header))]
    lines = [header, rule, *cells]
    return "\n".join("| " + " | ".join(line) + " |" for line in lines) + "\n"


def text_table(header: Sequence[str], cells: Sequence[Sequence[str]]) -> str:
    """Columns padded to their widest cell, numbers right-aligned, for a terminal."""
    widths = [max(len(str(c)) for c in column) for column in zip(header, *cells, strict=True)]
    numeric = {i for i in range(len(header)) if cells and all(_numeric(r[i]) for r in cells)}

    def line(row: Sequence[str]) -> str:
        return "  ".join(c.rjust(w) if i in numeric else c.ljust(w)
                         for i, (c, w) in enumerate(zip(row, widths, strict=True))).rstrip()

    return "\n".join([line(header), line(["-" * w for w in widths]),
                      *(line(row) for row in cells)]) + "\n"


def _numeric(text: str) -> bool:
    head = text.replace(MISS, "").strip().rstrip("%")
    if head == "–":
        return True
    try:
        float(head)
    except ValueError:
        return False
    return True


def results_markdown(results: dict) -> str:
    """results.md: the settings, every photo x method row (the OpenCV filters among them),
    and the means per method."""
    goals = Goals(**results["goals"])
    settings = [f"size {results['size']} (longer side)",
                f"blur sigma {results['blur_sigma']:g} px",
                f"renderer: {results['renderer']}"]
    if goals.tone is not None or goals.ssim is not None:
        wanted = [f"tone error <= {goals.tone:g}" if goals.tone is not None else "",
                  f"SSIM >= {goals.ssim:g}" if goals.ssim is not None else ""]
        settings.append(f"goals: {', '.join(w for w in wanted if w)} ({MISS}: missed)")
    parts = [
        "# Photo preset evaluation\n",
        "; ".join(settings) + ".\n",
        "Tone error: mean absolute difference of the blurred 8-bit greys (0-255). SSIM: "
        "their mean structural similarity. Black lifted / white dimmed: of the photo's "
        f"black (<= {BLACK}) / white (>= {WHITE}) pixels, the share lighter than "
        f"{BLACK_LIFTED} / darker than {WHITE_DIMMED} in the result (– where the photo has "
        "none). Time and peak memory are those of the stylization alone (peak: tracemalloc, "
        "so Python objects and NumPy arrays; not GPU memory).\n",
        "## Every photo\n",
        markdown_table(HEADER, table_cells(results["rows"], goals)),
        "## Means over the photos\n",
        markdown_table(SUMMARY_HEADER, summary_cells(results["summary"], goals)),
    ]
    gmic = results.get("gmic")
    if gmic is None:
        parts.append("G'MIC's filters: skipped (no `gmic` executable found, or turned off).\n")
    else:
        startup = ("" if gmic.get("startup_s") is None
                   else f" ({gmic['startup_s']:.2f} s, an empty run)")
        parts += [
            "## Against G'MIC\n",
            f"G'MIC {gmic['version']} ({gmic['executable']}); each filter's time is a whole "
            f"`gmic` run, its start-up{startup} and the PNG files in and out included. "
            "Filters: "
            + "; ".join(f"{name}: `{' '.join(look)}`" for name, look
                        in gmic["pipelines"].items()) + ".\n",
            markdown_table(RIVAL_HEADER, rival_cells(results["rows"], goals)),
        ]
    if results.get("failed"):
        parts += ["## Failed\n", *(f"- {f['photo']} {f.get('method') or ''}: {f['error']}\n"
                                   for f in results["failed"])]
    return "\n".join(parts)
