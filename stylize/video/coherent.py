"""Stylized video frames whose strokes move with what they paint (``--flow auto``).

Each frame is stylized as a photo (:func:`stylize.photo.pipeline.stylize_photo`'s steps: the
control maps of every layer, the canvas, fill and lines), except that the noise is not fixed
to the screen. Its sampling coordinates are a per-pixel map X (uv units) carried from frame
to frame along the backward optical flow, X_t(x) = X_{t-1}(x + b(x)) (Neyret 2003, "Advected
textures"), so a stroke stays on the surface that moved.

* **Renewal.** An advected map distorts where the motion is not rigid (zooms, parallax). Two
  phase-shifted layers are kept: when the one shown has stretched by more than
  :data:`RENEW_STRETCH` (in the 90th percentile of its pixels), the other is reset to the
  screen grid with a new seed and faded in over :data:`FADE_FRAMES` frames, and the two
  swap roles. A pan or a still shot never distorts, so it never fades: a still clip stays
  still.
* **Blend.** During a fade the two layers (independent noises: their seeds differ) are mixed
  with weights w and 1 - w about their analytic local mean m (docs/MATH.md, far field):
  N = m + Σ wᵢ (Nᵢ - mᵢ) / sqrt(Σ wᵢ²). The mean is unchanged, and the deviations, whose
  variances add as wᵢ², keep the variance of one layer: tone and contrast stay constant.
* **Disocclusion.** Pixels that fail the forward-backward check (:mod:`.flow`) get fresh
  coordinates, far from any in use, so a new stroke pattern grows there; content entering
  at the border continues the map linearly (:func:`.flow.advect_coords`).
* **Control maps** are made per frame from the frame (screen space) and smoothed along the
  flow, S_t = a S_{t-1}(x + b) + (1 - a) C_t where the flow is consistent, so that stroke
  orientation does not jitter. The noise reads them through its coordinates' local inverse
  (``LCSN_ADVECTED`` in the shaders), and the rotation map is turned by the map's rotation.
  The random colour of each spot (``color_variation``) is drawn per impulse in the shader
  (``lcsn_impulse_tint``), so it moves with the spot instead of flickering as the spot
  crosses screen texels.

Example:

>>> from stylize import load_preset
>>> from stylize.io.images import read_image
>>> from stylize.video.coherent import CoherentStylizer
>>> still = read_image("samples/photos/chelsea.png").rgb()[::8, ::8]  # 57x38, not moving
>>> with CoherentStylizer(renderer, load_preset("stipple"), (57, 38)) as coherent:
...     first, second = coherent.stylize(still), coherent.stylize(still)
>>> first.shape, bool(abs(second - first).max() < 1e-6), coherent.renewals  # it stays still
((38, 57, 3), True, 0)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..engine.control_maps import ControlMaps
from ..engine.model import Preset
from ..engine.renderer import Renderer
from ..engine.texture_result import TextureResult
from ..photo import analysis
from ..photo.calibration import tone_curve
from ..photo.compose import base_canvas, composite_layer, ink_fill, ink_lines, residual
from ..photo.layers import output_photo
from ..photo.maps import PhotoAnalysis, layer_controls
from ..photo.style import PhotoStyle, photo_style
from .flow import (
    FlowEstimator,
    advect_coords,
    flow_gray,
    inside,
    opened,
    resize_flow,
    resize_mask,
    sample_grid,
    warp,
)
from .noise import AdvectedNoise, AdvectedNoisePass

RENEW_STRETCH = math.log(1.5)
"""A layer is renewed when its map has stretched or shrunk by 1.5x (|log σ| of its Jacobian's
singular values against the screen grid's, 90th percentile of the tracked pixels): strokes
then differ in size by at most that from freshly laid ones."""
FADE_FRAMES = 8
"""Frames over which a renewed layer fades in (a third of a second at 24 fps)."""
SMOOTHING = 0.6
"""Weight a of the previous frame's control maps, carried along the flow (a time constant of
1 / (1 - a) = 2.5 frames)."""
SEED_STRIDE = 7919
"""Seed step between a layer's generations: independent hashes, so independent noises."""
FRESH_OFFSET = 50.0
"""uv step between the fresh coordinates of successive frames' disocclusions (50 picture
heights: beyond any map in use; p = f uv stays under 2¹⁷ cells, float32 keeps 0.01 cell)."""


def screen_coords(size: tuple[int, int]) -> np.ndarray:
    """(H, W, 2) the photo's uv of every pixel centre: ((c + ½)/H, (r + ½)/H) (photo_uv)."""
    width, height = size
    xs = (np.arange(width, dtype=np.float64) + 0.5) / height
    ys = (np.arange(height, dtype=np.float64) + 0.5) / height
    grid = np.empty((height, width, 2), dtype=np.float32)
    grid[..., 0] = xs[None, :]
    grid[..., 1] = ys[:, None]
    return grid


