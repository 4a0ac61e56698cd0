"""A float64 numpy evaluator of exactly the model in ``shaders/lib/lcsn.glsl``.

Same hash, same impulses, same windows, same far field, evaluated in double precision and
vectorised over points. Tests compare the GPU with it; it is also the readable statement of
the algorithm, line for line beside the shader.
"""

from __future__ import annotations

import math

import numpy as np

from .control_maps import ControlMaps, control_transform
from .kernel_pack import pack_kernel
from .model import REACH_SIGMAS, Preset
from .thinning import cell_ranks

FAR_FIELD_SKIP = 1e-3
"""lcsn.glsl's LCSN_FAR_FIELD_SKIP."""


def pcg3d(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """Jarzynski & Olano's pcg3d on uint32 arrays (wrapping arithmetic, as in GLSL)."""
    v = [np.asarray(a, dtype=np.uint32) * np.uint32(1664525) + np.uint32(1013904223)
         for a in (x, y, z)]
    for round_ in range(2):
        v[0] = v[0] + v[1] * v[2]
        v[1] = v[1] + v[2] * v[0]
        v[2] = v[2] + v[0] * v[1]
        if round_ == 0:
            v = [a ^ (a >> np.uint32(16)) for a in v]
    return tuple(v)


def hash_unit(h: np.ndarray) -> np.ndarray:
    """Top 24 bits as float64 in [0, 1) (exact in float32 too)."""
    return (h >> np.uint32(8)).astype(np.float64) / 16777216.0


def _det(m: np.ndarray) -> np.ndarray:
    return m[..., 0] * m[..., 2] - m[..., 1] ** 2


def clamp_eigenvalues(m: np.ndarray, limit: float) -> np.ndarray:
    """Symmetric (…, 3) matrices with eigenvalues above ``limit`` lowered to it."""
    half_trace = 0.5 * (m[..., 0] + m[..., 2])
    half_diff = 0.5 * (m[..., 0] - m[..., 2])
    radius = np.sqrt(half_diff**2 + m[..., 1] ** 2)
    l1, l2 = half_trace + radius, half_trace - radius
    out = m.copy()
    both = l2 >= limit
    out[both] = (limit, 0.0, limit)
    one = (l1 > limit) & ~both
    if np.any(one):
        projector = (m[one] - np.stack([l2[one], 0 * l2[one], l2[one]], -1)) / (
            l1[one] - l2[one]
        )[:, None]
        out[one] = m[one] - (l1[one] - limit)[:, None] * projector
    return out


def _sample(map_: np.ndarray, p: np.ndarray, control_from_noise) -> np.ndarray:
    """Nearest texel of ``map_`` (H, W, C) at noise positions p (…, 2), as texelFetch."""
    height, width = map_.shape[:2]
    sx, sy, ox, oy = control_from_noise
    col = np.clip(np.floor((p[..., 0] * sx + ox) * width), 0, width - 1).astype(np.int64)
    row = np.clip(np.floor((p[..., 1] * sy + oy) * height), 0, height - 1).astype(np.int64)
    return map_[row, col]


def evaluate(
    preset: Preset,
    points: np.ndarray,
    footprints: np.ndarray | None = None,
    controls: ControlMaps | None = None,
    control_from_noise=(1.0, 1.0, 0.0, 0.0),
    culling: bool = True,
) -> dict[str, np.ndarray]:
    """Noise at ``points`` (M, 2) in noise space.

    ``footprints`` (M, 3) are footprint covariances (xx, xy, yy) in noise units², or None for
    point sampling (the shader's LCSN_FILTER 0). Returns ``height`` (M,), ``albedo`` (M, 3)
    and ``slope`` (M, 2, ∂h/∂p in noise space).
    """
    pack = pack_kernel(preset, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    m = p.shape[0]
    filtered = footprints is not None
    footprint = (np.asarray(footprints, np.float64).reshape(-1, 3) if filtered
                 else np.zeros((m, 3)))

    if controls is not None and controls.present():
        params_map, color_map = controls.packed()
        params_map, color_map = params_map.astype(np.float64), color_map.astype(np.float64)
        flags = set(controls.present())
        scale_max = preset.scale * 2.0**preset.scale_randomness * controls.max_scale()
    else:
        params_map = color_map = None
        flags = set()
        scale_max = preset.scale * 2.0**preset.scale_randomness

    def params_at(q: np.ndarray) -> np.ndarray:
        out = np.empty((*q.shape[:-1], 4))
        out[...] = (0.0, 1.0, 1.0, preset.rotation_randomness)
        if params_map is not None:
            texel = _sample(params_map, q, control_from_noise)
            for index, name in enumerate(("rotation", "scale", "density", "randomness")):
                if name in flags:
                    out[..., index] = texel[..., index]
        return out

    def color_at(q: np.ndarray) -> np.ndarray:
        out = np.empty((*q.shape[:-1], 4))
        out[...] = (1.0, 1.0, 1.0, preset.jitter)
        if color_map is not None:
            texel = _sample(color_map, q, control_from_noise)
            if "color" in flags:
                out[..., :3] = texel[..., :3]
            if "jitter" in flags:
                out[..., 3] = texel[..., 3]
        return out

    clamped = clamp_eigenvalues(footprint, pack.footprint_limit) if filtered else footprint
    local = params_at(p)
    local_color = color_at(p)
    local_scale = preset.scale * local[:, 1]
    kernel_variance = pack.kernel_variance * local_scale**2
    height_contrast = np.ones(m)
    slope_contrast = np.ones(m)
    if filtered:
        changed = np.any(clamped != footprint, axis=1)
        iso = np.stack([kernel_variance, 0 * kernel_variance, kernel_variance], -1)
        ratio = _det(clamped + iso) / _det(footprint + iso)
        slope_contrast = np.where(changed, np.sqrt(ratio), 1.0)
        height_contrast = np.sqrt(slope_contrast)
    intensity = preset.impulses_per_cell * preset.density * local[:, 2]
    mean_amount = intensity * pack.mean_weight * pack.scale_square_factor * local_scale**2
    mean_height = mean_amount * pack.mean_height_unit
    mean_albedo = (np.asarray(preset.background) + mean_amount[:, None]
                   * pack.mean_albedo_unit[None, :] * local_color[:, :3])

    height = np.zeros(m)
    albedo = np.zeros((m, 3))
    slope = np.zeros((m, 2))
    active = height_contrast >= FAR_FIELD_SKIP

    reach = scale_max * pack.kernel_reach
    extent = reach + REACH_SIGMAS * np.sqrt(clamped[:, [0, 2]])
    first = np.floor(p - extent).astype(np.int64)
    last = np.floor(p + extent).astype(np.int64)
    footprint_max = 0.5 * (clamped[:, 0] + clamped[:, 2]) + np.sqrt(
        (0.5 * (clamped[:, 0] - clamped[:, 2])) ** 2 + clamped[:, 1] ** 2
    )
    footprint_reach = REACH_SIGMAS * np.sqrt(footprint_max)

    idx = np.nonzero(active)[0]
    if idx.size:
        base = np.floor(p[idx]).astype(np.int64)
        lo = (first[idx] - base).min(axis=0)
        hi = (last[idx] - base).max(axis=0)
        for oy in range(lo[1], hi[1] + 1):
            for ox in range(lo[0], hi[0] + 1):
                cell = base + (ox, oy)
                inside = np.all((cell >= first[idx]) & (cell <= last[idx]), axis=1)
                sel = idx[inside]
                if sel.size == 0:
                    continue
                cell = cell[inside]
                _accumulate(preset, pack, p[sel], clamped[sel], footprint_max[sel],
                            footprint_reach[sel], cell, filtered, culling, params_at,
                            color_at, height, albedo, slope, sel)

    height = mean_height + height_contrast * (height - mean_height)
    albedo = mean_albedo + height_contrast[:, None] * (
        np.asarray(preset.background) + albedo - mean_albedo
    )
    slope = slope_contrast[:, None] * slope
    for name, value in (("height", mean_height), ("albedo", mean_albedo)):
        target = height if name == "height" else albedo
        target[~active] = value[~active]
    slope[~active] = 0.0
    return {"height": height, "albedo": albedo, "slope": slope}


def _accumulate(preset, pack, p, clamped, footprint_max, footprint_reach, cell, filtered,
                culling, params_at, color_at, height, albedo, slope, sel) -> None:
    """Add the impulses of one cell per point (``cell`` (M, 2)) into the output rows ``sel``."""
    corner = cell.astype(np.float64)
    bits = cell.astype(np.int64) & 0xFFFFFFFF
    cx, cy = bits[:, 0].astype(np.uint32), bits[:, 1].astype(np.uint32)
    odd = ((cell[:, 0] + cell[:, 1]) & 1) != 0
    jitter = color_at(corner + 0.5)[:, 3]
    n = preset.impulses_per_cell
    rank = cell_ranks(cx, cy, pack.seed_base) if preset.thinning == "even" else None
    for k in range(n):
        z0 = np.full(cx.shape, (pack.seed_base + 2 * k) & 0xFFFFFFFF, dtype=np.uint32)
        r0 = np.stack([hash_unit(h) for h in pcg3d(cx, cy, z0)], -1)
        impulse = corner + 0.5 + jitter[:, None] * (r0[:, :2] - 0.5)
        control = params_at(impulse)
        density = preset.density * control[:, 2]
        # Even thinning: ξ = (k + rank)/K, compared as K ξ (lcsn_impulse_kept).
        keep = r0[:, 2] < density if rank is None else k + rank < density * n
        z1 = np.full(cx.shape, (pack.seed_base + 2 * k + 1) & 0xFFFFFFFF, dtype=np.uint32)
        r1 = np.stack([hash_unit(h) for h in pcg3d(cx, cy, z1)], -1)
        s = preset.scale * control[:, 1] * np.exp2(preset.scale_randomness * (2 * r1[:, 2] - 1))
        d = p - impulse
        if culling:
            impulse_reach = s * pack.kernel_reach + footprint_reach
            keep &= np.sum(d * d, axis=1) <= impulse_reach**2
        if not np.any(keep):
            continue
        w = preset.weights[0] + (preset.weights[1] - preset.weights[0]) * r1[:, 0]
        phi = preset.rotation + control[:, 0]
        if preset.rotation_mode == "mirror":
            phi = np.where(odd, -phi, phi)
        phi = phi + control[:, 3] * math.pi * (2 * r1[:, 1] - 1)
        c, sn = np.cos(phi), np.sin(phi)
        q = np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], -1) / s[:, None]
        # R(-φ) Σ_P R(-φ)ᵀ / s², the footprint in the kernel frame.
        fxx, fxy, fyy = clamped[:, 0], clamped[:, 1], clamped[:, 2]
        cr, sr = c, -sn
        fq = np.stack([
            cr * cr * fxx - 2 * cr * sr * fxy + sr * sr * fyy,
            cr * sr * (fxx - fyy) + (cr * cr - sr * sr) * fxy,
            sr * sr * fxx + 2 * cr * sr * fxy + cr * cr * fyy,
        ], -1) / (s * s)[:, None]
        fq_max = footprint_max / (s * s)
        spot_h = np.zeros(len(p))
        spot_a = np.zeros((len(p), 3))
        spot_g = np.zeros((len(p), 2))
        for j in range(pack.count):
            mu = pack.mean_amp[j, :2]
            amp = pack.mean_amp[j, 2]
            e = q - mu
            if filtered:
                widened = pack.cov[j, :3] + fq
                det = _det(widened)
                adjugate = np.stack([widened[:, 2], -widened[:, 1], widened[:, 0]], -1)
                inverse = adjugate / det[:, None]
                norm = amp * pack.inv[j, 3] / np.sqrt(det)
            else:
                inverse = np.broadcast_to(pack.inv[j, :3], (len(p), 3))
                norm = amp
            quad = (inverse[:, 0] * e[:, 0] ** 2 + 2 * inverse[:, 1] * e[:, 0] * e[:, 1]
                    + inverse[:, 2] * e[:, 1] ** 2)
            g = norm * np.exp(-0.5 * quad)
            if culling:
                g = np.where(np.sum(e * e, 1) <= REACH_SIGMAS**2 * (pack.cov[j, 3] + fq_max), g, 0)
            grad = -g[:, None] * np.stack([
                inverse[:, 0] * e[:, 0] + inverse[:, 1] * e[:, 1],
                inverse[:, 1] * e[:, 0] + inverse[:, 2] * e[:, 1],
            ], -1)
            spot_h += g
            spot_a += g[:, None] * pack.color[j, :3]
            spot_g += grad
        weight = np.where(keep, w, 0.0)
        spot_color = color_at(impulse)[:, :3]
        height[sel] += weight * spot_h
        albedo[sel] += (weight[:, None] * spot_a) * spot_color
        slope[sel] += (weight / s)[:, None] * np.stack([
            c * spot_g[:, 0] - sn * spot_g[:, 1],
            sn * spot_g[:, 0] + c * spot_g[:, 1],
        ], -1)


