"""Make the bundled exemplars of the by-example noise (stylize/engine/exemplars/).

Three are photographs from scikit-image's sample data (CC0, see
stylize/engine/exemplars/LICENSES.md), reduced to 256 x 256 grey; the others are made here
from filtered white noise, periodic because the filtering is done in the Fourier domain. Usage:

    python scripts/make_exemplars.py [SKIMAGE_DATA_FOLDER]

Without a folder only the procedural exemplars are written.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

OUT = Path(__file__).resolve().parent.parent / "stylize" / "engine" / "exemplars"
SIDE = 256


def band_noise(rng, wavelength: float, anisotropy: float = 1.0, angle: float = 0.0,
               side: int = SIDE) -> np.ndarray:
    """Periodic Gaussian noise of unit variance whose spectrum is a Gaussian around the
    origin of standard deviation side/wavelength cycles, stretched ``anisotropy`` times across
    ``angle`` (streaks along it)."""
    fx = np.fft.fftfreq(side)[None, :] * side
    fy = np.fft.fftfreq(side)[:, None] * side
    c, s = np.cos(angle), np.sin(angle)
    along = c * fx + s * fy
    across = -s * fx + c * fy
    sigma = side / wavelength
    spectrum = np.exp(-0.5 * ((along * anisotropy / sigma) ** 2 + (across / sigma) ** 2))
    field = np.fft.ifft2(np.fft.fft2(rng.standard_normal((side, side))) * spectrum).real
    return (field - field.mean()) / field.std()


def ramp(t: np.ndarray, colors: list[tuple[float, float, float]]) -> np.ndarray:
    """Linear-RGB colours at t in [0, 1] from evenly spaced stops."""
    t = np.clip(t, 0.0, 1.0) * (len(colors) - 1)
    i = np.minimum(t.astype(int), len(colors) - 2)
    f = (t - i)[..., None]
    stops = np.asarray(colors, dtype=np.float64)
    return stops[i] * (1 - f) + stops[i + 1] * f


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def moss(rng) -> np.ndarray:
    clumps = band_noise(rng, 40.0)
    tufts = band_noise(rng, 6.0)
    grain = band_noise(rng, 2.0)
    t = sigmoid(1.2 * clumps + 0.8 * tufts + 0.4 * grain)
    return ramp(t, [(0.02, 0.035, 0.008), (0.06, 0.12, 0.02), (0.16, 0.26, 0.04),
                    (0.32, 0.40, 0.09)])


def rust(rng) -> np.ndarray:
    patches = band_noise(rng, 30.0)
    flakes = band_noise(rng, 5.0)
    pits = band_noise(rng, 3.0)
    t = sigmoid(1.0 * patches + 0.9 * flakes)
    color = ramp(t, [(0.06, 0.02, 0.008), (0.22, 0.07, 0.02), (0.42, 0.16, 0.04),
                     (0.55, 0.30, 0.10)])
    dark = sigmoid(3.0 * (pits - 1.6))[..., None]
    return color * (1.0 - 0.8 * dark)


def metal(rng) -> np.ndarray:
    brushed = band_noise(rng, 3.0, anisotropy=0.04)
    waves = band_noise(rng, 60.0)
    t = 0.5 + 0.12 * brushed + 0.08 * waves
    grey = ramp(t, [(0.12, 0.125, 0.13), (0.55, 0.56, 0.58)])
    return grey


def fur(rng, colors) -> np.ndarray:
    hairs = band_noise(rng, 2.5, anisotropy=0.12, angle=1.35)
    locks = band_noise(rng, 24.0, anisotropy=0.4, angle=1.35)
    t = sigmoid(1.1 * hairs + 0.7 * locks)
    return ramp(t, colors)


def write_linear(name: str, linear: np.ndarray) -> None:
    srgb = np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(np.maximum(linear, 0.0031308), 1 / 2.4) - 0.055)
    bgr = np.clip(np.round(srgb * 255), 0, 255).astype(np.uint8)[..., ::-1]
    cv2.imwrite(str(OUT / f"{name}.png"), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main() -> None:
    OUT.mkdir(exist_ok=True)
    write_linear("moss", moss(np.random.default_rng(1)))
    write_linear("rust", rust(np.random.default_rng(2)))
    write_linear("metal", metal(np.random.default_rng(3)))
    write_linear("fur_light", fur(np.random.default_rng(4), [(0.30, 0.16, 0.05),
                                                            (0.58, 0.36, 0.13),
                                                            (0.80, 0.60, 0.30)]))
    write_linear("fur_dark", fur(np.random.default_rng(5), [(0.006, 0.004, 0.003),
                                                           (0.03, 0.018, 0.01),
                                                           (0.09, 0.05, 0.025)]))
    if len(sys.argv) > 1:
        source = Path(sys.argv[1])
        for name in ("brick", "grass", "gravel"):
            grey = cv2.imread(str(source / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
            small = cv2.resize(grey, (SIDE, SIDE), interpolation=cv2.INTER_AREA)
            cv2.imwrite(str(OUT / f"{name}.png"), small, [cv2.IMWRITE_PNG_COMPRESSION, 9])


if __name__ == "__main__":
    main()