def stretch(coords: np.ndarray, height: int, valid: np.ndarray | None = None) -> float:
    """The 90th percentile over ``valid`` pixels of max |log σᵢ| of the map's Jacobian
    (uv per pixel) times ``height`` (the screen grid has J = I / height)."""
    jx = np.gradient(coords, axis=1) * height
    jy = np.gradient(coords, axis=0) * height
    a, c, b, d = jx[..., 0], jx[..., 1], jy[..., 0], jy[..., 1]
    # Singular values of [[a, b], [c, d]] from its Frobenius norm and determinant.
    frob = a * a + b * b + c * c + d * d
    det = np.abs(a * d - b * c)
    root = np.sqrt(np.maximum(frob * frob - 4.0 * det * det, 0.0))
    big = np.sqrt(np.maximum(0.5 * (frob + root), 1e-12))
    small = np.sqrt(np.maximum(0.5 * (frob - root), 1e-12))
    worst = np.maximum(np.abs(np.log(big)), np.abs(np.log(small)))
    if valid is not None:
        worst = worst[valid]
    return float(np.percentile(worst, 90)) if worst.size else 0.0


def blend(noises: list[AdvectedNoise], weights: list[float]) -> TextureResult:
    """The variance-preserving mix of independent layers (module docstring, "Blend")."""
    if len(noises) == 1:
        n = noises[0]
        return TextureResult(n.albedo, n.height, n.dhdu, n.dhdv)
    total = sum(weights)
    weights = [w / total for w in weights]
    gain = 1.0 / math.sqrt(sum(w * w for w in weights))
    mean_h = sum(w * n.mean_height for w, n in zip(weights, noises, strict=True))
    mean_a = sum(w * n.mean_albedo for w, n in zip(weights, noises, strict=True))
    height = mean_h + gain * sum(w * (n.height - n.mean_height)
                                 for w, n in zip(weights, noises, strict=True))
    albedo = mean_a + gain * sum(w * (n.albedo - n.mean_albedo)
                                 for w, n in zip(weights, noises, strict=True))
    dhdu = gain * sum(w * n.dhdu for w, n in zip(weights, noises, strict=True))
    dhdv = gain * sum(w * n.dhdv for w, n in zip(weights, noises, strict=True))
    return TextureResult(albedo.astype(np.float32), height.astype(np.float32),
                         dhdu.astype(np.float32), dhdv.astype(np.float32))


@dataclasses.dataclass
class _Layer:
    """One advected layer: its coordinates and generation (which picks its seed)."""

    coords: np.ndarray
    generation: int


def _smoothed(previous: ControlMaps | None, current: ControlMaps, flow: np.ndarray | None,
              valid: np.ndarray | None) -> ControlMaps:
    """``current`` with :data:`SMOOTHING` of ``previous`` carried along ``flow`` where the
    flow is consistent; rotations average as doubled-angle vectors (no wrap at ±π/2)."""
    if previous is None or flow is None:
        return current
    out = ControlMaps()
    for name in current.present():
        now = getattr(current, name)
        before = getattr(previous, name)
        if before is None or before.shape != now.shape:
            setattr(out, name, now)
            continue
        size = (now.shape[1], now.shape[0])
        moved = resize_flow(flow, size)
        mask = resize_mask(valid, size)
        if name == "rotation":
            vectors = [np.cos(2.0 * now), np.sin(2.0 * now)]
            carried = [warp(np.cos(2.0 * before).astype(np.float32), moved),
                       warp(np.sin(2.0 * before).astype(np.float32), moved)]
            mixed = [np.where(mask, SMOOTHING * c + (1.0 - SMOOTHING) * v, v)
                     for c, v in zip(carried, vectors, strict=True)]
            value = 0.5 * np.arctan2(mixed[1], mixed[0])
        else:
            carried = warp(np.ascontiguousarray(before, dtype=np.float32), moved)
            keep = mask[..., None] if now.ndim == 3 else mask
            value = np.where(keep, SMOOTHING * carried + (1.0 - SMOOTHING) * now, now)
        setattr(out, name, np.ascontiguousarray(value, dtype=np.float32))
    return out


