"""How far a stylized photo strays from its photograph (``stylize evaluate photos``): tone
error and SSIM on blurred 8-bit greys, crushed shadows and dimmed highlights, the OpenCV
filters and (when its ``gmic`` program is installed) G'MIC's for comparison, and the time and
memory of a job; the sheets and tables that show them are :mod:`.evaluation_report`. Plain
NumPy and OpenCV, no GPU.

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
  230: highlights washed grey;
- faint structure: how much of the photo's thin lines (cracks, hair, twigs, veins: a few
  pixels wide, often a few per cent of contrast) the result still shows. The blur above takes
  them out with the strokes, so this one is measured on the sharp greys: each is smoothed by
  :data:`FAINT_SIGMA` (a pixel's grain), and its thin-structure response is the white top-hat
  minus the black top-hat (morphological, an ellipse :data:`FAINT_SIDE` pixels across): light
  lines narrower than the ellipse positive, dark ones negative, smooth ground and broad shapes
  zero. The measure is the Pearson correlation over the picture of the photo's response and
  the result's: 1 when the result draws every line with its sign, about 0 when they are gone
  (or drowned in a texture of the strokes' own that has nothing to do with them), negative
  when a line is drawn inverted.
"""

from __future__ import annotations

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
from .fine import thin_structure

BLUR_SIGMA = 4.0
"""Pixels; at 512 px this is about the size of a stroke of the coarser presets."""
SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
"""Window radius in sigmas, scikit-image's (and scipy's gaussian_filter's) choice."""
BLACK, BLACK_LIFTED = 10, 30
WHITE, WHITE_DIMMED = 245, 230
FAINT_SIGMA = 1.0
"""Pixels; smooths the single-pixel grain of the strokes and of JPEG, not a 2-3 px line."""
FAINT_SIDE = 9
"""Pixels across the top-hats' ellipse (:func:`.fine.thin_structure`): lines up to about 8 px
wide count as thin, while the presets' broad tone areas and the photo's shapes do not. Both
are pixels of the compared pictures, not scaled with --size, as the tone blur is not."""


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


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two arrays over their elements; 0 when either is constant
    (nothing to correlate with)."""
    x = np.asarray(a, np.float64).ravel()
    y = np.asarray(b, np.float64).ravel()
    x = x - x.mean()
    y = y - y.mean()
    norm = float(np.sqrt(np.dot(x, x) * np.dot(y, y)))
    return float(np.dot(x, y) / norm) if norm > 1e-12 else 0.0


def faint_structure(photo_grey: np.ndarray, result_grey: np.ndarray) -> float:
    """Correlation of the photo's and the result's :func:`thin_structure` responses, both 8-bit
    greys of one size (see the module's docstring)."""
    return correlation(thin_structure(photo_grey, FAINT_SIGMA, FAINT_SIDE),
                       thin_structure(result_grey, FAINT_SIGMA, FAINT_SIDE))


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
    faint: float = 0.0
    """The :func:`faint_structure` correlation."""

    def to_dict(self) -> dict:
        return asdict(self)


def photo_metrics(photo8: np.ndarray, result8: np.ndarray,
                  sigma: float = BLUR_SIGMA) -> Metrics:
    """Compare a result with its photo, both 8-bit sRGB (or grey) of one size."""
    if photo8.shape[:2] != result8.shape[:2]:
        raise ValueError(f"the photo is {photo8.shape[1]}x{photo8.shape[0]} and the result "
                         f"{result8.shape[1]}x{result8.shape[0]}")
    photo_grey, result_grey = grey8(photo8), grey8(result8)
    a = blurred(photo_grey, sigma)
    b = blurred(result_grey, sigma)
    black = a <= BLACK
    white = a >= WHITE
    return Metrics(
        tone_error=tone_error(a, b),
        ssim=ssim(a, b),
        black_share=float(black.mean()),
        black_lifted=float(np.mean(b[black] > BLACK_LIFTED)) if black.any() else None,
        white_share=float(white.mean()),
        white_dimmed=float(np.mean(b[white] < WHITE_DIMMED)) if white.any() else None,
        faint=faint_structure(photo_grey, result_grey),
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