def texture_points(size, uv, frequency):
    """Noise positions (H, W, 2) and footprints (H, W, 3) of the pixels of a flat render."""
    width, height = size
    u0, v0, u1, v1 = uv
    du, dv = (u1 - u0) / width, (v1 - v0) / height
    cols = u0 + (np.arange(width) + 0.5) * du
    rows = v0 + (np.arange(height) + 0.5) * dv
    uu, vv = np.meshgrid(cols, rows)
    points = np.stack([uu, vv], -1) * frequency
    sx, sy = 0.5 * du * frequency, 0.5 * dv * frequency
    footprints = np.broadcast_to(np.array([sx * sx, 0.0, sy * sy]), (height, width, 3))
    return points, footprints


def evaluate_texture(preset, size, uv=(0.0, 0.0, 1.0, 1.0), filter="analytic", controls=None,
                     culling=True):
    """The reference counterpart of :meth:`Renderer.render_texture` (small sizes only)."""
    width, height = size
    points, footprints = texture_points(size, uv, preset.frequency)
    f = preset.frequency
    out = evaluate(preset, points.reshape(-1, 2),
                   footprints.reshape(-1, 3) if filter == "analytic" else None,
                   controls, control_transform(uv, f), culling)
    return {
        "albedo": out["albedo"].reshape(height, width, 3),
        "height": out["height"].reshape(height, width),
        "dhdu": out["slope"][:, 0].reshape(height, width) * f,
        "dhdv": out["slope"][:, 1].reshape(height, width) * f,
    }


