"""Composite textures on the GPU: ``shaders/composite.frag`` drawn through a
:class:`~stylize.engine.renderer.Renderer` (which owns every GL object: the exemplars' textures are
made in its resource scopes), the by-example tables of :mod:`stylize.engine.byexample`, and the
composite section of :mod:`stylize.engine.composite`.

Three ways to filter the hierarchy, for comparison (``hierarchy``):

- ``joint`` (with ``filter="analytic"``, the default): each layer filtered on its own, and its
  weight the expectation of its transfer function under the mask's distribution over the pixel
  footprint;
- ``layers``: each layer filtered on its own and the transfer function applied to the filtered
  mask, as the paper does (§8);
- with ``filter="none"`` everything is point sampled.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from . import byexample
from .composite import (
    MAX_LAYERS,
    Composite,
    Layer,
    check_composite,
    mask_footprint_limit,
    stationary_mask_variance,
    stationary_weights,
)
from .model import FILTERS, Preset
from .noise_defines import noise_defines
from .renderer import TILE, bind_view
from .resources import GpuResources, set_uniforms
from .texture_result import TextureResult

HIERARCHIES = ("joint", "layers")
_KINDS = {"color": 0, "exemplar": 1, "preset": 2}
_TRANSFERS = {"threshold": 0, "smoothstep": 1}
FIRST_UNIT = 2
"""Texture units 0 and 1 are the control maps' (Renderer.bind_noise); each layer takes two."""


@dataclass
class CompositeResult(TextureResult):
    """A composite render: the texture contract, plus what the tests read."""

    weight: np.ndarray | None = None  # (H, W) weight of layer 1 over the base
    mask_variance: np.ndarray | None = None  # (H, W) Var_P of the mask (joint only, else 0)


def _edges(layer) -> tuple[float, float]:
    transfer = layer.transfer
    if transfer is None:
        return (0.0, 0.0)
    if transfer.kind == "threshold":
        at = transfer.edges[0]
        return (at, at - 1.0) if transfer.below else (at, at + 1.0)
    return transfer.edges


def upload_exemplar(scope: GpuResources, tables: byexample.ExemplarTables
                    ) -> tuple[moderngl.Texture, moderngl.Texture]:
    """The Gaussianized exemplar with the mip levels of the tables (not the driver's, so the
    GPU reads what the float64 reference reads), and the inverse tables, one row a level."""
    side = tables.size
    padded = [np.dstack([level, np.zeros(level.shape[:2])]).astype(np.float32)
              for level in tables.mips]
    image = scope.texture((side, side), 4, padded[0])
    image.build_mipmaps()
    for index, level in enumerate(padded[1:], start=1):
        image.write(level.tobytes(), level=index)
    image.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    lut = np.dstack([tables.lut, np.zeros(tables.lut.shape[:2])]).astype(np.float32)
    table = scope.texture((byexample.LUT_SIZE, tables.levels), 4, lut, clamp=True)
    return image, table


def layer_uniforms(composite: Composite, first_unit: int = FIRST_UNIT) -> dict:
    """The ``u_layer_*`` uniforms of ``lib/composite.glsl``; layer i's two textures (exemplar
    image and table, or a preset layer's render) are read from units ``first_unit + 2i`` and
    ``first_unit + 2i + 1``."""
    count = len(composite.layers)
    pad = MAX_LAYERS - count
    kinds, colors, means, bases, tiles, sizes, levels, seeds = [], [], [], [], [], [], [], []
    for layer in composite.layers:
        kinds.append(_KINDS[layer.kind])
        colors.append(layer.color)
        if layer.kind == "exemplar":
            tables = byexample.bundled_tables(layer.exemplar)
            means.append(tables.mean)
            bases.append(tables.basis)
            sizes.append(tables.size)
            levels.append(tables.levels)
        else:
            means.append(np.zeros(3))
            bases.append(np.eye(3))
            sizes.append(1.0)
            levels.append(1.0)
        tiles.append(layer.tiles)
        seeds.append(layer.seed)
    f32 = np.float32
    return {
        "u_layer_count": count,
        "u_layer_kind": np.array(kinds + [0] * pad, np.int32).tobytes(),
        "u_layer_color": np.array(colors + [(0, 0, 0)] * pad, f32).tobytes(),
        "u_layer_mean": np.array(means + [np.zeros(3)] * pad, f32).tobytes(),
        # GLSL matrices are column-major: basis.T's rows are the columns.
        "u_layer_basis": np.array([b.T for b in bases] + [np.eye(3)] * pad, f32).tobytes(),
        "u_layer_tiles": np.array(tiles + [1.0] * pad, f32).tobytes(),
        "u_layer_size": np.array(sizes + [1.0] * pad, f32).tobytes(),
        "u_layer_levels": np.array(levels + [1.0] * pad, f32).tobytes(),
        "u_layer_seed": np.array(seeds + [0] * pad, np.uint32).tobytes(),
        "u_layer_transfer": np.array(
            [_TRANSFERS[layer.transfer.kind] if layer.transfer else 0
             for layer in composite.layers] + [0] * pad, np.int32).tobytes(),
        "u_layer_edges": np.array([_edges(layer) for layer in composite.layers]
                                  + [(0.0, 0.0)] * pad, f32).tobytes(),
        "u_layer_relief": np.array([layer.relief for layer in composite.layers] + [0.0] * pad,
                                   f32).tobytes(),
        "t_layer_image": np.array([first_unit + 2 * i for i in range(MAX_LAYERS)],
                                  np.int32).tobytes(),
        "t_layer_table": np.array([first_unit + 2 * i + 1 for i in range(MAX_LAYERS)],
                                  np.int32).tobytes(),
    }


