"""What one draw of the mesh pass sets (:class:`~stylize.mesh.shading.MeshRenderer` draws
each :class:`~stylize.mesh.scene.MeshDraw` of a scene): the uniforms of its pose, material and
noise, the far field's limits of its slopes, a composite's layers and exemplars, and the
textures bound with them.
"""

from __future__ import annotations

import math

import numpy as np

from ..engine.kernel_pack import KernelPack, pack_kernel
from ..engine.model import MAX_GAUSSIANS, Preset
from ..engine.resources import set_uniforms
from .moments import (
    kernel_pair_constants,
    stationary_slope_excess_unit,
    stationary_slope_variance_unit,
)
from .scene import MeshDraw
from .settings import Shading


def is_composite(preset: Preset) -> bool:
    """Whether ``preset`` is a composite texture (a ``composite`` section)."""
    return "composite" in preset.extra


def composite_needs_bake(preset: Preset) -> bool:
    """Whether meshes shade the composite ``preset`` from its bake whatever the filter: it has
    a spot-noise preset layer, which the mesh pass does not evaluate per pixel."""
    from ..engine.composite import check_composite, has_preset_layer

    return is_composite(preset) and has_preset_layer(check_composite(preset))


COMPOSITE_UNIT = 5
"""First texture unit of a composite's layers (two each, ``composite_render.layer_uniforms``):
0 and 1 are the control maps', 2 and 3 the bake's, 4 the material's base colour."""

MATERIAL_TEXTURES = (
    # (the MeshDraw field, the uniform saying it is there, its sampler, its texture unit):
    # the base colour before the composite's units, the others past its 4 layers' last.
    ("base_color_texture", "u_base_texture", "t_base_color", 4),
    ("normal_texture", "u_normal_texture", "t_normal_map", 13),
    ("emissive_texture", "u_emissive_texture", "t_emissive", 14),
    ("occlusion_texture", "u_occlusion_texture", "t_occlusion", 15),
)


class DrawValues:
    """The per-draw half of :class:`~stylize.mesh.shading.MeshRenderer`, a base class of it,
    apart for its length: it uses the renderer's :meth:`far_limits`, :meth:`bake`,
    :meth:`material_texture` and :meth:`exemplar_textures` caches and its ``renderer``."""

    def draw_values(self, draw: MeshDraw, preset: Preset, mode: str, shading: Shading,
                    unit: float = 1.0) -> tuple[Preset, KernelPack, dict]:
        """(preset, its kernel pack, uniforms) of one draw: its pose, material and noise.
        ``unit`` is the world length one unit of triplanar or object noise coordinates spans
        (before ``shading.uv_scale``)."""
        # A draw's own preset brings its own bump; the render's comes through ``shading``.
        bump = shading.bump if draw.preset is None else draw.preset.bump
        preset = draw.preset if draw.preset is not None else preset
        pose = np.asarray(draw.pose, np.float64)
        linear = pose[:3, :3]
        values = {
            "u_world_from_model": pose,
            "u_normal_from_model": np.linalg.inv(linear).T,
            "u_handedness": 1.0 if np.linalg.det(linear) >= 0.0 else -1.0,
            "u_albedo_tint": tuple(float(t) for t in draw.tint),
            "u_roughness": draw.roughness if draw.roughness is not None else shading.roughness,
            "u_metallic": float(draw.metallic),
            "u_emissive": tuple(float(e) for e in draw.emissive),
            "u_frequency": preset.frequency,
            "u_bump": bump,
            # Object space to noise coordinates: the pose's mean scale makes the unit a world
            # length (exactly so for rigid and uniformly scaled poses).
            "u_object_scale": shading.uv_scale * abs(np.linalg.det(linear)) ** (1.0 / 3.0)
            / unit,
        }
        if mode == "analytic" and shading.slope_variance:
            pair_product, pair_mean = kernel_pair_constants(preset, MAX_GAUSSIANS)
            values.update(u_pair_product=pair_product, u_pair_mean=pair_mean)
            # The far field's limits from the noise's own slopes over the plane: with the cross
            # terms between spots the window's covariance tends to the measured variance, which
            # Campbell's theorem gives only for a Poisson process; without them, to the
            # modelled sum. The two-part lobe's excesses are scaled so that far away its share
            # holds the plane's measured mass of facets that reflect like the base
            # (plane_slopes.peak_share), in noise units: base = ½α² / (bump f)².
            roughness = values["u_roughness"]
            to_surface = bump * preset.frequency
            base = 0.5 * roughness * roughness / to_surface**2 if to_surface > 0 else math.inf
            plane_variance, scale = self.far_limits(preset, base)
            values.update(
                u_slope_moment_unit=(plane_variance if shading.slope_pairs
                                     else stationary_slope_variance_unit(preset)),
                u_slope_excess_unit=stationary_slope_excess_unit(preset) * scale,
                u_slope_excess_scale=scale)
        if mode == "mipmap":
            u0, v0, u1, v1 = draw.mesh.uv_bounds(shading.uv_scale)
            # Baked here, before the render's framebuffer is bound (a bake draws too).
            values.update(bake=self.bake(preset, (u0, v0, u1, v1), bump),
                          u_texture_from_uv=(
                1.0 / (u1 - u0), 1.0 / (v1 - v0), -u0 / (u1 - u0), -v0 / (v1 - v0)))
        if mode != "mipmap":
            values.update(self.composite_values(preset, mode))
        values["material_textures"] = []
        for field_name, flag, sampler, unit in MATERIAL_TEXTURES:
            image = getattr(draw, field_name)
            values.update({flag: int(image is not None), sampler: unit})
            if image is not None:
                values["material_textures"].append((unit, self.material_texture(image)))
        return preset, pack_kernel(preset), values

    def composite_values(self, preset: Preset, mode: str) -> dict:
        """A draw's composite uniforms and exemplar textures (``u_layer_count`` 0: the draw
        shades its noise's own albedo), for a program compiled with ``MESH_COMPOSITE``."""
        if not is_composite(preset) or composite_needs_bake(preset):
            return {"u_layer_count": 0}
        from ..engine.composite import check_composite
        from ..engine.composite_render import joint_uniforms, layer_uniforms

        composite = check_composite(preset)
        values = layer_uniforms(composite, COMPOSITE_UNIT)
        if mode == "analytic":
            values.update(joint_uniforms(self.renderer, preset, composite))
        values["exemplars"] = [(COMPOSITE_UNIT + 2 * i, self.exemplar_textures(layer.exemplar))
                               for i, layer in enumerate(composite.layers)
                               if layer.kind == "exemplar"]
        return values

    def bind_draw(self, program, draw_values: tuple[Preset, KernelPack, dict]) -> None:
        """Bind one draw's noise, bake, material and exemplar textures and set its uniforms
        (:meth:`draw_values`' output) on ``program``."""
        preset, pack, values = draw_values
        values = dict(values)
        self.renderer.bind_noise(program, preset, pack=pack)
        bake = values.pop("bake", None)
        if bake is not None:
            albedo, normal = bake
            albedo.use(2)
            normal.use(3)
            values.update(t_albedo=2, t_normal=3)
        for unit, texture in values.pop("material_textures", []):
            texture.use(unit)
        for unit, (image, table) in values.pop("exemplars", []):
            image.use(unit)
            table.use(unit + 1)
        set_uniforms(program, values)
