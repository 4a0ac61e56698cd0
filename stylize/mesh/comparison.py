"""Every filter mode against the supersampled reference: metrics and a figure (paper Figs. 2, 8).

The reference is rendered as two independent stratified halves (the second's sample square
rotated by the golden-ratio shift, Cranley-Patterson), averaged into the full reference: half
their RMS difference estimates the reference's own Monte Carlo error (``reference_noise``), so
a reader can tell a real difference from sampling noise. (Even and odd samples of one
Hammersley set would not do: they split the Gaussian into its lower and upper halves.)
RMSE is taken in linear RGB over the pixels every reference sample found covered (silhouette
pixels carry geometric aliasing that no texture filter addresses, and would blur the picture).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..engine.model import Preset
from ..io.images import srgb_decode, srgb_encode
from .scene import MeshScene
from .settings import ANISOTROPY, Shading
from .shading import MeshRenderer, MeshResult, pixel_filter_offsets

MODES = ("none", "mipmap", "analytic_mean_slopes", "analytic_gaussian_lobe", "analytic",
         "analytic_spot_pairs")
"""Columns after the reference; ``analytic_mean_slopes`` is the paper's shading (no variance),
``analytic_gaussian_lobe`` the hidden variance in one Gaussian lobe, ``analytic`` the default
(the two-part lobe), ``analytic_spot_pairs`` the default with the exact covariance
(``--slope-pairs``)."""
LABELS = {
    "reference": "reference ({spp} spp)",
    "none": "none (1 point sample)",
    "mipmap": "mipmap ({bake} bake, 16x aniso)",  # Hershey fonts: ASCII only
    "analytic_mean_slopes": "analytic, mean slopes",
    "analytic_gaussian_lobe": "analytic, one-lobe variance",
    "analytic": "analytic, two-part lobe",
    "analytic_spot_pairs": "analytic, two-part, spot pairs",
}
SHADES = ("albedo", "lit")
GOLDEN_SHIFT = (0.6180339887, 0.3819660113)
"""Rotation of the second reference half: 1/φ and 1 - 1/φ, aligned with no stratum."""


@dataclass
class Comparison:
    reference: MeshResult
    results: dict[str, MeshResult]
    mask: np.ndarray  # (H, W) pixels fully covered in the reference
    metrics: dict  # JSON-ready


def rmse(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Root mean square of ``a - b`` over the masked pixels and every channel."""
    if not np.any(mask):
        return float("nan")
    return float(np.sqrt(np.mean(np.square(a[mask].astype(np.float64) - b[mask]))))


SEAM_UV_JUMP = 8.0
"""A pair of neighbouring pixels straddles a UV seam when its uv difference is this many times
the median over all pairs: inside a chart the uv changes smoothly from pixel to pixel (the
median is that change), across a chart edge it jumps by a chart's offset."""


def seam_jump(albedo: np.ndarray, uv: np.ndarray, covered: np.ndarray
              ) -> tuple[float, int]:
    """(mean colour step across UV seams / mean step beside them, how many seam pairs had a
    pair beside them to compare with (once per side))
    for an (H, W, 3) image whose pixels saw the (H, W, 2) scaled ``uv`` (a mesh render's
    :attr:`MeshResult.uv`), over horizontal and vertical neighbours both ``covered``.

    A pair straddles a seam when its uv step is :data:`SEAM_UV_JUMP` times the median. The
    step beside it is that of the pairs two pixels before and after it along the same line
    (not across a seam themselves): the same place on the surface, the same foreshortening, so
    the ratio is about 1 where no seam shows, and well above 1 where the noise breaks at the
    chart edges (it does not continue across them)."""
    seam_steps, beside_steps = [], []
    for axis in (0, 1):
        both = np.logical_and(covered, np.roll(covered, -1, axis))
        both = np.delete(both, -1, axis)
        colour = np.abs(np.diff(albedo.astype(np.float64), axis=axis)).sum(-1)
        step = np.linalg.norm(np.diff(uv.astype(np.float64), axis=axis), axis=-1)
        seam = both & (step > SEAM_UV_JUMP * np.median(step[both]))
        plain = both & ~seam
        for shift in (2, -2):
            # The pair `shift` pixels along, and whether it is a plain one (edges: not).
            other = np.roll(plain, shift, axis)
            edge = [slice(None)] * 2
            edge[axis] = slice(0, shift) if shift > 0 else slice(shift, None)
            other[tuple(edge)] = False
            used = seam & other
            seam_steps.append(colour[used])
            beside_steps.append(np.roll(colour, shift, axis)[used])
    seam_step, beside = np.concatenate(seam_steps), np.concatenate(beside_steps)
    if not len(seam_step):
        return float("nan"), 0
    return float(seam_step.mean() / max(beside.mean(), 1e-12)), len(seam_step)


