"""How far a stylized photo strays from its photograph (``stylize evaluate photos``): tone
error and SSIM on blurred 8-bit greys, crushed shadows and dimmed highlights, the OpenCV
filters for comparison, time and memory of a job, labelled contact sheets and the results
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
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..images import srgb_encode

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
"""The photo and the three OpenCV filters fill the first row, the presets the next ones."""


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
    if results.get("failed"):
        parts += ["## Failed\n", *(f"- {f['photo']} {f.get('method') or ''}: {f['error']}\n"
                                   for f in results["failed"])]
    return "\n".join(parts)
