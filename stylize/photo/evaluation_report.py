"""What ``stylize evaluate photos`` shows of its measurements (:mod:`.evaluation`): labelled
contact sheets, side-by-side sheets with magnified crops, and the results tables (Markdown
and plain text). Plain NumPy and OpenCV, no GPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .evaluation import BLACK, BLACK_LIFTED, WHITE, WHITE_DIMMED, grey8, rivals

TILE_SIDE = 512
"""Longest side of a contact-sheet tile; the full-size results are written beside it."""
SHEET_COLUMNS = 4
"""The photo and the three OpenCV filters fill the first row, the presets the next ones, then
G'MIC's filters when they ran."""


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
    """Marks for the tables: a tone error above ``tone``, an SSIM below ``ssim`` or a faint-
    structure correlation below ``faint`` misses."""

    tone: float | None = None
    ssim: float | None = None
    faint: float | None = None

    def misses(self, tone: float, ssim_value: float, faint: float | None = None) -> list[str]:
        missed = []
        if self.tone is not None and tone > self.tone:
            missed.append("tone_error")
        if self.ssim is not None and ssim_value < self.ssim:
            missed.append("ssim")
        if self.faint is not None and faint is not None and faint < self.faint:
            missed.append("faint")
        return missed

    def any(self) -> bool:
        return self.tone is not None or self.ssim is not None or self.faint is not None


def _share(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


def _mark(text: str, missed: bool) -> str:
    return f"{text} {MISS}" if missed else text


HEADER = ["photo", "method", "tone error", "SSIM", "faint", "black lifted", "white dimmed",
          "time s", "peak MB"]


def _row_misses(metrics: dict, goals: Goals) -> list[str]:
    return goals.misses(metrics["tone_error"], metrics["ssim"], metrics.get("faint"))


def _faint_cell(value: float | None, missed: list[str]) -> str:
    return "–" if value is None else _mark(f"{value:.2f}", "faint" in missed)


def table_cells(rows: Sequence[dict], goals: Goals) -> list[list[str]]:
    """One line of cells per result row (``rows`` as in results.json)."""
    cells = []
    for row in rows:
        metrics = row["metrics"]
        missed = _row_misses(metrics, goals)
        cells.append([
            row["photo"], row["method"],
            _mark(f"{metrics['tone_error']:.1f}", "tone_error" in missed),
            _mark(f"{metrics['ssim']:.3f}", "ssim" in missed),
            _faint_cell(metrics.get("faint"), missed),
            _share(metrics["black_lifted"]), _share(metrics["white_dimmed"]),
            f"{row['seconds']:.2f}",
            "–" if row.get("peak_bytes") is None else f"{row['peak_bytes'] / 1e6:.0f}",
        ])
    return cells


SUMMARY_HEADER = ["method", "photos", "mean tone error", "mean SSIM", "mean faint",
                  "least faint", "misses", "mean time s", "max peak MB"]


def summary(rows: Sequence[dict], goals: Goals) -> list[dict]:
    """Per method, in first-seen order: means over the photos and how many rows miss."""
    methods: dict[str, list[dict]] = {}
    for row in rows:
        methods.setdefault(row["method"], []).append(row)
    out = []
    for method, group in methods.items():
        peaks = [r["peak_bytes"] for r in group if r.get("peak_bytes") is not None]
        faint = [r["metrics"]["faint"] for r in group if r["metrics"].get("faint") is not None]
        out.append({
            "method": method,
            "kind": group[0]["kind"],
            "photos": len(group),
            "tone_error": float(np.mean([r["metrics"]["tone_error"] for r in group])),
            "ssim": float(np.mean([r["metrics"]["ssim"] for r in group])),
            "faint": float(np.mean(faint)) if faint else None,
            "faint_least": float(min(faint)) if faint else None,
            "misses": sum(bool(_row_misses(r["metrics"], goals)) for r in group),
            "seconds": float(np.mean([r["seconds"] for r in group])),
            "peak_bytes": max(peaks) if peaks else None,
        })
    return out


def summary_cells(entries: Sequence[dict], goals: Goals) -> list[list[str]]:
    cells = []
    for entry in entries:
        missed = goals.misses(entry["tone_error"], entry["ssim"], entry.get("faint_least"))
        cells.append([
            entry["method"], str(entry["photos"]),
            _mark(f"{entry['tone_error']:.1f}", "tone_error" in missed),
            _mark(f"{entry['ssim']:.3f}", "ssim" in missed),
            "–" if entry.get("faint") is None else f"{entry['faint']:.2f}",
            _faint_cell(entry.get("faint_least"), missed),
            str(entry["misses"]) if goals.any() else "–",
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
    if goals.any():
        wanted = [f"tone error <= {goals.tone:g}" if goals.tone is not None else "",
                  f"SSIM >= {goals.ssim:g}" if goals.ssim is not None else "",
                  f"faint >= {goals.faint:g}" if goals.faint is not None else ""]
        settings.append(f"goals: {', '.join(w for w in wanted if w)} ({MISS}: missed)")
    parts = [
        "# Photo preset evaluation\n",
        "; ".join(settings) + ".\n",
        "Tone error: mean absolute difference of the blurred 8-bit greys (0-255). SSIM: "
        "their mean structural similarity. Faint: the correlation of the photo's and the "
        "result's thin-structure responses (white minus black top-hat of the sharp grey, "
        "lines up to about 8 px wide; 1: every line kept, 0: gone). Black lifted / white "
        "dimmed: of the photo's "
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