def joint_uniforms(renderer, preset: Preset, composite: Composite, bias: bool = True) -> dict:
    """The joint filter's uniforms (``lib/composite_mask.glsl``): the mask's variance and each
    layer's weight over the plane (their far-field limits), the footprint up to which the
    mask's moments are exact, and each layer's bias there (:func:`joint_bias`; 0 without
    ``bias``)."""
    weights = stationary_weights(preset, composite)
    pad = [0.0] * (MAX_LAYERS - len(weights))
    biases = joint_bias(renderer, preset, composite) if bias else [0.0] * len(weights)
    return {
        "u_mask_variance": stationary_mask_variance(preset),
        "u_layer_plane_weight": np.array(weights + pad, np.float32).tobytes(),
        "u_layer_bias": np.array(biases + pad, np.float32).tobytes(),
        "u_mask_footprint_limit": mask_footprint_limit(preset),
    }


BIAS_PIXELS = 96
"""The side of the render :func:`joint_bias` averages: 96² pixels of a footprint σ_c wide,
about 64 x 64 cells for the bundled composites, so the average's sampling error (a weight
correlated over about a cell) is a few 10⁻³, under the plane weight's own (about 2 %)."""
_BIASES: dict[str, list[float]] = {}


def joint_bias(renderer, preset: Preset, composite: Composite) -> list[float]:
    """Each layer's bias (0 for the base): the Gaussian model's weight at the footprint of
    :func:`~stylize.engine.composite.mask_footprint_limit`, averaged over a
    :data:`BIAS_PIXELS`² render of that footprint, less the weight over the plane
    (:func:`~stylize.engine.composite.stationary_weights`). Filtering moves no mass, so the
    true weights average to the plane's at any footprint; the shader subtracts the bias in
    proportion to the footprint's width (``composite_joint_weight``). Measured once per preset
    and process, on this renderer (the GPU's own model, float32 and all)."""
    import json

    key = json.dumps([preset.to_dict(), [layer.transfer and layer.transfer.edges
                                         for layer in composite.layers]], sort_keys=True,
                     default=str)
    if key not in _BIASES:
        plane = stationary_weights(preset, composite)
        step = 2.0 * np.sqrt(mask_footprint_limit(preset)) / preset.frequency
        side = BIAS_PIXELS * step
        uv = (0.37, 0.61, 0.37 + side, 0.61 + side)
        biases = [0.0]
        for index in range(1, len(composite.layers)):
            # The layer's mask between two colours: only its weight is read.
            alone = Composite(layers=(Layer(kind="color"), replace(
                composite.layers[index], kind="color", exemplar=None, preset=None)))
            ((_, band),) = render_composite_bands(
                renderer, preset, (BIAS_PIXELS, BIAS_PIXELS), uv, band_rows=BIAS_PIXELS,
                composite=alone, bias=False)
            biases.append(float(band.weight.mean()) - plane[index])
        _BIASES[key] = biases
    return list(_BIASES[key])


def _sub_window(uv, size, y0: int, rows: int) -> tuple[float, float, float, float]:
    """The uv window of rows y0 … y0 + rows of a render of ``size`` over ``uv``."""
    u0, v0, u1, v1 = uv
    dv = (v1 - v0) / size[1]
    return (u0, v0 + y0 * dv, u1, v0 + (y0 + rows) * dv)


def render_composite(renderer, preset: Preset, size: tuple[int, int] = (1024, 1024),
                     uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
                     filter: str = "analytic", hierarchy: str = "joint",
                     progress: Callable[[int, int], None] | None = None,
                     bias: bool = True) -> CompositeResult:
    """The composite ``preset`` over ``uv`` at ``size`` (pixel layout of
    :meth:`Renderer.render_texture <stylize.engine.renderer.Renderer.render_texture>`);
    ``bias`` False: the joint filter's Gaussian model as it is (:func:`joint_bias`)."""
    ((_, result),) = render_composite_bands(renderer, preset, size, uv, band_rows=size[1],
                                            filter=filter, hierarchy=hierarchy,
                                            progress=progress, bias=bias)
    return result