def gaussian_downsample_matrix(small: int, factor: int, margin: int,
                               sigma_small: float = 0.5) -> np.ndarray:
    """(small, (small + 2 margin) factor) weights that filter a ``factor``x point-sampled
    signal into ``small`` pixels with a Gaussian pixel filter, the brute-force counterpart of
    the analytic footprint (σ = ½ pixel, i.e. 4 samples at 8x).

    The large signal covers the small window plus ``margin`` small pixels on each side, so
    sample k (centre k + ½) sits at small coordinate (k + ½)/factor - margin; row c is a
    Gaussian of std ``sigma_small`` centred on pixel centre c + ½, normalised to sum 1 and
    cut at the margin (3 pixels = 6σ by default: 2e-9 of the mass lost).
    """
    centres = (np.arange((small + 2 * margin) * factor) + 0.5) / factor - margin
    target = np.arange(small) + 0.5
    weights = np.exp(-0.5 * ((centres[None, :] - target[:, None]) / sigma_small) ** 2)
    return weights / weights.sum(axis=1, keepdims=True)


def downsample(image: np.ndarray, wy: np.ndarray, wx: np.ndarray) -> np.ndarray:
    """Apply separable downsample matrices to an (H, W) or (H, W, C) image."""
    if image.ndim == 2:
        return wy @ image @ wx.T
    return np.stack([wy @ image[..., c] @ wx.T for c in range(image.shape[2])], axis=-1)


