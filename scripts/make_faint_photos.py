"""Make the test photographs of faint thin structure and of dark surrounds.

    .venv/bin/python scripts/make_faint_photos.py

``samples/photos/faint/``: six pictures drawn from random numbers (a fixed seed each), no
photograph in them: thin dark and light lines, 1-4 px wide at 5-10 % contrast, on smooth
coloured grounds with a little grain and texture, the kind of subject (cracks, hair, twigs,
leaf veins, handwriting, wrinkles) whose lines a stylization must keep.
``samples/photos/surround/``: three of ``samples/photos/`` framed by a dark surround (a black
border, a vignette falling to black, a circular field of view), whose surround must stay dark
and plain. All are 512 x 384 JPEG (quality 92).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PHOTOS = ROOT / "samples" / "photos"
WIDTH, HEIGHT = 512, 384
SUPER = 4
"""Lines are drawn at 4x and area-averaged down: anti-aliased, widths in quarter pixels."""
QUALITY = 92


class Lines:
    """Dark and light line masks (0..1) drawn at :data:`SUPER` times the picture's size."""

    def __init__(self) -> None:
        self.dark = np.zeros((HEIGHT * SUPER, WIDTH * SUPER), np.uint8)
        self.light = np.zeros_like(self.dark)

    def draw(self, points: np.ndarray, width: float, light: bool = False) -> None:
        """A polyline through (N, 2) points (picture pixels), ``width`` pixels wide."""
        target = self.light if light else self.dark
        pts = np.round(np.asarray(points) * SUPER).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(target, [pts], False, 255, max(1, round(width * SUPER)), cv2.LINE_AA)

    def masks(self) -> tuple[np.ndarray, np.ndarray]:
        def down(mask: np.ndarray) -> np.ndarray:
            return cv2.resize(mask.astype(np.float32) / 255.0, (WIDTH, HEIGHT),
                              interpolation=cv2.INTER_AREA)
        return down(self.dark), down(self.light)


def ground(rng: np.random.Generator, top: tuple, bottom: tuple, grain: float = 0.012,
           mottle: float = 0.03) -> np.ndarray:
    """(H, W, 3) sRGB in [0, 1]: a vertical gradient, a soft mottle (blurred noise, 25 px)
    and a pixel grain, each of the given relative amplitude."""
    t = np.linspace(0.0, 1.0, HEIGHT, dtype=np.float32)[:, None, None]
    image = (1 - t) * np.float32(top) + t * np.float32(bottom)
    image = np.broadcast_to(image, (HEIGHT, WIDTH, 3)).copy()
    soft = cv2.GaussianBlur(rng.standard_normal((HEIGHT, WIDTH)).astype(np.float32), (0, 0), 25)
    soft /= max(float(soft.std()), 1e-6)
    image *= (1.0 + mottle * soft)[..., None]
    image += grain * rng.standard_normal((HEIGHT, WIDTH, 1)).astype(np.float32)
    return image


def inked(image: np.ndarray, lines: Lines, dark: float, light: float) -> np.ndarray:
    """The ground darkened by ``dark`` (relative) under the dark lines and lightened by
    ``light`` under the light ones."""
    d, lt = lines.masks()
    out = image * (1.0 - dark * d)[..., None]
    return out + light * lt[..., None] * (1.0 - out)


def wander(rng: np.random.Generator, start, angle: float, steps: int, step: float,
           turn: float) -> np.ndarray:
    """A random walk of ``steps`` steps whose heading turns by N(0, turn) radians a step."""
    points = [np.asarray(start, np.float64)]
    for _ in range(steps):
        angle += rng.normal(0.0, turn)
        points.append(points[-1] + step * np.array([math.cos(angle), math.sin(angle)]))
    return np.array(points)


