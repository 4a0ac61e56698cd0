"""Tone reproduction for photo presets: the rendered picture, seen at a few strokes' scale, has
the photo's tone (plain numpy; the measurement itself is :mod:`stylize.photo.calibration`).

A preset's layers turn tone into strokes through densities, opacities and colours whose
combined effect on the mean tone is nonlinear (overlapping strokes, Beer-Lambert coverage,
paper between strokes, a canvas mixed with the photo). As tonal art maps do (Praun, Hoppe,
Webb, Finkelstein 2001), the effect is *measured* instead of modelled: the preset renders a
wedge of uniform grey patches, which gives its tone response ``O(p)``, the mean output tone
of a uniform photo of tone ``p``. To reproduce a photo of tone ``t`` the layers are then
driven by ``p = O⁻¹(t)`` (:meth:`ToneCurve.drive`): dark stays dark, mid-tones stay mid-tones.

Tone here is the sRGB-encoded luminance, ``srgb_encode(Y)`` in [0, 1]: the grey level an
8-bit display shows, close to perceptual lightness and the scale on which people (and the
usual image metrics) compare a drawing with its photograph. Means of tone are taken over
pixels of the encoded image, as a viewer's eye (or a blur of the 8-bit picture) takes them.

What strokes cannot reach, a *fill* supplies: below the darkest tone the layers give
(``O(0)``, paper showing between the densest strokes), ink fills the gaps in proportion
(:func:`fill_weight`), so the darkest tones reach full ink, as pen-and-ink artists spot their
blacks. Above the paper's own tone nothing can be done: white stays paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.images import srgb_decode, srgb_encode
from . import analysis

DARK_Y = 1e-4
"""Luminance under which a pixel has no usable colour: its new tone is given as grey."""


def tone_of(rgb: np.ndarray) -> np.ndarray:
    """(H, W) tone ``srgb_encode(Y)`` in [0, 1] of a linear-RGB image."""
    return srgb_encode(np.clip(analysis.luminance(rgb), 0.0, 1.0)).astype(np.float32)


def with_tone(rgb: np.ndarray, tone: np.ndarray) -> np.ndarray:
    """``rgb`` with its tone replaced by ``tone`` (same (H, W)), keeping each pixel's
    chromaticity: RGB scaled by Y'/Y; near-black pixels (no colour to keep) become grey.
    Channels are clipped to [0, 1], so a saturated colour brightened past the gamut loses a
    little of its new luminance rather than changing hue."""
    rgb = np.asarray(rgb, dtype=np.float32)
    target = srgb_decode(np.clip(np.asarray(tone, dtype=np.float32), 0.0, 1.0))
    current = analysis.luminance(rgb)
    gain = target / np.maximum(current, DARK_Y)
    out = rgb * gain[..., None]
    grey = current < DARK_Y
    if np.any(grey):
        out[grey] = target[grey, None]
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def contrast(tone: np.ndarray, levels: float) -> np.ndarray:
    """The tone with its contrast raised about its mean by ``levels`` (0..1): 1 stretches it
    until its 1st or 99th percentile reaches black or white, whichever comes first, so the
    mean tone never moves (apart from what clipping the other tail takes) and a photo that is
    already contrasty stays as it is."""
    if levels <= 0:
        return tone
    mean = float(np.mean(tone))
    low, high = np.percentile(tone, [1.0, 99.0])
    spans = [mean / (mean - low) if mean - low > 1e-3 else np.inf,
             (1.0 - mean) / (high - mean) if high - mean > 1e-3 else np.inf]
    stretch = min(spans)
    if not np.isfinite(stretch) or stretch <= 1.0:
        return tone
    gain = 1.0 + levels * (stretch - 1.0)
    return np.clip(mean + gain * (tone - mean), 0.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class ToneCurve:
    """A preset's measured tone response: ``outputs[k]`` is the mean output tone of a
    uniform photo of tone ``inputs[k]`` (increasing inputs spanning [0, 1])."""

    inputs: tuple[float, ...]
    outputs: tuple[float, ...]

    @classmethod
    def identity(cls) -> ToneCurve:
        return cls((0.0, 1.0), (0.0, 1.0))

    @classmethod
    def measured(cls, inputs, outputs) -> ToneCurve:
        """A curve from measurements, made non-decreasing: a darker photo never asks for a
        lighter result, whatever the measurement noise (pool-adjacent-violators, the least-
        squares monotone fit)."""
        x = np.asarray(inputs, dtype=np.float64)
        y = _monotone(np.asarray(outputs, dtype=np.float64))
        return cls(tuple(float(v) for v in x), tuple(float(v) for v in y))

    @property
    def darkest(self) -> float:
        """The darkest tone the layers reach by themselves, O(0)."""
        return self.outputs[0]

    @property
    def lightest(self) -> float:
        return self.outputs[-1]

    def response(self, drive: np.ndarray) -> np.ndarray:
        """O(p): the output tone for drive tone p (piecewise linear)."""
        return np.interp(drive, self.inputs, self.outputs).astype(np.float32)

    def drive(self, target: np.ndarray) -> np.ndarray:
        """p = O⁻¹(t): the tone to drive the layers with for output tone ``target``; targets
        outside [O(0), O(1)] get 0 or 1 (the fill and the paper take over there). Flat runs of
        O (a tone range the layers cannot tell apart) take their middle."""
        x = np.asarray(self.inputs)
        y = np.asarray(self.outputs)
        keep = np.concatenate([[True], np.diff(y) > 1e-6])
        ys, xs = y[keep], x[keep]
        if len(ys) < 2:
            return np.full_like(np.asarray(target, dtype=np.float32), 0.5)
        return np.interp(target, ys, xs).astype(np.float32)

    def to_dict(self) -> dict:
        return {"inputs": list(self.inputs), "outputs": list(self.outputs)}

    @classmethod
    def from_dict(cls, data: dict) -> ToneCurve:
        return cls(tuple(float(v) for v in data["inputs"]),
                   tuple(float(v) for v in data["outputs"]))


def _monotone(y: np.ndarray) -> np.ndarray:
    """The non-decreasing sequence nearest ``y`` in least squares (pool adjacent violators)."""
    blocks: list[list[float]] = []  # [mean, count]
    for value in y:
        blocks.append([float(value), 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            mean, count = blocks.pop()
            previous = blocks[-1]
            total = previous[1] + count
            previous[0] = (previous[0] * previous[1] + mean * count) / total
            previous[1] = total
    return np.concatenate([np.full(int(count), mean) for mean, count in blocks])


FILL_REACH = 0.08
"""Tone span (of [0, 1]) above the darkest stroke tone O(0) over which the fill fades in, so
that the fill's edge is a gradient instead of a contour line."""


def fill_weight(target: np.ndarray, canvas_tone: np.ndarray, ink_tone: float,
                darkest: float) -> np.ndarray:
    """How much ink to lay over the canvas (0..1) so that its local tone reaches ``target``
    where strokes alone cannot.

    ``canvas_tone`` is the canvas' tone seen at a few strokes' scale. Laying ink of tone
    ``ink_tone`` with weight β gives ``(1 - β) canvas + β ink``, so β = (canvas - target) /
    (canvas - ink), taken only where the target is at or below the darkest stroke tone (faded
    in over :data:`FILL_REACH` above it): mid-tones keep the texture of their strokes."""
    target = np.asarray(target, dtype=np.float32)
    span = np.maximum(canvas_tone - ink_tone, 1e-3)
    needed = np.clip((canvas_tone - target) / span, 0.0, 1.0)
    fade = np.clip((darkest + FILL_REACH - target) / FILL_REACH, 0.0, 1.0)
    fade = fade * fade * (3.0 - 2.0 * fade)
    return (needed * fade).astype(np.float32)