def supersampled(render, size: tuple[int, int], uv: tuple[float, float, float, float],
                 factor: int, margin: int):
    """A brute-force pixel filter around ``render(large_size, wide_uv)``, a point-sampled
    render of the window ``uv`` widened by ``margin`` pixels each side at ``factor``x:
    (that render, ``filtered``) where ``filtered(image)`` is one of its (H, W[, C]) arrays
    through :func:`gaussian_downsample_matrix`, as float32 at ``size``."""
    width, height = size
    u0, v0, u1, v1 = uv
    du, dv = (u1 - u0) / width, (v1 - v0) / height
    wide = (u0 - margin * du, v0 - margin * dv, u1 + margin * du, v1 + margin * dv)
    large = render(((width + 2 * margin) * factor, (height + 2 * margin) * factor), wide)
    wx = gaussian_downsample_matrix(width, factor, margin)
    wy = gaussian_downsample_matrix(height, factor, margin)
    return large, lambda image: downsample(image, wy, wx).astype(np.float32)


def impulses(preset: Preset, first: tuple[int, int], last: tuple[int, int]
             ) -> tuple[np.ndarray, np.ndarray]:
    """Every candidate impulse of the cells ``first`` … ``last`` (inclusive, noise space) with
    no control maps: positions (M, 2) and whether the density test keeps each (M,), by the
    formulas of ``_accumulate``; cells row by row, k = 0 … K−1 in each."""
    pack = pack_kernel(preset, dtype=np.float64)
    ys, xs = np.mgrid[first[1]:last[1] + 1, first[0]:last[0] + 1]
    cell = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.int64)
    bits = cell & 0xFFFFFFFF
    cx, cy = bits[:, 0].astype(np.uint32), bits[:, 1].astype(np.uint32)
    n = preset.impulses_per_cell
    rank = cell_ranks(cx, cy, pack.seed_base) if preset.thinning == "even" else None
    positions, kept = [], []
    for k in range(n):
        z0 = np.full(cx.shape, (pack.seed_base + 2 * k) & 0xFFFFFFFF, dtype=np.uint32)
        r0 = np.stack([hash_unit(h) for h in pcg3d(cx, cy, z0)], -1)
        positions.append(cell + 0.5 + preset.jitter * (r0[:, :2] - 0.5))
        kept.append(r0[:, 2] < preset.density if rank is None
                    else k + rank < preset.density * n)
    return (np.stack(positions, 1).reshape(-1, 2), np.stack(kept, 1).reshape(-1))