class CoherentStylizer:
    """Stylizes the frames of one clip in order, ``size`` (W, H) each, keeping the advected
    layers, the previous frame and the smoothed control maps between calls."""

    def __init__(self, renderer: Renderer, preset: Preset, size: tuple[int, int]):
        self.renderer = renderer
        self.preset = preset
        self.style: PhotoStyle = photo_style(preset)
        self.size = (int(size[0]), int(size[1]))
        self._pass = AdvectedNoisePass(renderer, self.size)
        self._flow = FlowEstimator()
        self._curve = (tone_curve(renderer, self.style, self.size[1])
                       if self.style.tone == "calibrated" else None)
        self._layers = [_Layer(screen_coords(self.size), 0)]
        self._fade: _Layer | None = None
        self._fade_step = 0
        self._gray: np.ndarray | None = None
        self._maps: list[ControlMaps | None] = [None] * len(self.style.layers)
        self.index = 0
        self.renewals = 0

    def release(self) -> None:
        self._pass.release()

    def __enter__(self) -> CoherentStylizer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def _advance(self, rgb: np.ndarray, motion: tuple[np.ndarray, np.ndarray] | None
                 ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Carry every layer to this frame; start or step a fade. Returns (b, valid)."""
        gray = flow_gray(rgb) if motion is None else None
        flow = valid = None
        if motion is not None and self.index > 0:
            flow, valid = motion
        elif self._gray is not None:
            flow, valid = self._flow.backward_and_valid(self._gray, gray)
        if flow is not None:
            fresh_from = screen_coords(self.size) + np.float32(
                FRESH_OFFSET * (1 + self.index % 8))
            # Tracked, or coming in over the border (extended linearly): advected; a failed
            # check inside the frame is a disocclusion: fresh coordinates.
            disoccluded = opened(~valid & inside(*sample_grid(flow)))
            for layer in [*self._layers, *([self._fade] if self._fade else [])]:
                moved = advect_coords(layer.coords, flow)
                layer.coords = np.where(disoccluded[..., None], fresh_from, moved)
        self._gray = gray
        if self._fade is not None:
            self._fade_step += 1
            if self._fade_step >= FADE_FRAMES:
                self._layers = [self._fade]
                self._fade = None
        elif valid is not None and stretch(self._layers[0].coords, self.size[1], valid) \
                > RENEW_STRETCH:
            self._fade = _Layer(screen_coords(self.size), self._layers[0].generation + 1)
            self._fade_step = 0
            self.renewals += 1
        return flow, valid

    def _weights(self) -> list[tuple[_Layer, float]]:
        if self._fade is None:
            return [(self._layers[0], 1.0)]
        # smoothstep of the fade's progress: no kink in the weights at either end
        s = (self._fade_step + 0.5) / FADE_FRAMES
        s = s * s * (3.0 - 2.0 * s)
        return [(self._layers[0], 1.0 - s), (self._fade, s)]

    def _frame(self, rgb: np.ndarray) -> np.ndarray:
        if (rgb.shape[1], rgb.shape[0]) != self.size:
            rgb = analysis.resize_map(rgb, self.size)
        return np.maximum(np.asarray(rgb, dtype=np.float32), 0.0)

    def skip(self, rgb: np.ndarray, motion: tuple[np.ndarray, np.ndarray] | None = None
             ) -> None:
        """Follow a frame without stylizing it (a resumed run's frames already written):
        the layers move on as they would have, so the next frame continues them; the
        control-map smoothing starts afresh."""
        self._advance(self._frame(rgb), motion)
        self._maps = [None] * len(self.style.layers)
        self.index += 1

    def stylize(self, rgb: np.ndarray,
                motion: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """The next frame, (H, W, 3) linear RGB of the stylizer's size, stylized.

        ``motion``: the frame's backward flow and where it is valid ((H, W, 2) pixels,
        (H, W) bool, :mod:`.flow`'s conventions) when the caller knows them (a renderer's
        motion vectors, a synthetic clip); None estimates them from the frames."""
        width, height = self.size
        rgb = self._frame(rgb)
        flow, valid = self._advance(rgb, motion)
        style = self.style
        work = PhotoAnalysis(rgb, style, curve=self._curve)
        photo, target = output_photo(rgb, work, self.size)
        canvas = base_canvas(photo, style, height / style.noise[0].frequency)
        weighted = self._weights()
        for index, (layer_style, noise) in enumerate(zip(style.layers, style.noise,
                                                         strict=True)):
            missed = (residual(photo, canvas, height / noise.frequency)
                      if layer_style.density == "residual" else None)
            # Each spot's random colour is drawn per impulse by the shader, so that it moves
            # with the spot; the maps hold the photo's colours alone.
            plain = dataclasses.replace(layer_style, color_variation=0.0, tint_variation=0.0)
            variation = ((layer_style.color_variation, layer_style.tint_variation)
                         if layer_style.color == "photo" else (0.0, 0.0))
            maps = layer_controls(work, plain, noise, index, None, None, missed)
            maps = _smoothed(self._maps[index], maps, flow, valid)
            self._maps[index] = maps
            noises = []
            for layer, _ in weighted:
                seeded = dataclasses.replace(
                    noise, seed=(noise.seed + SEED_STRIDE * layer.generation) % 2**32)
                noises.append(self._pass.render(seeded, layer.coords, maps,
                                                noise.filter or "analytic", variation))
            result = blend(noises, [w for _, w in weighted])
            canvas = composite_layer(canvas, result, noise.background, layer_style,
                                     noise.frequency)
        if style.fill > 0 and self._curve is not None:
            canvas = ink_fill(canvas, photo, target, style, self._curve.darkest, height)
        if style.lines is not None and style.lines.strength > 0:
            canvas = ink_lines(canvas, work.contours, style.lines)
        self.index += 1
        return canvas
