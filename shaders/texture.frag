#version 430
// A flat texture render: pixel (c, r) of the output is centred at
// uv = u_uv_origin + (c + 0.5, r + 0.5) * u_uv_per_pixel (row 0 first in the file), and noise
// space is uv * u_frequency. The Jacobian of noise space per pixel is diagonal and constant,
// so the footprint is Σ_P = σ² J Jᵀ = diag((σ Δp_x)², (σ Δp_y)²) with σ = 0.5 pixel (Eq. 5).
#include "lib/lcsn.glsl"

uniform vec2 u_uv_origin;
uniform vec2 u_uv_per_pixel;
uniform vec2 u_tile_origin;   // pixel offset of this tile in the whole image
uniform float u_frequency;    // cells per unit of uv

layout(location = 0) out vec4 out_albedo_height; // linear rgb albedo, height
layout(location = 1) out vec4 out_slopes;        // ∂h/∂u, ∂h/∂v, Gaussians evaluated, 1

#if LCSN_ADVECTED
// Video (stylize/video/noise.py): the noise of pixel (c, r) is at uv = texel (c, r) of
// t_coords instead, its footprint Σ_P = σ² J Jᵀ from the map's differences (lib/advect.glsl),
// and control maps, which cover the screen, are read through the map's local inverse.
#include "lib/advect.glsl"
#include "lib/footprint.glsl"
uniform sampler2D t_coords;   // RG: uv, one texel per output pixel, row 0 first
uniform vec2 u_view_size;     // output (W, H), pixels
uniform float u_screen_step;  // uv per pixel of the screen grid, 1 / H
uniform float u_step_limit;   // longest Jacobian column taken from the map, uv per pixel
layout(location = 2) out vec4 out_mean; // the analytic local mean: albedo, height

vec2 advected_coords(ivec2 texel, ivec2 size)
{
    return texelFetch(t_coords, clamp(texel, ivec2(0), size - 1), 0).xy;
}
#endif

void main()
{
    vec2 pixel = u_tile_origin + gl_FragCoord.xy;
#if LCSN_ADVECTED
    ivec2 texel = ivec2(pixel);
    ivec2 size = textureSize(t_coords, 0);
    vec2 here = advected_coords(texel, size);
    vec2 jx = u_frequency * advect_column(advect_difference(
        advected_coords(texel - ivec2(1, 0), size), here,
        advected_coords(texel + ivec2(1, 0), size), texel.x > 0, texel.x < size.x - 1),
        vec2(u_screen_step, 0.0), u_step_limit);
    vec2 jy = u_frequency * advect_column(advect_difference(
        advected_coords(texel - ivec2(0, 1), size), here,
        advected_coords(texel + ivec2(0, 1), size), texel.y > 0, texel.y < size.y - 1),
        vec2(0.0, u_screen_step), u_step_limit);
    vec2 p = here * u_frequency;
    vec3 footprint = footprint_covariance(jx, jy);
    advect_control_map(pixel, p, jx, jy, u_view_size, lcsn_control_matrix, lcsn_control_offset);
    lcsn_control_turn = advect_turn(jx, jy);
    LcsnFarField local = lcsn_far_field(p, footprint);
    out_mean = vec4(local.mean_albedo, local.mean_height);
#else
    vec2 p = (u_uv_origin + pixel * u_uv_per_pixel) * u_frequency;
    vec2 footprint_sigma = 0.5 * u_uv_per_pixel * u_frequency;
    vec3 footprint = vec3(footprint_sigma.x * footprint_sigma.x, 0.0,
                          footprint_sigma.y * footprint_sigma.y);
#endif
    LcsnSample s = lcsn_evaluate(p, footprint);
    out_albedo_height = vec4(s.albedo, s.height);
    // Slopes per unit of uv: ∂h/∂u = f ∂h/∂p.
    out_slopes = vec4(s.slope * u_frequency, s.evaluated, 1.0);
}