def compare(
    meshes: MeshRenderer,
    scene: MeshScene,
    preset: Preset,
    size: tuple[int, int],
    spp: int,
    shading: Shading,
    progress=None,
) -> Comparison:
    """Render the reference and every mode of :data:`MODES` and measure them (but
    ``mipmap``, which bakes the UVs, under the triplanar and object mappings)."""
    first = spp // 2
    parts = [pixel_filter_offsets(spp - first)]
    if first:
        parts.append(pixel_filter_offsets(first, shift=GOLDEN_SHIFT))
    steps = 2 + len(MODES)
    halves = []
    for part, chosen in enumerate(parts):
        if len(chosen):
            halves.append(meshes.render(scene, preset, size, offsets=chosen, shading=shading))
        if progress:
            progress(part + 1, steps)
    reference = _merge(halves, spp)
    mask = reference.covered()
    results = {}
    for index, mode in enumerate(MODES, start=3):
        if mode == "mipmap" and shading.mapping != "uv":
            continue
        mode_shading = replace(
            shading,
            slope_variance=mode in ("analytic", "analytic_gaussian_lobe", "analytic_spot_pairs"),
            slope_lobe="gaussian" if mode == "analytic_gaussian_lobe" else "two-part",
            slope_pairs=mode == "analytic_spot_pairs")
        filter_ = "analytic" if mode.startswith("analytic") else mode
        results[mode] = meshes.render(scene, preset, size, filter=filter_, shading=mode_shading)
        if progress:
            progress(index, steps)
    metrics = {
        "mesh": scene.name,
        "camera": str(scene.camera),
        "light": [scene.light.azimuth, scene.light.elevation, scene.light.intensity],
        "size": list(size),
        "spp": spp,
        "preset": preset.name,
        "bump": shading.bump,
        "uv_scale": shading.uv_scale,
        "mapping": shading.mapping,
        "roughness": shading.roughness,
        "pixels_compared": int(mask.sum()),
        "metric": "RMSE of linear RGB over pixels fully covered in the reference",
        "reference_seconds": round(sum(h.seconds for h in halves), 3),
        "mipmap": {"bake_size": meshes.bake_size,
                   "anisotropy": float(min(ANISOTROPY, meshes.renderer.max_anisotropy))},
        "modes": {},
    }
    if len(halves) == 2:
        # Var(A - B) = 4 Var(full mean) for two independent halves of equal size.
        metrics["reference_noise"] = {
            shade: 0.5 * rmse(getattr(halves[0], shade), getattr(halves[1], shade), mask)
            for shade in SHADES}
    for mode, result in results.items():
        entry = {f"{shade}_rmse": rmse(getattr(result, shade), getattr(reference, shade), mask)
                 for shade in SHADES}
        entry["seconds"] = round(result.seconds, 3)
        metrics["modes"][mode] = entry
    return Comparison(reference, results, mask, metrics)