def render_composite_bands(renderer, preset: Preset, size: tuple[int, int],
                           uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0), *,
                           band_rows: int, filter: str = "analytic", hierarchy: str = "joint",
                           progress: Callable[[int, int], None] | None = None,
                           composite: Composite | None = None, bias: bool = True
                           ) -> Iterator[tuple[int, CompositeResult]]:
    """The composite ``band_rows`` rows at a time, as ``render_texture_bands``: each band is
    the render of its own uv window, the same pixels as the whole image's. ``composite``
    replaces the preset's section (already checked), and ``bias`` False leaves the joint
    filter's bias out (:func:`joint_bias` measures it so)."""
    if filter not in FILTERS:
        raise ValueError(f"filter must be one of {FILTERS}, not {filter!r}")
    if hierarchy not in HIERARCHIES:
        raise ValueError(f"hierarchy must be one of {HIERARCHIES}, not {hierarchy!r}")
    if composite is None:
        composite = check_composite(preset)
    joint = filter == "analytic" and hierarchy == "joint"
    defines = noise_defines(filter, controls=False)
    defines["COMPOSITE_JOINT"] = int(joint)
    program = renderer.program("fullscreen.vert", "composite.frag", defines)
    vao = renderer.fullscreen(program)
    width, height = size
    bands = list(range(0, height, band_rows))
    total = len(bands)
    with renderer.resources() as exemplars:
        textures = {}
        for name in set(composite.exemplars()):
            textures[name] = upload_exemplar(exemplars, byexample.bundled_tables(name))
        uniforms = layer_uniforms(composite)
        if joint:
            uniforms.update(joint_uniforms(renderer, preset, composite, bias))
        for done, y0 in enumerate(bands, start=1):
            rows = min(band_rows, height - y0)
            window = _sub_window(uv, size, y0, rows)
            layers = [renderer.render_texture(layer.preset, size=(width, rows), uv=window,
                                              filter=filter)
                      if layer.kind == "preset" else None for layer in composite.layers]
            band = _draw(renderer, program, vao, preset, composite, (width, rows), window,
                         textures, uniforms, layers)
            del layers
            if progress:
                progress(done, total)
            yield y0, band


def _draw(renderer, program, vao, preset, composite, size, uv, textures, uniforms, layers
          ) -> CompositeResult:
    width, height = size
    with renderer.resources() as scope:
        renderer.bind_noise(program, preset, scope=scope)
        bind_view(program, preset, size, uv)
        set_uniforms(program, uniforms)
        for i, layer in enumerate(composite.layers):
            if layer.kind == "exemplar":
                image, table = textures[layer.exemplar]
            elif layer.kind == "preset":
                result = layers[i]
                image = scope.texture(size, 4, np.dstack([result.albedo, result.height]),
                                      filter=moderngl.NEAREST)
                table = scope.texture(size, 4, np.dstack(
                    [result.dhdu, result.dhdv, np.zeros((height, width, 2), np.float32)]),
                                      filter=moderngl.NEAREST)
            else:
                continue
            image.use(FIRST_UNIT + 2 * i)
            table.use(FIRST_UNIT + 2 * i + 1)
        tile_w, tile_h = min(TILE, width), min(TILE, height)
        fbo = scope.framebuffer([scope.texture((tile_w, tile_h)) for _ in range(2)])
        out0 = np.empty((height, width, 4), np.float32)
        out1 = np.empty((height, width, 4), np.float32)
        fbo.use()
        for y in range(0, height, TILE):
            for x in range(0, width, TILE):
                w, h = min(TILE, width - x), min(TILE, height - y)
                fbo.viewport = (0, 0, w, h)
                program["u_tile_origin"].value = (x, y)
                vao.render(moderngl.TRIANGLES, vertices=3)
                for attachment, out in ((0, out0), (1, out1)):
                    data = fbo.read(viewport=(0, 0, w, h), components=4,
                                    attachment=attachment, dtype="f4")
                    out[y : y + h, x : x + w] = np.frombuffer(data, np.float32).reshape(h, w, 4)
        renderer.check_error("render_composite")
    return CompositeResult(
        albedo=np.ascontiguousarray(out0[..., :3]), height=np.ascontiguousarray(out0[..., 3]),
        dhdu=np.ascontiguousarray(out1[..., 0]), dhdv=np.ascontiguousarray(out1[..., 1]),
        weight=np.ascontiguousarray(out1[..., 2]),
        mask_variance=np.ascontiguousarray(out1[..., 3]))


def render_composite_reference(renderer, preset: Preset, size: tuple[int, int],
                               uv: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
                               factor: int = 8, margin: int = 3) -> CompositeResult:
    """The brute-force composite: point sampled at ``factor``x (plus ``margin`` pixels each
    side), then filtered by the Gaussian pixel filter of σ = ½ pixel, as
    ``Renderer.render_texture_reference`` does for a plain noise."""
    from .reference import supersampled

    large, filtered = supersampled(
        lambda large_size, wide: render_composite(renderer, preset, large_size, wide,
                                                  filter="none"),
        size, uv, factor, margin)
    return CompositeResult(
        albedo=filtered(large.albedo), height=filtered(large.height),
        dhdu=filtered(large.dhdu), dhdv=filtered(large.dhdv), weight=filtered(large.weight),
        mask_variance=np.zeros((size[1], size[0]), np.float32))