def cracks(rng: np.random.Generator) -> np.ndarray:
    """Dried mud: a network of branching dark cracks, a few lighter crack rims."""
    lines = Lines()
    for _ in range(26):
        start = rng.uniform((0, 0), (WIDTH, HEIGHT))
        path = wander(rng, start, rng.uniform(0, 2 * math.pi), 60, 5.0, 0.35)
        lines.draw(path, rng.uniform(1.5, 3.0))
        for branch in path[10::15]:
            lines.draw(wander(rng, branch, rng.uniform(0, 2 * math.pi), 15, 4.0, 0.4), 1.25)
        lines.draw(path + rng.normal(0, 0.3, 2) + 2.5, 1.0, light=True)
    return inked(ground(rng, (0.62, 0.52, 0.40), (0.55, 0.45, 0.34), mottle=0.05), lines,
                 0.09, 0.05)


def hair(rng: np.random.Generator) -> np.ndarray:
    """Hair: long smooth strands, dark and a few light, over a warm brown ground."""
    lines = Lines()
    x = np.linspace(-20, WIDTH + 20, 200)
    for _ in range(70):
        y0, amp, freq, phase = (rng.uniform(-40, HEIGHT + 40), rng.uniform(10, 60),
                                rng.uniform(0.004, 0.012), rng.uniform(0, 2 * math.pi))
        y = y0 + amp * np.sin(freq * x + phase) + 0.08 * (x - WIDTH / 2)
        lines.draw(np.stack([x, y], 1), rng.uniform(1.0, 2.0), light=rng.random() < 0.3)
    return inked(ground(rng, (0.45, 0.33, 0.24), (0.52, 0.39, 0.28)), lines, 0.08, 0.07)


def branches(rng: np.random.Generator) -> np.ndarray:
    """Bare branches in mist against a sky gradient: a branching tree thinning upward."""
    lines = Lines()

    def grow(point, angle, width, depth):
        if depth == 0 or width < 0.8:
            return
        path = wander(rng, point, angle, 12, 4.0 + width, 0.12)
        lines.draw(path, width)
        for _ in range(2):
            grow(path[-1], angle + rng.normal(0, 0.45), width * 0.72, depth - 1)

    for x in (110, 300, 430):
        grow((x, HEIGHT + 5), -math.pi / 2 + rng.normal(0, 0.1), 4.0, 7)
    return inked(ground(rng, (0.55, 0.68, 0.85), (0.86, 0.88, 0.90), mottle=0.015), lines,
                 0.10, 0.0)


def veins(rng: np.random.Generator) -> np.ndarray:
    """A leaf: a light midrib, light secondary veins and a dark fine net between them."""
    lines = Lines()
    mid = np.stack([np.linspace(20, WIDTH - 20, 100),
                    HEIGHT / 2 + 15 * np.sin(np.linspace(0, math.pi, 100))], 1)
    lines.draw(mid, 3.5, light=True)
    for point in mid[5:95:6]:
        for side in (-1, 1):
            path = wander(rng, point, side * (math.pi / 2 - 0.6), 28, 4.5, 0.06)
            lines.draw(path, 1.75, light=True)
            for twig in path[6::6]:
                lines.draw(wander(rng, twig, rng.uniform(0, 2 * math.pi), 5, 3.5, 0.5), 1.0)
    return inked(ground(rng, (0.28, 0.50, 0.20), (0.22, 0.42, 0.16)), lines, 0.07, 0.08)


def handwriting(rng: np.random.Generator) -> np.ndarray:
    """Faint pencil handwriting on cream paper: rows of cursive loops."""
    lines = Lines()
    for row in range(7):
        y = 45 + row * 50
        x = 30.0
        while x < WIDTH - 60:
            letters = int(rng.integers(3, 8))
            t = np.linspace(0, letters * 2 * math.pi, letters * 24)
            size = rng.uniform(7, 11)
            px = x + t / (2 * math.pi) * size * 1.3 + 0.45 * size * np.sin(t)
            py = y - size * (0.5 + 0.5 * np.cos(t)) * rng.uniform(0.7, 1.4, len(t)).clip(0.8, 1.2)
            lines.draw(np.stack([px, py], 1), rng.uniform(1.2, 1.8))
            x = float(px[-1]) + rng.uniform(10, 20)
    return inked(ground(rng, (0.93, 0.89, 0.78), (0.90, 0.85, 0.74), mottle=0.02), lines,
                 0.10, 0.0)