def _merge(halves: list[MeshResult], spp: int) -> MeshResult:
    """The sample-weighted mean of reference parts (moments combined exactly)."""
    if len(halves) == 1:
        return halves[0]
    weights = [h.spp / spp for h in halves]
    hits = [np.maximum(h.coverage * h.spp, 1e-30)[..., None] for h in halves]
    total_hits = sum(hits)

    def mean(name):
        return sum(w * getattr(h, name) for w, h in zip(weights, halves, strict=True))

    def per_hit(values):
        return sum(v * k for v, k in zip(values, hits, strict=True)) / total_hits

    slopes = [h.slope for h in halves]
    slope = per_hit(slopes)

    def outer(s):
        return np.stack([s[..., 0] ** 2, s[..., 0] * s[..., 1], s[..., 1] ** 2], -1)

    second = per_hit([h.slope_covariance + outer(h.slope) for h in halves])
    normal = mean("normal")
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    return MeshResult(
        lit=mean("lit"), albedo=mean("albedo"),
        normal=np.where(length > 0, normal / np.maximum(length, 1e-30), 0.0).astype(np.float32),
        coverage=mean("coverage"), uv=per_hit([h.uv for h in halves]).astype(np.float32),
        slope=slope.astype(np.float32),
        slope_covariance=(second - outer(slope)).astype(np.float32),
        mode="reference", spp=spp, seconds=sum(h.seconds for h in halves),
    )


# -- the figure -------------------------------------------------------------------------
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _label(width: int, lines: list[str], height: int = 0) -> np.ndarray:
    """A black strip with white text lines (display-encoded floats)."""
    scale = max(0.35, min(0.6, width / 520))
    line_height = int(22 * scale / 0.5)
    strip = np.zeros((max(height, line_height * len(lines) + 6), width, 3), np.uint8)
    for i, text in enumerate(lines):
        cv2.putText(strip, text, (4, line_height * (i + 1) - 2), _FONT, scale, (255, 255, 255),
                    1, cv2.LINE_AA)
    return strip.astype(np.float32) / 255.0


def _heat(error: np.ndarray, scale: float, mask: np.ndarray) -> np.ndarray:
    """Per-pixel RMS error over channels, 0..scale mapped through inferno (display-encoded)."""
    magnitude = np.sqrt(np.mean(np.square(error), axis=-1))
    level = np.clip(magnitude / max(scale, 1e-12), 0.0, 1.0)
    colours = cv2.applyColorMap(np.round(level * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    colours = cv2.cvtColor(colours, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0
    colours[~mask] = 0.25
    return colours


def figure(comparison: Comparison, background=(0.02, 0.02, 0.02)) -> np.ndarray:
    """(H, W, 3) linear image: per shade, a row of renders and a row of error heat maps.

    Columns: reference, then :data:`MODES`. Each heat-map row shares one scale, the largest
    99th percentile of the filtered modes' errors (``none`` saturates, as it should), so
    colours compare across columns; the scale and each RMSE are printed under the maps.
    """
    ref = comparison.reference
    height, width = ref.coverage.shape
    mask = comparison.mask
    metrics = comparison.metrics
    modes = [mode for mode in MODES if mode in comparison.results]
    columns = ["reference", *modes]
    titles = [LABELS[c].format(spp=ref.spp, bake=metrics["mipmap"]["bake_size"])
              for c in columns]
    rows = [np.hstack([_label(width, [t]) for t in titles])]
    for shade in SHADES:
        images = [ref.image(shade, background)]
        images += [comparison.results[m].image(shade, background) for m in modes]
        rows.append(np.hstack([srgb_encode(i) for i in images]))
        errors = [comparison.results[m].image(shade) - ref.image(shade) for m in modes]
        filtered = [np.sqrt(np.mean(np.square(e), -1))[mask]
                    for mode, e in zip(modes, errors, strict=True) if mode != "none"]
        scale = max((float(np.percentile(e, 99)) for e in filtered if e.size), default=1.0)
        noise = metrics.get("reference_noise", {}).get(shade)
        first = [f"{shade}: |mode - ref|", f"0 to {scale:.3g} (linear)"]
        if noise is not None and math.isfinite(noise):
            first.append(f"ref noise ~{noise:.2g}")
        legend = [_label(width, first, height=0)]
        heat = [np.full((height, width, 3), 0.1, np.float32)]
        for mode, error in zip(modes, errors, strict=True):
            heat.append(_heat(error, scale, mask))
            value = metrics["modes"][mode][f"{shade}_rmse"]
            legend.append(_label(width, [f"RMSE {value:.4g}"]))
        rows.append(np.hstack(heat))
        strip_height = max(strip.shape[0] for strip in legend)
        rows.append(np.hstack([np.pad(s, ((0, strip_height - s.shape[0]), (0, 0), (0, 0)))
                               for s in legend]))
    return srgb_decode(np.vstack(rows))