def spots(preset: Preset, first: tuple[int, int], last: tuple[int, int]
          ) -> dict[str, np.ndarray]:
    """The kept impulses of the cells ``first`` … ``last`` (inclusive) with no control maps,
    by the formulas of ``_accumulate``: ``position`` (M, 2), ``weight`` w, ``angle`` φ and
    ``scale`` s (M,), each spot being ``w k(R(-φ)(p - position)/s)``."""
    pack = pack_kernel(preset, dtype=np.float64)
    ys, xs = np.mgrid[first[1]:last[1] + 1, first[0]:last[0] + 1]
    cell = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.int64)
    bits = cell & 0xFFFFFFFF
    cx, cy = bits[:, 0].astype(np.uint32), bits[:, 1].astype(np.uint32)
    odd = ((cell[:, 0] + cell[:, 1]) & 1) != 0
    n = preset.impulses_per_cell
    rank = cell_ranks(cx, cy, pack.seed_base) if preset.thinning == "even" else None
    out: dict[str, list[np.ndarray]] = {"position": [], "weight": [], "angle": [], "scale": []}
    for k in range(n):
        z0 = np.full(cx.shape, (pack.seed_base + 2 * k) & 0xFFFFFFFF, dtype=np.uint32)
        r0 = np.stack([hash_unit(h) for h in pcg3d(cx, cy, z0)], -1)
        keep = r0[:, 2] < preset.density if rank is None else k + rank < preset.density * n
        z1 = np.full(cx.shape, (pack.seed_base + 2 * k + 1) & 0xFFFFFFFF, dtype=np.uint32)
        r1 = np.stack([hash_unit(h) for h in pcg3d(cx, cy, z1)], -1)
        phi = np.full(len(cell), preset.rotation)
        if preset.rotation_mode == "mirror":
            phi = np.where(odd, -phi, phi)
        phi = phi + preset.rotation_randomness * math.pi * (2 * r1[:, 1] - 1)
        out["position"].append((cell + 0.5 + preset.jitter * (r0[:, :2] - 0.5))[keep])
        out["weight"].append((preset.weights[0] + (preset.weights[1] - preset.weights[0])
                              * r1[:, 0])[keep])
        out["angle"].append(phi[keep])
        out["scale"].append((preset.scale * np.exp2(preset.scale_randomness
                                                    * (2 * r1[:, 2] - 1)))[keep])
    return {key: np.concatenate(value) for key, value in out.items()}