def wrinkles(rng: np.random.Generator) -> np.ndarray:
    """Skin: soft shading, fine curved dark wrinkles and light creases."""
    lines = Lines()
    for _ in range(90):
        start = rng.uniform((0, 0), (WIDTH, HEIGHT))
        heading = rng.normal(0.15, 0.25) + (math.pi if rng.random() < 0.5 else 0.0)
        path = wander(rng, start, heading, int(rng.integers(6, 20)), 4.0, 0.12)
        lines.draw(path, rng.uniform(1.0, 2.5))
        if rng.random() < 0.4:
            lines.draw(path + (0.0, 2.5), 1.0, light=True)
    skin = ground(rng, (0.82, 0.62, 0.52), (0.72, 0.52, 0.43), mottle=0.04)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    shade = 1.0 - 0.15 * ((xx - WIDTH * 0.35) ** 2 + (yy - HEIGHT * 0.4) ** 2) / (WIDTH ** 2)
    return inked(skin * shade[..., None], lines, 0.08, 0.06)


FAINT: dict[str, Callable[[np.random.Generator], np.ndarray]] = {
    "cracks": cracks, "hair": hair, "branches": branches, "veins": veins,
    "handwriting": handwriting, "wrinkles": wrinkles,
}


def photo(name: str) -> np.ndarray:
    """A sample photo as sRGB float in [0, 1], cropped to 4:3 and scaled to 512 x 384."""
    bgr = cv2.imread(str(PHOTOS / name), cv2.IMREAD_COLOR)
    height, width = bgr.shape[:2]
    if width * 3 > height * 4:
        cut = (width - height * 4 // 3) // 2
        bgr = bgr[:, cut: cut + height * 4 // 3]
    else:
        cut = (height - width * 3 // 4) // 2
        bgr = bgr[cut: cut + width * 3 // 4]
    bgr = cv2.resize(bgr, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def surrounds() -> dict[str, np.ndarray]:
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    out = {}
    framed = photo("astronaut.png")
    border = 40
    inside = np.zeros((HEIGHT, WIDTH), np.float32)
    inside[border:-border, border:-border] = 1.0
    out["border"] = framed * inside[..., None]
    # A vignette falling smoothly to black: 1 in the middle, 0 past 0.95 of the half-diagonal.
    r = np.hypot((xx - WIDTH / 2) / (WIDTH / 2), (yy - HEIGHT / 2) / (HEIGHT / 2)) / math.sqrt(2)
    fall = np.clip((0.95 - r) / 0.55, 0.0, 1.0)
    out["vignette"] = photo("coffee.png") * (fall * fall * (3 - 2 * fall))[..., None]
    # A circular field of view (a microscope's or an endoscope's), its rim anti-aliased.
    radius = HEIGHT / 2 - 6
    disc = np.clip(radius - np.hypot(xx - WIDTH / 2, yy - HEIGHT / 2) + 0.5, 0.0, 1.0)
    out["circle"] = photo("chelsea.png") * disc[..., None]
    return out


def save(path: Path, image: np.ndarray) -> None:
    rgb8 = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    cv2.imwrite(str(path), cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, QUALITY])


def main() -> int:
    faint = PHOTOS / "faint"
    surround = PHOTOS / "surround"
    faint.mkdir(exist_ok=True)
    surround.mkdir(exist_ok=True)
    for seed, (name, make) in enumerate(FAINT.items()):
        save(faint / f"{name}.jpg", make(np.random.default_rng(1000 + seed)))
    for name, image in surrounds().items():
        save(surround / f"{name}.jpg", image)
    print(f"wrote {len(FAINT)} pictures to {faint} and 3 to {surround}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
